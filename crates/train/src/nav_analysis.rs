//! The supplementary's Fig. 7 experiment: does the navigation score `S_nav` (Eq. 1), which
//! sees only the instruction and the SOS along a trajectory, track nDS (suppl. Eq. 3), which
//! needs the ground truth? Augmented trajectories are built from the ground-truth paths
//! (detours and wanderings, then every prefix, 1 to 15 nodes), scored both ways, and
//! correlated.

use crate::stats::{pearson, spearman};
use me_env::baselines::id_hash;
use me_env::metrics::nds;
use me_env::{Episode, NavGraph};
use me_sos::{navigation_score, Sos};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashSet;

/// Success distance of nDS (DESIGN.md 3.7).
pub const D_SUCCESS: f64 = 3.0;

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

/// One episode ready for scoring: its graph, ground truth, the SOS of every graph node
/// (`None` = no spectrum there, read as zero) and the reference SOS of its object tokens.
pub struct Prepared<'a> {
    pub episode: &'a Episode,
    pub graph: &'a NavGraph,
    pub path: Vec<usize>,
    pub node_sos: &'a [Option<Sos>],
    pub references: Vec<Sos>,
    /// Rows (categories) of the instruction's tokens, for coverage.
    pub token_rows: Vec<usize>,
}

/// One scored trajectory.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Point {
    pub nodes: usize,
    pub nds: f64,
    pub s_nav: f64,
}

/// Per-episode outcome.
#[derive(Debug, Clone, Default)]
pub struct EpisodeResult {
    pub points: Vec<Point>,
    /// S_nav of the ground truth minus S_nav of a same-length random walk from the start.
    pub gt_minus_random: f64,
    /// Path nodes, and those whose SOS holds one of the instruction's categories.
    pub path_nodes: usize,
    pub covered_nodes: usize,
}

fn sos_of(p: &Prepared, nodes: &[usize], zero: &Sos) -> Vec<Sos> {
    nodes
        .iter()
        .map(|&n| p.node_sos[n].clone().unwrap_or_else(|| zero.clone()))
        .collect()
}

/// Scores the augmented trajectories of one episode.
pub fn score_episode(p: &Prepared, cfg: &AugmentConfig, zero: &Sos) -> EpisodeResult {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ id_hash(&p.episode.instr_id));
    let full = augment(p.graph, &p.path, cfg, &mut rng);
    let points = prefixes(&full)
        .iter()
        .map(|q| Point {
            nodes: q.len(),
            nds: nds(p.graph, &p.path, q, D_SUCCESS),
            s_nav: navigation_score(&p.references, &sos_of(p, q, zero)) as f64,
        })
        .collect();
    let walk = random_walk(p.graph, p.path[0], p.path.len(), &mut rng);
    let gt = navigation_score(&p.references, &sos_of(p, &p.path, zero)) as f64;
    let rand = navigation_score(&p.references, &sos_of(p, &walk, zero)) as f64;
    let covered = p
        .path
        .iter()
        .filter(|&&n| {
            p.node_sos[n].as_ref().is_some_and(|s| {
                p.token_rows
                    .iter()
                    .any(|&k| s.row(k).iter().any(|&v| v != 0.0))
            })
        })
        .count();
    EpisodeResult {
        points,
        gt_minus_random: gt - rand,
        path_nodes: p.path.len(),
        covered_nodes: covered,
    }
}

/// The numbers of one analysis (one box source).
#[derive(Debug, Clone, Serialize)]
pub struct NavScoreReport {
    pub boxes: String,
    pub episodes: usize,
    /// Episodes left out because fewer than two of their tokens have a reference (S_nav is 0
    /// by definition then).
    pub episodes_without_tokens: usize,
    pub mean_tokens: f64,
    pub trajectories: usize,
    pub pearson: f64,
    pub spearman: f64,
    /// The same over trajectories of two or more nodes (one node has no spread: S_nav = 0).
    pub pearson_multi_node: f64,
    pub spearman_multi_node: f64,
    /// Mean S_nav per nDS decile: (low, high, count, mean).
    pub by_nds: Vec<(f64, f64, usize, f64)>,
    /// Fraction of episodes whose ground truth scores higher than a same-length random walk
    /// from the same start, and the fraction of ties.
    pub gt_beats_random: f64,
    pub gt_ties_random: f64,
    /// Fraction of ground-truth path nodes whose SOS holds one of the instruction's
    /// categories.
    pub token_coverage: f64,
    pub seconds: f64,
    pub trajectories_per_second: f64,
}

