//! One worker's share of a training iteration (Sec. 3.4, docs/DESIGN.md 5), read top to bottom:
//! the rollouts of its episodes, forward-only (the teacher, then the sampled student for
//! DAgger; the sampled rollout for A2C); one batched pass with gradients over every recorded
//! decision ([`crate::replay`]); their objective, normalised by the whole batch so that the
//! shards add up. The rollouts decide without dropout; the batched pass trains with it.

use crate::ensemble::Member;
use crate::error::{Result, TrainError};
use crate::grounding::TokenParts;
use crate::language::WordCache;
use crate::log::{A2cLog, Phase, ShardLog};
use crate::objective::{a2c_objective, dagger_objective, A2cSettings, Objective};
use crate::replay::{replay, Grouping};
use crate::rl::RewardKind;
use crate::rollout::{rollout, Drive, Rollout, RolloutInputs, RolloutOptions};
use crate::setup::{EpisodeInfo, Setup};
use crate::trainer::derived_seed;
use crate::walk::StopRule;
use crate::workers::Reads;
use burn::prelude::*;
use me_env::batch::BatchEnv;
use me_env::episode::SUCCESS_RADIUS;
use me_env::metrics::prefix_ndtw;
use me_env::Episode;
use me_model::{Agent, StepOutput};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Success rate (%) of final goal distances under each episode's rule.
fn success_rate(eps: &[Episode], final_d: &[f64]) -> f64 {
    let ok = eps
        .iter()
        .zip(final_d)
        .filter(|(e, &d)| e.rule.succeeds(d))
        .count();
    100.0 * ok as f64 / eps.len().max(1) as f64
}

/// One worker's share of an iteration's batch.
pub struct Shard<'a> {
    pub eps: &'a [Episode],
    pub infos: &'a [EpisodeInfo],
    pub worker: usize,
    /// Episodes of the whole batch: every term is normalised by it, so the workers'
    /// objectives (and gradients) add up to the batch's.
    pub batch: usize,
}

/// The seed of a worker's purpose at an iteration; worker 0 keeps the one-worker seeds.
pub fn worker_seed(seed: u64, what: &str, it: usize, worker: usize) -> u64 {
    match worker {
        0 => derived_seed(seed, what, it),
        w => derived_seed(seed, &format!("{what}/{w}"), it),
    }
}

/// One shard's rollouts and objective, with the shard's log (loss terms, moves, train SR).
pub fn iteration(
    setup: &Setup,
    agent: &Agent,
    reads: Reads,
    shard: &Shard,
    it: usize,
    device: &Device,
) -> Result<(Objective, ShardLog)> {
    let c = &setup.config;
    let run = ShardRun {
        setup,
        agent,
        forward: agent.valid(),
        language: reads.language,
        teachers: reads.teachers,
        shard,
        device,
        inner: device.clone().without_autodiff(),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(worker_seed(c.seed, "rollout", it, shard.worker));
    let phase = Phase::at(it, &c.train);
    let (mut objective, rolled, a2c) = match phase {
        Phase::Dagger => {
            let (o, r) = run.dagger(it, &mut rng)?;
            (o, r, None)
        }
        Phase::A2cCriticWarmup | Phase::A2c => {
            let actor = if phase == Phase::A2c { 1.0 } else { 0.0 };
            let (o, r, log) = run.a2c(actor, &mut rng)?;
            (o, r, Some(log))
        }
    };
    let log = ShardLog {
        phase,
        // The last rollout's success rate (the student's when there is one), and throughput.
        train_sr: rolled
            .last()
            .map_or(0.0, |r| success_rate(shard.eps, &r.final_distance)),
        // The objective leaves with its total; its terms live on in the log.
        loss: std::mem::take(&mut objective.parts),
        episodes: rolled.iter().map(|r| r.records.len()).sum(),
        moves: rolled
            .iter()
            .flat_map(|r| &r.records)
            .map(|x| x.counted_moves)
            .sum(),
        a2c,
    };
    Ok((objective, log))
}

/// What one shard's iteration works with: the agent with its tape and forward-only, and the
/// shard's episodes.
struct ShardRun<'a> {
    setup: &'a Setup,
    /// The training agent (gradients on `device`).
    agent: &'a Agent,
    /// The same parameters without a tape, for the rollouts (on `inner`).
    forward: Agent,
    language: &'a WordCache,
    /// Distillation teachers (forward-only, on `inner`): watched in the sampled rollout.
    teachers: &'a [Member<'a>],
    shard: &'a Shard<'a>,
    device: &'a Device,
    inner: Device,
}

