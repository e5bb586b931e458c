//! The navigation score `S_nav` of a trajectory (Sec. 3.3, Eq. (1); supplementary Eq. (2)).

use crate::spectrum::Sos;

fn dot(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(&x, &y)| x as f64 * y as f64).sum()
}

fn mean(vs: &[&[f32]]) -> Vec<f64> {
    let mut m = vec![0.0f64; vs[0].len()];
    for v in vs {
        for (a, &x) in m.iter_mut().zip(*v) {
            *a += x as f64;
        }
    }
    let n = vs.len() as f64;
    m.iter_mut().for_each(|a| *a /= n);
    m
}

fn centred(vs: &[&[f32]]) -> Vec<Vec<f64>> {
    let m = mean(vs);
    vs.iter()
        .map(|v| v.iter().zip(&m).map(|(&x, &mu)| x as f64 - mu).collect())
        .collect()
}

/// `S_nav(T')`, Eq. (1), on flattened SOS vectors: with `d_i` the reference SOS of the `B`
/// object tokens and `s_j` the SOS of the `t'` nodes of the trajectory,
///
/// `sum_ij cos(d_i, s_j) ((d_i - mean d) . (s_j - mean s))`
/// ` / sqrt(t'/B * sum_i |d_i - mean d|^2 * sum_j |s_j - mean s|^2)`.
///
/// A pseudo-correlation weighted by similarity. Defined edge cases: 0 when either side is
/// empty or has no spread (one token, one node, or all equal) — the denominator vanishes — and
/// a zero vector (a node with no objects) has cosine 0 with everything. Like the equation, the
/// score does not depend on the order of the nodes or of the tokens.
pub fn navigation_score(reference: &[Sos], trajectory: &[Sos]) -> f32 {
    if reference.is_empty() || trajectory.is_empty() {
        return 0.0;
    }
    let d: Vec<&[f32]> = reference.iter().map(|s| s.data.as_slice()).collect();
    let s: Vec<&[f32]> = trajectory.iter().map(|s| s.data.as_slice()).collect();
    assert!(
        d.iter().chain(&s).all(|v| v.len() == d[0].len()),
        "navigation_score: reference and trajectory SOS differ in shape"
    );
    let (dc, sc) = (centred(&d), centred(&s));
    let sq = |v: &Vec<f64>| v.iter().map(|x| x * x).sum::<f64>();
    let (vd, vs): (f64, f64) = (dc.iter().map(sq).sum(), sc.iter().map(sq).sum());
    let (b, t) = (d.len() as f64, s.len() as f64);
    let denom = (t / b * vd * vs).sqrt();
    if denom.is_nan() || denom <= 1e-12 {
        return 0.0;
    }
    let norms_d: Vec<f64> = d.iter().map(|v| dot(v, v).sqrt()).collect();
    let norms_s: Vec<f64> = s.iter().map(|v| dot(v, v).sqrt()).collect();
    let mut num = 0.0;
    for (i, di) in d.iter().enumerate() {
        for (j, sj) in s.iter().enumerate() {
            if norms_d[i] == 0.0 || norms_s[j] == 0.0 {
                continue;
            }
            let cos = dot(di, sj) / (norms_d[i] * norms_s[j]);
            let cov: f64 = dc[i].iter().zip(&sc[j]).map(|(a, b)| a * b).sum();
            num += cos * cov;
        }
    }
    (num / denom) as f32
}

/// `cos(d_i, s_j)` for every token `i` (rows) and node `j` (columns); 0 against a zero vector.
pub fn cosine_matrix(reference: &[Sos], trajectory: &[Sos]) -> Vec<Vec<f64>> {
    let norm = |v: &[f32]| dot(v, v).sqrt();
    let ns: Vec<f64> = trajectory.iter().map(|s| norm(&s.data)).collect();
    reference
        .iter()
        .map(|d| {
            let nd = norm(&d.data);
            trajectory
                .iter()
                .zip(&ns)
                .map(|(s, &n)| {
                    if nd == 0.0 || n == 0.0 {
                        0.0
                    } else {
                        dot(&d.data, &s.data) / (nd * n)
                    }
                })
                .collect()
        })
        .collect()
}

/// The order-aware variant of `S_nav` (issue 16, variant c): the tokens are matched to the
/// trajectory's nodes in instruction order, each at a node no earlier than the previous
/// token's, and the score is the mean cosine `cos(d_i, s_j)` of the best such matching
/// (dynamic programming over tokens and nodes).
///
/// Eq. (1) is unchanged by reordering the nodes; this is not: a trajectory that shows the
/// tokens' objects in the order the instruction names them scores higher than one that shows
/// them backwards, and a prefix that stops before the later tokens loses their share. Nodes
/// that match nothing cost nothing (detours are not penalised). 0 when either side is empty.
pub fn ordered_navigation_score(reference: &[Sos], trajectory: &[Sos]) -> f32 {
    if reference.is_empty() || trajectory.is_empty() {
        return 0.0;
    }
    ordered_score_of(&cosine_matrix(reference, trajectory)) as f32
}

/// [`ordered_navigation_score`] from the token-node [`cosine_matrix`] (non-empty), for
/// callers that have it already.
pub fn ordered_score_of(c: &[Vec<f64>]) -> f64 {
    let t = c[0].len();
    // best[j]: the best sum of the tokens so far with the last one matched at a node <= j.
    let mut best = vec![0.0f64; t];
    for row in c {
        let mut run = f64::NEG_INFINITY;
        for j in 0..t {
            run = run.max(best[j] + row[j]);
            best[j] = run;
        }
    }
    best[t - 1] / c.len() as f64
}

/// The `(t, i)` similarity matrix of Fig. 5: `d_i . s_t` for every node `t` and token `i`.
pub fn similarity_matrix(reference: &[Sos], trajectory: &[Sos]) -> Vec<Vec<f32>> {
    trajectory
        .iter()
        .map(|s| {
            reference
                .iter()
                .map(|d| dot(&d.data, &s.data) as f32)
                .collect()
        })
        .collect()
}
