//! The training loop (Sec. 3.4, docs/DESIGN.md 5): `train.iters` DAgger iterations (a teacher
//! rollout weighted `ml_weight` plus a sampled student rollout labelled by the expert), then
//! `train.a2c_iters` A2C iterations; AdamW with warm-up + linear decay and global-norm
//! clipping; checkpoints, `best.bpk` and `metrics.jsonl` in the run folder.
//!
//! Both cores: the batch is split over `train.workers` threads (data parallel), each rolling
//! out its share forward-only and differentiating one batched pass over all of its recorded
//! decisions ([`crate::replay`]) on its own copy of the agent
//! ([`crate::workers::worker_copy`]); the gradients are summed before one optimiser step.
//!
//! Determinism: iteration `i` draws its batch, and each worker its sampling and dropout
//! masks, from seeds derived from (`seed`, `i`, worker) only, so a resumed run repeats an
//! uninterrupted one with the same `train.workers`.

use crate::checkpoint::{append, export_options, truncate_log, ExportWeights, RunDir, RunState};
use crate::config::RunConfig;
use crate::ema::Ema;
use crate::error::{Result, TrainError};
use crate::evaluate::eval_subset;
use crate::language::WordCache;
pub use crate::loading::{architecture_mismatch, initial_agent, load_agent, load_any};
use crate::log::{IterationLog, ValidationLog};
use crate::members::distillation_teachers;
use crate::optim::{clip_global_norm, learning_rate, take_grads};
use crate::setup::{EpisodeInfo, Setup};
use crate::validation::{keep_best, validate};
use crate::workers::{batch_gradients, Reads};
use burn::optim::{AdamWConfig, ModuleOptimizer};
use burn::prelude::Device;
use me_env::baselines::id_hash;
use me_env::Episode;
use me_model::Agent;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;
use std::time::Instant;

/// The seed of one purpose at one iteration.
pub fn derived_seed(seed: u64, what: &str, i: usize) -> u64 {
    id_hash(&format!("{seed}:{what}:{i}"))
}

/// What the caller sees of training (progress bars), and what it may lend the run.
pub trait TrainHooks: Sync {
    fn phase(&self, _msg: &str) {}
    fn iteration(&self, _log: &IterationLog) {}
    fn eval_progress(&self, _split: &str, _done: usize, _total: usize) {}
    /// A frozen encoder's instruction cache to use instead of a fresh one: `bench train`
    /// times iterations whose words an earlier run encoded, as a run's later epochs are.
    fn word_cache(&self) -> Option<&WordCache> {
        None
    }
}

pub struct NoHooks;
impl TrainHooks for NoHooks {}

struct Batches {
    n: usize,
    seed: u64,
    epoch: usize,
    perm: Vec<usize>,
}

impl Batches {
    /// Episode indices of iteration `it`: epoch-wise permutations seeded by (seed, epoch).
    fn get(&mut self, it: usize, b: usize) -> Vec<usize> {
        (it * b..(it + 1) * b)
            .map(|g| {
                let (e, pos) = (g / self.n, g % self.n);
                if e != self.epoch || self.perm.is_empty() {
                    self.perm = (0..self.n).collect();
                    let mut rng = ChaCha8Rng::seed_from_u64(derived_seed(self.seed, "epoch", e));
                    self.perm.shuffle(&mut rng);
                    self.epoch = e;
                }
                self.perm[pos]
            })
            .collect()
    }
}

/// Where a finished (or stopped) training run stands.
pub struct TrainReport {
    pub iters: usize,
    pub best_spl: Option<f64>,
    pub best_iter: Option<usize>,
    pub last_eval: Vec<ValidationLog>,
    pub seconds: f64,
}

/// A run's training episodes, the loop's view of its augmented ones (`Setup::augmented`) and
/// its validation splits (a subset of `train.eval_episodes`).
struct RunData {
    train: Vec<Episode>,
    infos: Vec<EpisodeInfo>,
    augmented_infos: Vec<EpisodeInfo>,
    splits: Vec<(String, Vec<Episode>, Vec<EpisodeInfo>)>,
}

impl RunData {
    fn prepare(setup: &Setup) -> Result<Self> {
        let c = &setup.config;
        let train = setup.episodes(&c.data.train_split)?;
        if train.is_empty() {
            return Err(TrainError::Invalid(format!(
                "split {} has no episodes",
                c.data.train_split
            )));
        }
        let infos = setup.prepare(&train)?;
        let augmented_infos = setup.prepare(&setup.augmented)?;
        let mut splits = Vec::new();
        for s in &c.data.val_splits {
            let eps = eval_subset(setup.episodes(s)?, c.train.eval_episodes);
            let infos = setup.prepare(&eps)?;
            splits.push((s.clone(), eps, infos));
        }
        Ok(RunData {
            train,
            infos,
            augmented_infos,
            splits,
        })
    }
}

/// How a training run starts.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    /// A new run in an empty run folder.
    Fresh,
    /// The run folder's last checkpoint, with the optimiser state (`--resume`).
    Resume,
    /// An export folder of the run ([`RunDir::save_export`], e.g. committed from another
    /// machine): its weights, log and progress, with a fresh optimiser (`--resume-from`).
    FromExport(PathBuf),
}

