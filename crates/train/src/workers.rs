//! Data parallelism over the batch (`train.workers`): each worker thread rolls out its share
//! of the episodes (forward-only) and differentiates the batched pass over their decisions on
//! its own fork of the agent (the same parameters, a tape of its own), and the gradients are
//! summed before one optimiser step.
//! Every term is normalised by the whole batch, so the sum is the batch's objective; the
//! workers' sampling and dropout masks come from seeds of (`seed`, iteration, worker).

use crate::error::Result;
use crate::iteration::{iteration, worker_seed, Shard};
use crate::language::WordCache;
use crate::log::ShardLog;
use crate::setup::{EpisodeInfo, Setup};
use crate::threads::on_workers;
use burn::module::Module;
use burn::optim::{GradientsAccumulator, GradientsParams};
use burn::prelude::*;
use me_env::Episode;
use me_model::dropout::seed_dropout;
use me_model::Agent;

/// A shard's rollouts, objective and gradients on its own thread's fork of the agent: the
/// loss, the gradients by parameter and the log of the shard.
fn shard_gradients(
    setup: &Setup,
    agent: &Agent,
    language: &WordCache,
    shard: &Shard,
    it: usize,
    device: &Device,
) -> Result<(f32, GradientsParams, ShardLog)> {
    seed_dropout(worker_seed(setup.config.seed, "dropout", it, shard.worker));
    let (objective, log) = iteration(setup, agent, language, shard, it, device)?;
    let loss = objective.total.clone().into_scalar::<f32>();
    let grads = GradientsParams::from_grads(objective.total.backward(), agent);
    Ok((loss, grads, log))
}

/// The batch split over `train.workers` threads, each differentiating its share on a fork of
/// `agent` (same parameters, its own tape); the gradients are summed in worker order.
/// Returns the batch's loss, gradients and log.
pub fn batch_gradients(
    setup: &Setup,
    agent: &Agent,
    language: &WordCache,
    eps: &[Episode],
    infos: &[EpisodeInfo],
    it: usize,
    device: &Device,
) -> Result<(f32, GradientsParams, ShardLog)> {
    let workers = setup.config.train.workers.clamp(1, eps.len().max(1));
    let per = eps.len().div_ceil(workers);
    let shards: Vec<Shard> = (0..workers)
        .map(|w| {
            let r = (w * per).min(eps.len())..((w + 1) * per).min(eps.len());
            Shard {
                eps: &eps[r.clone()],
                infos: &infos[r],
                worker: w,
                batch: eps.len(),
            }
        })
        .filter(|s| !s.eps.is_empty())
        .collect();
    if shards.len() == 1 {
        let (loss, grads, log) = shard_gradients(setup, agent, language, &shards[0], it, device)?;
        return Ok((
            loss,
            grads,
            ShardLog::merge(vec![(shards[0].eps.len(), log)]),
        ));
    }
    let forks: Vec<Agent> = shards.iter().map(|_| agent.clone().fork(device)).collect();
    let results = on_workers(shards.len(), |w| {
        shard_gradients(setup, &forks[w], language, &shards[w], it, device)
    });
    let mut acc = GradientsAccumulator::<Agent>::new();
    let (mut loss, mut logs) = (0.0, Vec::new());
    for (r, shard) in results.into_iter().zip(&shards) {
        let (l, g, log) = r?;
        loss += l;
        acc.accumulate(agent, g);
        logs.push((shard.eps.len(), log));
    }
    Ok((loss, acc.grads(), ShardLog::merge(logs)))
}
