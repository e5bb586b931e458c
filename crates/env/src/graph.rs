//! Matterport3D navigation graphs: one undirected graph per scan (petgraph), built from the
//! simulator's `{scan}_connectivity.json`, with all-pairs shortest paths.

use crate::error::{read_json_records, EnvError, Result};
use crate::geometry::{distance, elevation_of, heading_of, relative_heading, sub, view_index};
use crate::paths::ShortestPaths;
use petgraph::graph::{NodeIndex, UnGraph};
use serde::Deserialize;
use std::collections::HashMap;
use std::path::Path;

/// A panorama location of a scan.
#[derive(Debug, Clone, PartialEq)]
pub struct Viewpoint {
    pub id: String,
    /// Camera position in metres, z up: `pose[3], pose[7], pose[11]`.
    pub position: [f64; 3],
    /// Camera height above the floor (metres), as the connectivity file gives it.
    pub height: f64,
}

/// A navigable neighbour of a viewpoint seen from an agent pose.
#[derive(Debug, Clone, PartialEq)]
pub struct Candidate {
    /// Node index of the neighbour in its [`NavGraph`].
    pub node: usize,
    /// Heading of the neighbour relative to the agent's heading, in (-pi, pi].
    pub rel_heading: f64,
    /// Elevation of the neighbour: `atan2(dz, |dxy|)` (the agent's own elevation is not
    /// subtracted: candidates are found from the level view, as in the simulator's panorama).
    pub rel_elevation: f64,
    /// 3D Euclidean distance in metres.
    pub distance: f64,
    /// The discrete view (0..36) nearest to the neighbour's direction.
    pub view_index: usize,
}

/// The navigation graph of one scan with its shortest paths.
#[derive(Debug, Clone)]
pub struct NavGraph {
    pub scan: String,
    pub viewpoints: Vec<Viewpoint>,
    index: HashMap<String, usize>,
    /// Node weights are viewpoint indices' positions in `viewpoints`; edge weight = metres.
    pub graph: UnGraph<(), f64>,
    pub paths: ShortestPaths,
}

#[derive(Deserialize)]
struct RawViewpoint {
    image_id: String,
    pose: Vec<f64>,
    included: bool,
    unobstructed: Vec<bool>,
    #[serde(default)]
    height: Option<f64>,
}

impl NavGraph {
    /// Builds a graph from viewpoints and undirected edges `(a, b)` (weights are the Euclidean
    /// distances between the positions).
    pub fn new(scan: &str, viewpoints: Vec<Viewpoint>, edges: &[(usize, usize)]) -> Self {
        let mut graph = UnGraph::<(), f64>::with_capacity(viewpoints.len(), edges.len());
        for _ in &viewpoints {
            graph.add_node(());
        }
        for &(a, b) in edges {
            let w = distance(viewpoints[a].position, viewpoints[b].position);
            graph.update_edge(NodeIndex::new(a), NodeIndex::new(b), w);
        }
        let index = viewpoints
            .iter()
            .enumerate()
            .map(|(i, v)| (v.id.clone(), i))
            .collect();
        let paths = ShortestPaths::compute(&graph);
        NavGraph {
            scan: scan.to_string(),
            viewpoints,
            index,
            graph,
            paths,
        }
    }

    /// Loads `{scan}_connectivity.json`. An edge is `unobstructed` (in either direction)
    /// between two `included` viewpoints, like R2R's `load_nav_graphs`; excluded viewpoints are
    /// dropped.
    pub fn load(path: &Path, scan: &str) -> Result<Self> {
        let raw: Vec<RawViewpoint> = read_json_records(path, |v| {
            v.get("image_id")
                .and_then(|s| s.as_str())
                .map(str::to_string)
        })?;
        let n = raw.len();
        let mut keep = vec![usize::MAX; n];
        let mut viewpoints = Vec::new();
        let mut seen = HashMap::new();
        for (i, r) in raw.iter().enumerate() {
            let err =
                |msg: String| EnvError::data(path, msg).record(format!("#{i} ({})", r.image_id));
            if r.pose.len() != 16 {
                return Err(
                    err(format!("pose has {} values, expected 16", r.pose.len())).field("pose"),
                );
            }
            if r.unobstructed.len() != n {
                return Err(err(format!(
                    "unobstructed has {} entries, expected {n} (one per viewpoint)",
                    r.unobstructed.len()
                ))
                .field("unobstructed"));
            }
            if seen.insert(r.image_id.clone(), i).is_some() {
                return Err(err("duplicate image_id".into()).field("image_id"));
            }
            if !r.included {
                continue;
            }
            let position = [r.pose[3], r.pose[7], r.pose[11]];
            if position.iter().any(|x| !x.is_finite()) {
                return Err(err(format!("position {position:?} is not finite")).field("pose"));
            }
            let height = r.height.unwrap_or(position[2]);
            keep[i] = viewpoints.len();
            viewpoints.push(Viewpoint {
                id: r.image_id.clone(),
                position,
                height,
            });
        }
        let mut edges = Vec::new();
        for i in 0..n {
            for j in (i + 1)..n {
                let linked = raw[i].unobstructed[j] || raw[j].unobstructed[i];
                if linked && keep[i] != usize::MAX && keep[j] != usize::MAX {
                    edges.push((keep[i], keep[j]));
                }
            }
        }
        Ok(NavGraph::new(scan, viewpoints, &edges))
    }