/// Scores every prepared episode in parallel and summarises.
pub fn analyze(
    boxes: &str,
    prepared: &[Prepared],
    skipped_episodes: usize,
    mean_tokens: f64,
    cfg: &AugmentConfig,
    zero: &Sos,
    tick: impl Fn() + Sync,
) -> (NavScoreReport, Vec<Point>) {
    let t0 = std::time::Instant::now();
    let results: Vec<EpisodeResult> = prepared
        .par_iter()
        .map(|p| {
            let r = score_episode(p, cfg, zero);
            tick();
            r
        })
        .collect();
    let seconds = t0.elapsed().as_secs_f64();
    let points: Vec<Point> = results
        .iter()
        .flat_map(|r| r.points.iter().copied())
        .collect();
    let (x, y): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p.nds, p.s_nav)).unzip();
    let multi: Vec<&Point> = points.iter().filter(|p| p.nodes >= 2).collect();
    let (xm, ym): (Vec<f64>, Vec<f64>) = multi.iter().map(|p| (p.nds, p.s_nav)).unzip();
    let by_nds = (0..10)
        .map(|b| {
            let (lo, hi) = (b as f64 / 10.0, (b + 1) as f64 / 10.0);
            let ys: Vec<f64> = points
                .iter()
                .filter(|p| p.nds >= lo && (p.nds < hi || (b == 9 && p.nds <= hi)))
                .map(|p| p.s_nav)
                .collect();
            let mean = if ys.is_empty() {
                f64::NAN
            } else {
                ys.iter().sum::<f64>() / ys.len() as f64
            };
            (lo, hi, ys.len(), mean)
        })
        .collect();
    let n = results.len().max(1) as f64;
    let path_nodes: usize = results.iter().map(|r| r.path_nodes).sum();
    let covered: usize = results.iter().map(|r| r.covered_nodes).sum();
    let report = NavScoreReport {
        boxes: boxes.to_string(),
        episodes: results.len(),
        episodes_without_tokens: skipped_episodes,
        mean_tokens,
        trajectories: points.len(),
        pearson: pearson(&x, &y),
        spearman: spearman(&x, &y),
        pearson_multi_node: pearson(&xm, &ym),
        spearman_multi_node: spearman(&xm, &ym),
        by_nds,
        gt_beats_random: results.iter().filter(|r| r.gt_minus_random > 0.0).count() as f64 / n,
        gt_ties_random: results.iter().filter(|r| r.gt_minus_random == 0.0).count() as f64 / n,
        token_coverage: covered as f64 / path_nodes.max(1) as f64,
        seconds,
        trajectories_per_second: points.len() as f64 / seconds.max(1e-9),
    };
    (report, points)
}

#[cfg(test)]
mod tests {
    use super::*;
    use me_env::fixtures::line_graph;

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

/// Builds the prepared episodes of a split: object tokens with references (episodes with
/// fewer than two are counted and left out). Returns (prepared, left out, mean tokens).
pub fn prepare<'a>(
    episodes: &'a [Episode],
    world: &'a me_env::World,
    spectra: &'a crate::spectra::NodeSpectra,
    references: &[Option<Sos>],
    vocab: &me_sos::ObjectVocab,
    config: &me_sos::SosConfig,
) -> (Vec<Prepared<'a>>, usize, f64) {
    let mut out = Vec::new();
    let (mut skipped, mut tokens) = (0, 0usize);
    for e in episodes {
        let (Ok(g), Some(node_sos)) = (world.graph(&e.scan), spectra.get(&e.scan)) else {
            skipped += 1;
            continue;
        };
        let order = if e.dataset == me_env::Dataset::Soon {
            me_sos::TokenOrder::ReversedSentences
        } else {
            me_sos::TokenOrder::Appearance
        };
        let toks = vocab.object_tokens(&e.instruction, order);
        let mut refs = Vec::new();
        let mut rows = Vec::new();
        for t in &toks {
            if let (Some(Some(r)), Some(row)) = (
                references.get(t.category as usize),
                config.row_of(t.category),
            ) {
                refs.push(r.clone());
                rows.push(row);
            }
        }
        tokens += refs.len();
        let path: Option<Vec<usize>> = e.path.iter().map(|v| g.node(v)).collect();
        match path {
            Some(path) if refs.len() >= 2 => out.push(Prepared {
                episode: e,
                graph: g,
                path,
                node_sos,
                references: refs,
                token_rows: rows,
            }),
            _ => skipped += 1,
        }
    }
    let mean = tokens as f64 / episodes.len().max(1) as f64;
    (out, skipped, mean)
}
