//! The augmented data of back-translation: shortest paths sampled in the training houses as
//! R2R's were (5 to 7 nodes, at least 5 m; Anderson et al., CVPR 2018), none with the start
//! and goal of a path of any split, each given an instruction by the speaker and written as
//! an R2R file that `data.augment` reads.

use super::corpus::{features_name, path_batch, rows};
use super::file::SpeakerFile;
use super::steps::headings_of;
use super::vocab::{BOS, EOS};
use super::SpeakerConfig;
use crate::error::{Result, TrainError};
use crate::setup::Setup;
use crate::trainer::derived_seed;
use me_env::NavGraph;
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::HashSet;
use std::path::Path;

/// A sampled path: its scan, nodes and start heading.
#[derive(Debug, Clone, PartialEq)]
pub struct SampledPath {
    pub scan: String,
    pub nodes: Vec<usize>,
    pub heading: f64,
}

/// `(scan, start, goal)` of a path.
pub type Ends = (String, usize, usize);

/// The goals a path from `start` may take: shortest paths of `min_nodes..=max_nodes` nodes and
/// at least `min_distance` metres.
fn goals_from(g: &NavGraph, start: usize, cfg: &SpeakerConfig) -> Vec<usize> {
    (0..g.len())
        .filter(|&t| {
            let d = g.dist(start, t);
            d.is_finite()
                && d >= cfg.min_distance
                && g.paths
                    .path(start, t)
                    .is_some_and(|p| (cfg.min_nodes..=cfg.max_nodes).contains(&p.len()))
        })
        .collect()
}

/// Up to `n` distinct paths: a start drawn uniformly over the nodes of `graphs`, a goal
/// uniformly among those it may take, kept unless its ends are in `exclude`. Stops after
/// `50 n` draws, so a world with fewer such paths gives fewer.
pub fn sample_paths(
    graphs: &[&NavGraph],
    n: usize,
    cfg: &SpeakerConfig,
    exclude: &HashSet<Ends>,
    rng: &mut ChaCha8Rng,
) -> Vec<SampledPath> {
    let nodes: Vec<(usize, usize)> = graphs
        .iter()
        .enumerate()
        .flat_map(|(k, g)| (0..g.len()).map(move |v| (k, v)))
        .collect();
    let mut seen: HashSet<Ends> = HashSet::new();
    let mut out = Vec::new();
    if nodes.is_empty() {
        return out;
    }
    for _ in 0..50 * n {
        if out.len() == n {
            break;
        }
        let (k, start) = nodes[rng.gen_range(0..nodes.len())];
        let g = graphs[k];
        let goals = goals_from(g, start, cfg);
        if goals.is_empty() {
            continue;
        }
        let goal = goals[rng.gen_range(0..goals.len())];
        let ends = (g.scan.clone(), start, goal);
        if exclude.contains(&ends) || !seen.insert(ends) {
            continue;
        }
        out.push(SampledPath {
            scan: g.scan.clone(),
            nodes: g.paths.path(start, goal).expect("reachable goal"),
            heading: rng.gen_range(0.0..std::f64::consts::TAU),
        });
    }
    out
}

/// One record of the augmented file, in R2R's format.
#[derive(Debug, Clone, Serialize)]
pub struct AugRecord {
    pub scan: String,
    pub path_id: String,
    pub path: Vec<String>,
    pub heading: f64,
    pub distance: f64,
    pub instructions: Vec<String>,
}

/// What [`write_augmented`] wrote.
#[derive(Debug, Clone, Serialize)]
pub struct WriteReport {
    pub paths: usize,
    /// Instructions left out because the speaker wrote nothing (a path without any is left
    /// out).
    pub empty: usize,
    pub mean_words: f64,
    pub distinct_instructions: usize,
}

