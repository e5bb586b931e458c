//! Everything a run needs besides the network, built once from its [`RunConfig`]: the world
//! and its episodes, per-view features, the tokenizer, the agent's architecture, the Scene
//! Object Spectrum of every viewpoint and the reference SOS of every category (Sec. 3.3).

mod inputs;

use crate::augment::load_augmented;
use crate::config::{ModelSize, RunConfig, WorldKind};
use crate::episode_files::{load_episode_files, EpisodeFile};
use crate::error::{Result, TrainError};
use crate::exploit::PathScorer;
use crate::grounding::soon_target;
use inputs::{non_default, Language, Views};
use me_env::episode::{SoonBox, Target};
use me_env::features::FeatureSource;
use me_env::names::NameEmbeddings;
use me_env::source::Loaded;
use me_env::word_match::MATCH_PARTS;
use me_env::{Dataset, Episode};
use me_model::tokenizer::InstructionTokenizer;
use me_model::AgentConfig;
use me_report::spectra::{build_stats, node_spectra, object_vocab, NodeSpectra, SpectrumMaker};
use me_sos::learned::LearnedScore;
use me_sos::{ObjectVocab, Sos, TokenOrder};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub struct Setup {
    pub config: RunConfig,
    pub loaded: Loaded,
    pub dataset: Dataset,
    pub features: FeatureSource,
    pub tokenizer: InstructionTokenizer,
    pub agent: AgentConfig,
    /// SOS of every viewpoint of every scan, by graph node.
    pub spectra: NodeSpectra,
    /// Reference SOS per mpcat40 category (`None`: no statistics for it).
    pub references: Vec<Option<Sos>>,
    pub vocab: ObjectVocab,
    /// The pretrained language encoder's folder (size `minilm`), resolved once.
    pub pretrained: Option<PathBuf>,
    /// Object-name embeddings (`objects_named` features): the grounding head's name tokens.
    pub names: Option<Arc<NameEmbeddings>>,
    /// Instruction-word embeddings for the grounding head's per-object match: with
    /// `data.word_match` on a data set that grounds (REVERIE, SOON).
    pub match_words: Option<Arc<NameEmbeddings>>,
    /// The fitted path score of the `learned` policy (`sos.learned_model`).
    pub learned: Option<LearnedScore>,
    /// The augmented training episodes of `data.augment` (none without it), read once.
    pub augmented: Vec<Episode>,
    /// `data.episode_files`: splits of their own, by name.
    pub episode_files: Vec<EpisodeFile>,
}

/// `sos.learned_model`, refused when it was fitted on other boxes or tokens than `sos` gives
/// (its features would come from another distribution).
fn load_learned(path: &Path, sos: &me_sos::SosConfig) -> Result<LearnedScore> {
    let err = |e: String| TrainError::Invalid(format!("sos.learned_model: {e}"));
    let m = LearnedScore::load(path).map_err(err)?;
    let want = me_report::nav_analysis::fit_label(sos);
    if m.fitted_on != want {
        return Err(err(format!(
            "{} was fitted on {}, but this config's [sos] gives {want}",
            path.display(),
            m.fitted_on
        )));
    }
    Ok(m)
}

/// What the agent loop needs of an episode besides its observations.
#[derive(Debug, Clone)]
pub struct EpisodeInfo {
    pub start: usize,
    /// Goal nodes (empty on test splits).
    pub goals: Vec<usize>,
    /// Ground-truth path nodes (just the start on test splits).
    pub path: Vec<usize>,
    /// Instruction token ids.
    pub tokens: Vec<u32>,
    /// Reference SOS of the instruction's object tokens, in instruction order (Sec. 3.3).
    pub references: Vec<Sos>,
    /// REVERIE's target object id.
    pub target_object: Option<String>,
}

impl Setup {
    /// Whether the agent names a target object (REVERIE: RGS / RGSPL score its id; SOON: FSR /
    /// FSPL score its direction).
    pub fn grounds(&self) -> bool {
        grounds(self.config.data.dataset)
    }

    /// The object SOON's target boxes show: at each goal viewpoint the annotated object the box
    /// holds ([`soon_target`]), the most frequent over the goals (ties: the smallest id).
    fn soon_target(&self, scan: &str, boxes: &HashMap<String, SoonBox>) -> Option<String> {
        let ann = &self.loaded.world.annotations;
        let mut votes: BTreeMap<&str, usize> = BTreeMap::new();
        for (vp, b) in boxes {
            if let Some(o) = soon_target(ann.objects(scan, vp), b) {
                *votes.entry(o.id.as_str()).or_default() += 1;
            }
        }
        let most = votes.values().copied().max()?;
        votes
            .into_iter()
            .find(|(_, n)| *n == most)
            .map(|(id, _)| id.to_string())
    }
}

