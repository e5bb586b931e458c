//! The expert that labels every student step in DAgger (docs/DESIGN.md 5): among the tokens the
//! policy may choose, the map node minimising `d(cur, v) + d(v, goal)` (true geodesic
//! distances), or stop once the agent stands at a goal.

use crate::map::{MapTokens, STOP_TOKEN};
use me_env::metrics::goal_distance;
use me_env::NavGraph;

/// The teacher's token for one step: 0 (stop) when `current` is a goal, else the allowed node
/// `v` with the smallest `d(current, v) + min_goal d(v, goal)`; ties go to the lower token.
/// With nothing allowed but stop, stop. Visited nodes are never candidates: the policy masks
/// them (DUET's convention); going back is the exploitation mode's job.
pub fn teacher_token(g: &NavGraph, tokens: &MapTokens, current: usize, goals: &[usize]) -> usize {
    if goals.contains(&current) {
        return STOP_TOKEN;
    }
    let mut best = (STOP_TOKEN, f64::INFINITY);
    for (i, (node, &ok)) in tokens.nodes.iter().zip(&tokens.allowed).enumerate() {
        if let (Some(v), true) = (node, ok) {
            let cost = g.dist(current, *v) + goal_distance(g, *v, goals);
            if cost < best.1 - 1e-9 {
                best = (i, cost);
            }
        }
    }
    best.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use me_env::fixtures::line_graph;

    #[test]
    fn heads_for_the_goal_and_stops_there() {
        let g = line_graph();
        let m = crate::map::walked_two_nodes(&g);
        let t = m.tokens(&g, 1, 0.0, 32);
        // Tokens: stop, n0, n1 (visited), n2, n5. Goal n4: go north to n2.
        assert_eq!(t.nodes[teacher_token(&g, &t, 1, &[4])], Some(2));
        // Goal n5: take the spur.
        assert_eq!(t.nodes[teacher_token(&g, &t, 1, &[5])], Some(5));
        // Two goals: the nearer one wins.
        assert_eq!(t.nodes[teacher_token(&g, &t, 1, &[4, 5])], Some(5));
        // At the goal: stop.
        assert_eq!(teacher_token(&g, &t, 1, &[1]), 0);
        // Goal n0 behind the agent but visited, so not a choice (the policy masks visited
        // nodes, as DUET's does): n2 costs 2 + 4 m, n5 costs 3 + 5 m.
        assert_eq!(t.nodes[teacher_token(&g, &t, 1, &[0])], Some(2));
    }
}