/// Samples `cfg.paths` paths in the run's training houses and writes `per_path` of the
/// speaker's instructions for each to `out` as an R2R file (atomically; gzip when it ends in
/// `.gz`). `progress(done, total)` counts paths.
pub fn write_augmented(
    setup: &Setup,
    speaker: &SpeakerFile,
    cfg: &SpeakerConfig,
    per_path: usize,
    out: &Path,
    progress: &dyn Fn(usize, usize),
) -> Result<WriteReport> {
    check_features(setup, speaker)?;
    check_per_path(cfg, per_path)?;
    let world = &setup.loaded.world;
    let scans = setup.loaded.train_scans()?;
    let graphs: Vec<&NavGraph> = scans
        .iter()
        .map(|s| world.graph(s))
        .collect::<me_env::Result<_>>()?;
    let mut exclude = HashSet::new();
    for split in setup.loaded.splits(setup.dataset) {
        for e in setup.episodes(&split)? {
            let g = world.graph(&e.scan)?;
            if let (Some(a), Some(b)) = (e.path.first(), e.path.last()) {
                exclude.insert((e.scan.clone(), g.require(a)?, g.require(b)?));
            }
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(derived_seed(setup.config.seed, "speaker-paths", 0));
    let paths: Vec<(String, SampledPath)> =
        sample_paths(&graphs, cfg.paths, cfg, &exclude, &mut rng)
            .into_iter()
            .enumerate()
            .map(|(k, p)| (format!("aug{k}"), p))
            .collect();
    write_paths(setup, speaker, cfg, (&paths, per_path), out, progress)
}

/// The speaker's instructions for the paths of `split` itself, `per_path` of them per path
/// (sampled at `cfg.temperature`), each record with the split's path id, path and start
/// heading: `eval --episodes` then measures how well the agent follows the speaker on paths
/// it also has human instructions for. `progress(done, total)` counts paths.
pub fn write_for_split(
    setup: &Setup,
    speaker: &SpeakerFile,
    cfg: &SpeakerConfig,
    (split, per_path): (&str, usize),
    out: &Path,
    progress: &dyn Fn(usize, usize),
) -> Result<WriteReport> {
    check_features(setup, speaker)?;
    check_per_path(cfg, per_path)?;
    if setup.dataset != me_env::Dataset::R2r {
        return Err(TrainError::Invalid(format!(
            "speaker write --split writes R2R records; it needs data.dataset = \"r2r\", not \"{}\"",
            setup.dataset.name()
        )));
    }
    let world = &setup.loaded.world;
    let mut seen = HashSet::new();
    let mut paths = Vec::new();
    for e in setup.episodes(split)? {
        if !seen.insert(e.path_id.clone()) {
            continue;
        }
        if !e.has_goal() {
            return Err(TrainError::Invalid(format!(
                "split {split} hides its paths (path {}): the speaker needs whole paths",
                e.path_id
            )));
        }
        let g = world.graph(&e.scan)?;
        let p = SampledPath {
            scan: e.scan.clone(),
            nodes: g.require_path(&e.path)?,
            heading: e.heading,
        };
        paths.push((e.path_id.clone(), p));
    }
    write_paths(setup, speaker, cfg, (&paths, per_path), out, progress)
}

/// Several instructions per path need sampled words.
fn check_per_path(cfg: &SpeakerConfig, per_path: usize) -> Result<()> {
    if per_path == 0 || (per_path > 1 && cfg.temperature == 0.0) {
        return Err(TrainError::Invalid(format!(
            "{per_path} instructions per path: use 1, or more with speaker.temperature above 0 \
             (greedy writing gives the same one each time)"
        )));
    }
    Ok(())
}

/// A speaker reads the features it was trained on.
fn check_features(setup: &Setup, speaker: &SpeakerFile) -> Result<()> {
    let want = features_name(setup);
    if speaker.features != want {
        return Err(TrainError::Invalid(format!(
            "the speaker read features {} but this config's are {want} (data.features)",
            speaker.features
        )));
    }
    Ok(())
}

/// Writes `per_path` instructions for each `(path id, path)` and saves them as an R2R file
/// (atomically; gzip when `out` ends in `.gz`). A path the speaker writes nothing for is
/// left out; with several per path, only its empty instructions are.
fn write_paths(
    setup: &Setup,
    speaker: &SpeakerFile,
    cfg: &SpeakerConfig,
    (paths, per_path): (&[(String, SampledPath)], usize),
    out: &Path,
    progress: &dyn Fn(usize, usize),
) -> Result<WriteReport> {
    let world = &setup.loaded.world;
    let device = setup.config.model.device.device(false);
    let f = speaker.config.step_dim;
    let headings = headings_of(f, setup.features.dim()).ok_or_else(|| {
        TrainError::Invalid(format!(
            "the speaker reads rows {f} wide, which no heading count gives over this config's {}-wide features",
            setup.features.dim()
        ))
    })?;
    let mut records = Vec::with_capacity(paths.len());
    let (mut empty, mut words, mut written_total) = (0, 0usize, 0usize);
    let seed = setup.config.seed;
    let mut draws = ChaCha8Rng::seed_from_u64(derived_seed(seed, "speaker-words", 0));
    // Chunks of whole paths, each path repeated `per_path` times in its batch.
    let chunk_paths = (128 / per_path).max(1);
    let mut done = 0;
    for chunk in paths.chunks(chunk_paths) {
        let mut path_rows = Vec::with_capacity(chunk.len() * per_path);
        for (_, p) in chunk {
            let r = rows(setup, &p.scan, &p.nodes, (p.heading, headings))?;
            path_rows.extend(std::iter::repeat_n(r, per_path));
        }
        let refs: Vec<&[f32]> = path_rows.iter().map(Vec::as_slice).collect();
        let (steps, mask) = path_batch(&refs, f, &device);
        let specials = (BOS, EOS, speaker.config.max_words);
        let mut u = || draws.gen::<f64>();
        let written = speaker
            .net
            .write(steps, mask, specials, cfg.temperature, &mut u);
        for ((id, p), texts) in chunk.iter().zip(written.chunks(per_path)) {
            let instructions: Vec<String> = texts
                .iter()
                .map(|w| speaker.vocab.decode(w))
                .filter(|t| !t.is_empty())
                .collect();
            empty += per_path - instructions.len();
            if instructions.is_empty() {
                continue;
            }
            written_total += instructions.len();
            words += instructions
                .iter()
                .map(|t| super::vocab::words(t).len())
                .sum::<usize>();
            let g = world.graph(&p.scan)?;
            records.push(AugRecord {
                scan: p.scan.clone(),
                path_id: id.clone(),
                path: p.nodes.iter().map(|&n| g.id(n).to_string()).collect(),
                heading: p.heading,
                distance: me_env::metrics::trajectory_length(g, &p.nodes),
                instructions,
            });
        }
        done += chunk.len();
        progress(done, paths.len());
    }
    let distinct: HashSet<&str> = records
        .iter()
        .flat_map(|r| r.instructions.iter().map(String::as_str))
        .collect();
    let report = WriteReport {
        paths: records.len(),
        empty,
        mean_words: words as f64 / written_total.max(1) as f64,
        distinct_instructions: distinct.len(),
    };
    let bytes = serde_json::to_vec(&records).expect("records serialise");
    me_env::io::write_data(out, &bytes)?;
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use me_env::graph::Viewpoint;

    /// A line of 8 nodes 2 m apart.
    fn line() -> NavGraph {
        let vps = (0..8)
            .map(|i| Viewpoint {
                id: format!("v{i}"),
                position: [0.0, 2.0 * i as f64, 1.5],
                height: 1.5,
            })
            .collect();
        let edges: Vec<(usize, usize)> = (0..7).map(|i| (i, i + 1)).collect();
        NavGraph::new("line", vps, &edges)
    }

    #[test]
    fn sampled_paths_follow_the_rules_and_skip_excluded_ends() {
        let g = line();
        let cfg = SpeakerConfig {
            min_nodes: 4,
            max_nodes: 5,
            min_distance: 7.0,
            ..Default::default()
        };
        // 4 nodes = 6 m (< 7 m, too short); 5 nodes = 8 m: the ends are i and i +- 4, 8 in all.
        assert_eq!(goals_from(&g, 0, &cfg), vec![4]);
        let exclude: HashSet<Ends> = [("line".to_string(), 0, 4)].into_iter().collect();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let paths = sample_paths(&[&g], 100, &cfg, &exclude, &mut rng);
        assert_eq!(paths.len(), 7, "all eight pairs but the excluded one");
        for p in &paths {
            assert_eq!(p.nodes.len(), 5);
            assert!(p.nodes.windows(2).all(|w| g.is_edge(w[0], w[1])));
            assert_ne!((p.nodes[0], p.nodes[4]), (0, 4));
        }
        let again = sample_paths(
            &[&g],
            100,
            &cfg,
            &exclude,
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        assert_eq!(paths, again);
    }
}
