//! Extra agents loaded beside a run's own, forward-only: an ensemble's members (`eval
//! --ensemble`, [`crate::ensemble`]) and the teachers a student is distilled from
//! (`train.distill_from`). Each one's architecture comes from the run config beside its
//! weights; it must read the same inputs as the run that loads it
//! ([`Setup::member_architecture`]).

use crate::config::RunConfig;
use crate::ensemble::Member;
use crate::error::{Result, TrainError};
use crate::language::WordCache;
use crate::loading::load_agent_as;
use crate::setup::Setup;
use burn::prelude::Device;
use me_model::Agent;
use std::path::{Path, PathBuf};

/// Agents loaded from weight files, with an instruction cache each (their encoders are
/// frozen: they never learn).
pub struct Members {
    /// The weights of each member, as given.
    pub files: Vec<PathBuf>,
    agents: Vec<Agent>,
    caches: Vec<WordCache>,
}

impl Members {
    /// The agents of `files` on `device` (none: no members). `what` names where the list
    /// came from in errors (`--ensemble`, `train.distill_from`).
    pub fn load(setup: &Setup, device: &Device, files: &[PathBuf], what: &str) -> Result<Self> {
        let mut agents = Vec::new();
        for f in files {
            if !f.is_file() {
                return Err(TrainError::Invalid(format!(
                    "{what} {}: no such checkpoint",
                    f.display()
                )));
            }
            let config = member_config(f, what)?;
            let other = RunConfig::load(&config)?;
            let arch = setup.member_architecture(&other, &config)?;
            let agent = load_agent_as(setup, &arch, device, f)
                .map_err(|e| TrainError::Invalid(format!("loading {what} {}: {e}", f.display())))?;
            agents.push(agent);
        }
        let caches = agents.iter().map(|_| WordCache::frozen()).collect();
        Ok(Members {
            files: files.to_vec(),
            agents,
            caches,
        })
    }

    /// The members as the agent loop takes them.
    pub fn members(&self) -> Vec<Member<'_>> {
        self.agents
            .iter()
            .zip(&self.caches)
            .map(|(agent, language)| Member { agent, language })
            .collect()
    }
}

/// The teachers of `train.distill_from`, forward-only on the rollouts' device (none: no
/// distillation), loaded before the run folder exists.
pub fn distillation_teachers(setup: &Setup, device: &Device) -> Result<Members> {
    let inner = device.clone().without_autodiff();
    let files = &setup.config.train.distill_from;
    Members::load(setup, &inner, files, "train.distill_from")
}

/// The run config that describes a member's weights: `run-config.toml` beside an export, or
/// the run folder's `config.toml` beside a run checkpoint.
fn member_config(weights: &Path, what: &str) -> Result<PathBuf> {
    let dir = weights.parent().unwrap_or(Path::new("."));
    ["run-config.toml", "config.toml"]
        .iter()
        .map(|name| dir.join(name))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            TrainError::Invalid(format!(
                "{what} {}: no run-config.toml or config.toml beside it, so its architecture \
                 is unknown (an export folder holds run-config.toml, a run folder config.toml)",
                weights.display()
            ))
        })
}
