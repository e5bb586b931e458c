//! Navigation metrics as pure functions over a graph's geodesic distances (docs/DESIGN.md
//! section 7). Paths are node indices of one [`NavGraph`]; a path never is empty.
//!
//! Definitions follow the R2R evaluation (Anderson et al. 2018), nDTW/SDTW (Ilharco et al.
//! 2019), CLS (Jain et al. 2019) and nDS (Meta-Explore suppl. Eq. 3).

use crate::graph::NavGraph;

/// TL: the sum of the edge lengths walked (consecutive repeats add 0).
pub fn trajectory_length(g: &NavGraph, path: &[usize]) -> f64 {
    path.windows(2).map(|w| g.dist(w[0], w[1])).sum()
}

/// Geodesic distance from `node` to the nearest of `goals` (infinite without goals).
pub fn goal_distance(g: &NavGraph, node: usize, goals: &[usize]) -> f64 {
    goals
        .iter()
        .map(|&t| g.dist(node, t))
        .fold(f64::INFINITY, f64::min)
}

/// NE: geodesic distance from the final node to the nearest goal.
pub fn nav_error(g: &NavGraph, path: &[usize], goals: &[usize]) -> f64 {
    goal_distance(g, *path.last().expect("non-empty path"), goals)
}

/// Oracle error: the smallest distance to the nearest goal of any node on the path.
pub fn oracle_error(g: &NavGraph, path: &[usize], goals: &[usize]) -> f64 {
    path.iter()
        .flat_map(|&p| goals.iter().map(move |&t| (p, t)))
        .map(|(p, t)| g.dist(p, t))
        .fold(f64::INFINITY, f64::min)
}

/// SPL of one episode: `S * l / max(p, l)` with `l` the shortest start-goal length and `p` the
/// trajectory length. An episode that starts at its goal (`l = p = 0`) scores `S`.
pub fn spl(success: bool, shortest: f64, length: f64) -> f64 {
    if !success {
        return 0.0;
    }
    let denom = length.max(shortest);
    if denom <= 0.0 {
        1.0
    } else {
        shortest / denom
    }
}

/// Dynamic time warping cost between a query and a reference path with geodesic costs.
pub fn dtw(g: &NavGraph, query: &[usize], reference: &[usize]) -> f64 {
    dtw_prefixes(g, query, reference)
        .last()
        .copied()
        .unwrap_or(f64::INFINITY)
}

/// The DTW cost of every prefix `query[..=k]` against the whole reference, in one pass: the
/// dynamic programme's last column after each query node.
pub fn dtw_prefixes(g: &NavGraph, query: &[usize], reference: &[usize]) -> Vec<f64> {
    let m = reference.len();
    let mut prev = vec![f64::INFINITY; m + 1];
    let mut cur = vec![f64::INFINITY; m + 1];
    prev[0] = 0.0;
    let mut out = Vec::with_capacity(query.len());
    for &q in query {
        cur[0] = f64::INFINITY;
        for j in 1..=m {
            let best = prev[j].min(cur[j - 1]).min(prev[j - 1]);
            cur[j] = g.dist(q, reference[j - 1]) + best;
        }
        std::mem::swap(&mut prev, &mut cur);
        out.push(prev[m]);
    }
    out
}

/// nDTW = `exp(-DTW / (|R| * threshold))`, threshold = 3 m in R2R.
pub fn ndtw(g: &NavGraph, query: &[usize], reference: &[usize], threshold: f64) -> f64 {
    (-dtw(g, query, reference) / (reference.len() as f64 * threshold)).exp()
}

/// nDTW of every prefix `query[..=k]` (A2C's path-fidelity reward, issue 15).
pub fn prefix_ndtw(g: &NavGraph, query: &[usize], reference: &[usize], threshold: f64) -> Vec<f64> {
    let scale = reference.len() as f64 * threshold;
    dtw_prefixes(g, query, reference)
        .into_iter()
        .map(|d| (-d / scale).exp())
        .collect()
}

/// SDTW = SR * nDTW.
pub fn sdtw(success: bool, ndtw: f64) -> f64 {
    if success {
        ndtw
    } else {
        0.0
    }
}

