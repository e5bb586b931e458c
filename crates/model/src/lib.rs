//! `me-model`: the networks of Meta-Explore (Sec. 3.2, Fig. 3 and 4) in burn 0.22.
//!
//! - [`lang`]: BERT language encoder, pretrained MiniLM weights from safetensors;
//!   [`tokenizer`]: WordPiece / word-level tokenizers.
//! - [`pano`]: panorama encoder over the 36 views; [`node`]: node tokens of the map.
//! - [`cross`]: LXMERT-style cross-modal layer with the graph-distance bias.
//! - [`heads`]: exploration policy, mode selector, progress monitor, object grounding, critic;
//!   [`local`]: DUET's fine-scale branch over the current panorama, fused with the map's scores.
//! - [`agent`]: the whole step network and its config; [`io`]: safetensors export / import;
//!   [`dropout`]: per-thread dropout masks (reproducible data-parallel workers).
//! - [`speaker`]: the instruction writer of back-translation (EnvDrop).
//!
//! Shapes are written `[B, N, D]`: batch, tokens, hidden width.

pub mod agent;
pub mod attention;
pub mod blas;
#[cfg(all(feature = "gemm-blas", not(feature = "openblas")))]
pub mod cblas;
pub mod cross;
pub mod device;
pub mod dropout;
pub mod error;
pub mod fixtures;
pub mod heads;
pub mod io;
pub mod lang;
pub mod language_cache;
pub mod layer;
pub mod local;
pub mod node;
pub mod pano;
pub mod speaker;
pub mod tokenizer;

pub use agent::{Agent, AgentConfig, MapInput, StepInput, StepOutput};
pub use device::DeviceKind;
pub use error::{ModelError, Result};
pub use language_cache::LanguageCache;
