//! `data check`: validates a data directory end to end and counts what it holds.

use crate::datasets::DataDir;
use crate::episode::{Dataset, Episode};
use crate::error::Result;
use crate::metrics::trajectory_length;
use crate::world::World;
use serde::Serialize;
use std::collections::BTreeSet;

/// Tolerance between an annotated `distance` and the path's length (metres).
pub const DISTANCE_TOLERANCE: f64 = 0.05;

#[derive(Debug, Clone, Serialize)]
pub struct SplitReport {
    pub dataset: &'static str,
    pub split: String,
    pub instructions: usize,
    pub paths: usize,
    pub scans: usize,
    /// Episodes whose goal is hidden (test splits).
    pub without_goal: usize,
    /// REVERIE episodes whose path ends where the target is not visible.
    pub path_end_not_visible: usize,
}

#[derive(Debug, Clone, Serialize)]
pub struct CheckReport {
    pub scans: usize,
    pub viewpoints: usize,
    pub edges: usize,
    pub bbox_files: usize,
    pub objects: usize,
    pub category_names: usize,
    pub unknown_object_names: usize,
    pub splits: Vec<SplitReport>,
    /// Every problem found; the check passes when this is empty.
    pub problems: Vec<String>,
}

/// Checks one split's episodes: every step an edge, annotated distances equal to the path
/// length, every goal known. Returns how many REVERIE paths end at a viewpoint from which the
/// target is not visible (a fact of the published data: v2 paths, v1 BBox files), which is
/// reported but is not a problem: success is judged by visibility, not by the path's end.
pub fn check_episodes(world: &World, eps: &[Episode], problems: &mut Vec<String>) -> usize {
    let mut end_not_visible = 0;
    for e in eps {
        let Ok(g) = world.graph(&e.scan) else {
            problems.push(format!("{}: unknown scan {}", e.instr_id, e.scan));
            continue;
        };
        let nodes: Vec<usize> = e.path.iter().filter_map(|v| g.node(v)).collect();
        for w in nodes.windows(2) {
            if !g.is_edge(w[0], w[1]) {
                problems.push(format!(
                    "{}: path step {} -> {} is not an edge",
                    e.instr_id,
                    g.id(w[0]),
                    g.id(w[1])
                ));
            }
        }
        if let Some(d) = e.distance {
            let l = trajectory_length(g, &nodes);
            if (l - d).abs() > DISTANCE_TOLERANCE {
                problems.push(format!(
                    "{}: distance {d} but the path is {l:.3} m long",
                    e.instr_id
                ));
            }
        }
        if e.dataset == Dataset::Reverie
            && !e.has_goal()
            && !matches!(e.target, crate::episode::Target::None)
        {
            problems.push(format!(
                "{}: the target object is visible from no viewpoint",
                e.instr_id
            ));
        }
        if e.has_goal()
            && !e.goals.iter().any(|v| Some(v) == e.path.last())
            && e.dataset == Dataset::Reverie
        {
            end_not_visible += 1;
        }
    }
    end_not_visible
}

/// Loads everything in `dir` and validates it. Hard errors (malformed files) are returned as
/// `Err`; consistency problems are listed in the report.
pub fn check_data(dir: &DataDir) -> Result<(World, CheckReport)> {
    let world = World::load(dir, true)?;
    let mut problems = Vec::new();
    let mut splits = Vec::new();
    for dataset in [Dataset::R2r, Dataset::Reverie, Dataset::Soon] {
        for split in dir.available(dataset) {
            let eps = world.episodes(dir, dataset, &split)?;
            let path_end_not_visible = check_episodes(&world, &eps, &mut problems);
            let paths: BTreeSet<&str> = eps.iter().map(|e| e.path_id.as_str()).collect();
            let scans: BTreeSet<&str> = eps.iter().map(|e| e.scan.as_str()).collect();
            splits.push(SplitReport {
                dataset: dataset.name(),
                split: split.clone(),
                instructions: eps.len(),
                paths: paths.len(),
                scans: scans.len(),
                without_goal: eps.iter().filter(|e| !e.has_goal()).count(),
                path_end_not_visible,
            });
        }
    }
    let ann = &world.annotations;
    let report = CheckReport {
        scans: world.graphs.len(),
        viewpoints: world.graphs.values().map(|g| g.len()).sum(),
        edges: world.graphs.values().map(|g| g.edge_count()).sum(),
        bbox_files: ann.files,
        objects: ann.object_count(),
        category_names: world.categories.len(),
        unknown_object_names: ann.unknown_names.len(),
        splits,
        problems,
    };
    Ok((world, report))
}
