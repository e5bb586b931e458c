//! A run folder (`checkpoints/<run>/`): the resolved config, the agent's architecture, the
//! latest checkpoint with its optimiser state, the best one by the selection split's SPL, and
//! `metrics.jsonl`. Every file is written to a temporary name and renamed, and `state.json`
//! (which names the latest checkpoint) is replaced last: a run killed at any moment leaves
//! the previous checkpoint loadable.

use crate::config::{ModelSize, RunConfig};
use crate::error::{io_err, Result, TrainError};
use burn::optim::ModuleOptimizer;
use me_env::io::write_atomic;
use me_model::io::{
    checkpoint_bytes, load_checkpoint, load_weights, save_safetensors_with, ExportOptions,
    LanguageKept,
};
use me_model::{Agent, AgentConfig};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};

/// `state.json`: where training stands.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RunState {
    /// Iterations done.
    pub iter: usize,
    /// Latest checkpoint and its optimiser state, relative to the run folder.
    pub checkpoint: String,
    pub optimizer: String,
    /// Best selection-split SPL so far and the iteration that reached it.
    pub best_spl: Option<f64>,
    pub best_iter: Option<usize>,
    /// Wall-clock seconds of training over every leg of the run (restarts included).
    #[serde(default)]
    pub seconds: f64,
    /// With `train.ema_decay`: the latest checkpoint of the weight average and how many
    /// updates it has averaged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ema: Option<String>,
    #[serde(default)]
    pub ema_updates: usize,
}

impl RunState {
    /// Points the state at the checkpoint after `iter` iterations.
    pub fn checkpoint_at(&mut self, iter: usize) {
        self.iter = iter;
        self.checkpoint = format!("iter-{iter:06}.bpk");
        self.optimizer = format!("iter-{iter:06}.optim.bpk");
    }
}

/// The weight average's file in an export folder.
pub const EMA_EXPORT: &str = "ema.safetensors";
/// The best weights' file in an export folder (`best.bpk` as safetensors).
pub const BEST_EXPORT: &str = "best.safetensors";

/// What a run's exports hold: the language tensors of [`exported_language`], in
/// `train.export_precision`.
pub fn export_options(c: &RunConfig) -> ExportOptions {
    ExportOptions {
        language: exported_language(c),
        precision: c.train.export_precision,
    }
}

/// The language tensors a run's exports keep: a frozen pretrained MiniLM is the published
/// file itself, which `eval` loads in its place, so only its top layers that learn
/// (`model.tune_language_layers`) are the run's own.
pub fn exported_language(c: &RunConfig) -> LanguageKept {
    if c.model.freeze_language && c.model.size == ModelSize::Minilm {
        LanguageKept::Top(c.model.tune_language_layers)
    } else {
        LanguageKept::All
    }
}

/// The weights [`RunDir::save_export`] writes: the latest, the average (with
/// `train.ema_decay`) and, when this checkpoint set a new best, the best.
#[derive(Clone, Copy)]
pub struct ExportWeights<'a> {
    pub latest: &'a Agent,
    pub average: Option<&'a Agent>,
    pub best: Option<&'a Agent>,
}

pub struct RunDir {
    pub root: PathBuf,
}

impl RunDir {
    pub fn new(root: &Path) -> Result<Self> {
        std::fs::create_dir_all(root).map_err(io_err(root))?;
        Ok(RunDir {
            root: root.to_path_buf(),
        })
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.root.join(name)
    }