    pub fn len(&self) -> usize {
        self.viewpoints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.viewpoints.is_empty()
    }

    /// Node index of a viewpoint id.
    pub fn node(&self, id: &str) -> Option<usize> {
        self.index.get(id).copied()
    }

    /// Node index of a viewpoint id, or an error naming the scan and the id.
    pub fn require(&self, id: &str) -> Result<usize> {
        self.node(id).ok_or_else(|| {
            EnvError::Invalid(format!("viewpoint {id} is not in scan {}", self.scan))
        })
    }

    /// Node indices of a path of viewpoint ids, or an error naming the first unknown one.
    pub fn require_path(&self, ids: &[String]) -> Result<Vec<usize>> {
        ids.iter().map(|v| self.require(v)).collect()
    }

    pub fn id(&self, node: usize) -> &str {
        &self.viewpoints[node].id
    }

    pub fn position(&self, node: usize) -> [f64; 3] {
        self.viewpoints[node].position
    }

    /// The node nearest a point (straight line); `None` for an empty graph.
    pub fn nearest(&self, point: [f64; 3]) -> Option<usize> {
        (0..self.len()).min_by(|&a, &b| {
            distance(self.position(a), point).total_cmp(&distance(self.position(b), point))
        })
    }

    pub fn neighbors(&self, node: usize) -> impl Iterator<Item = usize> + '_ {
        self.graph
            .neighbors(NodeIndex::new(node))
            .map(|n| n.index())
    }

    pub fn is_edge(&self, a: usize, b: usize) -> bool {
        self.graph
            .find_edge(NodeIndex::new(a), NodeIndex::new(b))
            .is_some()
    }

    pub fn edge_count(&self) -> usize {
        self.graph.edge_count()
    }

    /// Geodesic (shortest-path) distance in metres; infinite when unreachable.
    pub fn dist(&self, a: usize, b: usize) -> f64 {
        self.paths.dist(a, b)
    }

    /// Navigable candidates of `node` for an agent facing `heading`, sorted by node index so
    /// the order is stable.
    pub fn candidates(&self, node: usize, heading: f64) -> Vec<Candidate> {
        let from = self.position(node);
        let mut out: Vec<Candidate> = self
            .neighbors(node)
            .map(|n| {
                let to = self.position(n);
                let d = sub(to, from);
                let elev = elevation_of(d);
                Candidate {
                    node: n,
                    rel_heading: relative_heading(from, to, heading),
                    rel_elevation: elev,
                    distance: distance(from, to),
                    view_index: view_index(heading_of(d), elev),
                }
            })
            .collect();
        out.sort_by_key(|c| c.node);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn vp(id: &str, x: f64, y: f64) -> Viewpoint {
        Viewpoint {
            id: id.into(),
            position: [x, y, 1.5],
            height: 1.5,
        }
    }

    #[test]
    fn candidates_have_simulator_angles() {
        // a at origin; b 2 m north; c 2 m east, 2 m up.
        let g = NavGraph::new(
            "s",
            vec![
                vp("a", 0.0, 0.0),
                vp("b", 0.0, 2.0),
                Viewpoint {
                    id: "c".into(),
                    position: [2.0, 0.0, 3.5],
                    height: 1.5,
                },
            ],
            &[(0, 1), (0, 2)],
        );
        let c = g.candidates(0, std::f64::consts::FRAC_PI_2);
        assert_eq!(c.len(), 2);
        assert!((c[0].rel_heading + std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        assert_eq!(c[0].view_index, 12);
        assert!((c[1].rel_heading).abs() < 1e-9);
        assert!((c[1].rel_elevation - std::f64::consts::FRAC_PI_4).abs() < 1e-9);
        assert_eq!(c[1].view_index, 3 + 24);
        assert!((c[1].distance - 8f64.sqrt()).abs() < 1e-9);
    }
}
