//! Run configuration (`meta-explore train --config configs/X.toml`): typed sections with
//! defaults, unknown keys rejected with the file and the key named. Sec. 4 of the paper gives
//! the defaults' sources where it has them.

mod data;
mod model;
mod train;

pub use data::{DataConfig, FeatureKind, WorldKind};
pub use model::{ModelConfig, ModelSize};
pub use train::{LossWeights, TrainConfig, PAPER_EXPLORE_GATE};

use crate::exploit::ExploitPolicy;
use me_sos::SosConfig;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `objects_named` without a pretrained encoder to embed the names with: rejected by
/// [`RunConfig::validate`] and, for configs built in code, by `Setup::open`.
pub const NAMED_NEEDS_MINILM: &str = "data.features = \"objects_named\" (or \"objpos_named\") needs model.size = \"minilm\" (the names are embedded with the pretrained encoder)";

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// The one seed of the run: data order, sampling, dropout, weight initialisation.
    pub seed: u64,
    pub data: DataConfig,
    pub model: ModelConfig,
    pub sos: SosConfig,
    pub train: TrainConfig,
    /// The back-translation speaker (`meta-explore speaker`); ignored by `train`.
    pub speaker: crate::speaker::SpeakerConfig,
}

/// A config that cannot be used: the file and what is wrong, with the key.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {msg}")]
pub struct ConfigError {
    pub file: String,
    pub msg: String,
}

/// A mode gate (`train.explore_gate`) is a probability in [0, 1].
pub fn valid_explore_gate(g: f64) -> bool {
    (0.0..=1.0).contains(&g)
}

/// A stop threshold (`train.stop_threshold`) is a probability in (0, 1].
pub fn valid_stop_threshold(t: f64) -> bool {
    t > 0.0 && t <= 1.0
}

