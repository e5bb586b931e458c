//! The agent a run starts from or evaluates: its config's architecture, the pretrained
//! language encoder, and weights from a run checkpoint (`.bpk`) or an export (`.safetensors`,
//! with or without its frozen MiniLM).

use crate::error::{Result, TrainError};
use crate::setup::Setup;
use burn::module::Module;
use burn::prelude::*;
use me_model::Agent;

/// The agent of a run's config, with pretrained / initial weights loaded and the language
/// encoder frozen when configured.
pub fn initial_agent(setup: &Setup, device: &Device) -> Result<Agent> {
    let c = &setup.config;
    let mut agent = setup.agent.init(device);
    if let Some(dir) = &setup.pretrained {
        load_pretrained_language(&mut agent, dir)?;
    }
    if let Some(init) = &c.train.init {
        load_any(&mut agent, init)?;
    }
    if c.model.freeze_language {
        agent.lang = agent.lang.no_grad();
    }
    materialize(&agent);
    Ok(agent)
}

struct Materialize;

impl burn::module::ModuleVisitor for Materialize {
    fn visit_float<const D: usize>(&mut self, param: &burn::module::Param<Tensor<D>>) {
        let _ = param.val();
    }
}

/// Runs every lazy parameter initialiser now, in module order. burn draws a fresh module's
/// weights on first use; a data-parallel worker's fork of a never-used agent would draw its
/// own (different) weights, so the agent must exist in full before the first fork.
pub fn materialize<M: Module>(module: &M) {
    module.visit(&mut Materialize);
}

/// The agent of `setup` with the weights of `path` (a run's `.bpk` or an export). An export
/// without its language encoder gets the pretrained one the config names.
pub fn load_agent(setup: &Setup, device: &Device, path: &std::path::Path) -> Result<Agent> {
    let mut agent = setup.agent.init(device);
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
    load_any(&mut agent, path)?;
    Ok(agent)
}

/// The pretrained encoder of folder `dir` (`model.safetensors`) into `agent.lang`.
fn load_pretrained_language(agent: &mut Agent, dir: &std::path::Path) -> Result<()> {
    Ok(agent
        .lang
        .load_hf_safetensors(&dir.join("model.safetensors"))?)
}

/// Loads weights from a run checkpoint (`.bpk`) or an exported `.safetensors`.
pub fn load_any(agent: &mut Agent, path: &std::path::Path) -> Result<()> {
    if path.extension().is_some_and(|e| e == "safetensors") {
        me_model::io::load_weights(agent, path)?;
    } else {
        me_model::io::load_checkpoint(agent, path)?;
    }
    Ok(())
}
