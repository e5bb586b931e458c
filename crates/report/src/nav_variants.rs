//! Issue 16's navigation-score variants beside the paper's `S_nav` (Eq. 1), all judged the
//! same way on the scans held out of fitting ([`crate::nav_analysis::held_out`]): Pearson and
//! Spearman against nDS over the augmented trajectories, and how often the ground truth beats
//! a same-length random walk from the same start.
//!
//! - `paper`: Eq. (1).
//! - `ordered`: [`me_sos::ordered_navigation_score`], tokens matched to nodes in order.
//! - `learned`: [`me_sos::learned`], fitted to nDS on the other scans' trajectories.
//! - `lengths only`: the same network on the node and token counts alone. Not a navigation
//!   score but a control: nDS rises along every ground-truth prefix, so length alone
//!   correlates with it, and a variant is only as good as its margin over this row. The
//!   `pearson_within_length` column takes length out for every row; `pearson_within_episode`
//!   compares trajectories of one instruction only, as a local-goal choice does.

use crate::nav_analysis::{EpisodeResult, Point};
use me_sos::learned::{fit, Features, FitConfig, LearnedScore};
use me_sos::stats::{pearson, spearman};
use serde::Serialize;

/// One variant's numbers on the held-out scans.
#[derive(Debug, Clone, Serialize)]
pub struct VariantRow {
    pub score: String,
    pub pearson: f64,
    pub spearman: f64,
    /// Over trajectories of two or more nodes.
    pub pearson_multi_node: f64,
    /// Pearson of the score and nDS, each minus its mean over the trajectories of the same
    /// node count: what the score tells beyond length.
    pub pearson_within_length: f64,
    /// The same within each episode (minus the episode's mean): how well the score ranks
    /// one instruction's trajectories, which is what choosing a local goal needs.
    pub pearson_within_episode: f64,
    pub gt_beats_random: f64,
    pub gt_ties_random: f64,
}

/// All variants of one analysis.
#[derive(Debug, Clone, Serialize)]
pub struct Variants {
    pub held_out_episodes: usize,
    pub held_out_trajectories: usize,
    /// Trajectories of the other scans, which `learned` is fitted on.
    pub fitted_trajectories: usize,
    pub fit: FitConfig,
    pub rows: Vec<VariantRow>,
    /// The fitted `learned` model (written beside the report).
    #[serde(skip)]
    pub learned: Option<LearnedScore>,
}

fn row(
    name: &str,
    score: impl Fn(&Features) -> f64,
    points: &[&Point],
    episodes: &[&EpisodeResult],
) -> VariantRow {
    let (x, y): (Vec<f64>, Vec<f64>) = points.iter().map(|p| (p.nds, score(&p.features))).unzip();
    let multi: Vec<&&Point> = points.iter().filter(|p| p.nodes >= 2).collect();
    let (xm, ym): (Vec<f64>, Vec<f64>) = multi.iter().map(|p| (p.nds, score(&p.features))).unzip();
    let margins: Vec<f64> = episodes
        .iter()
        .map(|e| score(&e.gt_features) - score(&e.random_features))
        .collect();
    let n = margins.len().max(1) as f64;
    let (xr, yr) = (
        within(points, &x, |p| p.nodes),
        within(points, &y, |p| p.nodes),
    );
    let (xe, ye) = (
        within(points, &x, |p| p.episode),
        within(points, &y, |p| p.episode),
    );
    VariantRow {
        pearson_within_length: pearson(&xr, &yr),
        pearson_within_episode: pearson(&xe, &ye),
        score: name.to_string(),
        pearson: pearson(&x, &y),
        spearman: spearman(&x, &y),
        pearson_multi_node: pearson(&xm, &ym),
        gt_beats_random: margins.iter().filter(|&&m| m > 0.0).count() as f64 / n,
        gt_ties_random: margins.iter().filter(|&&m| m == 0.0).count() as f64 / n,
    }
}

/// `v` minus its mean over the points of the same group (node count, episode).
fn within(points: &[&Point], v: &[f64], group: impl Fn(&Point) -> usize) -> Vec<f64> {
    let mut sums: std::collections::HashMap<usize, (f64, usize)> = Default::default();
    for (p, &x) in points.iter().zip(v) {
        let e = sums.entry(group(p)).or_default();
        e.0 += x;
        e.1 += 1;
    }
    points
        .iter()
        .zip(v)
        .map(|(p, &x)| {
            let (s, n) = sums[&group(p)];
            x - s / n as f64
        })
        .collect()
}

/// Fits `learned` (and the length-only control) on the trajectories of the fitting scans and
/// scores every variant on the held-out ones. `label` names the data the model was fitted on.
pub fn compare(
    results: &[EpisodeResult],
    points: &[Point],
    cfg: &FitConfig,
    label: &str,
) -> Variants {
    let (held, train): (Vec<&Point>, Vec<&Point>) = points.iter().partition(|p| p.held_out);
    let episodes: Vec<&EpisodeResult> = results.iter().filter(|r| r.held_out).collect();
    let xs: Vec<Features> = train.iter().map(|p| p.features).collect();
    let ys: Vec<f32> = train.iter().map(|p| p.nds as f32).collect();
    let mut rows = vec![
        row("paper", |f| f[0] as f64, &held, &episodes),
        row("ordered", |f| f[1] as f64, &held, &episodes),
    ];
    let mut learned = None;
    if !xs.is_empty() {
        let model = fit(&xs, &ys, cfg, label);
        let lengths = fit(&xs, &ys, &cfg.lengths_only(), label);
        rows.push(row(
            "learned",
            |f| model.predict(f) as f64,
            &held,
            &episodes,
        ));
        rows.push(row(
            "lengths only (control)",
            |f| lengths.predict(f) as f64,
            &held,
            &episodes,
        ));
        learned = Some(model);
    }
    Variants {
        held_out_episodes: episodes.len(),
        held_out_trajectories: held.len(),
        fitted_trajectories: train.len(),
        fit: cfg.clone(),
        rows,
        learned,
    }
}