impl RunConfig {
    pub fn from_toml(text: &str, file: &Path) -> Result<Self, ConfigError> {
        let err = |msg: String| ConfigError {
            file: file.display().to_string(),
            msg,
        };
        let c: RunConfig = toml::from_str(text).map_err(|e| err(e.to_string()))?;
        c.validate().map_err(err)?;
        Ok(c)
    }

    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: path.display().to_string(),
            msg: e.to_string(),
        })?;
        Self::from_toml(&text, path)
    }

    /// Values no run can use, named by key.
    pub fn validate(&self) -> Result<(), String> {
        if self.data.features == FeatureKind::File && self.data.feature_file.is_none() {
            return Err("data.features = \"file\" needs data.feature_file".into());
        }
        if self.data.features.named() && self.model.size != ModelSize::Minilm {
            return Err(NAMED_NEEDS_MINILM.into());
        }
        if self.data.word_match && !self.data.features.named() {
            return Err(
                "data.word_match = true needs named features (data.features = \"objects_named\" \
                 or \"objpos_named\"): it matches object names against the instruction"
                    .into(),
            );
        }
        if self.model.size == ModelSize::Minilm && self.model.pretrained.is_none() {
            return Err("model.size = \"minilm\" needs model.pretrained".into());
        }
        let m = &self.model;
        if m.hidden == 0 || m.heads == 0 || !m.hidden.is_multiple_of(m.heads) {
            return Err(format!(
                "model.hidden = {} must be a positive multiple of model.heads = {}",
                m.hidden, m.heads
            ));
        }
        // Sizes a model can be built with (a typo such as `lang_layers = 1e9` must not hang
        // or overflow `init`); the bounds are me-model's own.
        use me_model::lang::{MAX_LAYERS, MAX_ROWS, MAX_WIDTH};
        if m.hidden.max(m.map_hidden) > MAX_WIDTH {
            return Err(format!(
                "model.hidden and model.map_hidden must be at most {MAX_WIDTH}"
            ));
        }
        for (k, n) in [
            ("lang_layers", m.lang_layers),
            ("cross_layers", m.cross_layers),
            ("pano_layers", m.pano_layers),
            ("local_layers", m.local_layers),
        ] {
            if n > MAX_LAYERS {
                return Err(format!("model.{k} = {n} is above {MAX_LAYERS}"));
            }
        }
        if !(m.local_map_weight > 0.0 && m.local_map_weight < 1.0) {
            return Err(format!(
                "model.local_map_weight = {} must lie in (0, 1)",
                m.local_map_weight
            ));
        }
        if m.max_words == 0 || m.max_words > MAX_ROWS {
            return Err(format!(
                "model.max_words = {} must lie in 1..={MAX_ROWS}",
                m.max_words
            ));
        }
        if !(m.dropout.is_finite() && (0.0..1.0).contains(&m.dropout)) {
            return Err(format!("model.dropout = {} must lie in [0, 1)", m.dropout));
        }
        let map_set = m.map_hidden > 0 || m.map_heads > 0;
        if map_set
            && (m.map_hidden == 0 || m.map_heads == 0 || !m.map_hidden.is_multiple_of(m.map_heads))
        {
            return Err(format!(
                "model.map_hidden = {} and model.map_heads = {} go together: a positive multiple of a positive head count",
                m.map_hidden, m.map_heads
            ));
        }
        if m.tune_language_layers > 0 && !m.freeze_language {
            return Err(format!(
                "model.tune_language_layers = {} needs model.freeze_language = true (without it every layer learns)",
                m.tune_language_layers
            ));
        }
        let t = &self.train;
        if t.batch_size == 0 || t.max_steps == 0 || t.eval_batch == 0 || t.workers == 0 {
            return Err(
                "train.batch_size, train.eval_batch, train.max_steps and train.workers must be > 0"
                    .into(),
            );
        }
        if t.max_steps > MAX_ROWS / 2 {
            return Err(format!(
                "train.max_steps = {} is above {}",
                t.max_steps,
                MAX_ROWS / 2
            ));
        }
        if t.checkpoint_every == 0 {
            return Err("train.checkpoint_every must be > 0".into());
        }
        if !(0.0..=1.0).contains(&t.detour) {
            return Err(format!("train.detour = {} must lie in [0, 1]", t.detour));
        }
        if !(0.0..1.0).contains(&t.feature_dropout) {
            return Err(format!(
                "train.feature_dropout = {} must lie in [0, 1)",
                t.feature_dropout
            ));
        }
        if !(0.0..=1.0).contains(&t.augment_share) {
            return Err(format!(
                "train.augment_share = {} must lie in [0, 1]",
                t.augment_share
            ));
        }
        if !(0.0..1.0).contains(&t.ema_decay) {
            return Err(format!(
                "train.ema_decay = {} must lie in [0, 1) (0 = no averaging)",
                t.ema_decay
            ));
        }
        if let Some(th) = t.stop_threshold.filter(|&th| !valid_stop_threshold(th)) {
            return Err(format!(
                "train.stop_threshold = {th} must lie in (0, 1] (unset: the argmax stop)"
            ));
        }
        if !valid_explore_gate(t.explore_gate) {
            return Err(format!(
                "train.explore_gate = {} must lie in [0, 1] (0.5: the paper's gate)",
                t.explore_gate
            ));
        }
        if !crate::travel::valid_travel_cost(t.travel_cost) {
            return Err(format!(
                "train.travel_cost = {} must be a non-negative number (0 = the plain argmax)",
                t.travel_cost
            ));
        }
        if !(t.lr > 0.0 && t.lr.is_finite()) {
            return Err(format!("train.lr = {} must be a positive number", t.lr));
        }
        if !(t.language_lr_scale >= 0.0 && t.language_lr_scale.is_finite()) {
            return Err(format!(
                "train.language_lr_scale = {} must be a non-negative number",
                t.language_lr_scale
            ));
        }
        if !(0.0..=1.0).contains(&t.ml_weight) || !(0.0..=1.0).contains(&t.gamma) {
            return Err("train.ml_weight and train.gamma must lie in [0, 1]".into());
        }
        t.loss.validate("train.loss")?;
        let no_student = t.student_weight == 0.0 || t.student_from >= t.iters;
        if !t.distill_from.is_empty() && (no_student || t.a2c_iters > 0) {
            return Err(
                "train.distill_from distils at the decisions of DAgger's sampled student rollout: \
                 it needs train.student_weight > 0, train.student_from below train.iters and no \
                 A2C (train.a2c_iters = 0)"
                    .into(),
            );
        }
        self.speaker.validate()?;
        if let Some(w) = &t.student_loss {
            w.validate("train.student_loss")?;
        }
        self.data.objpos.validate()?;
        if self.train.exploit == ExploitPolicy::Learned && self.sos.learned_model.is_none() {
            return Err(
                "train.exploit = \"learned\" needs sos.learned_model (a model written by \
                 `analyze nav-score`)"
                    .into(),
            );
        }
        self.sos.validate()
    }
}

#[cfg(test)]
mod tests;
