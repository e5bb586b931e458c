//! The topological map of an episode (Sec. 3.2, docs/DESIGN.md 4): visited nodes and
//! unvisited-but-observed neighbours, the edges seen so far, shortest paths inside the map,
//! last-visit step ids and per-node embeddings (visited: the panorama's; observed: the running
//! mean of the candidate views that saw it). [`TopoMap::tokens`] lays it out as the model's
//! node tokens `[stop] + visited + observed` in one place.

use me_env::geometry::{distance, elevation_of, heading_of, sub, wrap_pi};
use me_env::NavGraph;
use std::collections::HashMap;

mod paths;

/// Scales of the location encoding (docs/DESIGN.md 4): metres / 30, hops / 10.
pub const DISTANCE_SCALE: f64 = 30.0;
pub const HOP_SCALE: f64 = 10.0;

#[derive(Debug, Clone)]
pub struct MapNode {
    /// Index of the viewpoint in the scan's graph.
    pub node: usize,
    pub visited: bool,
    /// Step at which it was last visited (1-based; 0 = never).
    pub last_visit: usize,
    /// Visual embedding `[D]`: the panorama's once visited, else the mean of the candidate
    /// views it was seen in.
    pub embedding: Vec<f32>,
    /// What `embedding` averages, as (panorama id, view) pairs: a visited node's panorama
    /// ([`MEAN_VIEW`]), else the candidate views it was seen in. The batched training pass
    /// rebuilds the embedding from these with gradients ([`crate::replay`]).
    pub sources: Vec<(usize, usize)>,
    seen: usize,
}

/// The "view" of a source that stands for the mean of the panorama's 36 views.
pub const MEAN_VIEW: usize = me_env::geometry::VIEWS;

impl MapNode {
    /// Candidate views averaged into the embedding of an observed node.
    pub fn seen(&self) -> usize {
        self.seen
    }
}

/// The map of one episode.
#[derive(Debug, Clone)]
pub struct TopoMap {
    dim: usize,
    nodes: Vec<MapNode>,
    index: HashMap<usize, usize>,
    /// Edges seen so far between map indices, with their lengths (metres).
    edges: HashMap<(usize, usize), f64>,
    step: usize,
}

/// The stop token's index in every [`MapTokens`] (Sec. 3.2: the map's nodes plus a stop node).
pub const STOP_TOKEN: usize = 0;

/// The model's view of the map at one step, as plain row-major arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct MapTokens {
    /// Graph node of each token; `None` for the stop token (token 0).
    pub nodes: Vec<Option<usize>>,
    /// `[N, D]` visual embeddings (row 0 zeros).
    pub visual: Vec<f32>,
    /// `[N, 7]` location encoding relative to the current node and heading.
    pub location: Vec<f32>,
    /// `[N]` last-visit step ids, clamped to `max_steps - 1`.
    pub steps: Vec<usize>,
    /// `[N]` tokens the exploration policy may pick: stop and unvisited nodes.
    pub allowed: Vec<bool>,
    /// `[N, N]` shortest-path distances inside the map (metres; 0 for the stop token).
    pub distances: Vec<f32>,
    /// Token of the current node.
    pub current: usize,
    /// `[N]` each token's [`MapNode::sources`] (none for the stop token).
    pub sources: Vec<Vec<(usize, usize)>>,
}