/// The run folder's state at the start: a fresh folder gets the config (without the
/// machine's data directory) and the architecture; `Resume` loads the last checkpoint and
/// the optimiser state into `agent` and cuts the log back to it; `FromExport` starts the
/// folder from an export.
fn open_run(
    run: &RunDir,
    setup: &Setup,
    agent: &mut Agent,
    start: &Start,
) -> Result<(ModuleOptimizer, RunState)> {
    let c = &setup.config;
    let optim: ModuleOptimizer = AdamWConfig::new()
        .with_weight_decay(c.train.weight_decay as f32)
        .init();
    let log_path = run.path("metrics.jsonl");
    if *start == Start::Resume {
        let saved = run.agent_config()?;
        if saved != setup.agent {
            return Err(TrainError::Invalid(architecture_mismatch(
                &run.path("agent.json"),
                &saved,
                &setup.agent,
                None,
            )));
        }
        crate::loading::resumes_same_language(&run.path("config.toml"), &c.model)?;
        let (state, optim) = run.resume(agent, optim)?;
        crate::loading::freeze_language(agent, &c.model);
        truncate_log(&log_path, state.iter)?;
        // A leg may change the schedule or the export (`train.iters`, `export_precision`):
        // the folder, and the export's `run-config.toml`, hold the config it ran under.
        write_run_config(run, c)?;
        return Ok((optim, state));
    }
    if run.state()?.is_some() {
        return Err(TrainError::Invalid(format!(
            "{} already holds a run; pass --resume to continue it or choose another --out",
            run.root.display()
        )));
    }
    let _ = std::fs::remove_file(&log_path);
    let state = match start {
        Start::FromExport(dir) => {
            crate::loading::keeps_trained_language(&dir.join("agent.safetensors"), &c.model)?;
            run.adopt_export(dir, agent)?
        }
        _ => RunState::default(),
    };
    write_run_config(run, c)?;
    let agent_json = serde_json::to_string_pretty(&setup.agent).expect("config serialises");
    run.write("agent.json", agent_json.as_bytes())?;
    Ok((optim, state))
}

/// Writes `config.toml`, the config the run (or its latest leg) trains under.
fn write_run_config(run: &RunDir, c: &RunConfig) -> Result<()> {
    let mut saved = c.clone();
    // A run folder moves between machines: `--data-dir` or METAEXPLORE_DATA name the data.
    saved.data.dir = None;
    let config_text = toml::to_string(&saved).map_err(|e| TrainError::Invalid(e.to_string()))?;
    run.write("config.toml", config_text.as_bytes())
}

/// One optimiser step on iteration `it`'s batch: the workers' rollouts and gradients,
/// global-norm clipping, AdamW at the scheduled rate. Returns the updated agent and the log.
fn update(
    setup: &Setup,
    agent: Agent,
    optim: &mut ModuleOptimizer,
    reads: Reads,
    batch: (&[Episode], &[EpisodeInfo]),
    it: usize,
    device: &Device,
) -> Result<(Agent, IterationLog)> {
    let t = &setup.config.train;
    let t0 = Instant::now();
    device.seed(derived_seed(setup.config.seed, "burn", it));
    let (loss, mut grads, shard) =
        batch_gradients(setup, &agent, reads, batch.0, batch.1, it, device)?;
    if !loss.is_finite() {
        return Err(TrainError::Invalid(format!(
            "iteration {}: the loss is {loss}; lower train.lr",
            it + 1
        )));
    }
    let grad_norm = clip_global_norm(&agent, &mut grads, t.grad_clip);
    let lr = learning_rate(it, t.warmup_iters, t.iters + t.a2c_iters, t.lr);
    let agent = if t.language_lr_scale == 1.0 {
        optim.step(lr, agent, grads)
    } else {
        let language = take_grads(&agent.lang, &mut grads);
        let agent = optim.step(lr, agent, grads);
        // Disjoint parameters: each keeps its own optimiser state.
        match language.len() {
            0 => agent,
            _ => optim.step(lr * t.language_lr_scale, agent, language),
        }
    };
    let log = IterationLog {
        iter: it + 1,
        shard,
        total: loss as f64,
        lr,
        grad_norm,
        seconds: t0.elapsed().as_secs_f64(),
    };
    Ok((agent, log))
}

/// When a run stops early, as if interrupted (a later resume continues the same schedule):
/// after iteration `iters` (counted from the run's start), or after the first iteration that
/// ends past `seconds` of this session's training (wall time after loading, validations
/// included: equal wall-time budgets for recipe studies, time-boxed sessions). Both save the
/// checkpoint and the export; the time stop also validates, so that the budget's last
/// iterations can give `best.bpk`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Stop {
    pub iters: Option<usize>,
    pub seconds: Option<f64>,
}

