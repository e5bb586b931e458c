//! The lines of a run's `metrics.jsonl` (docs/DESIGN.md 8), typed from the shards that make
//! them to the trainer's best-model selection and the command line's progress bar.

use crate::config::TrainConfig;
use me_env::score::Summary;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// What an iteration trains (Sec. 3.4): DAgger for `train.iters` iterations, then A2C, whose
/// first `train.a2c_critic_warmup` iterations train the critic but not the actor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Dagger,
    A2cCriticWarmup,
    A2c,
}

impl Phase {
    /// The phase of 0-based iteration `it`.
    pub fn at(it: usize, t: &TrainConfig) -> Phase {
        match it.checked_sub(t.iters) {
            None => Phase::Dagger,
            Some(k) if k < t.a2c_critic_warmup => Phase::A2cCriticWarmup,
            Some(_) => Phase::A2c,
        }
    }

    /// For progress bars.
    pub fn label(self) -> &'static str {
        match self {
            Phase::Dagger => "DAgger",
            Phase::A2cCriticWarmup => "A2C critic warm-up",
            Phase::A2c => "A2C",
        }
    }
}

/// One shard's (or, merged, the batch's) share of an iteration's log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardLog {
    pub phase: Phase,
    /// Success rate (%) of the last rollout (the student's when there is one).
    pub train_sr: f64,
    /// Unweighted loss terms by name (`teacher_*` for DAgger's teacher rollout).
    pub loss: BTreeMap<String, f64>,
    pub episodes: usize,
    pub moves: usize,
}

impl ShardLog {
    /// The batch's log from its shards' (episodes, log): loss terms, moves and episodes add
    /// up (every term is normalised by the whole batch), the success rate is weighted by
    /// episodes.
    pub fn merge(shards: Vec<(usize, ShardLog)>) -> ShardLog {
        let total: usize = shards.iter().map(|s| s.0).sum();
        let mut it = shards.into_iter();
        let (n, mut out) = it.next().expect("at least one shard");
        out.train_sr *= n as f64;
        for (n, s) in it {
            out.train_sr += n as f64 * s.train_sr;
            out.episodes += s.episodes;
            out.moves += s.moves;
            for (k, v) in s.loss {
                *out.loss.entry(k).or_insert(0.0) += v;
            }
        }
        out.train_sr /= total.max(1) as f64;
        out
    }
}

/// A line of `metrics.jsonl` per iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct IterationLog {
    /// 1-based: iterations done.
    pub iter: usize,
    #[serde(flatten)]
    pub shard: ShardLog,
    /// The weighted objective.
    pub total: f64,
    pub lr: f64,
    /// Global gradient norm before clipping.
    pub grad_norm: f64,
    pub seconds: f64,
}

/// A line of `metrics.jsonl` per validated split at a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ValidationLog {
    pub iter: usize,
    pub split: String,
    pub metrics: Summary,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shard(sr: f64, il: f64, episodes: usize) -> ShardLog {
        ShardLog {
            phase: Phase::Dagger,
            train_sr: sr,
            loss: [("il".to_string(), il)].into_iter().collect(),
            episodes,
            moves: 3 * episodes,
        }
    }

    #[test]
    fn phases_follow_the_schedule() {
        let t = TrainConfig {
            iters: 2,
            a2c_iters: 3,
            a2c_critic_warmup: 1,
            ..TrainConfig::default()
        };
        let p: Vec<Phase> = (0..5).map(|i| Phase::at(i, &t)).collect();
        use Phase::*;
        assert_eq!(p, [Dagger, Dagger, A2cCriticWarmup, A2c, A2c]);
    }

    #[test]
    fn merged_shards_add_terms_and_weigh_the_success_rate() {
        let m = ShardLog::merge(vec![(3, shard(100.0, 1.0, 3)), (1, shard(0.0, 0.5, 1))]);
        assert_eq!(m.train_sr, 75.0);
        assert_eq!(m.loss["il"], 1.5);
        assert_eq!((m.episodes, m.moves), (4, 12));
    }

    #[test]
    fn an_iteration_line_is_flat_json() {
        let l = IterationLog {
            iter: 7,
            shard: shard(50.0, 2.0, 8),
            total: 2.0,
            lr: 1e-4,
            grad_norm: 3.0,
            seconds: 0.5,
        };
        let v: serde_json::Value = serde_json::to_value(&l).unwrap();
        assert_eq!(v["phase"], "dagger");
        assert_eq!(v["loss"]["il"], 2.0);
        assert_eq!(v["train_sr"], 50.0);
        let back: IterationLog = serde_json::from_value(v).unwrap();
        assert_eq!(back, l);
    }
}
