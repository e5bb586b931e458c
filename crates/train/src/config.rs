//! Run configuration (`meta-explore train --config configs/X.toml`): typed sections with
//! defaults, unknown keys rejected with the file and the key named. Sec. 4 of the paper gives
//! the defaults' sources where it has them.

use crate::exploit::ExploitPolicy;
use me_env::scene_objects::ObjposConfig;
use me_env::synth::SynthConfig;
use me_model::layer::Activation;

/// `objects_named` without a pretrained encoder to embed the names with: rejected by
/// [`RunConfig::validate`] and, for configs built in code, by `Setup::open`.
pub const NAMED_NEEDS_MINILM: &str = "data.features = \"objects_named\" (or \"objpos_named\") needs model.size = \"minilm\" (the names are embedded with the pretrained encoder)";
use me_model::DeviceKind;
use me_sos::SosConfig;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// The one seed of the run: data order, sampling, dropout, weight initialisation.
    pub seed: u64,
    pub data: DataConfig,
    pub model: ModelConfig,
    pub sos: SosConfig,
    pub train: TrainConfig,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DataConfig {
    /// `synth`: the built-in synthetic world (section `synth`); `dir`: a data directory from
    /// `dir`, `--data-dir` or `METAEXPLORE_DATA`.
    pub world: String,
    /// Data directory (world `dir`); `--data-dir` overrides it.
    pub dir: Option<PathBuf>,
    /// r2r, reverie or soon.
    pub dataset: String,
    pub train_split: String,
    pub val_splits: Vec<String>,
    /// Per-view features: `objects` (from the REVERIE boxes), `objects_named` (the same plus
    /// each view's mean object-name embedding from the pretrained encoder; the grounding head
    /// then reads the names too) or `file` (`feature_file`).
    /// `objpos` and `objpos_named`: as `objects` and `objects_named`, over the dense objects
    /// of `objpos.json` in sight of each viewpoint (section `objpos`, `me_env::scene_objects`).
    pub features: String,
    pub feature_file: Option<PathBuf>,
    pub objpos: ObjposConfig,
    pub synth: SynthConfig,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    pub device: DeviceKind,
    /// `minilm`: the pretrained MiniLM-L6 language encoder from `pretrained`; `small`: a small
    /// encoder trained from scratch with `tokenizer` (the synthetic demo).
    pub size: String,
    /// Folder with `model.safetensors`, `config.json` and `tokenizer.json` (size `minilm`).
    pub pretrained: Option<PathBuf>,
    /// `tokenizer.json` (size `small`).
    pub tokenizer: PathBuf,
    /// Size `small` only: width, attention heads and layers of the language encoder (the map
    /// layers share width and heads; MiniLM fixes them at 384 / 12 / 6).
    pub hidden: usize,
    pub heads: usize,
    pub lang_layers: usize,
    /// Cross-modal layers `n_x` and panorama layers `n_pano`.
    pub cross_layers: usize,
    pub pano_layers: usize,
    pub max_words: usize,
    /// Dropout of the layers trained from scratch (the `small` language encoder's too; MiniLM
    /// keeps its own `hidden_dropout_prob`, and a frozen encoder runs without any).
    pub dropout: f64,
    /// Keep the language encoder's weights fixed (the pretrained MiniLM): much cheaper
    /// backward and optimiser steps.
    pub freeze_language: bool,
    /// Width and heads of the map layers (panorama encoder, node tokens, cross-modal layers,
    /// heads), set together; 0 = the language encoder's (384 / 12 for MiniLM). A narrower map
    /// adds a learnt word projection and makes every navigation step several times cheaper.
    pub map_hidden: usize,
    pub map_heads: usize,
    /// Feed-forward non-linearity of the layers trained from scratch (map layers, and the
    /// `small` language encoder): `gelu` (BERT's) or `relu` (far cheaper on CPU). MiniLM keeps
    /// its own GELU.
    pub activation: Activation,
    /// A LayerNorm on the projected view features before the angle and navigability terms
    /// join them (as DUET's `img_layer_norm`): the sparse object histograms then enter each
    /// view token at the scale of the other terms instead of a few per cent of it.
    pub view_norm: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LossWeights {
    pub mode: f64,
    pub progress: f64,
    pub corr: f64,
    pub il: f64,
    pub og: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    pub iters: usize,
    pub batch_size: usize,
    /// Data-parallel worker threads per iteration (the batch is split between them, the
    /// gradients summed): 2 uses both cores of a 2-core machine. A run repeats exactly for
    /// the same `seed` and `workers`.
    pub workers: usize,
    pub lr: f64,
    pub warmup_iters: usize,
    pub weight_decay: f64,
    /// Global gradient-norm clip.
    pub grad_clip: f64,
    /// Step budget `T` per episode (exploitation steps count too).
    pub max_steps: usize,
    /// DAgger: weight of the teacher-forced rollout; the student rollout samples.
    pub ml_weight: f64,
    /// DAgger: weight of the sampled student rollout (DUET: 1).
    pub student_weight: f64,
    /// DAgger: iterations of teacher forcing alone before the student rollout joins (0 = from
    /// the first). A model from scratch learns fastest from the teacher; the student's own
    /// off-path states are what calibrate the mode selector.
    pub student_from: usize,
    pub loss: LossWeights,
    /// DAgger: the student rollout's own term weights (default: `loss`). E.g. `il = 0` lets the
    /// student's off-path states teach the mode selector and progress monitor without
    /// retraining the explorer on the expert's labels.
    pub student_loss: Option<LossWeights>,
    /// A2C finetuning after `iters` DAgger iterations.
    pub a2c_iters: usize,
    /// The first this many A2C iterations train the critic (and the other terms) but not the
    /// actor's `L_RL`: a DAgger checkpoint's critic is untrained, and advantages against it
    /// are noise that the policy would follow.
    pub a2c_critic_warmup: usize,
    pub gamma: f64,
    pub entropy: f64,
    pub exploit: ExploitPolicy,
    /// Teacher rollouts leave the ground-truth path at a step with this probability
    /// (mode-selector demonstrations).
    pub detour: f64,
    /// Environmental dropout of the view-feature channels in training rollouts (per episode,
    /// the same channels in every view; 0 = off). See `RolloutOptions::feature_dropout`.
    pub feature_dropout: f64,
    /// Weights to start from (`.bpk` of a run or exported `.safetensors`), e.g. the DAgger
    /// checkpoint that A2C finetunes.
    pub init: Option<PathBuf>,
    /// Checkpoint (and evaluate the val splits) every this many iterations.
    pub checkpoint_every: usize,
    /// Episodes per val split evaluated during training (0 = all; `eval` always runs all).
    pub eval_episodes: usize,
    pub eval_batch: usize,
    /// The split whose SPL picks `best.bpk`.
    pub select_split: String,
    /// Run folder: checkpoints, metrics.jsonl, eval outputs.
    pub out: PathBuf,
}

impl Default for DataConfig {
    fn default() -> Self {
        DataConfig {
            world: "synth".into(),
            dir: None,
            dataset: "r2r".into(),
            train_split: "train".into(),
            val_splits: vec!["val_seen".into(), "val_unseen".into()],
            features: "objects".into(),
            feature_file: None,
            objpos: ObjposConfig::default(),
            synth: SynthConfig::default(),
        }
    }
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            device: DeviceKind::Ndarray,
            size: "small".into(),
            pretrained: None,
            tokenizer: PathBuf::from("configs/synth_tokenizer.json"),
            hidden: 128,
            heads: 4,
            lang_layers: 2,
            cross_layers: 4,
            pano_layers: 2,
            max_words: 80,
            dropout: 0.1,
            freeze_language: false,
            map_hidden: 0,
            map_heads: 0,
            activation: Activation::Gelu,
            view_norm: false,
        }
    }
}

