//! One worker's share of a training iteration (Sec. 3.4, DESIGN.md 5), read top to bottom:
//! the rollouts of its episodes, forward-only (the teacher, then the sampled student for
//! DAgger; the sampled rollout for A2C); one batched pass with gradients over every recorded
//! decision ([`crate::replay`]); their objective, normalised by the whole batch so that the
//! shards add up. The rollouts decide without dropout; the batched pass trains with it.

use crate::error::{Result, TrainError};
use crate::language::WordCache;
use crate::objective::{a2c_objective, dagger_objective, A2cSettings, Objective};
use crate::replay::{replay, Grouping};
use crate::rollout::{rollout, Drive, Rollout, RolloutInputs, RolloutOptions};
use crate::setup::{EpisodeInfo, Setup};
use crate::trainer::derived_seed;
use burn::prelude::*;
use me_env::batch::BatchEnv;
use me_env::names::NameEmbeddings;
use me_env::Episode;
use me_model::{Agent, StepOutput};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};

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
    language: &WordCache,
    shard: &Shard,
    it: usize,
    device: &Device,
) -> Result<(Objective, Value)> {
    let c = &setup.config;
    let t = &c.train;
    let (eps, infos, b) = (shard.eps, shard.infos, shard.batch);
    let mut rng = ChaCha8Rng::seed_from_u64(worker_seed(c.seed, "rollout", it, shard.worker));
    let d0: Vec<f64> = eps
        .iter()
        .zip(infos)
        .map(|(e, i)| {
            setup
                .loaded
                .world
                .graph(&e.scan)
                .map_or(0.0, |g| i.goal_distance(g, i.start))
        })
        .collect();
    // Rollouts run forward-only on the inner backend; the losses come from one batched pass.
    let inner = device.clone().without_autodiff();
    let forward = agent.valid();
    let opts = RolloutOptions {
        drive: Drive::Argmax,
        exploit: t.exploit,
        max_steps: t.max_steps,
        ground: setup.grounds(),
        names: setup.names.as_deref(),
        feature_dropout: t.feature_dropout,
    };
    let roll = |drive: Drive, rng: &mut ChaCha8Rng| -> Result<Rollout> {
        let mut env = BatchEnv::new(
            setup.loaded.world.clone(),
            setup.features.clone(),
            eps.to_vec(),
        )?;
        let x = RolloutInputs {
            agent: &forward,
            infos,
            spectra: &setup.spectra,
            language,
            opts: RolloutOptions { drive, ..opts },
            device: &inner,
        };
        rollout(x, &mut env, rng)
    };
    // The model's outputs at every decision of `rolls`, with gradients.
    let replayed = |rolls: &[&Rollout]| -> Vec<Vec<StepOutput>> {
        let tokens: Vec<&[u32]> = infos.iter().map(|i| i.tokens.as_slice()).collect();
        let (words, mask) = language.encode(agent, &tokens, device);
        let lang = agent.prepare_language(words, mask);
        let names = setup.names.as_deref().map(NameEmbeddings::dim);
        replay(agent, &lang, rolls, names, Grouping::Batched)
    };
    let mut log = json!({ "iter": it + 1 });
    // (moves, episodes) of every rollout of the iteration, for throughput.
    let mut moves = (0usize, 0usize);
    let mut count = |r: &crate::rollout::Rollout| {
        moves.0 += r.records.iter().map(|x| x.counted_moves).sum::<usize>();
        moves.1 += r.records.len();
    };
    let objective = if it < t.iters {
        log["phase"] = "dagger".into();
        let teacher = roll(Drive::Teacher { detour: t.detour }, &mut rng)?;
        count(&teacher);
        log["train_sr"] = success_rate(eps, &teacher.final_distance).into();
        // A zero-weight student is not rolled out at all (teacher forcing only).
        let student = if t.student_weight > 0.0 && it >= t.student_from {
            let s = roll(Drive::Sample, &mut rng)?;
            count(&s);
            log["train_sr"] = success_rate(eps, &s.final_distance).into();
            Some(s)
        } else {
            None
        };
        let rolls: Vec<&Rollout> = std::iter::once(&teacher).chain(&student).collect();
        let outs = replayed(&rolls);
        let ot = dagger_objective(&teacher, &outs[0], &t.loss, &d0, b, device);
        let os = student.as_ref().and_then(|s| {
            let w = t.student_loss.as_ref().unwrap_or(&t.loss);
            dagger_objective(s, &outs[1], w, &d0, b, device)
        });
        match (ot, os) {
            (Some(a), Some(s)) => {
                let mut parts = s.parts;
                for (k, v) in a.parts {
                    parts.insert(format!("teacher_{k}"), v);
                }
                Objective {
                    total: a.total.mul_scalar(t.ml_weight as f32)
                        + s.total.mul_scalar(t.student_weight as f32),
                    parts,
                }
            }
            (Some(o), None) => Objective {
                total: o.total.mul_scalar(t.ml_weight as f32),
                parts: o
                    .parts
                    .into_iter()
                    .map(|(k, v)| (format!("teacher_{k}"), v))
                    .collect(),
            },
            (None, Some(o)) => o,
            (None, None) => return Err(TrainError::Invalid("a rollout made no decision".into())),
        }
    } else {
        log["phase"] = "a2c".into();
        let s = roll(Drive::Sample, &mut rng)?;
        count(&s);
        log["train_sr"] = success_rate(eps, &s.final_distance).into();
        let rules: Vec<_> = eps.iter().map(|e| e.rule).collect();
        let settings = A2cSettings {
            gamma: t.gamma,
            entropy: t.entropy,
            il: t.loss.il,
            actor: if it - t.iters < t.a2c_critic_warmup {
                0.0
            } else {
                1.0
            },
            rules: &rules,
            weights: &t.loss,
        };
        let outs = replayed(&[&s]);
        a2c_objective(&s, &outs[0], &settings, &d0, b, device)
            .ok_or_else(|| TrainError::Invalid("a rollout made no decision".into()))?
    };
    log["loss"] = json!(objective.parts);
    log["episodes"] = moves.1.into();
    log["moves"] = moves.0.into();
    Ok((objective, log))
}