/// The data directory of a `world = "dir"` run, checked to exist (`None` for the synthetic
/// world).
fn data_dir(config: &RunConfig) -> Result<Option<&Path>> {
    let dir = match config.data.world {
        WorldKind::Dir => Some(config.data.dir.as_deref().ok_or_else(|| {
            TrainError::Invalid(
                "data.world = \"dir\" needs a data directory: pass --data-dir DIR or set \
                 METAEXPLORE_DATA (scripts/fetch_data.sh fetches one)"
                    .into(),
            )
        })?),
        WorldKind::Synth => None,
    };
    match dir {
        Some(d) if !d.is_dir() => Err(TrainError::Invalid(format!(
            "data directory {} does not exist (see scripts/fetch_data.sh)",
            d.display()
        ))),
        _ => Ok(dir),
    }
}

/// The SOS of every viewpoint (statistics from the train scans) and the reference SOS of
/// every category (Sec. 3.3).
fn spectra_and_references(
    loaded: &Loaded,
    sos: &me_sos::SosConfig,
) -> Result<(NodeSpectra, Vec<Option<Sos>>)> {
    let world = &loaded.world;
    let stats = build_stats(world, &loaded.train_scans()?, sos);
    let maker =
        SpectrumMaker::new(world, sos, &stats).map_err(|e| TrainError::Invalid(e.to_string()))?;
    let scans: Vec<String> = world.graphs.keys().cloned().collect();
    let (spectra, _) = node_spectra(&maker, &scans, || {});
    let mut ex = maker.extractor();
    let references = (0..=40u8)
        .map(|k| me_sos::reference_sos(k, &stats, sos.reference, &mut ex))
        .collect();
    Ok((spectra, references))
}

impl EpisodeInfo {
    /// Geodesic distance from `node` to the nearest goal (infinite without goals).
    pub fn goal_distance(&self, g: &me_env::NavGraph, node: usize) -> f64 {
        me_env::metrics::goal_distance(g, node, &self.goals)
    }
}

fn json<T: serde::Serialize>(v: &T) -> serde_json::Value {
    serde_json::to_value(v).unwrap_or_default()
}

/// Whether the agent of `dataset` names a target object: REVERIE and SOON.
fn grounds(dataset: Dataset) -> bool {
    matches!(dataset, Dataset::Reverie | Dataset::Soon)
}

/// A path of the config: relative paths resolve against the data directory when it holds
/// them, else against the working directory.
pub fn resolve(data_dir: Option<&Path>, p: &Path) -> PathBuf {
    match data_dir {
        Some(d) if p.is_relative() && d.join(p).exists() => d.join(p),
        _ => p.to_path_buf(),
    }
}

/// The architecture `m` sets on an agent whose inputs (language encoder, view features,
/// steps, object tokens) `inputs` fixes.
fn with_model(inputs: AgentConfig, m: &crate::config::ModelConfig) -> AgentConfig {
    inputs
        .with_pano_layers(m.pano_layers)
        .with_cross_layers(m.cross_layers)
        .with_dropout(m.dropout)
        .with_map_hidden((m.map_hidden > 0).then_some(m.map_hidden))
        .with_map_heads((m.map_heads > 0).then_some(m.map_heads))
        .with_activation(non_default(m.activation))
        .with_view_norm(m.view_norm.then_some(true))
        .with_local_layers((m.local_layers > 0).then_some(m.local_layers))
        .with_local_map_weight((m.local_layers > 0).then_some(m.local_map_weight))
}

impl Setup {
    /// The architecture of another run's agent on this setup's inputs (an ensemble member,
    /// [`crate::ensemble`]): its `[model]`, refused when it reads other inputs than this run
    /// (data set, view features, word match, language encoder, T), which would be another
    /// distribution, or has the fine-scale branch (whose views the shared map does not keep
    /// per member). `source` names the other run's config in the error.
    pub fn member_architecture(&self, other: &RunConfig, source: &Path) -> Result<AgentConfig> {
        let (a, b) = (&self.config, other);
        let same = [
            (
                "data.dataset",
                json(&a.data.dataset) == json(&b.data.dataset),
            ),
            (
                "data.features",
                json(&a.data.features) == json(&b.data.features),
            ),
            (
                "data.feature_file",
                a.data.feature_file == b.data.feature_file,
            ),
            ("data.word_match", a.data.word_match == b.data.word_match),
            ("data.objpos", json(&a.data.objpos) == json(&b.data.objpos)),
            ("model.size", json(&a.model.size) == json(&b.model.size)),
            ("model.pretrained", a.model.pretrained == b.model.pretrained),
            ("model.tokenizer", a.model.tokenizer == b.model.tokenizer),
            ("model.hidden", a.model.hidden == b.model.hidden),
            ("model.heads", a.model.heads == b.model.heads),
            (
                "model.lang_layers",
                a.model.lang_layers == b.model.lang_layers,
            ),
            ("model.max_words", a.model.max_words == b.model.max_words),
            ("train.max_steps", a.train.max_steps == b.train.max_steps),
            // The small encoder is built from this run's activation (MiniLM has its own).
            (
                "model.activation",
                a.model.size == ModelSize::Minilm
                    || json(&a.model.activation) == json(&b.model.activation),
            ),
        ];
        if let Some((field, _)) = same.iter().find(|(_, same)| !same) {
            return Err(TrainError::Invalid(format!(
                "{}: {field} differs from this run's, so its agent reads other inputs and cannot \
                 join this run (as an ensemble member or a distillation teacher)",
                source.display()
            )));
        }
        if a.model.local_layers > 0 || b.model.local_layers > 0 {
            return Err(TrainError::Invalid(format!(
                "{}: an ensemble of agents, or distillation teachers, with the fine-scale branch \
                 (model.local_layers) is not supported",
                source.display()
            )));
        }
        Ok(with_model(self.agent.clone(), &other.model))
    }

