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
mod tests {
    use super::*;
    use me_env::Dataset;

    fn parse(text: &str) -> Result<RunConfig, ConfigError> {
        RunConfig::from_toml(text, Path::new("configs/x.toml"))
    }

    #[test]
    fn defaults_and_overrides() {
        let c =
            parse("seed = 3\n[train]\nlr = 5e-5\nexploit = \"homing\"\n[sos]\neta = 16\n").unwrap();
        assert_eq!(c.seed, 3);
        assert_eq!(c.train.lr, 5e-5);
        assert_eq!(c.train.exploit, ExploitPolicy::Homing);
        assert_eq!(c.sos.eta, 16);
        assert_eq!(c.train.batch_size, TrainConfig::default().batch_size);
        assert_eq!(parse("").unwrap(), RunConfig::default());
        let c = parse("[train]\nstudent_from = 7\n[train.student_loss]\nil = 0.0\n").unwrap();
        assert_eq!(c.train.student_from, 7);
        let sl = c.train.student_loss.unwrap();
        assert_eq!((sl.il, sl.mode), (0.0, LossWeights::default().mode));
        let e = parse("[train.student_loss]\nill = 0.0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("ill"), "{e}");
        let c = parse("[train.loss]\nil_stop = 3.0\n").unwrap();
        assert_eq!((c.train.loss.il_stop, c.train.loss.il), (3.0, 1.0));
        for (text, key) in [
            ("[train.loss]\nil_stop = -1.0\n", "train.loss.il_stop"),
            ("[train.loss]\nmode = nan\n", "train.loss.mode"),
            ("[train.student_loss]\nil = -0.5\n", "train.student_loss.il"),
            ("[train]\nexplore_gate = nan\n", "train.explore_gate"),
            ("[train]\nexplore_gate = 1.5\n", "train.explore_gate"),
        ] {
            let e = parse(text).unwrap_err().to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
    }

    /// Every `.toml` the repository ships under `configs/` and `checkpoints/{published,
    /// experiments}/` (run configs, exports', stage configs) parses and validates: a renamed or
    /// misspelt key in one of them would otherwise surface only when a user runs it.
    #[test]
    fn every_shipped_config_loads() {
        fn tomls(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
            let entries =
                std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
            for e in entries {
                let p = e.unwrap().path();
                if p.is_dir() {
                    tomls(&p, out);
                } else if p.extension().is_some_and(|x| x == "toml") {
                    out.push(p);
                }
            }
        }
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut files = Vec::new();
        for dir in [
            "configs",
            "checkpoints/published",
            "checkpoints/experiments",
        ] {
            tomls(&root.join(dir), &mut files);
        }
        for f in &files {
            RunConfig::load(f).unwrap_or_else(|e| panic!("{e}"));
        }
        assert!(files.len() > 50, "only {} configs found", files.len());
    }

    #[test]
    fn unknown_keys_and_wrong_types_name_the_file_and_key() {
        let e = parse("[train]\nlrr = 1e-4\n").unwrap_err().to_string();
        assert!(e.contains("configs/x.toml") && e.contains("lrr"), "{e}");
        let e = parse("[sos]\nboxes = \"lidar\"\n").unwrap_err().to_string();
        assert!(e.contains("lidar") || e.contains("boxes"), "{e}");
        // Issue 16's keys: a score that is not one, and combinations that mean nothing.
        let e = parse("[sos]\nscore = \"vqa\"\n").unwrap_err().to_string();
        assert!(e.contains("vqa") || e.contains("score"), "{e}");
        let e = parse("[sos]\nocclusion = true\n").unwrap_err().to_string();
        assert!(e.contains("sos.occlusion"), "{e}");
        let e = parse("[sos]\nlearned_margin = 0.1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sos.learned_model"), "{e}");
        let e = parse("[train]\nexploit = \"learned\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("sos.learned_model"), "{e}");
        let ok = "[sos]\nboxes = \"objpos\"\nocclusion = true\nroom_objects = true\nscore = \"ordered\"\n";
        assert!(parse(ok).is_ok());
        let e = parse("[train]\nbatch_size = \"eight\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("batch_size"), "{e}");
        let e = parse("[model]\nsize = \"minilm\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("model.pretrained"), "{e}");
        let e = parse("[data]\nsynth = { seeds = 3 }\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("seeds"), "{e}");
    }

    #[test]
    fn enum_keys_name_the_key_and_the_allowed_values() {
        for (section, key, allowed) in [
            ("data", "world", "dir"),
            ("data", "dataset", "reverie"),
            ("data", "features", "objpos_named"),
            ("model", "size", "minilm"),
        ] {
            let e = parse(&format!("[{section}]\n{key} = \"bogus\"\n"))
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(key) && e.contains("bogus") && e.contains(allowed),
                "{key}: {e}"
            );
        }
        let c =
            parse("[data]\nworld = \"dir\"\ndataset = \"soon\"\nfeatures = \"objpos\"\n").unwrap();
        assert_eq!(c.data.world, WorldKind::Dir);
        assert_eq!(c.data.dataset, Dataset::Soon);
        assert!(c.data.features.dense() && !c.data.features.named());
        let e = parse("[data]\nfeatures = \"objects_named\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("needs model.size"), "{e}");
    }

    #[test]
    fn tuned_language_layers_need_a_frozen_encoder_and_a_usable_rate() {
        for (bad, key) in [
            ("[model]\ntune_language_layers = 1", "model.freeze_language"),
            (
                "[train]\nlanguage_lr_scale = -0.1",
                "train.language_lr_scale",
            ),
            (
                "[train]\nlanguage_lr_scale = nan",
                "train.language_lr_scale",
            ),
        ] {
            let e = parse(bad).unwrap_err().to_string();
            assert!(e.contains(key), "{bad}: {e}");
        }
        let ok = parse("[model]\nfreeze_language = true\ntune_language_layers = 1\n[train]\nlanguage_lr_scale = 0.1")
            .unwrap();
        assert_eq!(
            (ok.model.tune_language_layers, ok.train.language_lr_scale),
            (1, 0.1)
        );
    }

    #[test]
    fn sizes_no_model_can_be_built_with_are_refused_by_key() {
        // Found by tests/fuzz_loaders.rs: each of these validated, then panicked or hung in
        // the agent's `init`.
        for (bad, key) in [
            ("[model]\ndropout = 1.5", "model.dropout"),
            ("[model]\ndropout = -1.0", "model.dropout"),
            ("[model]\nlang_layers = 1000000000", "model.lang_layers"),
            ("[model]\ncross_layers = 1000000000", "model.cross_layers"),
            ("[model]\nlocal_layers = 1000000000", "model.local_layers"),
            ("[model]\nlocal_map_weight = 1.0", "model.local_map_weight"),
            ("[model]\nhidden = 1048576\nheads = 4", "model.hidden"),
            ("[model]\nmax_words = 0", "model.max_words"),
            (
                "[train]\nmax_steps = 18446744073709551615",
                "train.max_steps",
            ),
        ] {
            let e = parse(bad).unwrap_err().to_string();
            assert!(e.contains(key), "{bad}: {e}");
        }
    }

    #[test]
    fn map_width_and_heads_come_together() {
        let ok = parse("[model]\nmap_hidden = 128\nmap_heads = 4\n").unwrap();
        assert_eq!((ok.model.map_hidden, ok.model.map_heads), (128, 4));
        for bad in [
            "map_hidden = 128",
            "map_heads = 4",
            "map_hidden = 130\nmap_heads = 4",
        ] {
            let e = parse(&format!("[model]\n{bad}\n")).unwrap_err().to_string();
            assert!(e.contains("model.map_hidden"), "{bad}: {e}");
        }
    }
}
