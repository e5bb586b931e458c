//! Data parallelism over the batch (`train.workers`): each worker thread rolls out its share
//! of the episodes (forward-only) and differentiates the batched pass over their decisions on
//! its own copy of the agent (the same parameters, a tape of its own), and the gradients are
//! summed before one optimiser step.
//! Every term is normalised by the whole batch, so the sum is the batch's objective; the
//! workers' sampling and dropout masks come from seeds of (`seed`, iteration, worker).

use crate::ensemble::Member;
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

/// What the agent of an iteration reads besides its own weights: its instruction cache and
/// the teachers it is distilled from (`train.distill_from`; forward-only, shared by the
/// workers).
#[derive(Clone, Copy)]
pub struct Reads<'a> {
    pub language: &'a WordCache,
    pub teachers: &'a [Member<'a>],
}

/// A shard's rollouts, objective and gradients on its own thread's copy of the agent: the
/// loss, the gradients by parameter and the log of the shard.
fn shard_gradients(
    setup: &Setup,
    agent: &Agent,
    reads: Reads,
    shard: &Shard,
    it: usize,
    device: &Device,
) -> Result<(f32, GradientsParams, ShardLog)> {
    seed_dropout(worker_seed(setup.config.seed, "dropout", it, shard.worker));
    let (objective, log) = iteration(setup, agent, reads, shard, it, device)?;
    let loss = objective.total.clone().into_scalar::<f32>();
    let grads = GradientsParams::from_grads(objective.total.backward(), agent);
    Ok((loss, grads, log))
}

/// A worker's own copy of `module`: the same parameters (ids, values, which of them learn,
/// training flags) as fresh leaves of a tape of its own. Not `Module::fork`: on an autodiff
/// device `fork` moves every parameter with a recorded `to_device` step and detaches the result,
/// and burn never frees those orphaned steps, so every later backward pass scans more of them
/// (measured: an iteration of `configs/r2r_match_long.toml` went from 0.5 s to 2.7 s over 1,900
/// iterations). `valid().train()` records nothing.
pub fn worker_copy<M: Module>(module: &M) -> M {
    module.valid().train()
}

/// The batch split over `train.workers` threads, each differentiating its share on a copy of
/// `agent` (same parameters, its own tape); the gradients are summed in worker order.
/// Returns the batch's loss, gradients and log.
pub fn batch_gradients(
    setup: &Setup,
    agent: &Agent,
    reads: Reads,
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
        let (loss, grads, log) = shard_gradients(setup, agent, reads, &shards[0], it, device)?;
        return Ok((
            loss,
            grads,
            ShardLog::merge(vec![(shards[0].eps.len(), log)]),
        ));
    }
    let copies: Vec<Agent> = shards.iter().map(|_| worker_copy(agent)).collect();
    let results = on_workers(shards.len(), |w| {
        shard_gradients(setup, &copies[w], reads, &shards[w], it, device)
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

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};
    use burn::optim::{AdamWConfig, ModuleOptimizer};
    use std::time::{Duration, Instant};

    #[derive(Module, Debug)]
    struct Net {
        a: Linear,
        b: Linear,
        /// Gets no gradient, so the optimiser hands the same tensor back every step.
        idle: Linear,
    }

    fn net(dev: &Device) -> Net {
        Net {
            a: LinearConfig::new(16, 16).init(dev),
            b: LinearConfig::new(16, 1).init(dev),
            idle: LinearConfig::new(16, 16).init(dev),
        }
    }

    fn loss(n: &Net, dev: &Device) -> Tensor<1> {
        let x = Tensor::<2>::ones([4, 16], dev);
        n.b.forward(n.a.forward(x).tanh()).sum()
    }

    #[test]
    fn a_worker_copy_gives_the_same_gradients_and_keeps_frozen_parameters_frozen() {
        let dev = me_model::DeviceKind::Flex.device(true);
        let mut n = net(&dev);
        n.idle = n.idle.no_grad();
        let want = GradientsParams::from_grads(loss(&n, &dev).backward(), &n);
        let copy = worker_copy(&n);
        let got = GradientsParams::from_grads(loss(&copy, &dev).backward(), &copy);
        let (w, g) = (
            want.get::<2>(n.a.weight.id).unwrap(),
            got.get::<2>(n.a.weight.id).unwrap(),
        );
        assert_eq!(
            w.into_data(),
            g.into_data(),
            "same parameter ids, same gradients"
        );
        assert!(copy.a.weight.val().is_require_grad());
        assert!(!copy.idle.weight.val().is_require_grad());
    }

    /// `Module::fork` left recorded steps behind at every iteration, which made every later
    /// backward pass slower: in its place the late window took 53 times as long as the early one.
    #[test]
    fn iterations_on_worker_copies_do_not_slow_down() {
        let dev = me_model::DeviceKind::Flex.device(true);
        let mut n = net(&dev);
        let mut optim: ModuleOptimizer = AdamWConfig::new().init();
        let mut window = |n: &mut Net, iters: usize| -> Duration {
            let t = Instant::now();
            for _ in 0..iters {
                let mut acc = GradientsAccumulator::<Net>::new();
                for copy in [worker_copy(n), worker_copy(n)] {
                    let g = GradientsParams::from_grads(loss(&copy, &dev).backward(), &copy);
                    acc.accumulate(n, g);
                }
                *n = optim.step(1e-3, n.clone(), acc.grads());
            }
            t.elapsed()
        };
        window(&mut n, 50);
        let early = window(&mut n, 200);
        window(&mut n, 1500);
        let late = window(&mut n, 200);
        assert!(
            late < early * 4,
            "200 iterations took {early:?} early and {late:?} after 1,750"
        );
    }
}