    /// Loads the world, features, tokenizer and spectra. `phase` announces slow steps.
    pub fn open(config: RunConfig, phase: &dyn Fn(&str)) -> Result<Self> {
        let dataset = config.data.dataset;
        let dir = data_dir(&config)?;
        phase("loading the world");
        let loaded = Loaded::open(dir, &config.data.synth, true)?;
        let language = Language::open(dir, &config.model)?;
        let augmented = load_augmented(&loaded, &config.data, dir)?;
        let episode_files = load_episode_files(&loaded, &config.data, dir)?;
        let extra: Vec<&str> = augmented
            .iter()
            .chain(episode_files.iter().flat_map(|f| &f.episodes))
            .map(|e| e.instruction.as_str())
            .collect();
        let views = Views::open(&config, &loaded, (dir, &extra), &language, phase)?;
        let match_words = views.words.filter(|_| grounds(dataset));
        let m = &config.model;
        if m.tune_language_layers > language.bert.layers {
            return Err(TrainError::Invalid(format!(
                "model.tune_language_layers = {} is above the language encoder's {} layers",
                m.tune_language_layers, language.bert.layers
            )));
        }
        let inputs = AgentConfig::new(language.bert)
            .with_view_dim(views.source.dim())
            .with_max_steps((config.train.max_steps + 2).max(32))
            .with_object_name_dim(views.names.as_ref().map(|e| e.dim()))
            .with_object_match_dim(match_words.as_ref().map(|_| MATCH_PARTS));
        let agent = with_model(inputs, m);
        phase("scene object spectra");
        let (spectra, references) = spectra_and_references(&loaded, &config.sos)?;
        let vocab = object_vocab(&loaded.world, &config.sos);
        let learned = match &config.sos.learned_model {
            Some(p) => Some(load_learned(p, &config.sos)?),
            None => None,
        };
        Ok(Setup {
            config,
            loaded,
            dataset,
            features: views.source,
            tokenizer: language.tokenizer,
            agent,
            spectra,
            references,
            vocab,
            pretrained: language.pretrained,
            names: views.names,
            match_words,
            learned,
            augmented,
            episode_files,
        })
    }

    /// The path score of the `spectral` and `learned` policies.
    pub fn scorer(&self) -> PathScorer<'_> {
        PathScorer {
            kind: self.config.sos.score,
            learned: self.learned.as_ref(),
            margin: self.config.sos.learned_margin,
        }
    }

    /// A split's episodes: a data set split, or a `data.episode_files` file by its name.
    pub fn episodes(&self, split: &str) -> Result<Vec<Episode>> {
        match self.episode_files.iter().find(|f| f.name == split) {
            Some(f) => Ok(f.episodes.clone()),
            None => Ok(self.loaded.episodes(self.dataset, split)?),
        }
    }

    /// The loop's view of each episode: nodes, tokens, object references.
    pub fn prepare(&self, episodes: &[Episode]) -> Result<Vec<EpisodeInfo>> {
        let world = &self.loaded.world;
        episodes
            .iter()
            .map(|e| {
                let g = world.graph(&e.scan)?;
                let node = |v: &String| g.require(v).map_err(TrainError::from);
                let order = if e.dataset == Dataset::Soon {
                    TokenOrder::ReversedSentences
                } else {
                    TokenOrder::Appearance
                };
                let references = self
                    .vocab
                    .object_tokens(&e.instruction, order)
                    .iter()
                    .filter_map(|t| self.references.get(t.category as usize).cloned().flatten())
                    .collect();
                Ok(EpisodeInfo {
                    start: node(&e.path[0])?,
                    goals: e.goals.iter().map(node).collect::<Result<_>>()?,
                    path: e.path.iter().map(node).collect::<Result<_>>()?,
                    tokens: self.tokenizer.encode(&e.instruction)?,
                    references,
                    target_object: match &e.target {
                        Target::Object(o) => Some(o.clone()),
                        Target::SoonBoxes(boxes) => self.soon_target(&e.scan, boxes),
                        Target::None => None,
                    },
                })
            })
            .collect()
    }
}
