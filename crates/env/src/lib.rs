//! `me-env`: the navigation environment of Meta-Explore, without any learning.
//!
//! Matterport3D navigation graphs ([`graph`], [`paths`]) in the simulator's conventions
//! ([`geometry`]), R2R / REVERIE / SOON episodes ([`datasets`]), REVERIE object annotations
//! ([`objects`], [`categories`]), dense objects from `objpos.json` ([`scene_objects`]),
//! per-view features ([`features`]) with instruction-object match channels ([`word_match`]), a batched environment
//! ([`batch`]), the built-in synthetic world ([`synth`]), the standard metrics ([`metrics`],
//! [`score`]), data validation ([`check`]), learning-free baselines ([`baselines`]) and small
//! hand-checkable graphs for tests ([`fixtures`]).

pub mod baselines;
pub mod batch;
pub mod categories;
pub mod check;
pub mod datasets;
pub mod episode;
pub mod error;
pub mod features;
pub mod fixtures;
pub mod geometry;
pub mod graph;
pub mod io;
pub mod metrics;
pub mod names;
pub mod objects;
pub mod paths;
pub mod scene_objects;
pub mod score;
pub mod source;
pub mod synth;
pub mod word_match;
pub mod world;

pub use datasets::DataDir;
pub use episode::{Dataset, Episode};
pub use error::{EnvError, Result};
pub use graph::NavGraph;
pub use world::World;
