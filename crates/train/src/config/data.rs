//! The `data` section: which world, data set, splits and per-view features a run reads.

use me_env::scene_objects::ObjposConfig;
use me_env::synth::SynthConfig;
use me_env::Dataset;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Where a run's world comes from (`data.world`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WorldKind {
    /// The built-in synthetic world (section `synth`).
    #[default]
    Synth,
    /// A data directory from `data.dir`, `--data-dir` or `METAEXPLORE_DATA`.
    Dir,
}

/// Per-view features (`data.features`; docs/DESIGN.md 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeatureKind {
    /// Category histograms of the REVERIE boxes.
    #[default]
    Objects,
    /// `objects` plus each view's mean object-name embedding from the pretrained encoder.
    ObjectsNamed,
    /// As `objects`, over the dense objects of `objpos.json` in sight (section `objpos`).
    Objpos,
    /// As `objects_named`, over the dense objects.
    ObjposNamed,
    /// A feature file (`data.feature_file`), e.g. written by `meta-explore features`.
    File,
}

impl FeatureKind {
    /// Whether the features carry object-name embeddings (they need MiniLM).
    pub fn named(self) -> bool {
        matches!(self, FeatureKind::ObjectsNamed | FeatureKind::ObjposNamed)
    }

    /// Whether the objects are the dense `objpos.json` ones.
    pub fn dense(self) -> bool {
        matches!(self, FeatureKind::Objpos | FeatureKind::ObjposNamed)
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DataConfig {
    pub world: WorldKind,
    /// Data directory (world `dir`); `--data-dir` overrides it.
    pub dir: Option<PathBuf>,
    pub dataset: Dataset,
    pub train_split: String,
    pub val_splits: Vec<String>,
    /// Per-view features; with names (`*_named`) the grounding head reads the names too.
    pub features: FeatureKind,
    pub feature_file: Option<PathBuf>,
    /// Append to each view, with `*_named` features, how well its object names match the
    /// instruction's words (me_env::word_match; 8 channels). Changes the architecture.
    pub word_match: bool,
    pub objpos: ObjposConfig,
    pub synth: SynthConfig,
    /// Augmented training episodes: R2R-format files, gzip-compressed when named `*.gz`
    /// (`meta-explore speaker write` makes them; EnvDrop's published `aug_paths.json` has the same form), in the training houses
    /// only, mixed into each batch by `train.augment_share`. Relative paths resolve against
    /// the data directory when it holds them, else the working directory.
    pub augment: Vec<PathBuf>,
    /// Episode files in the data set's format (gzip when `*.gz`), each a split of its own
    /// named by its file name without `.json`/`.gz` (e.g. the speaker's instructions for
    /// val_seen's paths, `speaker write --split val_seen`), for `val_splits` and `eval`
    /// (`eval --episodes` adds to it). Any house of the world; relative paths as `augment`.
    pub episode_files: Vec<PathBuf>,
}

impl Default for DataConfig {
    fn default() -> Self {
        DataConfig {
            world: WorldKind::Synth,
            dir: None,
            dataset: Dataset::R2r,
            train_split: "train".into(),
            val_splits: vec!["val_seen".into(), "val_unseen".into()],
            features: FeatureKind::Objects,
            feature_file: None,
            word_match: false,
            objpos: ObjposConfig::default(),
            synth: SynthConfig::default(),
            augment: Vec::new(),
            episode_files: Vec::new(),
        }
    }
}
