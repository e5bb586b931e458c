//! A2C finetuning signals (Sec. 3.4, DESIGN.md 5): per-step rewards from geodesic progress,
//! discounted returns, advantages against the critic.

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