/// CLS = PC * LS with path coverage `PC = mean_r exp(-d(r, P) / th)` and length score
/// `LS = PC*L(R) / (PC*L(R) + |PC*L(R) - L(P)|)` (1 when both lengths are 0).
pub fn cls(g: &NavGraph, query: &[usize], reference: &[usize], threshold: f64) -> f64 {
    let pc = reference
        .iter()
        .map(|&r| {
            let d = query
                .iter()
                .map(|&q| g.dist(r, q))
                .fold(f64::INFINITY, f64::min);
            (-d / threshold).exp()
        })
        .sum::<f64>()
        / reference.len() as f64;
    let expected = pc * trajectory_length(g, reference);
    let actual = trajectory_length(g, query);
    let denom = expected + (expected - actual).abs();
    let ls = if denom <= 0.0 { 1.0 } else { expected / denom };
    pc * ls
}

/// nDS (suppl. Eq. 3): `exp(-(sum_{v in R} min_u d(v,u) + sum_{u in Q} min_v d(u,v)) /
/// ((|R| + |Q|) / 2 * d_success))` with geodesic `d` and `d_success = 3` m.
pub fn nds(g: &NavGraph, reference: &[usize], query: &[usize], d_success: f64) -> f64 {
    let nearest = |a: usize, set: &[usize]| {
        set.iter()
            .map(|&b| g.dist(a, b))
            .fold(f64::INFINITY, f64::min)
    };
    let sum: f64 = reference.iter().map(|&v| nearest(v, query)).sum::<f64>()
        + query.iter().map(|&u| nearest(u, reference)).sum::<f64>();
    let norm = (reference.len() + query.len()) as f64 / 2.0 * d_success;
    (-sum / norm).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The line n0..n4 (2 m edges) with the 3 m spur n1 - n5.
    fn line() -> NavGraph {
        crate::fixtures::line_graph()
    }

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-9, "{a} != {b}");
    }

    #[test]
    fn length_error_and_oracle() {
        let g = line();
        let p = [0, 1, 5, 1, 2];
        close(trajectory_length(&g, &p), 2.0 + 3.0 + 3.0 + 2.0);
        close(nav_error(&g, &p, &[4]), 4.0);
        close(oracle_error(&g, &[0, 1, 5], &[4]), 6.0);
        close(nav_error(&g, &[5], &[4]), 9.0);
    }

    #[test]
    fn spl_cases() {
        close(spl(true, 8.0, 8.0), 1.0);
        close(spl(true, 8.0, 10.0), 0.8);
        close(spl(true, 8.0, 4.0), 1.0);
        close(spl(false, 8.0, 8.0), 0.0);
        close(spl(true, 0.0, 0.0), 1.0);
    }

    #[test]
    fn dtw_by_hand() {
        let g = line();
        let r = [0, 1, 2, 3, 4];
        close(dtw(&g, &r, &r), 0.0);
        close(ndtw(&g, &r, &r, 3.0), 1.0);
        // Query stops at 2: nodes 3 and 4 align to 2 at costs 2 and 4.
        close(dtw(&g, &[0, 1, 2], &r), 6.0);
        close(ndtw(&g, &[0, 1, 2], &r, 3.0), (-6.0f64 / 15.0).exp());
        // Every prefix's nDTW equals the nDTW of that prefix on its own.
        let q = [0, 1, 2, 1, 3];
        let p = prefix_ndtw(&g, &q, &r, 3.0);
        assert_eq!(p.len(), q.len());
        for k in 0..q.len() {
            close(p[k], ndtw(&g, &q[..=k], &r, 3.0));
        }
        // Detour to 5: best alignment pairs 5 with 1 (cost 3).
        close(dtw(&g, &[0, 1, 5, 1, 2, 3, 4], &r), 3.0);
        close(sdtw(false, 0.5), 0.0);
    }

    #[test]
    fn cls_by_hand() {
        let g = line();
        let r = [0, 1, 2, 3, 4];
        close(cls(&g, &r, &r, 3.0), 1.0);
        // Query [0, 1, 2]: PC = (3 + e^{-2/3} + e^{-4/3}) / 5; L(R) = 8, L(P) = 4.
        let pc = (3.0 + (-2.0f64 / 3.0).exp() + (-4.0f64 / 3.0).exp()) / 5.0;
        let e = pc * 8.0;
        close(cls(&g, &[0, 1, 2], &r, 3.0), pc * e / (e + (e - 4.0).abs()));
        close(cls(&g, &[0], &[0], 3.0), 1.0);
    }

    #[test]
    fn nds_by_hand() {
        let g = line();
        close(nds(&g, &[0, 1, 2], &[0, 1, 2], 3.0), 1.0);
        // R = [0, 1, 2], Q = [0, 5]: R->Q mins 0, 2, 4; Q->R mins 0, 3. Norm = 2.5 * 3.
        close(nds(&g, &[0, 1, 2], &[0, 5], 3.0), (-9.0f64 / 7.5).exp());
    }
}