impl Stop {
    /// Whether the session stops after iteration `done`, and whether by the clock.
    fn now(&self, done: usize, started: Instant) -> (bool, bool) {
        let clock = self
            .seconds
            .is_some_and(|s| started.elapsed().as_secs_f64() >= s);
        (clock || self.iters == Some(done), clock)
    }
}

/// Trains per the setup's config into its run folder, from `start`, until the schedule ends
/// or `stop` says so. Every checkpoint also refreshes the run's `export/` folder.
pub fn train(
    setup: &Setup,
    start: &Start,
    stop: Stop,
    hooks: &dyn TrainHooks,
) -> Result<TrainReport> {
    let c = &setup.config;
    let t = &c.train;
    let started = Instant::now();
    // Episodes first: a config whose data is missing leaves no run folder behind.
    hooks.phase("preparing episodes");
    let data = RunData::prepare(setup)?;
    let device = c.model.device.device(true);
    device.seed(c.seed);
    let mut agent = initial_agent(setup, &device)?;
    let teachers = distillation_teachers(setup, &device)?;
    let teachers = teachers.members();
    let run = RunDir::new(&t.out)?;
    let (mut optim, mut state) = open_run(&run, setup, &mut agent, start)?;
    let mut ema = (t.ema_decay > 0.0)
        .then(|| Ema::open(&run, start, &agent, &state, t.ema_decay))
        .transpose()?;
    let seconds_before = state.seconds;
    let budget_clock = Instant::now();
    let log_path = run.path("metrics.jsonl");
    let top = c.model.tune_language_layers;
    let own = if c.model.freeze_language {
        WordCache::frozen_below(top)
    } else {
        WordCache::off()
    };
    let language = match hooks.word_cache() {
        Some(lent) if c.model.freeze_language && lent.top_layers() == top => lent,
        _ => &own,
    };
    let mut batches = Batches {
        n: data.train.len(),
        seed: c.seed,
        epoch: usize::MAX,
        perm: Vec::new(),
    };
    // The augmented episodes in epochs of their own, from a seed of their own.
    let mut augmented_batches = Batches {
        n: setup.augmented.len(),
        seed: derived_seed(c.seed, "augment", 0),
        epoch: usize::MAX,
        perm: Vec::new(),
    };
    let n_aug =
        crate::augment::augmented_count(t.batch_size, t.augment_share, setup.augmented.len());
    let total = t.iters + t.a2c_iters;
    let mut last_eval = Vec::new();
    for it in state.iter..total {
        let idx = batches.get(it, t.batch_size - n_aug);
        let aug = augmented_batches.get(it, n_aug);
        let mut eps: Vec<Episode> = idx.iter().map(|&i| data.train[i].clone()).collect();
        let mut infos: Vec<EpisodeInfo> = idx.iter().map(|&i| data.infos[i].clone()).collect();
        eps.extend(aug.iter().map(|&i| setup.augmented[i].clone()));
        infos.extend(aug.iter().map(|&i| data.augmented_infos[i].clone()));
        let log;
        (agent, log) = update(
            setup,
            agent,
            &mut optim,
            Reads {
                language,
                teachers: &teachers,
            },
            (&eps, &infos),
            it,
            &device,
        )?;
        if let Some(e) = ema.as_mut() {
            e.update(&agent);
        }
        hooks.iteration(&log);
        append(&log_path, &[log])?;
        let done = it + 1;
        let (stops, by_clock) = stop.now(done, budget_clock);
        let at_checkpoint = done % t.checkpoint_every == 0 || done == total;
        // What validation judges and `best.bpk` keeps: the average when there is one.
        let judged = ema.as_ref().map_or(&agent, |e| &e.agent);
        if at_checkpoint || by_clock {
            hooks.phase("evaluating");
            last_eval = validate(setup, judged, language, &data.splits, done, hooks)?;
            keep_best(&run, judged, &mut state, &last_eval, &t.select_split, done)?;
            append(&log_path, &last_eval)?;
            if ema.is_some() && t.ema_validate_raw {
                let mut raw = validate(setup, &agent, language, &data.splits, done, hooks)?;
                raw.iter_mut().for_each(|v| v.split.push_str(":raw"));
                append(&log_path, &raw)?;
            }
        }
        if at_checkpoint || stops {
            state.checkpoint_at(done);
            match &ema {
                Some(e) => e.record(&mut state, done),
                // A run resumed without averaging no longer points at an average.
                None => state.ema = None,
            }
            state.seconds = seconds_before + started.elapsed().as_secs_f64();
            let avg = ema.as_ref().map(|e| &e.agent);
            run.save(&agent, &optim, &state, avg)?;
            let weights = ExportWeights {
                latest: &agent,
                average: avg,
                // Only a validation at `done` sets the best to `done`.
                best: (state.best_iter == Some(done)).then_some(judged),
            };
            run.save_export(weights, &setup.agent, &state, export_options(c))?;
        }
        if stops {
            break;
        }
    }
    Ok(TrainReport {
        iters: state.iter,
        best_spl: state.best_spl,
        best_iter: state.best_iter,
        last_eval,
        seconds: started.elapsed().as_secs_f64(),
    })
}
