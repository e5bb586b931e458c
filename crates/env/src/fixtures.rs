//! Small hand-checkable worlds for tests here and in the crates downstream, so every test that
//! needs "a graph whose distances you can do in your head" uses the same one.

use crate::graph::{NavGraph, Viewpoint};

/// A line `n0 - n1 - n2 - n3 - n4` of 2 m edges going north (+y), and a spur `n1 - n5` of
/// 3 m going east (+x); scan name `"line"`, camera height 1.5 m.
pub fn line_graph() -> NavGraph {
    let mut v: Vec<Viewpoint> = (0..5)
        .map(|i| Viewpoint {
            id: format!("n{i}"),
            position: [0.0, 2.0 * i as f64, 0.0],
            height: 1.5,
        })
        .collect();
    v.push(Viewpoint {
        id: "n5".into(),
        position: [3.0, 2.0, 0.0],
        height: 1.5,
    });
    NavGraph::new("line", v, &[(0, 1), (1, 2), (2, 3), (3, 4), (1, 5)])
}
