//! `eval --ensemble`: more agents averaged with the checkpoint's at every decision
//! (`me_train::ensemble`). Each member's architecture comes from the run config beside its
//! weights; it must read the same inputs as the evaluated config.

use crate::run::comma_paths;
use anyhow::{anyhow, Context, Result};
use burn::prelude::Device;
use me_model::Agent;
use me_train::config::RunConfig;
use me_train::ensemble::Member;
use me_train::language::WordCache;
use me_train::loading::load_agent_as;
use me_train::setup::Setup;
use std::path::{Path, PathBuf};

/// The ensemble's other agents, loaded, with their instruction caches.
pub struct Members {
    /// The weights of each member, as given.
    pub files: Vec<PathBuf>,
    agents: Vec<Agent>,
    caches: Vec<WordCache>,
}

impl Members {
    /// `--ensemble FILES` (comma-separated weights; none: no members).
    pub fn load(setup: &Setup, device: &Device, list: Option<&str>) -> Result<Self> {
        let files = comma_paths(list);
        let mut agents = Vec::new();
        for f in &files {
            if !f.is_file() {
                return Err(anyhow!("--ensemble {}: no such checkpoint", f.display()));
            }
            let config = member_config(f)?;
            let other = RunConfig::load(&config)?;
            let arch = setup.member_architecture(&other, &config)?;
            let agent = load_agent_as(setup, &arch, device, f)
                .with_context(|| format!("loading --ensemble {}", f.display()))?;
            agents.push(agent);
        }
        let caches = agents.iter().map(|_| WordCache::frozen()).collect();
        Ok(Members {
            files,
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

/// The run config that describes a member's weights: `run-config.toml` beside an export, or
/// the run folder's `config.toml` beside a run checkpoint.
fn member_config(weights: &Path) -> Result<PathBuf> {
    let dir = weights.parent().unwrap_or(Path::new("."));
    ["run-config.toml", "config.toml"]
        .iter()
        .map(|name| dir.join(name))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            anyhow!(
                "--ensemble {}: no run-config.toml or config.toml beside it, so its architecture \
                 is unknown (an export folder holds run-config.toml, a run folder config.toml)",
                weights.display()
            )
        })
}
