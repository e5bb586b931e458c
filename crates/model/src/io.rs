//! Export / import of the whole agent as safetensors (Sec. "Export"): stable dotted names
//! (`lang.layers.0.attn.query.weight`, ...) from the module tree, PyTorch conventions in the
//! file (Linear weights `[out, in]`, LayerNorm `weight` / `bias`) so it loads anywhere, and the
//! [`AgentConfig`] as JSON in the metadata under `config`, so a file describes itself.

use crate::agent::{Agent, AgentConfig};
use crate::error::{ModelError, Result};
use burn::module::Module;
use burn::prelude::*;
use burn::store::{
    ApplyResult, BurnToPyTorchAdapter, BurnpackStore, ModuleSnapshot, ModuleStore, PathFilter,
    PyTorchToBurnAdapter, SafetensorsStore,
};
use std::path::Path;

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

/// Metadata key of an export without the language encoder's tensors (`"true"`): a frozen
/// pretrained encoder (MiniLM) is the published file itself, so the export need not repeat it.
pub const WITHOUT_LANGUAGE: &str = "without_language";

/// Metadata key of an export [`WITHOUT_LANGUAGE`] that still holds the encoder's top layers,
/// trained on the frozen rest (their number).
pub const LANGUAGE_TOP_LAYERS: &str = "language_top_layers";

/// The language encoder's tensors an export keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LanguageKept {
    /// All of them: the file is the whole agent.
    All,
    /// Only its top `n` layers (0: none), the ones trained on a frozen pretrained encoder
    /// that the loader reads first ([`WITHOUT_LANGUAGE`]).
    Top(usize),
}

impl LanguageKept {
    /// The indices of `agent`'s encoder layers kept (with `All`, also its embeddings).
    fn layers(self, agent: &Agent) -> std::ops::Range<usize> {
        match self {
            LanguageKept::All => 0..agent.lang.layers.len(),
            LanguageKept::Top(top) => agent.lang.top_range(top),
        }
    }

    /// How many of `agent`'s language encoder weights an export keeps.
    pub fn parameters(self, agent: &Agent) -> usize {
        match self {
            LanguageKept::All => agent.lang.num_params(),
            LanguageKept::Top(_) => agent.lang.layers[self.layers(agent)]
                .iter()
                .map(|l| l.num_params())
                .sum(),
        }
    }
}

/// Writes the agent's weights and config; atomic (temporary file, then rename).
pub fn save_safetensors(agent: &Agent, config: &AgentConfig, path: &Path) -> Result<()> {
    save_safetensors_with(agent, config, path, LanguageKept::All)
}

/// How many of the language encoder's top layers an export without it still holds, trained
/// ([`LANGUAGE_TOP_LAYERS`]; 0 when none, or when it holds the whole encoder).
pub fn language_top_layers(path: &Path) -> Result<usize> {
    top_layers_of(path, &read_metadata(path)?)
}

/// [`language_top_layers`] from the metadata of `path`, already read.
fn top_layers_of(path: &Path, meta: &std::collections::HashMap<String, String>) -> Result<usize> {
    match meta.get(LANGUAGE_TOP_LAYERS) {
        None => Ok(0),
        Some(n) => n.parse().map_err(|_| {
            ModelError::Invalid(format!(
                "{}: metadata `{LANGUAGE_TOP_LAYERS}` = {n:?} is not a layer count",
                path.display()
            ))
        }),
    }
}

/// Whether an export holds the language encoder (see [`WITHOUT_LANGUAGE`]).
pub fn has_language(path: &Path) -> Result<bool> {
    Ok(holds_language(&read_metadata(path)?))
}

/// [`has_language`] from an export's metadata.
fn holds_language(meta: &std::collections::HashMap<String, String>) -> bool {
    meta.get(WITHOUT_LANGUAGE).map(String::as_str) != Some("true")
}

fn is_language(path: &str) -> bool {
    path.starts_with("lang.")
}

/// [`save_safetensors`], with the `lang.*` tensors that `language` keeps.
pub fn save_safetensors_with(
    agent: &Agent,
    config: &AgentConfig,
    path: &Path,
    language: LanguageKept,
) -> Result<()> {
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
        .with_to_adapter(BurnToPyTorchAdapter)
        .metadata("format", FORMAT)
        .metadata("config", config_json);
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
    let mut store = SafetensorsStore::from_file(path)
        .with_from_adapter(PyTorchToBurnAdapter)
        .allow_partial(true)
        .validate(true);
    let r = apply_store(agent, path, &mut store, |_| false, absent)?;
    if language {
        return Ok(());
    }
    let top = top_layers_of(path, &meta)?;
    check_language_layers(path, &r, top, agent.lang.top_range(top))
}

/// An export without the language encoder must hold exactly the encoder's top `top` layers
/// its metadata names ([`LANGUAGE_TOP_LAYERS`]), `kept` by index: a file whose tensors and
/// metadata disagree (edited by hand, or cut short) would otherwise load with the pretrained
/// layers in place of trained ones, or trained ones the metadata does not own up to.
fn check_language_layers(
    path: &Path,
    r: &ApplyResult,
    top: usize,
    kept: std::ops::Range<usize>,
) -> Result<()> {
    let layer = |name: &str| -> Option<usize> {
        name.strip_prefix("lang.layers.")?
            .split('.')
            .next()?
            .parse()
            .ok()
    };
    let owned = |name: &str| layer(name).is_some_and(|i| kept.contains(&i));
    let mut problems: Vec<String> = r
        .missing
        .iter()
        .filter(|(name, _)| owned(name))
        .map(|(name, _)| format!("  missing tensor {name}"))
        .collect();
    problems.extend(
        r.applied
            .iter()
            .filter(|name| is_language(name) && !owned(name))
            .map(|name| format!("  unexpected tensor {name}")),
    );
    if problems.is_empty() {
        return Ok(());
    }
    Err(ModelError::Weights {
        file: path.display().to_string(),
        problems: format!(
            "  metadata `{LANGUAGE_TOP_LAYERS}` = {top}: the file must hold the language encoder's top {top} layers ({kept:?}) and no other language tensor\n{}",
            problems.join("\n")
        ),
    })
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
