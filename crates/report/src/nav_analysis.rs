//! The supplementary's Fig. 7 experiment: does the navigation score `S_nav` (Eq. 1), which
//! sees only the instruction and the SOS along a trajectory, track nDS (suppl. Eq. 3), which
//! needs the ground truth? Augmented trajectories are built from the ground-truth paths
//! (detours and wanderings, then every prefix, 1 to 15 nodes), scored both ways, and
//! correlated.

use crate::augment::{augment, prefixes, random_walk, AugmentConfig};
use crate::nav_diagnosis::{diagnose, Diagnosis};
use crate::nav_variants::compare;
use me_env::baselines::id_hash;
use me_env::metrics::nds;
use me_env::{Episode, NavGraph};
use me_sos::learned::FitConfig;
use me_sos::learned::{trajectory_features, Features};
use me_sos::stats::{pearson, spearman};
use me_sos::Sos;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

/// Success distance of nDS (docs/DESIGN.md 3.7).
pub const D_SUCCESS: f64 = 3.0;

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
    /// What the variants score it by ([`me_sos::learned::FEATURES`]; `[0]` is `s_nav`).
    #[serde(skip)]
    pub features: Features,
    /// Its scan is in the held-out fifth ([`held_out`]).
    #[serde(skip)]
    pub held_out: bool,
    /// Index of its episode among the prepared ones.
    #[serde(skip)]
    pub episode: usize,
}

/// Whether a scan is in the held-out fifth the variants are compared on (a hash of its id,
/// so the split is fixed and needs no list).
pub fn held_out(scan: &str) -> bool {
    id_hash(scan).is_multiple_of(5)
}

/// Per-episode outcome.
#[derive(Debug, Clone, Default)]
pub struct EpisodeResult {
    pub points: Vec<Point>,
    /// The features of the ground truth and of that random walk, for the variants.
    pub gt_features: Features,
    pub random_features: Features,
    pub held_out: bool,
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

impl EpisodeResult {
    /// S_nav of the ground truth minus S_nav of a same-length random walk from the start.
    pub fn gt_minus_random(&self) -> f64 {
        self.gt_features[0] as f64 - self.random_features[0] as f64
    }
}

/// Scores the augmented trajectories of one episode.
pub fn score_episode(p: &Prepared, index: usize, cfg: &AugmentConfig, zero: &Sos) -> EpisodeResult {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ id_hash(&p.episode.instr_id));
    let full = augment(p.graph, &p.path, cfg, &mut rng);
    let held = held_out(&p.episode.scan);
    let features = |q: &[usize]| trajectory_features(&p.references, &sos_of(p, q, zero));
    let points = prefixes(&full)
        .iter()
        .map(|q| {
            let f = features(q);
            Point {
                nodes: q.len(),
                nds: nds(p.graph, &p.path, q, D_SUCCESS),
                s_nav: f[0] as f64,
                features: f,
                held_out: held,
                episode: index,
            }
        })
        .collect();
    let walk = random_walk(p.graph, p.path[0], p.path.len(), &mut rng);
    let (gt_features, random_features) = (features(&p.path), features(&walk));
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
        gt_features,
        random_features,
        held_out: held,
        path_nodes: p.path.len(),
        covered_nodes: covered,
    }
}

/// The numbers of one analysis (one box source).
#[derive(Debug, Clone, Serialize)]
pub struct NavScoreReport {
    pub boxes: String,
    pub tokens: String,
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
    /// The paper's score and issue 16's variants, compared on the held-out scans.
    pub variants: crate::nav_variants::Variants,
    /// What the instruction's tokens find along the ground truth.
    pub diagnosis: crate::nav_diagnosis::Diagnosis,
}

/// What one analysis is run with, besides its episodes.
pub struct Analysis {
    /// The box source's label (`bbox`, `objpos`, `objpos+occlusion`).
    pub boxes: String,
    /// The token parser's label (`paper`, `rooms`).
    pub tokens: String,
    /// What a fitted model records ([`fit_label`]).
    pub fit_label: String,
    pub augment: AugmentConfig,
    pub fit: FitConfig,
    /// The zero SOS of a node with no spectrum.
    pub zero: Sos,
}