impl TopoMap {
    pub fn new(dim: usize) -> Self {
        TopoMap {
            dim,
            nodes: Vec::new(),
            index: HashMap::new(),
            edges: HashMap::new(),
            step: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Every map node, in the order they entered the map.
    pub fn nodes(&self) -> impl Iterator<Item = &MapNode> {
        self.nodes.iter()
    }

    pub fn node(&self, graph_node: usize) -> Option<&MapNode> {
        self.index.get(&graph_node).map(|&i| &self.nodes[i])
    }

    fn slot(&mut self, graph_node: usize) -> usize {
        if let Some(&i) = self.index.get(&graph_node) {
            return i;
        }
        self.nodes.push(MapNode {
            node: graph_node,
            visited: false,
            last_visit: 0,
            embedding: vec![0.0; self.dim],
            sources: Vec::new(),
            seen: 0,
        });
        self.index.insert(graph_node, self.nodes.len() - 1);
        self.nodes.len() - 1
    }

    /// Records a visit to `node` with its panorama (recorded by the rollout as `pano`) and
    /// embedding `[D]` and, for each navigable candidate, the view facing it and that view's
    /// embedding `[D]`. Edges to the candidates enter the map with their straight-line lengths.
    pub fn visit(
        &mut self,
        g: &NavGraph,
        node: usize,
        pano: usize,
        panorama: &[f32],
        candidates: &[(usize, usize, &[f32])],
    ) {
        assert_eq!(panorama.len(), self.dim, "panorama embedding width");
        self.step += 1;
        let i = self.slot(node);
        let n = &mut self.nodes[i];
        n.visited = true;
        n.last_visit = self.step;
        n.embedding.copy_from_slice(panorama);
        n.sources = vec![(pano, MEAN_VIEW)];
        for &(c, view_index, view) in candidates {
            let j = self.slot(c);
            let len = distance(g.position(node), g.position(c));
            self.edges.insert((i.min(j), i.max(j)), len);
            let m = &mut self.nodes[j];
            if !m.visited {
                // Running mean of the views it was seen in.
                m.seen += 1;
                m.sources.push((pano, view_index));
                let k = m.seen as f32;
                for (e, &v) in m.embedding.iter_mut().zip(view) {
                    *e += (v - *e) / k;
                }
            }
        }
    }

    /// The node tokens `[stop] + visited (in visit order) + observed` at `current` with the
    /// agent facing `heading`.
    pub fn tokens(
        &self,
        g: &NavGraph,
        current: usize,
        heading: f64,
        max_steps: usize,
    ) -> MapTokens {
        let (dist, hops, _) = self.all_pairs();
        let n = self.nodes.len();
        let mut order: Vec<usize> = (0..n).filter(|&i| self.nodes[i].visited).collect();
        order.sort_by_key(|&i| self.nodes[i].last_visit);
        order.extend((0..n).filter(|&i| !self.nodes[i].visited));
        let cur = self.index[&current];
        let here = g.position(current);
        let t = n + 1;
        let mut out = MapTokens {
            nodes: vec![None],
            visual: vec![0.0; self.dim],
            location: vec![0.0; 7],
            steps: vec![0],
            allowed: vec![true],
            distances: vec![0.0; t * t],
            current: 0,
            sources: vec![Vec::new()],
        };
        for &i in &order {
            let m = &self.nodes[i];
            let p = g.position(m.node);
            let d = sub(p, here);
            let (rh, el) = if m.node == current {
                (0.0, 0.0)
            } else {
                (wrap_pi(heading_of(d) - heading), elevation_of(d))
            };
            let md = dist[cur * n + i];
            let hp = hops[cur * n + i];
            out.nodes.push(Some(m.node));
            out.visual.extend_from_slice(&m.embedding);
            out.sources.push(m.sources.clone());
            out.location.extend_from_slice(&[
                rh.sin() as f32,
                rh.cos() as f32,
                el.sin() as f32,
                el.cos() as f32,
                (distance(p, here) / DISTANCE_SCALE) as f32,
                if md.is_finite() {
                    (md / DISTANCE_SCALE) as f32
                } else {
                    0.0
                },
                if hp == usize::MAX {
                    0.0
                } else {
                    (hp as f64 / HOP_SCALE) as f32
                },
            ]);
            out.steps
                .push(m.last_visit.min(max_steps.saturating_sub(1)));
            out.allowed.push(!m.visited);
            if m.node == current {
                out.current = out.nodes.len() - 1;
            }
        }
        for (a, &i) in order.iter().enumerate() {
            for (b, &j) in order.iter().enumerate() {
                let v = dist[i * n + j];
                // Never infinite in practice: every map node was seen from a visited one, so
                // the map is connected.
                out.distances[(a + 1) * t + b + 1] = if v.is_finite() { v as f32 } else { 0.0 };
            }
        }
        out
    }
}

/// The map of the exploitation and expert tests: the agent walked n0 -> n1 of
/// `me_env::fixtures::line_graph`, so n2 (north) and n5 (the east spur) are its frontier.
#[cfg(test)]
pub(crate) fn walked_two_nodes(g: &NavGraph) -> TopoMap {
    let mut m = TopoMap::new(1);
    m.visit(g, 0, 0, &[0.0], &[(1, 0, &[0.0])]);
    m.visit(
        g,
        1,
        1,
        &[0.0],
        &[(0, 0, &[0.0]), (2, 1, &[0.0]), (5, 2, &[0.0])],
    );
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use me_env::fixtures::line_graph;

    fn e(v: f32) -> Vec<f32> {
        vec![v, 2.0 * v]
    }

    /// Walk n0 -> n1 on the line graph (n0..n4 north, 2 m apart; spur n1 - n5 east, 3 m).
    fn walked() -> (NavGraph, TopoMap) {
        let g = line_graph();
        let mut m = TopoMap::new(2);
        m.visit(&g, 0, 0, &e(10.0), &[(1, 3, &e(1.0))]);
        m.visit(
            &g,
            1,
            1,
            &e(11.0),
            &[(0, 4, &e(5.0)), (2, 5, &e(2.0)), (5, 6, &e(4.0))],
        );
        (g, m)
    }

    #[test]
    fn visited_observed_and_embeddings() {
        let (g, mut m) = walked();
        assert_eq!(m.len(), 4);
        assert!(m.node(0).unwrap().visited && m.node(1).unwrap().visited);
        assert!(!m.node(2).unwrap().visited);
        // n0's panorama embedding is not overwritten by a candidate view after its visit.
        assert_eq!(m.node(0).unwrap().embedding, e(10.0));
        assert_eq!(m.node(1).unwrap().embedding, e(11.0));
        // n2 seen again, from n3: the running mean of the two views it was seen in.
        m.visit(&g, 3, 2, &e(13.0), &[(2, 7, &e(4.0)), (4, 8, &e(6.0))]);
        assert_eq!(m.node(2).unwrap().embedding, e(3.0));
        assert_eq!(m.node(2).unwrap().sources, vec![(1, 5), (2, 7)]);
        assert_eq!(m.node(4).unwrap().embedding, e(6.0));
        // Once visited, the panorama embedding replaces the mean.
        m.visit(&g, 2, 3, &e(12.0), &[(3, 9, &e(9.0))]);
        assert_eq!(m.node(2).unwrap().embedding, e(12.0));
        assert_eq!(m.node(2).unwrap().sources, vec![(3, MEAN_VIEW)]);
        assert_eq!(m.node(0).unwrap().sources, vec![(0, MEAN_VIEW)]);
        assert_eq!(m.node(3).unwrap().embedding, e(13.0));
    }

    #[test]
    fn shortest_paths_stay_inside_the_map() {
        let (_, m) = walked();
        assert_eq!(m.shortest_path(0, 5), Some(vec![0, 1, 5]));
        assert_eq!(m.shortest_path(2, 5), Some(vec![2, 1, 5]));
        assert_eq!(m.shortest_path(0, 4), None, "n4 is not in the map yet");
    }

    #[test]
    fn tokens_by_hand() {
        let (g, m) = walked();
        let t = m.tokens(&g, 1, 0.0, 32);
        assert_eq!(t.nodes, vec![None, Some(0), Some(1), Some(2), Some(5)]);
        assert_eq!(t.current, 2);
        assert_eq!(t.allowed, vec![true, false, false, true, true]);
        assert_eq!(t.sources[0], vec![]);
        assert_eq!(
            t.sources[4],
            vec![(1, 6)],
            "n5, seen in view 6 of panorama 1"
        );
        assert_eq!(t.steps, vec![0, 1, 2, 0, 0]);
        assert_eq!(
            &t.visual[..2],
            &[0.0, 0.0],
            "the stop token has no visual embedding"
        );
        assert_eq!(&t.visual[6..8], &e(2.0)[..]);
        // n5 is 3 m east of n1: relative heading +90 deg, level, 3 m straight and on the map, 1 hop.
        let loc = &t.location[4 * 7..5 * 7];
        let want = [1.0, 0.0, 0.0, 1.0, 0.1, 0.1, 0.1];
        for (a, b) in loc.iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{loc:?}");
        }
        // n0 is 2 m behind (south): heading 180 deg.
        let loc0 = &t.location[7..14];
        assert!((loc0[1] + 1.0).abs() < 1e-6 && loc0[0].abs() < 1e-6);
        // Map distances: n0 - n5 = 2 + 3 m; the stop token's row is zero.
        assert_eq!(t.distances[5 + 4], 5.0);
        assert!(t.distances[..5].iter().all(|&d| d == 0.0));
    }
}
