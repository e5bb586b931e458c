//! Augmented trajectories for the Fig. 7 analysis (supplementary 2.3): detours and
//! wanderings off a ground-truth path, and all their prefixes.

use me_env::NavGraph;
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;

/// How trajectories are augmented.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AugmentConfig {
    /// Augmented full trajectories per ground-truth path (besides the path itself); half
    /// detour back to the goal, half wander off.
    pub per_path: usize,
    /// Longest trajectory, in nodes (the paper's maximum hop is 15).
    pub max_nodes: usize,
    pub seed: u64,
}

impl Default for AugmentConfig {
    fn default() -> Self {
        AugmentConfig {
            per_path: 8,
            max_nodes: 15,
            seed: 0,
        }
    }
}

/// A random step from `cur`, avoiding the previous node (no immediate back-tracking) and, if
/// possible, the nodes in `avoid`.
fn random_step(
    g: &NavGraph,
    cur: usize,
    prev: Option<usize>,
    avoid: &HashSet<usize>,
    rng: &mut ChaCha8Rng,
) -> Option<usize> {
    let all: Vec<usize> = g.neighbors(cur).collect();
    let fresh: Vec<usize> = all
        .iter()
        .copied()
        .filter(|n| Some(*n) != prev && !avoid.contains(n))
        .collect();
    let onward: Vec<usize> = all.iter().copied().filter(|n| Some(*n) != prev).collect();
    [fresh, onward, all]
        .into_iter()
        .find(|v| !v.is_empty())
        .and_then(|v| v.choose(rng).copied())
}

/// A random walk of `nodes` nodes from `start` without immediate back-tracking where the graph
/// allows.
pub fn random_walk(g: &NavGraph, start: usize, nodes: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let mut t = vec![start];
    let none = HashSet::new();
    while t.len() < nodes {
        let prev = t.len().checked_sub(2).map(|i| t[i]);
        match random_step(g, *t.last().unwrap(), prev, &none, rng) {
            Some(n) => t.push(n),
            None => break,
        }
    }
    t
}

/// The full augmented trajectories of one ground-truth path: the path itself, then
/// `per_path` branches that leave the path at a random node — even ones take 1 to 3 random
/// steps off the path and return to the goal by the shortest path (mostly successes), odd
/// ones wander 1 to 6 random steps and stop (mostly failures). At most `max_nodes` nodes each,
/// duplicates removed.
pub fn augment(
    g: &NavGraph,
    path: &[usize],
    cfg: &AugmentConfig,
    rng: &mut ChaCha8Rng,
) -> Vec<Vec<usize>> {
    let on_path: HashSet<usize> = path.iter().copied().collect();
    let goal = *path.last().unwrap();
    let mut out = vec![path[..path.len().min(cfg.max_nodes)].to_vec()];
    for a in 0..cfg.per_path {
        let i = rng.gen_range(0..path.len());
        let mut t = path[..=i].to_vec();
        let steps = if a % 2 == 0 {
            rng.gen_range(1..=3)
        } else {
            rng.gen_range(1..=6)
        };
        for _ in 0..steps {
            let prev = t.len().checked_sub(2).map(|k| t[k]);
            match random_step(g, *t.last().unwrap(), prev, &on_path, rng) {
                Some(n) => t.push(n),
                None => break,
            }
        }
        if a % 2 == 0 {
            if let Some(back) = g.paths.path(*t.last().unwrap(), goal) {
                t.extend(back.into_iter().skip(1));
            }
        }
        t.truncate(cfg.max_nodes);
        if !out.contains(&t) {
            out.push(t);
        }
    }
    out
}

/// Every distinct non-empty prefix of the trajectories.
pub fn prefixes(trajectories: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    for t in trajectories {
        for n in 1..=t.len() {
            if seen.insert(t[..n].to_vec()) {
                out.push(t[..n].to_vec());
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use me_env::fixtures::line_graph;
    use rand::SeedableRng;

    #[test]
    fn augmented_trajectories_are_walks_from_the_start() {
        let g = line_graph();
        let path = vec![0, 1, 2, 3, 4];
        let cfg = AugmentConfig {
            per_path: 12,
            max_nodes: 6,
            seed: 3,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let ts = augment(&g, &path, &cfg, &mut rng);
        assert_eq!(ts[0], path);
        assert!(ts.len() > 2, "branches exist: {ts:?}");
        for t in &ts {
            assert_eq!(t[0], 0);
            assert!(t.len() <= 6);
            assert!(t.windows(2).all(|w| g.is_edge(w[0], w[1])), "{t:?}");
        }
        // The only way off the line is the spur n5.
        assert!(ts.iter().any(|t| t.contains(&5)), "{ts:?}");
        let pre = prefixes(&ts);
        assert!(pre.contains(&vec![0]) && pre.contains(&vec![0, 1, 2]));
        let uniq: HashSet<&Vec<usize>> = pre.iter().collect();
        assert_eq!(uniq.len(), pre.len());
    }

    #[test]
    fn random_walk_does_not_turn_back_unless_stuck() {
        let g = line_graph();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let w = random_walk(&g, 0, 5, &mut rng);
        assert_eq!(w.len(), 5);
        assert!(w.windows(2).all(|p| g.is_edge(p[0], p[1])));
        assert!(w
            .windows(3)
            .all(|p| p[0] != p[2] || g.neighbors(p[1]).count() == 1));
    }
}