/// Scores every prepared episode in parallel and summarises; `skipped` episodes were left
/// out (fewer than two tokens), `mean_tokens` is over all of them.
pub fn analyze(
    a: &Analysis,
    prepared: &[Prepared],
    (skipped_episodes, mean_tokens): (usize, f64),
    tick: impl Fn() + Sync,
) -> (NavScoreReport, Vec<Point>, Vec<EpisodeResult>) {
    let t0 = std::time::Instant::now();
    let results: Vec<EpisodeResult> = prepared
        .par_iter()
        .enumerate()
        .map(|(i, p)| {
            let r = score_episode(p, i, &a.augment, &a.zero);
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
    let variants = compare(&results, &points, &a.fit, &a.fit_label);
    let report = NavScoreReport {
        boxes: a.boxes.clone(),
        tokens: a.tokens.clone(),
        episodes: results.len(),
        episodes_without_tokens: skipped_episodes,
        mean_tokens,
        trajectories: points.len(),
        pearson: pearson(&x, &y),
        spearman: spearman(&x, &y),
        pearson_multi_node: pearson(&xm, &ym),
        spearman_multi_node: spearman(&xm, &ym),
        by_nds,
        gt_beats_random: results.iter().filter(|r| r.gt_minus_random() > 0.0).count() as f64 / n,
        gt_ties_random: results
            .iter()
            .filter(|r| r.gt_minus_random() == 0.0)
            .count() as f64
            / n,
        token_coverage: covered as f64 / path_nodes.max(1) as f64,
        seconds,
        trajectories_per_second: points.len() as f64 / seconds.max(1e-9),
        variants,
        diagnosis: Diagnosis::default(),
    };
    (report, points, results)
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

/// The whole analysis for one box source and token parser (both in `config`): spectra of
/// every viewpoint of the episodes' scans, reference SOS of every category, object tokens,
/// then [`analyze`] and the diagnosis. `phase(label, total)` announces each parallel phase
/// and `tick` counts its items (for progress bars).
pub fn run(
    world: &me_env::World,
    episodes: &[Episode],
    config: &me_sos::SosConfig,
    stats: &me_sos::SosStats,
    (augment, fit): (&AugmentConfig, &FitConfig),
    phase: impl Fn(&str, usize),
    tick: impl Fn() + Sync,
) -> Result<(NavScoreReport, Vec<Point>), me_sos::InvalidConfig> {
    use crate::spectra::{node_spectra, object_vocab, SpectrumMaker};
    let mut scans: Vec<String> = episodes.iter().map(|e| e.scan.clone()).collect();
    scans.sort();
    scans.dedup();
    let maker = SpectrumMaker::new(world, config, stats)?;
    let n_vp = maker
        .viewpoints()
        .iter()
        .filter(|(s, _)| scans.binary_search(s).is_ok())
        .count();
    phase("spectra", n_vp);
    let (spectra, _) = node_spectra(&maker, &scans, &tick);
    let mut ex = maker.extractor();
    let references: Vec<Option<Sos>> = (0..=40u8)
        .map(|k| me_sos::reference_sos(k, stats, config.reference, &mut ex))
        .collect();
    let vocab = object_vocab(world, config);
    let (prepared, left_out, mean_tokens) =
        prepare(episodes, world, &spectra, &references, &vocab, config);
    phase("trajectories", prepared.len());
    let a = Analysis {
        boxes: box_label(config),
        tokens: tokens_label(config).to_string(),
        fit_label: fit_label(config),
        augment: augment.clone(),
        fit: fit.clone(),
        zero: Sos::zeros(config.rows().len(), config.eta),
    };
    let (mut report, points, results) = analyze(&a, &prepared, (left_out, mean_tokens), tick);
    report.diagnosis = diagnose(episodes, &prepared, &results, &vocab, config);
    Ok((report, points))
}

/// `paper` or `rooms` (`sos.room_objects`).
pub fn tokens_label(config: &me_sos::SosConfig) -> &'static str {
    if config.room_objects {
        "rooms"
    } else {
        "paper"
    }
}

/// What a learned score records as `fitted_on`; a model is used only with the same boxes
/// and tokens.
pub fn fit_label(config: &me_sos::SosConfig) -> String {
    format!(
        "{} boxes, {} tokens",
        box_label(config),
        tokens_label(config)
    )
}

/// `bbox`, `objpos` or `objpos+occlusion`.
pub fn box_label(config: &me_sos::SosConfig) -> String {
    let name = serde_json::to_value(config.boxes)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default();
    if config.boxes == me_sos::BoxSource::Objpos && config.occlusion {
        format!("{name}+occlusion")
    } else {
        name
    }
}
