//! A learned navigation score (issue 16, variant d): a small network over what a trajectory's
//! SOS shows of the instruction's object tokens, fitted to predict nDS (suppl. Eq. 3) on the
//! augmented trajectories of the Fig. 7 analysis. It sees only what `S_nav` sees (the token
//! references, the node spectra, their counts), never the ground truth.
//!
//! Input: [`trajectory_features`], a fixed vector built from the token-node cosine matrix.
//! Model: standardised features -> `hidden` tanh units -> one linear output, trained with Adam
//! on the mean squared error. Pure Rust, deterministic for a seed, saved as JSON.

use crate::navigation::{cosine_matrix, navigation_score, ordered_score_of};
use crate::spectrum::Sos;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Names of the [`trajectory_features`], in order.
pub const FEATURES: [&str; 12] = [
    "s_nav",
    "ordered",
    "token_recall",
    "node_precision",
    "last_token_at_end",
    "last_token_anywhere",
    "first_token_early",
    "end_node_best",
    "tokens_seen",
    "ln_nodes",
    "ln_nodes_per_token",
    "ln_tokens",
];

/// One trajectory's [`FEATURES`].
pub type Features = [f32; FEATURES.len()];

/// The features that only count (nodes and tokens): the length-only control, which tells how
/// much of a fitted score's correlation with nDS the lengths alone give.
pub const LENGTH_FEATURES: [usize; 3] = [9, 10, 11];

fn max(v: impl Iterator<Item = f64>) -> f64 {
    v.fold(0.0, f64::max)
}

/// The features of a trajectory (named by [`FEATURES`]); zeros for an empty side.
pub fn trajectory_features(reference: &[Sos], trajectory: &[Sos]) -> Features {
    let (b, t) = (reference.len(), trajectory.len());
    if b == 0 || t == 0 {
        return [0.0; FEATURES.len()];
    }
    let c = cosine_matrix(reference, trajectory);
    let recall = c.iter().map(|r| max(r.iter().copied())).sum::<f64>() / b as f64;
    let precision = (0..t).map(|j| max(c.iter().map(|r| r[j]))).sum::<f64>() / t as f64;
    let early = t.div_ceil(2);
    [
        navigation_score(reference, trajectory) as f64,
        ordered_score_of(&c),
        recall,
        precision,
        c[b - 1][t - 1],
        max(c[b - 1].iter().copied()),
        max(c[0][..early].iter().copied()),
        max(c.iter().map(|r| r[t - 1])),
        c.iter().filter(|r| r.iter().any(|&x| x > 0.0)).count() as f64 / b as f64,
        (t as f64).ln(),
        (t as f64 / b as f64).ln(),
        (b as f64).ln(),
    ]
    .map(|x| x as f32)
}

/// How a [`LearnedScore`] is fitted.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FitConfig {
    pub hidden: usize,
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
    pub seed: u64,
    /// Feature indices used; the others are held at their mean. Empty = all.
    pub features: Vec<usize>,
}

impl FitConfig {
    /// The same fit on the [`LENGTH_FEATURES`] alone: the lengths-only control.
    pub fn lengths_only(&self) -> FitConfig {
        FitConfig {
            features: LENGTH_FEATURES.to_vec(),
            ..self.clone()
        }
    }
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            hidden: 16,
            epochs: 12,
            batch: 256,
            lr: 3e-3,
            seed: 0,
            features: Vec::new(),
        }
    }
}

/// A fitted score: `w2 . tanh(W1 z + b1) + b2` with `z` the standardised features.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnedScore {
    /// [`FEATURES`], so that a model fitted on other features is refused.
    pub features: Vec<String>,
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
    /// `[hidden][features]`.
    pub w1: Vec<Vec<f32>>,
    pub b1: Vec<f32>,
    pub w2: Vec<f32>,
    pub b2: f32,
    /// What it was fitted on, for the record.
    pub fitted_on: String,
}

impl LearnedScore {
    /// Standardised input; unused features are 0 (their mean).
    fn standardise(&self, x: &[f32]) -> Vec<f32> {
        x.iter()
            .zip(self.mean.iter().zip(&self.std))
            .map(|(&v, (&m, &s))| if s > 0.0 { (v - m) / s } else { 0.0 })
            .collect()
    }

    fn hidden(&self, z: &[f32]) -> Vec<f32> {
        self.w1
            .iter()
            .zip(&self.b1)
            .map(|(w, &b)| (w.iter().zip(z).map(|(a, x)| a * x).sum::<f32>() + b).tanh())
            .collect()
    }

