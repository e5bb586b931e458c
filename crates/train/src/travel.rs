//! The greedy choice with a travel cost (`train.travel_cost`): evaluation's argmax over the
//! map's tokens, charged for the metres each choice would walk.
//!
//! The global action space (Sec. 3.2, as DUET's) lets the agent jump back to any frontier
//! node, however far it lies along the map; SPL (Anderson et al. 2018) charges those metres.
//! The greedy agent then picks `argmax_j log p_j - c * d_j`, with `d_j` the map distance from
//! the current node to token `j` (0 for the stop token): a far node must be `exp(c * Δd)`
//! times as likely as a near one to win. `c = 0` is the plain argmax. Like the stop threshold
//! and the mode gate it calibrates the decoder, not the model, and is chosen on val_seen.
//! The stop is charged nothing, even where a stop rule (`best_stop`) then walks back to
//! another visited node: that walk is what the rule decides, not the greedy choice.

use crate::decide::argmax;
use crate::map::MapTokens;

/// A travel cost (`train.travel_cost`, nats per metre) is non-negative and finite as the
/// `f32` the rollouts use.
pub fn valid_travel_cost(c: f64) -> bool {
    (0.0..=f32::MAX as f64).contains(&c)
}

/// The token maximising `ln p_j - cost * d_j` over `p` (the exploration probabilities over
/// `tokens`), `d_j` the map distance (metres) from the current node; the first of ties. A
/// token of probability 0 (masked) never wins over one above 0.
pub fn travel_argmax(p: &[f32], tokens: &MapTokens, cost: f32) -> usize {
    if cost == 0.0 {
        return argmax(p);
    }
    let t = tokens.nodes.len();
    let row = &tokens.distances[tokens.current * t..(tokens.current + 1) * t];
    let score = |j: usize| p[j].ln() - cost * row[j];
    (1..p.len()).fold(0, |best, j| if score(j) > score(best) { j } else { best })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Stop, the current node (token 1) and two frontier nodes 2 m and 6 m away.
    fn tokens() -> MapTokens {
        let d = [0.0, 0.0, 2.0, 6.0];
        let t = 4;
        let mut distances = vec![0.0; t * t];
        for (j, &v) in d.iter().enumerate() {
            distances[t + j] = v;
            distances[j * t + 1] = v;
        }
        distances[1] = 0.0;
        distances[t] = 0.0;
        MapTokens {
            nodes: vec![None, Some(10), Some(11), Some(12)],
            visual: vec![0.0; 4],
            location: vec![0.0; 28],
            steps: vec![0; 4],
            allowed: vec![true, false, true, true],
            distances,
            current: 1,
            sources: vec![Vec::new(); 4],
        }
    }

    #[test]
    fn no_cost_is_the_argmax() {
        let p = [0.1, 0.0, 0.3, 0.6];
        assert_eq!(travel_argmax(&p, &tokens(), 0.0), 3);
        assert_eq!(travel_argmax(&p, &tokens(), 0.0), argmax(&p));
    }

    /// The far node is twice as likely (ln 2 = 0.693) and 4 m further: it wins below a cost
    /// of 0.693 / 4 = 0.173 per metre and loses above it.
    #[test]
    fn the_far_node_wins_only_while_its_odds_pay_for_the_metres() {
        let p = [0.1, 0.0, 0.3, 0.6];
        assert_eq!(travel_argmax(&p, &tokens(), 0.17), 3);
        assert_eq!(travel_argmax(&p, &tokens(), 0.18), 2);
        // The stop token walks nowhere: ln 0.1 = -2.30 against ln 0.3 - 2c.
        assert_eq!(travel_argmax(&p, &tokens(), 0.5), 2, "-2.30 < -1.20 - 1.0");
        assert_eq!(travel_argmax(&p, &tokens(), 0.7), 0, "-2.30 > -1.20 - 1.4");
    }

    #[test]
    fn a_masked_token_never_wins() {
        // The current node (p = 0, 0 m) against a far node.
        let p = [0.0, 0.0, 0.0, 1.0];
        assert_eq!(travel_argmax(&p, &tokens(), 10.0), 3);
    }

    #[test]
    fn costs_are_checked() {
        assert!(valid_travel_cost(0.0) && valid_travel_cost(0.2));
        assert!(!valid_travel_cost(-0.1) && !valid_travel_cost(f64::NAN));
        assert!(!valid_travel_cost(f64::INFINITY) && !valid_travel_cost(1e39));
    }
}
