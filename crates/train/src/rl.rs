//! A2C finetuning signals (Sec. 3.4, docs/DESIGN.md 5): per-decision rewards, discounted
//! returns, advantages against the critic.
//!
//! Two reward recipes (`train.a2c_reward`): `fidelity`, VLN-HAMT's R2R finetuning (progress
//! quantised to +-1 plus the change in nDTW, a penalty for walking away from a goal within
//! 1 m, +2 + 2 nDTW for a successful stop and -2 for a failed one, returns bootstrapped with
//! the critic when the budget cuts the episode), and `progress`, the earlier one (+-1 progress,
//! +-2 at the stop, a budget cut judged as a stop).

use serde::{Deserialize, Serialize};

/// Which per-decision reward A2C learns from (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RewardKind {
    #[default]
    Fidelity,
    Progress,
}

/// Where an episode stands at a decision: goal distance and the walked path's nDTW.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Standing {
    pub distance: f64,
    pub ndtw: f64,
}

/// A decision's reward by component, for the log; the reward is their sum.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Reward {
    /// +1 closer to the goal, -1 farther, 0 level.
    pub progress: f64,
    /// The change in the walked path's nDTW.
    pub fidelity: f64,
    /// At a stop: +2 + 2 nDTW inside the success rule, else -2.
    pub stop: f64,
    /// Walking away from a goal within 1 m: -2 (1 - d).
    pub miss: f64,
}

impl Reward {
    pub fn total(&self) -> f64 {
        self.progress + self.fidelity + self.stop + self.miss
    }
}

/// VLN-HAMT's reward of one decision from `before` to `after`; `stop`: `Some(success)` when
/// the decision stopped (then `after` is `before`).
pub fn fidelity_reward(before: Standing, after: Standing, stop: Option<bool>) -> Reward {
    match stop {
        Some(true) => Reward {
            stop: 2.0 + 2.0 * before.ndtw,
            ..Reward::default()
        },
        Some(false) => Reward {
            stop: -2.0,
            ..Reward::default()
        },
        None => {
            let miss = if before.distance <= 1.0 && after.distance > before.distance {
                -2.0 * (1.0 - before.distance)
            } else {
                0.0
            };
            Reward {
                progress: step_reward(before.distance, after.distance, None),
                fidelity: after.ndtw - before.ndtw,
                stop: 0.0,
                miss,
            }
        }
    }
}

/// The `fidelity` rewards of one episode's decisions: `at[j]` where decision `j` stood,
/// `stops[j]` whether it stopped, `end` where the episode ended and `succeeds` the success
/// rule. Returns the rewards and whether the budget cut the episode (its last decision did
/// not stop), in which case the returns bootstrap from the critic.
pub fn fidelity_rewards(
    at: &[Standing],
    stops: &[bool],
    end: Standing,
    succeeds: impl Fn(f64) -> bool,
) -> (Vec<Reward>, bool) {
    let rewards = (0..at.len())
        .map(|j| {
            let stop = stops[j].then(|| succeeds(at[j].distance));
            let after = if stops[j] {
                at[j]
            } else {
                at.get(j + 1).copied().unwrap_or(end)
            };
            fidelity_reward(at[j], after, stop)
        })
        .collect();
    (rewards, !stops.last().copied().unwrap_or(true))
}

/// Reward of one step. `stop`: `None` for a move, else whether the stop succeeds under the
/// data set's rule (radius for R2R / SOON, visibility for REVERIE): +2 or -2. A move earns +1
/// if the geodesic distance to the goal shrank, -1 if it grew, 0 if equal.
pub fn step_reward(d_before: f64, d_after: f64, stop: Option<bool>) -> f64 {
    if let Some(success) = stop {
        if success {
            2.0
        } else {
            -2.0
        }
    } else if d_after < d_before - 1e-9 {
        1.0
    } else if d_after > d_before + 1e-9 {
        -1.0
    } else {
        0.0
    }
}

/// Rewards of one episode's decisions. `distances[j]`: goal distance at decision `j`;
/// `stops[j]`: decision `j` stopped; `final_distance`: where the episode ended; `succeeds`:
/// the data set's success rule. A move is rewarded by the distance to the next decision (or
/// to the end). An episode cut off by the budget ends at its last move all the same, and that
/// move also earns the stop reward of where it ended (RecBERT's terminal reward): without it,
/// wandering until `T` (return ~0) beats any wrong stop (-2), and finetuning learns not to stop.
pub fn episode_rewards(
    distances: &[f64],
    stops: &[bool],
    final_distance: f64,
    succeeds: impl Fn(f64) -> bool,
) -> Vec<f64> {
    let n = distances.len();
    (0..n)
        .map(|j| {
            let here = distances[j];
            if stops[j] {
                return step_reward(here, here, Some(succeeds(here)));
            }
            let next = distances.get(j + 1).copied().unwrap_or(final_distance);
            let mut r = step_reward(here, next, None);
            if j + 1 == n {
                r += step_reward(next, next, Some(succeeds(final_distance)));
            }
            r
        })
        .collect()
}

