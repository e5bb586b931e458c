//! All-pairs shortest paths of a navigation graph: Dijkstra from every node (graphs are
//! sparse: ~4 edges a node), storing distances and predecessors in flat `n x n` arrays.

use petgraph::graph::{NodeIndex, UnGraph};
use petgraph::visit::EdgeRef;
use std::cmp::Ordering;
use std::collections::BinaryHeap;

const NONE: u32 = u32::MAX;

#[derive(Debug, Clone, Default)]
pub struct ShortestPaths {
    n: usize,
    dist: Vec<f64>,
    /// `pred[s * n + t]` = node before `t` on the shortest path from `s`.
    pred: Vec<u32>,
}

#[derive(PartialEq)]
struct Item(f64, u32);
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Item {
    // Reversed: BinaryHeap is a max-heap. Ties broken by node index for determinism.
    fn cmp(&self, o: &Self) -> Ordering {
        o.0.total_cmp(&self.0).then_with(|| o.1.cmp(&self.1))
    }
}

impl ShortestPaths {
    pub fn compute(graph: &UnGraph<(), f64>) -> Self {
        let n = graph.node_count();
        let mut dist = vec![f64::INFINITY; n * n];
        let mut pred = vec![NONE; n * n];
        let mut heap = BinaryHeap::new();
        for s in 0..n {
            let (d, p) = (&mut dist[s * n..(s + 1) * n], &mut pred[s * n..(s + 1) * n]);
            d[s] = 0.0;
            heap.push(Item(0.0, s as u32));
            while let Some(Item(du, u)) = heap.pop() {
                if du > d[u as usize] {
                    continue;
                }
                for e in graph.edges(NodeIndex::new(u as usize)) {
                    let v = if e.source().index() == u as usize {
                        e.target()
                    } else {
                        e.source()
                    };
                    let nd = du + *e.weight();
                    if nd < d[v.index()] {
                        d[v.index()] = nd;
                        p[v.index()] = u;
                        heap.push(Item(nd, v.index() as u32));
                    }
                }
            }
        }
        ShortestPaths { n, dist, pred }
    }

    pub fn len(&self) -> usize {
        self.n
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Shortest-path length in metres (infinite when unreachable).
    pub fn dist(&self, a: usize, b: usize) -> f64 {
        self.dist[a * self.n + b]
    }

    /// The node sequence of a shortest path from `a` to `b`, both included; `None` when `b`
    /// cannot be reached.
    pub fn path(&self, a: usize, b: usize) -> Option<Vec<usize>> {
        if !self.dist(a, b).is_finite() {
            return None;
        }
        let mut out = vec![b];
        let mut t = b;
        while t != a {
            t = self.pred[a * self.n + t] as usize;
            out.push(t);
        }
        out.reverse();
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dijkstra_on_a_small_graph() {
        // 0 -1- 1 -1- 2, and a long direct edge 0 -5- 2; 3 isolated.
        let mut g = UnGraph::<(), f64>::new_undirected();
        for _ in 0..4 {
            g.add_node(());
        }
        g.add_edge(NodeIndex::new(0), NodeIndex::new(1), 1.0);
        g.add_edge(NodeIndex::new(1), NodeIndex::new(2), 1.0);
        g.add_edge(NodeIndex::new(0), NodeIndex::new(2), 5.0);
        let sp = ShortestPaths::compute(&g);
        assert_eq!(sp.dist(0, 2), 2.0);
        assert_eq!(sp.dist(2, 0), 2.0);
        assert_eq!(sp.path(0, 2), Some(vec![0, 1, 2]));
        assert_eq!(sp.path(1, 1), Some(vec![1]));
        assert!(sp.dist(0, 3).is_infinite());
        assert_eq!(sp.path(3, 0), None);
    }
}
