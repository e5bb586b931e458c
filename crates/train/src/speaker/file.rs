//! A speaker in one safetensors file: the network's tensors (PyTorch conventions, as the
//! agent's export), and in the metadata its config, its vocabulary and the per-view
//! features it was trained on, so that writing refuses other features.

use super::vocab::Vocab;
use crate::error::{Result, TrainError};
use burn::prelude::*;
use burn::store::{BurnToPyTorchAdapter, ModuleSnapshot, PyTorchToBurnAdapter, SafetensorsStore};
use me_model::io::{load_store, read_metadata};
use me_model::speaker::{SpeakerNet, SpeakerNetConfig};
use std::path::Path;

/// `format` metadata of a speaker file.
pub const FORMAT: &str = "meta-explore-speaker/1";

/// A trained speaker and what it reads and writes.
#[derive(Debug, Clone)]
pub struct SpeakerFile {
    pub net: SpeakerNet,
    pub config: SpeakerNetConfig,
    pub vocab: Vocab,
    /// `data.features` of the run it was trained in, with the view width.
    pub features: String,
}

pub fn save(
    net: &SpeakerNet,
    config: &SpeakerNetConfig,
    vocab: &Vocab,
    features: &str,
    path: &Path,
) -> Result<()> {
    let mut store = SafetensorsStore::from_bytes(None)
        .with_to_adapter(BurnToPyTorchAdapter)
        .metadata("format", FORMAT)
        .metadata(
            "config",
            serde_json::to_string(config).expect("config serialises"),
        )
        .metadata(
            "vocab",
            serde_json::to_string(&vocab.words).expect("words serialise"),
        )
        .metadata("features", features);
    let bad = |e: String| TrainError::Invalid(format!("{}: {e}", path.display()));
    net.save_into(&mut store).map_err(|e| bad(e.to_string()))?;
    let bytes = store.get_bytes().map_err(|e| bad(e.to_string()))?;
    me_env::io::write_atomic(path, &bytes)?;
    Ok(())
}

/// Loads a speaker written by [`save`]; every tensor must be present and fit.
pub fn load(path: &Path, device: &Device) -> Result<SpeakerFile> {
    let meta = read_metadata(path)?;
    let field = |k: &str| {
        meta.get(k).ok_or_else(|| {
            TrainError::Invalid(format!(
                "{}: no `{k}` in the metadata: not a meta-explore speaker (format {FORMAT})",
                path.display()
            ))
        })
    };
    if field("format")? != FORMAT {
        return Err(TrainError::Invalid(format!(
            "{}: metadata `format` is {:?}, not {FORMAT:?}",
            path.display(),
            field("format")?
        )));
    }
    let bad = |k: &str, e: serde_json::Error| {
        TrainError::Invalid(format!("{}: metadata `{k}`: {e}", path.display()))
    };
    let config: SpeakerNetConfig =
        serde_json::from_str(field("config")?).map_err(|e| bad("config", e))?;
    let words: Vec<String> = serde_json::from_str(field("vocab")?).map_err(|e| bad("vocab", e))?;
    if words.len() != config.vocab {
        return Err(TrainError::Invalid(format!(
            "{}: metadata `vocab` has {} words but `config` says {}",
            path.display(),
            words.len(),
            config.vocab
        )));
    }
    let mut net = config.init(device);
    let mut store = SafetensorsStore::from_file(path).with_from_adapter(PyTorchToBurnAdapter);
    load_store(&mut net, path, &mut store, |_| false, |_| false)?;
    Ok(SpeakerFile {
        net,
        config,
        vocab: Vocab::from_words(words),
        features: field("features")?.clone(),
    })
}