    /// The predicted nDS of a feature vector.
    pub fn predict(&self, x: &[f32]) -> f32 {
        let h = self.hidden(&self.standardise(x));
        h.iter().zip(&self.w2).map(|(a, b)| a * b).sum::<f32>() + self.b2
    }

    /// The predicted nDS of a trajectory.
    pub fn score(&self, reference: &[Sos], trajectory: &[Sos]) -> f32 {
        self.predict(&trajectory_features(reference, trajectory))
    }

    /// Reads a model written by [`LearnedScore::to_json`]; the error names the file and field.
    pub fn load(path: &std::path::Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let m: LearnedScore =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        let (f, h) = (FEATURES.len(), m.b1.len());
        if m.features != FEATURES {
            return Err(format!(
                "{}: features {:?} are not this build's {:?}",
                path.display(),
                m.features,
                FEATURES
            ));
        }
        for (field, n, want) in [
            ("mean", m.mean.len(), f),
            ("std", m.std.len(), f),
            ("w1", m.w1.len(), h),
            ("w2", m.w2.len(), h),
        ] {
            if n != want {
                return Err(format!(
                    "{}: {field} has {n} entries, not {want} ({f} features, {h} hidden units by b1)",
                    path.display()
                ));
            }
        }
        if let Some(r) = m.w1.iter().position(|r| r.len() != f) {
            return Err(format!("{}: w1[{r}] has not {f} entries", path.display()));
        }
        Ok(m)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("a LearnedScore serialises")
    }
}

/// Fits a [`LearnedScore`] to `(features, nDS)` pairs by Adam on the squared error.
pub fn fit(xs: &[Features], ys: &[f32], cfg: &FitConfig, fitted_on: &str) -> LearnedScore {
    assert_eq!(xs.len(), ys.len());
    let f = FEATURES.len();
    let n = xs.len().max(1) as f64;
    let used = |k: usize| cfg.features.is_empty() || cfg.features.contains(&k);
    let mut mean = vec![0.0f32; f];
    let mut std = vec![0.0f32; f];
    for k in 0..f {
        let m = xs.iter().map(|x| x[k] as f64).sum::<f64>() / n;
        let v = xs.iter().map(|x| (x[k] as f64 - m).powi(2)).sum::<f64>() / n;
        mean[k] = m as f32;
        std[k] = if used(k) { v.sqrt() as f32 } else { 0.0 };
    }
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let h = cfg.hidden.max(1);
    let scale = 1.0 / (f as f32).sqrt();
    let mut m = LearnedScore {
        features: FEATURES.iter().map(|s| s.to_string()).collect(),
        mean,
        std,
        w1: (0..h)
            .map(|_| (0..f).map(|_| rng.gen_range(-scale..scale)).collect())
            .collect(),
        b1: vec![0.0; h],
        w2: (0..h).map(|_| rng.gen_range(-0.1..0.1)).collect(),
        b2: (ys.iter().map(|&y| y as f64).sum::<f64>() / n) as f32,
        fitted_on: fitted_on.to_string(),
    };
    let zs: Vec<Vec<f32>> = xs.iter().map(|x| m.standardise(x)).collect();
    let mut adam = Adam::new(h * f + 2 * h + 1, cfg.lr);
    let mut order: Vec<usize> = (0..xs.len()).collect();
    for _ in 0..cfg.epochs {
        order.shuffle(&mut rng);
        for chunk in order.chunks(cfg.batch.max(1)) {
            let g = gradient(&m, &zs, ys, chunk);
            adam.step(&mut m, &g);
        }
    }
    m
}

/// The mean squared error's gradient over `rows`, flattened as `[w1, b1, w2, b2]`.
fn gradient(m: &LearnedScore, zs: &[Vec<f32>], ys: &[f32], rows: &[usize]) -> Vec<f64> {
    let (h, f) = (m.b1.len(), m.mean.len());
    let mut g = vec![0.0f64; h * f + 2 * h + 1];
    let inv = 2.0 / rows.len() as f64;
    for &r in rows {
        let z = &zs[r];
        let a = m.hidden(z);
        let out = a.iter().zip(&m.w2).map(|(x, w)| x * w).sum::<f32>() + m.b2;
        let e = (out - ys[r]) as f64 * inv;
        for u in 0..h {
            let back = e * m.w2[u] as f64 * (1.0 - (a[u] as f64).powi(2));
            for k in 0..f {
                g[u * f + k] += back * z[k] as f64;
            }
            g[h * f + u] += back;
            g[h * f + h + u] += e * a[u] as f64;
        }
        g[h * f + 2 * h] += e;
    }
    g
}

