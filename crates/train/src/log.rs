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
    /// A2C iterations: the rewards and how well the critic fits the returns.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub a2c: Option<A2cLog>,
}

/// What A2C's sampled rollout earned and how well the critic predicted it. Sums, so shards
/// add up; [`A2cLog::finish`] turns them into means and the explained variance.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct A2cLog {
    /// Decisions scored.
    pub decisions: usize,
    /// Reward components per episode (summed over its decisions): `progress`, `fidelity`,
    /// `stop`, `miss` ([`crate::rl::Reward`]), and `return`, the first decision's return.
    pub rewards: BTreeMap<String, f64>,
    /// `1 - Var(R - V) / Var(R)` over the iteration's decisions: above 0 once the critic
    /// predicts the returns better than their mean does.
    pub critic_ev: f64,
    /// Sums of `R`, `R^2`, `R - V` and `(R - V)^2` over decisions.
    pub moments: [f64; 4],
}

impl A2cLog {
    /// Adds decision returns `r` with the critic's values `v`.
    pub fn add_returns(&mut self, r: &[f64], v: &[f64]) {
        for (r, v) in r.iter().zip(v) {
            let e = r - v;
            for (m, x) in self.moments.iter_mut().zip([*r, r * r, e, e * e]) {
                *m += x;
            }
        }
        self.decisions += r.len();
    }

    fn merge(&mut self, o: A2cLog) {
        self.decisions += o.decisions;
        for (k, v) in o.rewards {
            *self.rewards.entry(k).or_insert(0.0) += v;
        }
        for (m, x) in self.moments.iter_mut().zip(o.moments) {
            *m += x;
        }
    }

    /// The explained variance of the summed moments, and per-episode reward means.
    fn finish(&mut self, episodes: usize) {
        let n = self.decisions.max(1) as f64;
        let var = |s: f64, s2: f64| (s2 / n - (s / n).powi(2)).max(0.0);
        let [r, r2, e, e2] = self.moments;
        let vr = var(r, r2);
        self.critic_ev = if vr > 1e-12 {
            1.0 - var(e, e2) / vr
        } else {
            0.0
        };
        for v in self.rewards.values_mut() {
            *v /= episodes.max(1) as f64;
        }
    }
}

impl ShardLog {
    /// The batch's log from its shards' (episodes, log): loss terms, moves and episodes add
    /// up (every term is normalised by the whole batch), the success rate is weighted by
    /// episodes.
    /// A2C's reward means are per episode of the sampled rollout.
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
            match (&mut out.a2c, s.a2c) {
                (Some(a), Some(b)) => a.merge(b),
                (a @ None, b) => *a = b,
                (Some(_), None) => {}
            }
        }
        out.train_sr /= total.max(1) as f64;
        if let Some(a) = &mut out.a2c {
            a.finish(total);
        }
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
            a2c: None,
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
    fn explained_variance_of_merged_shards() {
        let log = |r: &[f64], v: &[f64]| {
            let mut a = A2cLog::default();
            a.add_returns(r, v);
            a.rewards.insert("stop".into(), 2.0);
            ShardLog {
                a2c: Some(a),
                ..shard(0.0, 0.0, 1)
            }
        };
        // A perfect critic explains everything, a constant one at the mean nothing.
        let m = ShardLog::merge(vec![
            (1, log(&[1.0, 3.0], &[1.0, 3.0])),
            (1, log(&[5.0], &[5.0])),
        ]);
        let a = m.a2c.unwrap();
        assert!((a.critic_ev - 1.0).abs() < 1e-12 && a.decisions == 3);
        assert_eq!(a.rewards["stop"], 2.0);
        let m = ShardLog::merge(vec![(1, log(&[1.0, 3.0], &[2.0, 2.0]))]);
        assert!(m.a2c.unwrap().critic_ev.abs() < 1e-12);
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
