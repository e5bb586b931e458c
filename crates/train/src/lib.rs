//! `me-train`: the Meta-Explore agent and everything that joins the environment, the Scene
//! Object Spectrum and the model (Sec. 3.2-3.4, supplementary Algorithm 1).
//!
//! - [`setup`]: a run's world, features, tokenizer, architecture and spectra from its
//!   [`config`]; [`views`]: panorama inputs; [`map`]: the topological map; [`batch`]: maps
//!   padded into the model's step input.
//! - [`rollout`], [`decide`] and [`walk`]: the agent loop, forward-only (mode gate, exploration,
//!   exploitation by [`exploit`], map paths walked edge by edge), leaving a
//!   [`me_report::record`] per episode and the decisions' inputs; [`replay`]: the batched training pass over them;
//!   [`tensors`]: host <-> tensor helpers.
//! - [`expert`] (DAgger labels), [`losses`], [`rl`] and [`objective`] (DAgger and A2C
//!   objectives), [`iteration`] (one worker's rollouts and objective), [`workers`] (data
//!   parallelism over the batch), [`optim`] (global-norm clipping, schedule), [`trainer`] (the loop),
//!   [`loading`] (the agent a run starts from or evaluates), [`checkpoint`] (the run folder),
//!   [`evaluate`].
//! - [`language`] (the frozen encoder's instruction cache) and [`object_names`] (label
//!   embeddings of the `objects_named` features).
//! - Viewpoint spectra ([`me_report::spectra`]), the navigation-score analysis and the
//!   pictures live in `me-report`, which does not depend on burn.
//! - [`augment`]: augmented training episodes (`data.augment`); [`speaker`]: back-translation (EnvDrop): the speaker that writes instructions for new
//!   training paths, read back through `data.augment`.
//! - [`error`]: the crate's error, naming files and keys.

pub mod arrival;
pub mod augment;
pub mod batch;
pub mod checkpoint;
pub mod config;
pub mod decide;
pub mod ema;
pub mod ensemble;
pub mod episode_files;
pub mod error;
pub mod evaluate;
pub mod expert;
pub mod exploit;
pub mod grounding;
pub mod iteration;
pub mod language;
pub mod loading;
pub mod local_views;
pub mod log;
pub mod losses;
pub mod map;
pub mod members;
pub mod model_step;
pub mod object_names;
pub mod objective;
pub mod optim;
pub mod replay;
pub mod rl;
pub mod rollout;
pub mod setup;
pub mod speaker;
pub mod tensors;
pub mod threads;
pub mod trainer;
pub mod travel;
pub mod validation;
pub mod views;
pub mod walk;
pub mod workers;