/// Adam over the flattened parameters of a [`LearnedScore`].
struct Adam {
    m: Vec<f64>,
    v: Vec<f64>,
    t: i32,
    lr: f64,
}

impl Adam {
    fn new(n: usize, lr: f64) -> Self {
        Adam {
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
            lr,
        }
    }

    fn step(&mut self, p: &mut LearnedScore, g: &[f64]) {
        let (b1, b2) = (0.9f64, 0.999f64);
        self.t += 1;
        let (c1, c2) = (1.0 - b1.powi(self.t), 1.0 - b2.powi(self.t));
        let mut params: Vec<&mut f32> = p.w1.iter_mut().flatten().collect();
        params.extend(p.b1.iter_mut());
        params.extend(p.w2.iter_mut());
        params.push(&mut p.b2);
        for (i, w) in params.into_iter().enumerate() {
            self.m[i] = b1 * self.m[i] + (1.0 - b1) * g[i];
            self.v[i] = b2 * self.v[i] + (1.0 - b2) * g[i] * g[i];
            *w -= (self.lr * (self.m[i] / c1) / ((self.v[i] / c2).sqrt() + 1e-8)) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 3-category SOS with weight `v` in row `k`.
    fn one(k: usize, v: f32) -> Sos {
        let mut s = Sos::zeros(3, 2);
        s.data[k * 2] = v;
        s
    }

    #[test]
    fn features_by_hand() {
        let refs = [one(0, 1.0), one(1, 1.0)];
        // Nodes show token 0, then nothing, then token 1.
        let traj = [one(0, 2.0), Sos::zeros(3, 2), one(1, 0.5)];
        let x = trajectory_features(&refs, &traj);
        assert_eq!(x[2], 1.0, "both tokens seen");
        assert!((x[3] - 2.0 / 3.0).abs() < 1e-6, "two of three nodes match");
        assert_eq!((x[4], x[5], x[6], x[7], x[8]), (1.0, 1.0, 1.0, 1.0, 1.0));
        assert!((x[9] - 3f32.ln()).abs() < 1e-6);
        // Reversed order: the ordered score can keep only one of the two tokens.
        let rev = [one(1, 0.5), Sos::zeros(3, 2), one(0, 2.0)];
        assert_eq!(trajectory_features(&refs, &rev)[1], 0.5);
        assert_eq!(x[1], 1.0);
        assert_eq!(trajectory_features(&[], &traj), [0.0; 12]);
    }

    #[test]
    fn fit_learns_a_planted_relation_and_round_trips() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let xs: Vec<[f32; 12]> = (0..2000)
            .map(|_| std::array::from_fn(|_| rng.gen_range(0.0..1.0)))
            .collect();
        let ys: Vec<f32> = xs.iter().map(|x| 0.8 * x[2] - 0.3 * x[9] + 0.2).collect();
        let cfg = FitConfig {
            epochs: 40,
            ..Default::default()
        };
        let m = fit(&xs, &ys, &cfg, "planted");
        let error = |m: &LearnedScore| {
            xs.iter()
                .zip(&ys)
                .map(|(x, y)| (m.predict(x) - y).powi(2))
                .sum::<f32>()
                / xs.len() as f32
        };
        let mse = error(&m);
        let var: f32 = {
            let mu = ys.iter().sum::<f32>() / ys.len() as f32;
            ys.iter().map(|y| (y - mu).powi(2)).sum::<f32>() / ys.len() as f32
        };
        assert!(mse < 0.05 * var, "mse {mse} vs variance {var}");
        // Deterministic for a seed.
        assert_eq!(m, fit(&xs, &ys, &cfg, "planted"));
        // Only the length features: x[2] is out of reach, so the fit is worse.
        let mse_len = error(&fit(&xs, &ys, &cfg.lengths_only(), "lengths"));
        assert!(mse_len > 5.0 * mse, "{mse_len} vs {mse}");
        let dir = std::env::temp_dir().join(format!("me-learned-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("m.json");
        std::fs::write(&p, m.to_json()).unwrap();
        assert_eq!(LearnedScore::load(&p).unwrap(), m);
        std::fs::write(&p, m.to_json().replace("ln_tokens", "other")).unwrap();
        let e = LearnedScore::load(&p).unwrap_err();
        assert!(e.contains("m.json") && e.contains("features"), "{e}");
    }
}
