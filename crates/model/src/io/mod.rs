//! Export / import of the whole agent as safetensors (Sec. "Export"): stable dotted names
//! (`lang.layers.0.attn.query.weight`, ...) from the module tree, PyTorch conventions in the
//! file (Linear weights `[out, in]`, LayerNorm `weight` / `bias`) so it loads anywhere, and the
//! [`AgentConfig`] as JSON in the metadata under `config`, so a file describes itself.

use crate::agent::{Agent, AgentConfig};
use crate::error::{ModelError, Result};
use burn::module::Module;
use burn::prelude::*;
use burn::store::{
    ApplyResult, BurnToPyTorchAdapter, BurnpackStore, FloatCastAdapter, ModuleAdapter,
    ModuleSnapshot, ModuleStore, PathFilter, PyTorchToBurnAdapter, SafetensorsStore,
};
use burn::tensor::DType;
use std::path::Path;

mod contents;
use contents::{check_language_layers, holds_language, is_language, top_layers_of};
pub use contents::{
    has_language, language_kept, language_top_layers, ExportOptions, LanguageKept, Precision,
    LANGUAGE_TOP_LAYERS, PRECISION, WITHOUT_LANGUAGE,
};

/// `format` metadata of an exported agent.
pub const FORMAT: &str = "meta-explore-agent/1";

/// Turns a load report into an error listing every missing, unexpected or mismatched tensor.
pub fn check_apply(
    path: &Path,
    r: &ApplyResult,
    ignorable: fn(&str) -> bool,
    absent: fn(&str) -> bool,
) -> Result<()> {
    let mut problems: Vec<String> = r.errors.iter().map(|e| format!("  {e}")).collect();
    problems.extend(
        r.missing
            .iter()
            .filter(|(name, _)| !absent(name))
            .map(|(name, _)| format!("  missing tensor {name}")),
    );
    problems.extend(
        r.unused
            .iter()
            .filter(|n| !ignorable(n))
            .map(|n| format!("  unexpected tensor {n}")),
    );
    if problems.is_empty() {
        Ok(())
    } else {
        Err(ModelError::Weights {
            file: path.display().to_string(),
            problems: problems.join("\n"),
        })
    }
}

/// Loads `store` (read from `path`) into `module`: every tensor must be present (unless
/// `absent` allows it: the module keeps its own) and fit, and every tensor of the file must be
/// used unless `ignorable`.
pub fn load_store<M: ModuleSnapshot, P: ModuleStore>(
    module: &mut M,
    path: &Path,
    store: &mut P,
    ignorable: fn(&str) -> bool,
    absent: fn(&str) -> bool,
) -> Result<()>
where
    P::Error: std::fmt::Display,
{
    apply_store(module, path, store, ignorable, absent).map(|_| ())
}

/// [`load_store`], returning what was applied.
fn apply_store<M: ModuleSnapshot, P: ModuleStore>(
    module: &mut M,
    path: &Path,
    store: &mut P,
    ignorable: fn(&str) -> bool,
    absent: fn(&str) -> bool,
) -> Result<ApplyResult>
where
    P::Error: std::fmt::Display,
{
    if !path.exists() {
        return Err(ModelError::Invalid(format!(
            "{} does not exist",
            path.display()
        )));
    }
    let r = module
        .load_from(store)
        .map_err(|e| ModelError::Invalid(format!("{}: {e}", path.display())))?;
    check_apply(path, &r, ignorable, absent)?;
    Ok(r)
}

/// Writes the agent's weights and config; atomic (temporary file, then rename).
pub fn save_safetensors(agent: &Agent, config: &AgentConfig, path: &Path) -> Result<()> {
    save_safetensors_with(agent, config, path, ExportOptions::ALL)
}

/// [`save_safetensors`], with the `lang.*` tensors that `options.language` keeps, stored in
/// `options.precision`.
pub fn save_safetensors_with(
    agent: &Agent,
    config: &AgentConfig,
    path: &Path,
    options: impl Into<ExportOptions>,
) -> Result<()> {
    let ExportOptions {
        language,
        precision,
    } = options.into();
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| ModelError::io(dir, e))?;
    let tmp = dir.join(format!(
        ".{}.tmp{}",
        path.file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default(),
        std::process::id()
    ));
    let config_json =
        serde_json::to_string(config).map_err(|e| ModelError::Invalid(format!("config: {e}")))?;
    let mut store = SafetensorsStore::from_file(&tmp)
        .with_to_adapter(BurnToPyTorchAdapter.chain(FloatCastAdapter::to(precision.dtype())))
        .metadata("format", FORMAT)
        .metadata("config", config_json);
    if precision != Precision::F32 {
        store = store.metadata(PRECISION, precision.name());
    }
    if language != LanguageKept::All {
        let mut keep = PathFilter::new().with_predicate(|p, _| !is_language(p));
        let kept: Vec<String> = language.layers(agent).map(|i| i.to_string()).collect();
        store = store.metadata(WITHOUT_LANGUAGE, "true");
        if !kept.is_empty() {
            keep = keep.with_regex(format!(r"^lang\.layers\.({})\.", kept.join("|")));
            store = store.metadata(LANGUAGE_TOP_LAYERS, kept.len().to_string());
        }
        store = store.filter(keep);
    }
    let saved = agent
        .save_into(&mut store)
        .map_err(|e| ModelError::Invalid(format!("{}: {e}", path.display())));
    if let Err(e) = saved {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    std::fs::rename(&tmp, path).map_err(|e| ModelError::io(path, e))
}

