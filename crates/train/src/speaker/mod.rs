//! Back-translation (Fried et al., NeurIPS 2018; EnvDrop, Tan et al., NAACL 2019): a speaker
//! learns to write instructions for the training paths, then writes them for new paths
//! sampled in the training houses; the agent trains on both (`data.augment`).
//!
//! - [`vocab`]: words; [`bleu`]: the speaker's metric; [`steps`]: a path as the speaker reads
//!   it; [`file`]: its weights, vocabulary and config in one safetensors file.
//! - [`corpus`]: a split's paths and instructions in padded batches; [`fit`]: training on a
//!   split's instructions, validated by loss and BLEU;
//!   [`write`]: path sampling and the augmented R2R file.

pub mod bleu;
pub mod corpus;
pub mod file;
pub mod fit;
pub mod steps;
pub mod vocab;
pub mod write;

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The `speaker` section of a run config: the speaker's network, its training and what it
/// writes. The world and per-view features are the config's own `data` section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SpeakerConfig {
    pub hidden: usize,
    pub heads: usize,
    pub encoder_layers: usize,
    pub decoder_layers: usize,
    pub dropout: f64,
    /// Words seen fewer times in the training instructions become `<unk>` (EnvDrop: 5).
    pub min_count: usize,
    /// Longest instruction in tokens, `<bos>` and `<eos>` included.
    pub max_words: usize,
    pub epochs: usize,
    pub batch_size: usize,
    /// Threads sharing each batch (data parallelism, as `train.workers`; a result depends on
    /// the count).
    pub workers: usize,
    pub lr: f64,
    pub warmup_iters: usize,
    pub weight_decay: f64,
    pub grad_clip: f64,
    pub label_smoothing: f64,
    /// The split whose loss and BLEU choose the kept weights (never val_unseen's houses).
    pub val_split: String,
    /// Instructions of the validation split written for BLEU (0: all).
    pub bleu_episodes: usize,
    /// Run folder: `speaker.safetensors` (the best by validation BLEU), `metrics.jsonl`, and
    /// with `keep_epochs` every epoch's `epoch-N.safetensors`.
    pub out: PathBuf,
    /// New paths to write instructions for.
    pub paths: usize,
    /// Nodes of a sampled path, inclusive (R2R's paths have 5 to 7).
    pub min_nodes: usize,
    pub max_nodes: usize,
    /// Shortest geodesic length of a sampled path in metres (R2R's: 5).
    pub min_distance: f64,
    /// 0 writes the likeliest word; above 0 samples from the softened distribution.
    pub temperature: f64,
    /// Directions read at each node (docs/DESIGN.md 5): 4 (ahead, left, right, behind) or 12
    /// (the whole panorama, every 30 degrees). `speaker write` reads it from the speaker file.
    pub headings: usize,
    /// Also write every epoch's weights as `epoch-N.safetensors` in `out`, to choose a speaker
    /// by how well the agent follows its instructions (`speaker write --split`, `eval
    /// --episodes`) rather than by BLEU.
    pub keep_epochs: bool,
}

impl Default for SpeakerConfig {
    fn default() -> Self {
        SpeakerConfig {
            hidden: 256,
            heads: 4,
            encoder_layers: 2,
            decoder_layers: 3,
            dropout: 0.3,
            min_count: 5,
            max_words: 80,
            epochs: 20,
            batch_size: 64,
            workers: 2,
            lr: 5e-4,
            warmup_iters: 200,
            weight_decay: 0.01,
            grad_clip: 5.0,
            label_smoothing: 0.1,
            val_split: "val_seen".into(),
            bleu_episodes: 0,
            out: PathBuf::from("checkpoints/speaker"),
            paths: 10_000,
            min_nodes: 5,
            max_nodes: 7,
            min_distance: 5.0,
            temperature: 0.0,
            headings: 4,
            keep_epochs: false,
        }
    }
}

impl SpeakerConfig {
    /// Values no speaker can use, named by key.
    pub fn validate(&self) -> Result<(), String> {
        if self.hidden == 0 || self.heads == 0 || !self.hidden.is_multiple_of(self.heads) {
            return Err(format!(
                "speaker.hidden = {} must be a positive multiple of speaker.heads = {}",
                self.hidden, self.heads
            ));
        }
        // The agent's bounds, so a typo cannot hang or overflow `init`.
        use me_model::lang::{MAX_LAYERS, MAX_WIDTH};
        if self.hidden > MAX_WIDTH {
            return Err(format!("speaker.hidden must be at most {MAX_WIDTH}"));
        }
        for (k, n) in [
            ("encoder_layers", self.encoder_layers),
            ("decoder_layers", self.decoder_layers),
        ] {
            if n > MAX_LAYERS {
                return Err(format!("speaker.{k} = {n} is above {MAX_LAYERS}"));
            }
        }
        if self.epochs == 0 {
            return Err("speaker.epochs must be at least 1".into());
        }
        if !steps::HEADING_CHOICES.contains(&self.headings) {
            return Err(format!(
                "speaker.headings = {} must be one of {:?}",
                self.headings,
                steps::HEADING_CHOICES
            ));
        }
        if !(self.dropout.is_finite() && (0.0..1.0).contains(&self.dropout)) {
            return Err(format!(
                "speaker.dropout = {} must lie in [0, 1)",
                self.dropout
            ));
        }
        if !(self.label_smoothing.is_finite() && (0.0..1.0).contains(&self.label_smoothing)) {
            return Err(format!(
                "speaker.label_smoothing = {} must lie in [0, 1)",
                self.label_smoothing
            ));
        }
        if self.max_words < 3 || self.max_words > 512 {
            return Err(format!(
                "speaker.max_words = {} must lie in 3..=512",
                self.max_words
            ));
        }
        if self.batch_size == 0 || self.workers == 0 {
            return Err("speaker.batch_size and speaker.workers must be positive".into());
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return Err(format!("speaker.lr = {} must be positive", self.lr));
        }
        if self.min_nodes < 2 || self.min_nodes > self.max_nodes || self.max_nodes > 16 {
            return Err(format!(
                "speaker.min_nodes = {} and max_nodes = {} must satisfy 2 <= min <= max <= 16",
                self.min_nodes, self.max_nodes
            ));
        }
        if !(self.min_distance.is_finite() && self.min_distance >= 0.0) {
            return Err(format!(
                "speaker.min_distance = {} must be a non-negative number of metres",
                self.min_distance
            ));
        }
        if !(self.temperature.is_finite() && self.temperature >= 0.0) {
            return Err(format!(
                "speaker.temperature = {} must be 0 or more",
                self.temperature
            ));
        }
        Ok(())
    }
}
