//! The agent a run starts from or evaluates: its config's architecture, the pretrained
//! language encoder, and weights from a run checkpoint (`.bpk`) or an export (`.safetensors`,
//! with or without its frozen MiniLM).

use crate::error::{Result, TrainError};
use crate::setup::Setup;
use burn::module::Module;
use burn::prelude::*;
use me_model::{Agent, AgentConfig};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The agent of a run's config, with pretrained / initial weights loaded and the language
/// encoder frozen when configured.
pub fn initial_agent(setup: &Setup, device: &Device) -> Result<Agent> {
    let c = &setup.config;
    let mut agent = setup.agent.init(device);
    if let Some(dir) = &setup.pretrained {
        load_pretrained_language(&mut agent, dir)?;
    }
    if let Some(init) = &c.train.init {
        keeps_trained_language(init, &c.model)?;
        load_weights_as(&mut agent, &setup.agent, init, true)?;
    }
    freeze_language(&mut agent, &c.model);
    materialize(&agent);
    Ok(agent)
}

/// Refuses to start a run from `path`, an export holding MiniLM's top layers trained
/// ([`me_model::io::language_top_layers`]), when the run would not keep them: its own
/// exports would leave them out, and `eval` would put the pretrained ones in their place.
pub fn keeps_trained_language(path: &Path, m: &crate::config::ModelConfig) -> Result<()> {
    if path.extension().is_none_or(|e| e != "safetensors") || !path.exists() {
        return Ok(());
    }
    let trained = me_model::io::language_top_layers(path)?;
    if trained > 0 && (!m.freeze_language || m.tune_language_layers < trained) {
        return Err(TrainError::Invalid(format!(
            "{}: holds the language encoder's top {trained} layers trained; set model.freeze_language = true and model.tune_language_layers = {trained} (or more), or this run's exports would lose them",
            path.display()
        )));
    }
    Ok(())
}

/// Refuses to resume a run (`--resume`) whose first config, `saved` (the run folder's
/// `config.toml`), let other language layers learn (`model.freeze_language`,
/// `model.tune_language_layers`) than `m`: the optimiser state and the layers the run's
/// exports keep follow the first config, so the resumed run would silently train or drop
/// layers. A run folder without a saved config is not checked; the two keys are read alone
/// (with their defaults), so a config saved by another version still resumes.
pub fn resumes_same_language(saved: &Path, m: &crate::config::ModelConfig) -> Result<()> {
    let Ok(text) = std::fs::read_to_string(saved) else {
        return Ok(());
    };
    let value: toml::Value = toml::from_str(&text).map_err(|e| crate::config::ConfigError {
        file: saved.display().to_string(),
        msg: e.to_string(),
    })?;
    let key = |k: &str| value.get("model").and_then(|m| m.get(k));
    let was = (
        key("freeze_language")
            .and_then(toml::Value::as_bool)
            .unwrap_or(false),
        key("tune_language_layers")
            .and_then(toml::Value::as_integer)
            .map_or(0, |n| n as usize),
    );
    let now = (m.freeze_language, m.tune_language_layers);
    if was != now {
        return Err(TrainError::Invalid(format!(
            "{}: the run started with model.freeze_language = {} and model.tune_language_layers = {}, \
             this config has {} and {}; resume with the run's values, or start a new run from its \
             export (train.init or --resume-from)",
            saved.display(),
            was.0,
            was.1,
            now.0,
            now.1
        )));
    }
    Ok(())
}

/// Fixes the language encoder's weights when the config says so (`model.freeze_language`),
/// all but its top `model.tune_language_layers` layers. Runs after every load of a training
/// agent, so that what is frozen follows the config whatever the file held.
pub fn freeze_language(agent: &mut Agent, m: &crate::config::ModelConfig) {
    if m.freeze_language {
        agent.lang = agent.lang.clone().freeze_below(m.tune_language_layers);
    }
}

struct Materialize;

impl burn::module::ModuleVisitor for Materialize {
    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
        let _ = param.val();
    }
}

/// Runs every lazy parameter initialiser now, in module order. burn draws a fresh module's
/// weights on first use; a data-parallel worker's copy of a never-used agent would draw its
/// own (different) weights, so the agent must exist in full before the first copy.
pub fn materialize<M: Module>(module: &M) {
    module.visit(&mut Materialize);
}

/// The agent of `setup` with the weights of `path` (a run's `.bpk` or an export). An export
/// without its language encoder gets the pretrained one the config names.
pub fn load_agent(setup: &Setup, device: &Device, path: &Path) -> Result<Agent> {
    load_agent_as(setup, &setup.agent, device, path)
}