impl ShardRun<'_> {
    /// One forward-only rollout of the shard's episodes; `watched`: the distillation teachers
    /// watch it (DAgger's sampled rollout).
    fn rollout(&self, drive: Drive, watched: bool, rng: &mut ChaCha8Rng) -> Result<Rollout> {
        let (s, t) = (self.setup, &self.setup.config.train);
        let mut env = BatchEnv::new(
            s.loaded.world.clone(),
            s.features.clone(),
            self.shard.eps.to_vec(),
        )?;
        let x = RolloutInputs {
            agent: &self.forward,
            ensemble: &[],
            teachers: if watched { self.teachers } else { &[] },
            infos: self.shard.infos,
            spectra: &s.spectra,
            language: self.language,
            opts: RolloutOptions {
                drive,
                exploit: t.exploit,
                max_steps: t.max_steps,
                ground: s.grounds(),
                names: s.names.as_deref(),
                words: s.match_words.as_deref(),
                feature_dropout: t.feature_dropout,
                scorer: s.scorer(),
                stop_rule: StopRule::Here,
                stop_threshold: None,
                explore_gate: t.explore_gate as f32,
                travel_cost: 0.0,
            },
            device: &self.inner,
        };
        rollout(x, &mut env, rng)
    }

    /// The model's outputs at every decision of `rolls`, in one batched pass with gradients.
    fn replay(&self, rolls: &[&Rollout]) -> Vec<Vec<StepOutput>> {
        let tokens: Vec<&[u32]> = self
            .shard
            .infos
            .iter()
            .map(|i| i.tokens.as_slice())
            .collect();
        let (words, mask) = self.language.encode(self.agent, &tokens, self.device);
        let lang = self.agent.prepare_language(words, mask);
        let parts = TokenParts::of(
            self.setup.names.as_deref(),
            self.setup.match_words.as_deref(),
        );
        replay(self.agent, &lang, rolls, parts, Grouping::Batched)
    }

    /// Each episode's goal distance at its start.
    fn start_distances(&self) -> Vec<f64> {
        let world = &self.setup.loaded.world;
        self.shard
            .eps
            .iter()
            .zip(self.shard.infos)
            .map(|(e, i)| {
                world
                    .graph(&e.scan)
                    .map_or(0.0, |g| i.goal_distance(g, i.start))
            })
            .collect()
    }

    /// DAgger: the teacher's rollout weighted `ml_weight` and, from `student_from` on, the
    /// sampled student's weighted `student_weight` (not rolled out at all at weight 0).
    fn dagger(&self, it: usize, rng: &mut ChaCha8Rng) -> Result<(Objective, Vec<Rollout>)> {
        let t = &self.setup.config.train;
        let (b, d0) = (self.shard.batch, self.start_distances());
        let mut rolled = vec![self.rollout(Drive::Teacher { detour: t.detour }, false, rng)?];
        if t.student_weight > 0.0 && it >= t.student_from {
            rolled.push(self.rollout(Drive::Sample, true, rng)?);
        }
        let outs = self.replay(&rolled.iter().collect::<Vec<_>>());
        let teacher = dagger_objective(&rolled[0], &outs[0], &t.loss, &d0, b, self.device);
        let student = rolled.get(1).and_then(|s| {
            let w = t.student_loss.as_ref().unwrap_or(&t.loss);
            let o = dagger_objective(s, &outs[1], w, &d0, b, self.device)?;
            Some(Objective {
                total: o.total.mul_scalar(t.student_weight as f32),
                parts: o.parts,
            })
        });
        let teacher = teacher.map(|o| Objective {
            total: o.total.mul_scalar(t.ml_weight as f32),
            parts: o
                .parts
                .into_iter()
                .map(|(k, v)| (format!("teacher_{k}"), v))
                .collect(),
        });
        let objective = match (teacher, student) {
            (Some(a), Some(s)) => {
                let mut parts = s.parts;
                parts.extend(a.parts);
                Objective {
                    total: a.total + s.total,
                    parts,
                }
            }
            (Some(o), None) | (None, Some(o)) => o,
            (None, None) => return Err(TrainError::Invalid("a rollout made no decision".into())),
        };
        Ok((objective, rolled))
    }

    /// A2C (`L_fine`): the sampled rollout's A2C objective, its actor's terms weighted
    /// `actor` (0 while the critic warms up), plus the teacher rollout's imitation objective
    /// weighted `ml_weight` (`lambda L_IL`; VLN-HAMT's recipe), replayed in one pass.
    fn a2c(&self, actor: f64, rng: &mut ChaCha8Rng) -> Result<(Objective, Vec<Rollout>, A2cLog)> {
        let t = &self.setup.config.train;
        let (b, d0) = (self.shard.batch, self.start_distances());
        let mut rolled = vec![self.rollout(Drive::Sample, false, rng)?];
        if t.ml_weight > 0.0 {
            rolled.push(self.rollout(Drive::Teacher { detour: t.detour }, false, rng)?);
        }
        let rules: Vec<_> = self.shard.eps.iter().map(|e| e.rule).collect();
        let ndtw = match t.a2c_reward {
            RewardKind::Fidelity => self.prefix_ndtw(&rolled[0]),
            RewardKind::Progress => Vec::new(),
        };
        let settings = A2cSettings {
            gamma: t.gamma,
            entropy: t.entropy,
            actor,
            reward: t.a2c_reward,
            rules: &rules,
            ndtw: &ndtw,
            weights: &t.loss,
        };
        let outs = self.replay(&rolled.iter().collect::<Vec<_>>());
        let (mut o, log) = a2c_objective(&rolled[0], &outs[0], &settings, &d0, b, self.device)
            .ok_or_else(|| TrainError::Invalid("a rollout made no decision".into()))?;
        let teacher = rolled
            .get(1)
            .and_then(|r| dagger_objective(r, &outs[1], &t.loss, &d0, b, self.device));
        if let Some(tf) = teacher {
            o.total = o.total + tf.total.mul_scalar(t.ml_weight as f32);
            o.parts.extend(
                tf.parts
                    .into_iter()
                    .map(|(k, v)| (format!("teacher_{k}"), v)),
            );
        }
        // The sampled rollout is the one the log's success rate describes.
        rolled.truncate(1);
        Ok((o, rolled, log))
    }

    /// nDTW of every prefix of each episode's walked path against its ground truth.
    fn prefix_ndtw(&self, r: &Rollout) -> Vec<Vec<f64>> {
        let world = &self.setup.loaded.world;
        self.shard
            .eps
            .iter()
            .zip(self.shard.infos)
            .zip(&r.paths)
            .map(|((e, info), path)| {
                world.graph(&e.scan).map_or_else(
                    |_| vec![0.0; path.len()],
                    |g| prefix_ndtw(g, path, &info.path, SUCCESS_RADIUS),
                )
            })
            .collect()
    }
}
