//! `me-sos`: the Scene Object Spectrum of Meta-Explore (Sec. 3.3, supplementary 1.2), pinned
//! in docs/DESIGN.md section 3.
//!
//! - [`pano`]: a box in one of the 36 views -> a rectangle of the panorama.
//! - [`spectrum`]: [`scene_object_spectrum`] — per-category masks, 2D FFT, `(K, eta)` matrix.
//! - [`reference`]: median box statistics and the reference SOS of an object token.
//! - [`navigation`]: [`navigation_score`], Eq. (1), and the order-aware variant.
//! - [`learned`]: a small fitted score over a trajectory's token-node similarities (issue 16).
//! - [`tokens`]: object tokens of an instruction (supplementary 2.2).
//! - [`stats`]: Pearson and Spearman correlations.
//!
//! No dependency on the environment or on burn: callers hand in plain boxes and categories.
//! nDS and nDTW (suppl. Eq. 3) are navigation metrics and live once, in `me-env::metrics`.

pub mod config;
pub mod learned;
pub mod navigation;
pub mod pano;
pub mod reference;
pub mod spectrum;
pub mod stats;
pub mod tokens;

pub use config::{BoxSource, InvalidConfig, ScoreKind, SosConfig};
pub use navigation::{navigation_score, ordered_navigation_score};
pub use reference::{reference_sos, ReferenceKind, SosStats};
pub use spectrum::{scene_object_spectrum, Skipped, Sos, SosExtractor, ViewBox};
pub use tokens::{ObjectToken, ObjectVocab, TokenOrder};