/// [`load_agent`] for an agent of architecture `arch` on `setup`'s inputs (an ensemble
/// member, [`Setup::member_architecture`]).
pub fn load_agent_as(
    setup: &Setup,
    arch: &AgentConfig,
    device: &Device,
    path: &Path,
) -> Result<Agent> {
    let mut agent = arch.init(device);
    let export = path.extension().is_some_and(|e| e == "safetensors");
    if export && path.exists() && !me_model::io::has_language(path)? {
        let dir = setup.pretrained.as_ref().ok_or_else(|| {
            TrainError::Invalid(format!(
                "{}: exported without its language encoder, and the config names no pretrained one (model.size = \"minilm\")",
                path.display()
            ))
        })?;
        load_pretrained_language(&mut agent, dir)?;
    }
    load_any(&mut agent, arch, path)?;
    Ok(agent)
}

/// The pretrained encoder of folder `dir` (`model.safetensors`) into `agent.lang`.
fn load_pretrained_language(agent: &mut Agent, dir: &Path) -> Result<()> {
    Ok(agent
        .lang
        .load_hf_safetensors(&dir.join("model.safetensors"))?)
}

/// Loads weights from a run checkpoint (`.bpk`) or an exported `.safetensors` into `agent`,
/// built as `wanted`. A file of another architecture fails with one paragraph naming the
/// fields that differ (from the export's metadata, or the run folder's `agent.json`).
pub fn load_any(agent: &mut Agent, wanted: &AgentConfig, path: &Path) -> Result<()> {
    load_weights_as(agent, wanted, path, false)
}

/// [`load_any`]; a run's starting point (`init`) that is an export may lack a head the run
/// adds (me_model::io::load_init_weights), which starts fresh.
fn load_weights_as(agent: &mut Agent, wanted: &AgentConfig, path: &Path, init: bool) -> Result<()> {
    let loaded = if path.extension().is_some_and(|e| e == "safetensors") {
        if init {
            me_model::io::load_init_weights(agent, path)
        } else {
            me_model::io::load_weights(agent, path)
        }
    } else {
        me_model::io::load_checkpoint(agent, path)
    };
    loaded.map_err(|e| match saved_architecture(path) {
        Some((saved, from)) if &saved != wanted => {
            let run_config = path.with_file_name("config.toml");
            let run_config = run_config.exists().then_some(run_config.as_path());
            TrainError::Invalid(architecture_mismatch(&from, &saved, wanted, run_config))
        }
        _ => e.into(),
    })
}

/// The architecture a weights file was saved with, and the file that says so.
fn saved_architecture(path: &Path) -> Option<(AgentConfig, PathBuf)> {
    if path.extension().is_some_and(|e| e == "safetensors") {
        return me_model::io::read_config(path)
            .ok()
            .map(|c| (c, path.to_path_buf()));
    }
    let json = path.with_file_name("agent.json");
    let text = std::fs::read_to_string(&json).ok()?;
    serde_json::from_str(&text).ok().map(|c| (c, json))
}

/// One paragraph on why weights saved as `saved` (per `file`) do not fit the config's
/// `wanted` architecture: the fields that differ, and where the run's own config is.
pub fn architecture_mismatch(
    file: &Path,
    saved: &AgentConfig,
    wanted: &AgentConfig,
    run_config: Option<&Path>,
) -> String {
    let (a, b) = (
        serde_json::to_value(saved).unwrap_or_default(),
        serde_json::to_value(wanted).unwrap_or_default(),
    );
    let mut diffs = Vec::new();
    differing_fields("", &a, &b, &mut diffs);
    let mut msg = format!(
        "{}: the weights were saved with another architecture than this config's: {}.",
        file.display(),
        diffs.join("; ")
    );
    match run_config {
        Some(c) => {
            msg += &format!(
                " The run's own config is {}: pass it with --config, or change the model section to match.",
                c.display()
            )
        }
        None => msg += " Change the config's model section to match.",
    }
    msg
}

/// `path: saved vs wanted` for every leaf where `a` and `b` differ.
fn differing_fields(path: &str, a: &Value, b: &Value, out: &mut Vec<String>) {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                let null = Value::Null;
                differing_fields(
                    &p,
                    x.get(k).unwrap_or(&null),
                    y.get(k).unwrap_or(&null),
                    out,
                );
            }
        }
        _ if a != b => out.push(format!("{path} is {a} in the weights, {b} in the config")),
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use me_model::lang::BertConfig;

    #[test]
    fn a_mismatch_names_only_the_fields_that_differ() {
        let base = AgentConfig::new(BertConfig::new().with_hidden(64));
        let other = base.clone().with_cross_layers(3).with_view_dim(7);
        let msg = architecture_mismatch(
            Path::new("run/agent.json"),
            &base,
            &other,
            Some(Path::new("run/config.toml")),
        );
        assert!(msg.contains("cross_layers is"), "{msg}");
        assert!(msg.contains("view_dim is"), "{msg}");
        assert!(msg.contains("run/config.toml"), "{msg}");
        assert_eq!(msg.matches(" in the weights").count(), 2, "{msg}");
        assert!(msg.len() < 600 && !msg.contains('\n'), "{msg}");
    }
}