    pub fn state(&self) -> Result<Option<RunState>> {
        let p = self.path("state.json");
        if !p.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&p).map_err(io_err(&p))?;
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| TrainError::Invalid(format!("{}: {e}", p.display())))
    }

    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<()> {
        Ok(write_atomic(&self.path(name), bytes)?)
    }

    /// Saves the latest checkpoint (and the weight average's, when `state.ema` names one),
    /// then points `state.json` at it, then removes the one before.
    pub fn save(
        &self,
        agent: &Agent,
        optim: &ModuleOptimizer,
        state: &RunState,
        ema: Option<&Agent>,
    ) -> Result<()> {
        let old = self.state()?;
        self.write(&state.checkpoint, &checkpoint_bytes(agent)?)?;
        if let (Some(name), Some(ema)) = (&state.ema, ema) {
            self.write(name, &checkpoint_bytes(ema)?)?;
        }
        let opt = optim
            .into_bytes()
            .map_err(|e| TrainError::Invalid(format!("optimizer state: {e}")))?;
        self.write(&state.optimizer, &opt)?;
        let json = serde_json::to_string_pretty(state).expect("state serialises");
        self.write("state.json", json.as_bytes())?;
        if let Some(o) = old {
            let keep = [
                Some(&state.checkpoint),
                Some(&state.optimizer),
                state.ema.as_ref(),
            ];
            for f in [Some(o.checkpoint), Some(o.optimizer), o.ema]
                .into_iter()
                .flatten()
            {
                if !keep.contains(&Some(&f)) {
                    let _ = std::fs::remove_file(self.path(&f));
                }
            }
        }
        Ok(())
    }

    /// Saves `best.bpk` (weights only).
    pub fn save_best(&self, agent: &Agent) -> Result<()> {
        self.write("best.bpk", &checkpoint_bytes(agent)?)
    }

    /// Loads the latest checkpoint and optimiser state into `agent` / `optim`.
    pub fn resume(
        &self,
        agent: &mut Agent,
        optim: ModuleOptimizer,
    ) -> Result<(RunState, ModuleOptimizer)> {
        let state = self.state()?.ok_or_else(|| {
            TrainError::Invalid(format!(
                "{}: no state.json, nothing to resume",
                self.root.display()
            ))
        })?;
        load_checkpoint(agent, &self.path(&state.checkpoint))?;
        let p = self.path(&state.optimizer);
        let optim = optim
            .load(&p)
            .map_err(|e| TrainError::Invalid(format!("{}: {e}", p.display())))?;
        Ok((state, optim))
    }

    /// Writes `export/`, the part of the run worth committing: the weights as safetensors
    /// (with the language tensors and in the precision of `options`), `progress.json` (the
    /// state), `metrics.jsonl`, `run-config.toml`, with `train.ema_decay` the weight
    /// average as `ema.safetensors`, and `best.safetensors`, the weights `best.bpk` holds:
    /// `weights.best` is `Some` when this checkpoint set a new best, and an older best's file
    /// stays (or is written from `best.bpk` when missing). A run on another machine continues
    /// from it (`train --resume-from`), without the optimiser state.
    pub fn save_export(
        &self,
        weights: ExportWeights<'_>,
        config: &AgentConfig,
        state: &RunState,
        options: ExportOptions,
    ) -> Result<()> {
        let dir = self.path("export");
        std::fs::create_dir_all(&dir).map_err(io_err(&dir))?;
        let files = [
            (Some(weights.latest), "agent.safetensors"),
            (weights.average, EMA_EXPORT),
            (weights.best, BEST_EXPORT),
        ];
        for (agent, name) in files {
            if let Some(agent) = agent {
                save_safetensors_with(agent, config, &dir.join(name), options)?;
            }
        }
        // A run adopted from an export, or one from before the best travelled (`--resume`):
        // its export gets the best it has.
        let (best_bpk, best_export) = (self.path("best.bpk"), dir.join(BEST_EXPORT));
        if weights.best.is_none() && !best_export.exists() && best_bpk.exists() {
            let mut best = weights.latest.clone();
            load_checkpoint(&mut best, &best_bpk)?;
            save_safetensors_with(&best, config, &best_export, options)?;
        }
        for (from, to) in [
            ("metrics.jsonl", "metrics.jsonl"),
            ("config.toml", "run-config.toml"),
        ] {
            let p = self.path(from);
            let bytes = std::fs::read(&p).map_err(io_err(&p))?;
            write_atomic(&dir.join(to), &bytes)?;
        }
        let mut progress = state.clone();
        progress.checkpoint.clear();
        progress.optimizer.clear();
        progress.ema = None;
        let json = serde_json::to_string_pretty(&progress).expect("state serialises");
        Ok(write_atomic(&dir.join("progress.json"), json.as_bytes())?)
    }

    /// Starts this (empty) run folder from an export folder `from` ([`RunDir::save_export`]):
    /// its best weights as `best.bpk`, its weights into `agent`,
    /// its log cut back to its iteration. Returns its state; the optimiser starts afresh.
    pub fn adopt_export(&self, from: &Path, agent: &mut Agent) -> Result<RunState> {
        let p = from.join("progress.json");
        let text = std::fs::read_to_string(&p).map_err(io_err(&p))?;
        let mut state: RunState = serde_json::from_str(&text)
            .map_err(|e| TrainError::Invalid(format!("{}: {e}", p.display())))?;
        let best = from.join(BEST_EXPORT);
        if best.exists() {
            // The run's best so far travels with it: a later checkpoint that does not beat
            // it leaves `best.bpk` what the run chose.
            // The run's own export gets it back from `best.bpk` ([`RunDir::save_export`]).
            let mut kept = agent.clone();
            load_weights(&mut kept, &best)?;
            self.save_best(&kept)?;
        } else {
            // An export without its best weights (written before they travelled): the best
            // so far is unknown here, so the next validation sets it rather than the run
            // ending without a `best.bpk`.
            state.best_spl = None;
            state.best_iter = None;
        }
        load_weights(agent, &from.join("agent.safetensors"))?;
        let bytes = read_export_log(from)?;
        let own = self.path("metrics.jsonl");
        write_atomic(&own, &bytes)?;
        truncate_log(&own, state.iter)?;
        Ok(state)
    }

    /// The agent architecture saved with the run.
    pub fn agent_config(&self) -> Result<AgentConfig> {
        let p = self.path("agent.json");
        let text = std::fs::read_to_string(&p).map_err(io_err(&p))?;
        let bad = |e: String| TrainError::Invalid(format!("{}: {e}", p.display()));
        let c: AgentConfig = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
        c.validate().map_err(bad)?;
        Ok(c)
    }
}

/// Appends JSON lines to `path`.
pub fn append<T: Serialize>(path: &std::path::Path, lines: &[T]) -> Result<()> {
    let mut f = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(io_err(path))?;
    for l in lines {
        let l = serde_json::to_string(l).expect("log lines serialise");
        writeln!(f, "{l}").map_err(io_err(path))?;
    }
    Ok(())
}

/// An export's log: `metrics.jsonl`, or `metrics.jsonl.gz` where a long run's log was
/// committed compressed (16,000 iterations write 6.8 MB, 1.9 MB gzipped).
fn read_export_log(from: &Path) -> Result<Vec<u8>> {
    Ok(me_env::error::read_file_or_gz(&from.join("metrics.jsonl"))?)
}

/// Keeps the log lines of iterations up to `iter` (a resumed run rewrites what followed).
pub fn truncate_log(path: &std::path::Path, iter: usize) -> Result<()> {
    if !path.exists() {
        return Ok(());
    }
    let text = std::fs::read_to_string(path).map_err(io_err(path))?;
    let kept: String = text
        .lines()
        .filter(|l| {
            serde_json::from_str::<Value>(l)
                .ok()
                .and_then(|v| v["iter"].as_u64())
                .is_some_and(|i| i as usize <= iter)
        })
        .map(|l| format!("{l}\n"))
        .collect();
    Ok(me_env::io::write_atomic(path, kept.as_bytes())?)
}
