//! What the network reads, opened for [`Setup`](super::Setup): the language side (MiniLM's
//! folder, tokenizer and configuration, or the small encoder's) and the per-view features,
//! with the object-name and instruction-word embeddings of the named kinds.

use super::resolve;
use crate::config::{FeatureKind, ModelConfig, ModelSize, RunConfig, NAMED_NEEDS_MINILM};
use crate::error::{Result, TrainError};
use crate::object_names::TextEmbedder;
use me_env::features::{FeatureFile, FeatureSource};
use me_env::names::NameEmbeddings;
use me_env::scene_objects::dense_annotations;
use me_env::source::Loaded;
use me_env::Dataset;
use me_model::lang::BertConfig;
use me_model::layer::Activation;
use me_model::tokenizer::InstructionTokenizer;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The language side of the architecture: MiniLM's folder, tokenizer and configuration
/// (size `minilm`), or the small trainable encoder's.
pub(super) struct Language {
    pub(super) pretrained: Option<PathBuf>,
    pub(super) tokenizer: InstructionTokenizer,
    pub(super) bert: BertConfig,
}

impl Language {
    pub(super) fn open(dir: Option<&Path>, m: &ModelConfig) -> Result<Self> {
        let pretrained = (m.size == ModelSize::Minilm).then(|| {
            resolve(
                dir,
                m.pretrained.as_deref().unwrap_or(Path::new("minilm-l6")),
            )
        });
        let (tokenizer, bert) = match &pretrained {
            Some(p) => {
                let tok = InstructionTokenizer::from_file(&p.join("tokenizer.json"), m.max_words)?;
                (tok, BertConfig::from_hf_json(&p.join("config.json"))?)
            }
            None => {
                let tok =
                    InstructionTokenizer::from_file(&resolve(dir, &m.tokenizer), m.max_words)?;
                let bert = BertConfig::new()
                    .with_vocab_size(tok.vocab_size())
                    .with_hidden(m.hidden)
                    .with_heads(m.heads)
                    .with_layers(m.lang_layers)
                    .with_intermediate(4 * m.hidden)
                    .with_max_position(m.max_words.max(128))
                    .with_activation(non_default(m.activation))
                    .with_dropout(m.dropout); // the whole model's dropout, the small encoder's too
                (tok, bert)
            }
        };
        Ok(Language {
            pretrained,
            tokenizer,
            bert,
        })
    }
}

/// The per-view features (`data.features`) with, for the named kinds, the object-name
/// embeddings and (with `data.word_match`) the instruction-word embeddings.
pub(super) struct Views {
    pub(super) source: FeatureSource,
    pub(super) names: Option<Arc<NameEmbeddings>>,
    pub(super) words: Option<Arc<NameEmbeddings>>,
}

impl Views {
    /// `extra`: instructions beyond the data set's splits (augmented data, episode files)
    /// whose words the word match must know too.
    pub(super) fn open(
        config: &RunConfig,
        loaded: &Loaded,
        (dir, extra): (Option<&Path>, &[&str]),
        language: &Language,
        phase: &dyn Fn(&str),
    ) -> Result<Self> {
        let kind = config.data.features;
        // `objpos*`: the BBox objects plus every named objpos object in sight (docs/DESIGN.md 3).
        let annotations = if kind.dense() {
            phase("placing objpos objects");
            Arc::new(dense_annotations(&loaded.world, &config.data.objpos))
        } else {
            loaded.world.annotations.clone()
        };
        let plain = |source| Views {
            source,
            names: None,
            words: None,
        };
        match (kind, &config.data.feature_file) {
            (FeatureKind::File, Some(f)) => Ok(plain(FeatureSource::File(Arc::new(
                FeatureFile::open(&resolve(dir, f))?,
            )))),
            (FeatureKind::File, None) => Err(TrainError::Invalid(
                "data.features = \"file\" needs data.feature_file".into(),
            )),
            (FeatureKind::Objects | FeatureKind::Objpos, _) => {
                Ok(plain(FeatureSource::Objects(annotations)))
            }
            (FeatureKind::ObjectsNamed | FeatureKind::ObjposNamed, _) => {
                let p = language
                    .pretrained
                    .as_ref()
                    .ok_or_else(|| TrainError::Invalid(NAMED_NEEDS_MINILM.into()))?;
                phase("embedding object names");
                let device = config.model.device.device(false);
                let embedder = TextEmbedder::load(
                    &language.tokenizer,
                    &language.bert,
                    &p.join("model.safetensors"),
                    &device,
                )?;
                let names = Arc::new(embedder.object_names(&loaded.world.annotations)?);
                let words = if config.data.word_match {
                    phase("embedding instruction words");
                    let mut vocab = instruction_vocabulary(loaded, config.data.dataset)?;
                    vocab.extend(me_env::word_match::vocabulary(extra.iter().copied()));
                    vocab.sort();
                    vocab.dedup();
                    Some(Arc::new(embedder.embed(&vocab, str::to_string)?))
                } else {
                    None
                };
                Ok(Views {
                    source: FeatureSource::NamedObjects {
                        annotations,
                        names: names.clone(),
                        words: words.clone(),
                    },
                    names: Some(names),
                    words,
                })
            }
        }
    }
}

/// The content words of every instruction of every split of `dataset` the source holds, so
/// that any split a run evaluates finds its words embedded.
fn instruction_vocabulary(loaded: &Loaded, dataset: Dataset) -> Result<Vec<String>> {
    let mut episodes = Vec::new();
    for split in loaded.splits(dataset) {
        episodes.extend(loaded.episodes(dataset, &split)?);
    }
    Ok(me_env::word_match::vocabulary(
        episodes.iter().map(|e| e.instruction.as_str()),
    ))
}

/// GELU is written as `None` in the architecture, as before the option existed, so weights
/// files of either age compare equal to the config that made them.
pub(super) fn non_default(a: Activation) -> Option<Activation> {
    (a != Activation::default()).then_some(a)
}
