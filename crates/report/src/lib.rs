//! `me-report`: what runs leave behind and what is drawn from it, without burn.
//!
//! - [`record`]: the per-episode decision log that `eval` writes as `episodes.jsonl`.
//! - [`spectra`]: viewpoint Scene Object Spectra from the environment's boxes (Sec. 3.3), for
//!   the agent's exploitation and for the analyses.
//! - [`nav_analysis`] and [`augment`]: S_nav against path fidelity on augmented trajectories
//!   (supplementary Fig. 7); [`nav_variants`] and [`nav_diagnosis`]: issue 16's variants of the
//!   score and why the paper's does not track it on real data.
//! - [`study`]: the recipe study's table, read from its runs' folders.
//! - [`plot`], [`bars`], [`lines`] and [`viz`]: SVG charts and top-down maps (Fig. 9); [`svg`]:
//!   what they share.

pub mod augment;
pub mod bars;
pub mod lines;
pub mod nav_analysis;
pub mod nav_diagnosis;
pub mod nav_variants;
pub mod plot;
pub mod record;
pub mod spectra;
pub mod study;
pub mod svg;
pub mod viz;