/// The metadata of a safetensors file, reading only its header (not the tensors).
pub fn read_metadata(path: &Path) -> Result<std::collections::HashMap<String, String>> {
    use std::io::Read;
    let bad = |msg: String| {
        ModelError::Invalid(format!(
            "{}: not a valid safetensors file: {msg}",
            path.display()
        ))
    };
    let mut f = std::fs::File::open(path).map_err(|e| ModelError::io(path, e))?;
    let file_len = f.metadata().map_err(|e| ModelError::io(path, e))?.len();
    let mut len = [0u8; 8];
    f.read_exact(&mut len)
        .map_err(|_| bad("shorter than its 8-byte header length".into()))?;
    let n = u64::from_le_bytes(len);
    if n > file_len.saturating_sub(8) || n > 100_000_000 {
        return Err(bad(format!("header length {n} does not fit the file")));
    }
    let mut header = vec![0u8; n as usize];
    f.read_exact(&mut header).map_err(|e| bad(e.to_string()))?;
    let v: serde_json::Value = serde_json::from_slice(&header).map_err(|e| bad(e.to_string()))?;
    Ok(v.get("__metadata__")
        .and_then(|m| m.as_object())
        .map(|m| {
            m.iter()
                .filter_map(|(k, v)| Some((k.clone(), v.as_str()?.to_string())))
                .collect()
        })
        .unwrap_or_default())
}

/// The config embedded in an exported agent.
pub fn read_config(path: &Path) -> Result<AgentConfig> {
    let meta = read_metadata(path)?;
    let text = meta.get("config").ok_or_else(|| {
        ModelError::Invalid(format!(
            "{}: no `config` in the metadata: not a meta-explore agent export",
            path.display()
        ))
    })?;
    let config: AgentConfig = serde_json::from_str(text)
        .map_err(|e| ModelError::Invalid(format!("{}: metadata `config`: {e}", path.display())))?;
    config
        .validate()
        .map_err(|e| ModelError::Invalid(format!("{}: metadata `config`: {e}", path.display())))?;
    Ok(config)
}

/// Loads weights into an existing agent; every tensor must be present and fit. An export
/// without the language encoder leaves `agent.lang` as it is (load the pretrained one first).
pub fn load_weights(agent: &mut Agent, path: &Path) -> Result<()> {
    load_exported(agent, path, false)
}

/// A part of the agent a training run may add to the one it starts from (`train.init`): the
/// grounding head's instruction match, new with `data.word_match`, and the fine-scale branch,
/// new with `model.local_layers`. It starts fresh.
fn is_new_head(path: &str) -> bool {
    path.starts_with("grounding.word_match.")
        || path.starts_with("grounding.match_logit.")
        || path.starts_with("local.")
}

/// [`load_weights`] for a run's starting point: the file may lack the parts of
/// [`is_new_head`] (an R2R agent starting REVERIE with the match head).
pub fn load_init_weights(agent: &mut Agent, path: &Path) -> Result<()> {
    load_exported(agent, path, true)
}

/// An export into `agent`; the language encoder may be absent when the file says so, and with
/// `new_heads` the parts of [`is_new_head`].
fn load_exported(agent: &mut Agent, path: &Path, new_heads: bool) -> Result<()> {
    // A file that does not exist is named by `load_store`.
    let meta = if path.exists() {
        read_metadata(path)?
    } else {
        Default::default()
    };
    let language = holds_language(&meta);
    let absent: fn(&str) -> bool = match (language, new_heads) {
        (true, false) => |_| false,
        (false, false) => is_language,
        (true, true) => is_new_head,
        (false, true) => |p| is_language(p) || is_new_head(p),
    };
    // An f16 export widens to the f32 the agent computes in; an f32 one passes through.
    let mut store = SafetensorsStore::from_file(path)
        .with_from_adapter(PyTorchToBurnAdapter.chain(FloatCastAdapter::to(DType::F32)))
        .allow_partial(true)
        .validate(true);
    let r = apply_store(agent, path, &mut store, |_| false, absent)?;
    if language {
        return Ok(());
    }
    let top = top_layers_of(path, &meta)?;
    check_language_layers(path, &r, top, agent.lang.top_range(top))
}

/// Builds the agent its file describes and loads its weights.
pub fn load_safetensors(path: &Path, device: &Device) -> Result<(Agent, AgentConfig)> {
    let config = read_config(path)?;
    let mut agent = config.init(device);
    load_weights(&mut agent, path)?;
    Ok((agent, config))
}

/// Writes a native burn checkpoint (`.bpk`) of the weights, for training state: it keeps
/// parameter ids, so an optimizer's state still matches after loading. The file is replaced
/// only once complete.
pub fn save_checkpoint(agent: &Agent, path: &Path) -> Result<()> {
    let mut store = BurnpackStore::from_file(path).overwrite(true);
    agent
        .save_into(&mut store)
        .map_err(|e| ModelError::Invalid(format!("{}: {e}", path.display())))
}

/// The bytes of a `.bpk` checkpoint (for callers that write files atomically themselves).
pub fn checkpoint_bytes(agent: &Agent) -> Result<Vec<u8>> {
    let mut store = BurnpackStore::from_bytes(None);
    agent
        .save_into(&mut store)
        .map_err(|e| ModelError::Invalid(format!("checkpoint: {e}")))?;
    let bytes = store
        .get_bytes()
        .map_err(|e| ModelError::Invalid(format!("checkpoint: {e}")))?;
    Ok(bytes.to_vec())
}

/// Loads a `.bpk` checkpoint written by [`save_checkpoint`] into an agent of the same config.
pub fn load_checkpoint(agent: &mut Agent, path: &Path) -> Result<()> {
    let mut store = BurnpackStore::from_file(path)
        .allow_partial(true)
        .validate(true);
    load_store(agent, path, &mut store, |_| false, |_| false)
}

/// Number of scalar parameters.
pub fn parameter_count(agent: &Agent) -> usize {
    agent.num_params()
}