/// Discounted returns `R_t = r_t + gamma * R_{t+1}`, bootstrapped from `last_value` when the
/// episode was cut off (0 when it ended with a stop).
pub fn discounted_returns(rewards: &[f64], gamma: f64, last_value: f64) -> Vec<f64> {
    let mut out = vec![0.0; rewards.len()];
    let mut acc = last_value;
    for (t, r) in rewards.iter().enumerate().rev() {
        acc = r + gamma * acc;
        out[t] = acc;
    }
    out
}

/// Advantages `A_t = R_t - V(s_t)`.
pub fn advantages(returns: &[f64], values: &[f64]) -> Vec<f64> {
    returns.iter().zip(values).map(|(r, v)| r - v).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_episode_out_of_budget_is_judged_where_it_ended() {
        let ok = |d: f64| d <= 3.0;
        // Stopped on its own at 2 m after two good moves: +1 +1 +2.
        assert_eq!(
            episode_rewards(&[9.0, 6.0, 2.0], &[false, false, true], 2.0, ok),
            vec![1.0, 1.0, 2.0]
        );
        // Cut off: the last move (6 -> 7 m) is -1 and the episode failed there, -2 more.
        assert_eq!(
            episode_rewards(&[9.0, 6.0], &[false, false], 7.0, ok),
            vec![1.0, -3.0]
        );
        // Cut off inside the radius: the last move earns +1 and the success +2.
        assert_eq!(
            episode_rewards(&[9.0, 6.0], &[false, false], 2.5, ok),
            vec![1.0, 3.0]
        );
    }

    #[test]
    fn fidelity_rewards_by_hand() {
        let at = |distance, ndtw| Standing { distance, ndtw };
        let ok = |d: f64| d <= 3.0;
        // Two moves closer (nDTW 1.0 -> 0.9 -> 0.8), then a successful stop at 2 m.
        let (r, cut) = fidelity_rewards(
            &[at(9.0, 1.0), at(6.0, 0.9), at(2.0, 0.8)],
            &[false, false, true],
            at(2.0, 0.8),
            ok,
        );
        assert!(!cut);
        let t: Vec<f64> = r.iter().map(Reward::total).collect();
        let want = [1.0 - 0.1, 1.0 - 0.1, 2.0 + 1.6];
        for (a, b) in t.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{t:?}");
        }
        // Standing 0.5 m from the goal and walking away: -1 and the miss penalty -1.
        let r = fidelity_reward(at(0.5, 0.7), at(2.5, 0.6), None);
        assert_eq!((r.progress, r.miss), (-1.0, -1.0));
        assert!((r.total() - (-2.1)).abs() < 1e-12);
        // A failed stop is -2 whatever the nDTW; a budget cut is not a stop.
        assert_eq!(
            fidelity_reward(at(5.0, 0.9), at(5.0, 0.9), Some(false)).total(),
            -2.0
        );
        let (r, cut) = fidelity_rewards(&[at(9.0, 1.0)], &[false], at(8.0, 0.95), ok);
        assert!(cut);
        assert!((r[0].total() - (1.0 - 0.05)).abs() < 1e-12);
    }

    #[test]
    fn rewards_returns_and_advantages_by_hand() {
        assert_eq!(step_reward(8.0, 6.0, None), 1.0);
        assert_eq!(step_reward(6.0, 8.0, None), -1.0);
        assert_eq!(step_reward(6.0, 6.0, None), 0.0);
        assert_eq!(step_reward(2.0, 2.0, Some(true)), 2.0);
        assert_eq!(step_reward(2.0, 3.5, Some(false)), -2.0);
        // r = (1, 1, 2), gamma 0.5: R2 = 2, R1 = 1 + 1 = 2, R0 = 1 + 1 = 2.
        assert_eq!(
            discounted_returns(&[1.0, 1.0, 2.0], 0.5, 0.0),
            vec![2.0, 2.0, 2.0]
        );
        // Cut off: bootstrap from the critic's last value 4 -> R1 = 1 + 2 = 3, R0 = 1 + 1.5.
        assert_eq!(discounted_returns(&[1.0, 1.0], 0.5, 4.0), vec![2.5, 3.0]);
        assert_eq!(advantages(&[2.5, 3.0], &[2.0, 3.5]), vec![0.5, -0.5]);
    }
}
