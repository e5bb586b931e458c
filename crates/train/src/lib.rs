//! `me-train`: the Meta-Explore agent and everything that joins the environment, the Scene
//! Object Spectrum and the model. So far: the topological map ([`map`]) and its
//! tensors ([`batch`]), the typed run config ([`config`]), the DAgger expert ([`expert`]), the exploitation policies' local-goal
//! search ([`exploit`]), the losses ([`losses`]), viewpoint spectra
//! ([`spectra`]) and the navigation score analysis of the supplementary's Fig. 7
//! ([`nav_analysis`]).

pub mod augment;
pub mod batch;
pub mod config;
pub mod expert;
pub mod exploit;
pub mod losses;
pub mod map;
pub mod nav_analysis;
pub mod plot;
pub mod spectra;
