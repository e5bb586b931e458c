//! Shortest paths inside an episode's map (Floyd-Warshall: maps hold tens of nodes). The
//! exploitation walks and the node tokens' map distances and hops read them; only the edges
//! the agent has seen count, never the scan's whole graph.

use super::TopoMap;
use std::collections::HashMap;

impl TopoMap {
    /// All-pairs shortest distances and hop counts inside the map (Floyd–Warshall: maps hold
    /// tens of nodes). Returns `(dist, hops, next)` over map indices.
    pub(super) fn all_pairs(&self) -> (Vec<f64>, Vec<usize>, Vec<usize>) {
        let n = self.nodes.len();
        let mut d = vec![f64::INFINITY; n * n];
        let mut h = vec![usize::MAX; n * n];
        let mut next = vec![usize::MAX; n * n];
        for i in 0..n {
            d[i * n + i] = 0.0;
            h[i * n + i] = 0;
            next[i * n + i] = i;
        }
        for (&(a, b), &w) in &self.edges {
            for (x, y) in [(a, b), (b, a)] {
                d[x * n + y] = w;
                h[x * n + y] = 1;
                next[x * n + y] = y;
            }
        }
        for k in 0..n {
            for i in 0..n {
                if d[i * n + k].is_infinite() {
                    continue;
                }
                for j in 0..n {
                    let via = d[i * n + k] + d[k * n + j];
                    if via < d[i * n + j] - 1e-12 {
                        d[i * n + j] = via;
                        h[i * n + j] = h[i * n + k] + h[k * n + j];
                        next[i * n + j] = next[i * n + k];
                    }
                }
            }
        }
        (d, h, next)
    }

    /// Shortest path inside the map between two graph nodes (both ends included).
    pub fn shortest_path(&self, from: usize, to: usize) -> Option<Vec<usize>> {
        self.shortest_paths_from(from).remove(&to)
    }

    /// Shortest paths inside the map from `from` to every node it reaches (both ends
    /// included), keyed by graph node; one all-pairs pass for all of them.
    pub fn shortest_paths_from(&self, from: usize) -> HashMap<usize, Vec<usize>> {
        let Some(&a) = self.index.get(&from) else {
            return HashMap::new();
        };
        let (_, _, next) = self.all_pairs();
        let n = self.nodes.len();
        (0..n)
            .filter(|&b| next[a * n + b] != usize::MAX)
            .map(|b| {
                let mut path = vec![self.nodes[a].node];
                let mut cur = a;
                while cur != b {
                    cur = next[cur * n + b];
                    path.push(self.nodes[cur].node);
                }
                (self.nodes[b].node, path)
            })
            .collect()
    }
}