impl Default for LossWeights {
    fn default() -> Self {
        LossWeights {
            mode: 1.0,
            progress: 1.0,
            corr: 1.0,
            il: 1.0,
            og: 1.0,
        }
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            iters: 1000,
            batch_size: 8,
            workers: 1,
            lr: 1e-4,
            warmup_iters: 100,
            weight_decay: 0.01,
            grad_clip: 2.0,
            max_steps: 15,
            ml_weight: 0.2,
            student_weight: 1.0,
            student_from: 0,
            loss: LossWeights::default(),
            student_loss: None,
            a2c_iters: 0,
            a2c_critic_warmup: 0,
            gamma: 0.9,
            entropy: 0.01,
            exploit: ExploitPolicy::Spectral,
            detour: 0.2,
            feature_dropout: 0.0,
            init: None,
            checkpoint_every: 200,
            eval_episodes: 0,
            eval_batch: 16,
            select_split: "val_unseen".into(),
            out: PathBuf::from("checkpoints/run"),
        }
    }
}

/// A config that cannot be used: the file and what is wrong, with the key.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {msg}")]
pub struct ConfigError {
    pub file: String,
    pub msg: String,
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
        if me_env::Dataset::parse(&self.data.dataset).is_none() {
            return Err(format!(
                "data.dataset = {:?}: use r2r, reverie or soon",
                self.data.dataset
            ));
        }
        if !matches!(self.data.world.as_str(), "synth" | "dir") {
            return Err(format!(
                "data.world = {:?}: use synth or dir",
                self.data.world
            ));
        }
        match (self.data.features.as_str(), &self.data.feature_file) {
            ("objects" | "objects_named" | "objpos" | "objpos_named", _) | ("file", Some(_)) => {}
            ("file", None) => return Err("data.features = \"file\" needs data.feature_file".into()),
            (f, _) => {
                return Err(format!(
                "data.features = {f:?}: use objects, objects_named, objpos, objpos_named or file"
            ))
            }
        }
        if self.data.features.ends_with("_named") && self.model.size != "minilm" {
            return Err(NAMED_NEEDS_MINILM.into());
        }
        match (self.model.size.as_str(), &self.model.pretrained) {
            ("small", _) | ("minilm", Some(_)) => {}
            ("minilm", None) => return Err("model.size = \"minilm\" needs model.pretrained".into()),
            (s, _) => return Err(format!("model.size = {s:?}: use small or minilm")),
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
        ] {
            if n > MAX_LAYERS {
                return Err(format!("model.{k} = {n} is above {MAX_LAYERS}"));
            }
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
        if !(t.lr > 0.0 && t.lr.is_finite()) {
            return Err(format!("train.lr = {} must be a positive number", t.lr));
        }
        if !(0.0..=1.0).contains(&t.ml_weight) || !(0.0..=1.0).contains(&t.gamma) {
            return Err("train.ml_weight and train.gamma must lie in [0, 1]".into());
        }
        self.data.objpos.validate()?;
        self.sos.validate()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
    }

    #[test]
    fn unknown_keys_and_wrong_types_name_the_file_and_key() {
        let e = parse("[train]\nlrr = 1e-4\n").unwrap_err().to_string();
        assert!(e.contains("configs/x.toml") && e.contains("lrr"), "{e}");
        let e = parse("[sos]\nboxes = \"lidar\"\n").unwrap_err().to_string();
        assert!(e.contains("lidar") || e.contains("boxes"), "{e}");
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
    fn sizes_no_model_can_be_built_with_are_refused_by_key() {
        // Found by tests/fuzz_loaders.rs: each of these validated, then panicked or hung in
        // the agent's `init`.
        for (bad, key) in [
            ("[model]\ndropout = 1.5", "model.dropout"),
            ("[model]\ndropout = -1.0", "model.dropout"),
            ("[model]\nlang_layers = 1000000000", "model.lang_layers"),
            ("[model]\ncross_layers = 1000000000", "model.cross_layers"),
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
