//! `me-train`: the Meta-Explore agent and everything that joins the environment, the Scene
//! Object Spectrum and the model. So far:
//!
//! - [`map`]: the topological map; [`batch`]: maps padded into the model's step input.
//! - [`config`]: the typed run config; [`expert`]: DAgger labels; [`losses`]: Sec. 3.4 losses;
//!   [`optim`]: global-norm clipping and the learning-rate schedule; [`rl`]: A2C rewards.
//! - [`exploit`]: the exploitation policies' local-goal search (Algorithm 1).
//! - [`spectra`]: viewpoint SOS from the environment's boxes; [`nav_analysis`] and
//!   [`augment`]: the supplementary's Fig. 7; [`plot`]: SVG charts.
//!
//! Still to come (issue 4): the episode loop, DAgger and A2C training, evaluation.

pub mod augment;
pub mod batch;
pub mod checkpoint;
pub mod config;
pub mod error;
pub mod evaluate;
pub mod expert;
pub mod exploit;
pub mod losses;
pub mod map;
pub mod nav_analysis;
pub mod objective;
pub mod optim;
pub mod plot;
pub mod record;
pub mod rl;
pub mod rollout;
pub mod setup;
pub mod spectra;
pub mod trainer;
pub mod views;
pub mod viz;
