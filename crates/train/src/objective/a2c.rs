//! A2C's objective (Sec. 3.4, docs/DESIGN.md 5): `L_fine = L_mode + L_progress + L_RL +
//! critic` over a sampled [`Rollout`], with the rewards of `train.a2c.reward`; the policy,
//! entropy and critic terms are averaged per decision.

use super::{shared_terms, Acc, Objective, Term};
use crate::config::LossWeights;
use crate::log::A2cLog;
use crate::rl::{
    advantages, discounted_returns, episode_rewards, fidelity_rewards, Reward, RewardKind, Standing,
};
use crate::rollout::Rollout;
use crate::tensors::{floats, host, ints};
use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use me_env::episode::SuccessRule;
use me_model::StepOutput;

/// Settings of the A2C objective.
pub struct A2cSettings<'a> {
    pub gamma: f64,
    pub entropy: f64,
    /// Weight of the actor's terms (policy gradient and entropy bonus): 0 while the critic
    /// warms up.
    pub actor: f64,
    pub reward: RewardKind,
    pub rules: &'a [SuccessRule],
    /// Per episode, the nDTW of every prefix of its walked path ([`Rollout::paths`]) against
    /// the ground truth; read by the `fidelity` reward only (empty for `progress`).
    pub ndtw: &'a [Vec<f64>],
    pub weights: &'a LossWeights,
}

/// One episode's rewards per decision (`seq`: its (step, row) in order) under the settings'
/// recipe, and the value its returns bootstrap from (0 unless the budget cut a `fidelity`
/// episode: then the critic's value at the last decision). Reward components go to `log`.
fn episode_signal(
    r: &Rollout,
    i: usize,
    seq: &[(usize, usize)],
    s: &A2cSettings,
    values: &[f64],
    log: &mut A2cLog,
) -> (Vec<f64>, f64) {
    let distances: Vec<f64> = seq
        .iter()
        .map(|&(k, row)| r.decisions[k].goal_distance[row])
        .collect();
    let stops: Vec<bool> = (0..seq.len())
        .map(|j| {
            r.records[i]
                .steps
                .get(j)
                .is_some_and(|x| x.target.is_none())
        })
        .collect();
    let rule = &s.rules[i];
    let mut add = |name: &str, v: f64| *log.rewards.entry(name.into()).or_insert(0.0) += v;
    match s.reward {
        RewardKind::Progress => {
            let rewards = episode_rewards(&distances, &stops, r.final_distance[i], |d| {
                rule.succeeds(d)
            });
            add("total", rewards.iter().sum());
            (rewards, 0.0)
        }
        RewardKind::Fidelity => {
            let nd = &s.ndtw[i];
            let last = nd.last().copied().unwrap_or(0.0);
            let ndtw_at = |m: usize| nd.get(m).copied().unwrap_or(last);
            let at: Vec<Standing> = seq
                .iter()
                .zip(&distances)
                .map(|(&(k, row), &distance)| Standing {
                    distance,
                    ndtw: ndtw_at(r.decisions[k].moves[row]),
                })
                .collect();
            let end = Standing {
                distance: r.final_distance[i],
                ndtw: last,
            };
            let (parts, cut) = fidelity_rewards(&at, &stops, end, |d| rule.succeeds(d));
            for p in &parts {
                add("progress", p.progress);
                add("fidelity", p.fidelity);
                add("stop", p.stop);
                add("miss", p.miss);
            }
            let rewards: Vec<f64> = parts.iter().map(Reward::total).collect();
            add("total", rewards.iter().sum());
            let last = if cut {
                values.last().copied().unwrap_or(0.0)
            } else {
                0.0
            };
            (rewards, last)
        }
    }
}

/// A2C's part of `L_fine` (docs/DESIGN.md 5) over one sampled rollout: `L_mode`, `L_progress`
/// and `L_corr` as in DAgger, the policy gradient `-log pi * A`, the entropy bonus and the
/// critic's `0.5 (R - V)^2`. As VLN-HAMT, the last three are means over the decisions (here
/// the shard's, scaled by its share of the batch); the imitation term `lambda L_IL` comes from
/// the iteration's teacher rollout. Returns the objective and the rewards' log.
pub fn a2c_objective(
    r: &Rollout,
    outs: &[StepOutput],
    s: &A2cSettings,
    d0: &[f64],
    batch: usize,
    device: &Device,
) -> Option<(Objective, A2cLog)> {
    // Each episode's decisions in order: (step, row).
    let mut by_ep: Vec<Vec<(usize, usize)>> = vec![Vec::new(); r.records.len()];
    for (k, d) in r.decisions.iter().enumerate() {
        for (row, &i) in d.rows.iter().enumerate() {
            by_ep[i].push((k, row));
        }
    }
    let values: Vec<Vec<f32>> = outs.iter().map(|o| host(o.value.clone())).collect();
    let mut adv: Vec<Vec<f32>> = r
        .decisions
        .iter()
        .map(|d| vec![0.0; d.rows.len()])
        .collect();
    let mut ret = adv.clone();
    let mut log = A2cLog::default();
    for (i, seq) in by_ep.iter().enumerate().filter(|(_, q)| !q.is_empty()) {
        let vals: Vec<f64> = seq.iter().map(|&(k, row)| values[k][row] as f64).collect();
        let (rewards, last_value) = episode_signal(r, i, seq, s, &vals, &mut log);
        let returns = discounted_returns(&rewards, s.gamma, last_value);
        *log.rewards.entry("return".into()).or_insert(0.0) += returns[0];
        log.add_returns(&returns, &vals);
        for (j, a) in advantages(&returns, &vals).into_iter().enumerate() {
            let (k, row) = seq[j];
            adv[k][row] = a as f32;
            ret[k][row] = returns[j] as f32;
        }
    }
    let decisions: usize = r.decisions.iter().map(|d| d.rows.len()).sum();
    // A mean over the shard's decisions, weighted by its share of the batch's episodes.
    let frac = r.records.len() as f32 / (decisions.max(1) * batch) as f32;
    let mut acc = Acc::new();
    for (k, (d, o)) in r.decisions.iter().zip(outs).enumerate() {
        shared_terms(&mut acc, d, o, d0, batch, device);
        let logp = log_softmax(o.logits.clone(), 1);
        let rows: Vec<usize> = (0..d.rows.len())
            .filter(|&j| d.taken[j].is_some())
            .collect();
        if !rows.is_empty() {
            let sel = ints(rows.iter().map(|&j| j as i64).collect(), device);
            let lp = logp.clone().select(0, sel);
            let n = rows.len();
            let acts = ints(
                rows.iter().map(|&j| d.taken[j].unwrap() as i64).collect(),
                device,
            );
            let taken = lp.clone().gather(1, acts.reshape([n, 1])).reshape([n]);
            let a = floats(rows.iter().map(|&j| adv[k][j]).collect(), device);
            acc.add(Term::Rl, (taken * a).sum().neg().mul_scalar(frac));
            let p = lp.clone().exp();
            let entropy = (p * lp).sum().neg();
            acc.add(Term::NegEntropy, entropy.mul_scalar(-frac));
        }
        let v = o.value.clone();
        let target = floats(ret[k].clone(), device);
        acc.add(
            Term::Critic,
            (v - target).powi_scalar(2).sum().mul_scalar(0.5 * frac),
        );
    }
    let o = acc.finish(|t| match t {
        Term::Mode => s.weights.mode,
        Term::Progress => s.weights.progress,
        Term::Corr => s.weights.corr,
        Term::Rl => s.actor,
        Term::NegEntropy => s.entropy * s.actor,
        // L_fine adds the critic's error unweighted (its 0.5 is inside the term).
        Term::Critic => 1.0,
        // Imitation and grounding come from the teacher rollout.
        Term::Il | Term::Og | Term::Distill => 0.0,
    })?;
    Some((o, log))
}
