//! A path as the speaker reads it: one feature row per node. At node `t` the walker faces the
//! next node (at the last node, the way it arrived); the row holds what it sees in
//! `speaker.headings` directions (4: ahead, left, right and behind; 12: every 30 degrees
//! clockwise from ahead; each the mean of that heading's three elevations of the per-view
//! features), and the move: the turn from the previous heading, the elevation and length of
//! the step, and whether this is the last node. EnvDrop's speaker reads the action view and
//! the panorama at each step; four directions keep the row small, twelve keep the panorama.

use me_env::geometry::{
    distance, elevation_of, heading_of, sub, view_index, wrap_pi, HEADINGS, VIEWS,
};
use me_env::NavGraph;

/// Width of the move part of a row: sin and cos of the turn, elevation, metres / 3, last.
pub const MOVE_DIM: usize = 5;

/// The heading counts a speaker may read (`speaker.headings`).
pub const HEADING_CHOICES: [usize; 2] = [4, HEADINGS];

/// Heading columns read at each node, relative to the facing one: for 4, ahead, left, right
/// and behind; for 12, every column clockwise from ahead.
fn directions(headings: usize) -> Vec<usize> {
    match headings {
        4 => vec![0, HEADINGS - HEADINGS / 4, HEADINGS / 4, HEADINGS / 2],
        _ => (0..HEADINGS).collect(),
    }
}

/// Width `F` of a row for per-view features of width `view_dim`, reading `headings`
/// directions.
pub fn step_dim(view_dim: usize, headings: usize) -> usize {
    headings * view_dim + MOVE_DIM
}

/// The heading count of rows `step_dim` wide over `view_dim`-wide features, if it is one a
/// speaker reads (a speaker file's rows tell how it was trained).
pub fn headings_of(step_dim: usize, view_dim: usize) -> Option<usize> {
    HEADING_CHOICES
        .into_iter()
        .find(|&h| self::step_dim(view_dim, h) == step_dim)
}

/// The heading the walker faces at each node of `path` (`start_heading` before the first
/// move): towards the next node, and at the last node the heading of the last move.
pub fn facing(graph: &NavGraph, path: &[usize], start_heading: f64) -> Vec<f64> {
    let mut out: Vec<f64> = path
        .windows(2)
        .map(|w| heading_of(sub(graph.position(w[1]), graph.position(w[0]))))
        .collect();
    out.push(out.last().copied().unwrap_or(start_heading));
    out
}

/// `[T, F]` rows of `path` (row-major), with `views(node)` the node's `[36, D]` features,
/// reading `headings` directions (4 or 12).
pub fn path_steps<E>(
    graph: &NavGraph,
    path: &[usize],
    (start_heading, headings): (f64, usize),
    view_dim: usize,
    views: &mut dyn FnMut(usize) -> Result<Vec<f32>, E>,
) -> Result<Vec<f32>, E> {
    let heads = facing(graph, path, start_heading);
    let mut out = Vec::with_capacity(path.len() * step_dim(view_dim, headings));
    let mut previous = start_heading;
    for (t, (&node, &h)) in path.iter().zip(&heads).enumerate() {
        let v = views(node)?;
        assert_eq!(v.len(), VIEWS * view_dim, "[36, D] view features");
        let column = view_index(h, 0.0) % HEADINGS;
        for d in directions(headings) {
            let c = (column + d) % HEADINGS;
            let rows = (0..VIEWS / HEADINGS).map(|level| c + HEADINGS * level);
            let mut mean = vec![0f32; view_dim];
            for r in rows {
                for (m, x) in mean.iter_mut().zip(&v[r * view_dim..(r + 1) * view_dim]) {
                    *m += x / 3.0;
                }
            }
            out.extend(mean);
        }
        let turn = wrap_pi(h - previous);
        previous = h;
        let (elevation, metres) = match path.get(t + 1) {
            Some(&next) => {
                let (from, to) = (graph.position(node), graph.position(next));
                (elevation_of(sub(to, from)), distance(from, to))
            }
            None => (0.0, 0.0),
        };
        let last = if t + 1 == path.len() { 1.0 } else { 0.0 };
        out.extend([
            turn.sin() as f32,
            turn.cos() as f32,
            elevation as f32,
            (metres / 3.0) as f32,
            last,
        ]);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use me_env::graph::Viewpoint;
    use std::f64::consts::FRAC_PI_2;

    fn graph() -> NavGraph {
        let vp = |id: &str, x: f64, y: f64| Viewpoint {
            id: id.into(),
            position: [x, y, 1.5],
            height: 1.5,
        };
        // a -> b is 3 m north; b -> c 3 m east.
        NavGraph::new(
            "s",
            vec![vp("a", 0.0, 0.0), vp("b", 0.0, 3.0), vp("c", 3.0, 3.0)],
            &[(0, 1), (1, 2)],
        )
    }

    #[test]
    fn rows_read_the_four_directions_and_the_moves() {
        let g = graph();
        // One feature per view: its index, so each direction's mean names its column.
        let mut views = |_: usize| Ok::<_, ()>((0..VIEWS).map(|v| v as f32).collect());
        let rows = path_steps(&g, &[0, 1, 2], (FRAC_PI_2, 4), 1, &mut views).unwrap();
        let f = step_dim(1, 4);
        assert_eq!(rows.len(), 3 * f);
        // Node a faces north (column 0): ahead = mean of views 0, 12, 24 = 12; left is
        // column 9 (21), right column 3 (15), behind column 6 (18). The turn from east
        // (start heading 90 degrees) to north is -90 degrees; the move is 3 m, level.
        let want_a = [12.0, 21.0, 15.0, 18.0, -1.0, 0.0, 0.0, 1.0, 0.0];
        for (x, y) in rows[..f].iter().zip(want_a) {
            assert!((x - y).abs() < 1e-6, "{:?}", &rows[..f]);
        }
        // Node b turns +90 degrees to face east (column 3).
        assert!((rows[f] - 15.0).abs() < 1e-6 && (rows[f + 4] - 1.0).abs() < 1e-6);
        // Node c, the last, keeps facing east: no turn, no move, the last flag.
        let c = &rows[2 * f..];
        assert!((c[0] - 15.0).abs() < 1e-6);
        assert_eq!(&c[4..], &[0.0, 1.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn twelve_headings_read_every_column_clockwise_from_ahead() {
        let g = graph();
        let mut views = |_: usize| Ok::<_, ()>((0..VIEWS).map(|v| v as f32).collect());
        let rows = path_steps(&g, &[0, 1, 2], (FRAC_PI_2, 12), 1, &mut views).unwrap();
        let f = step_dim(1, 12);
        assert_eq!((f, rows.len()), (17, 3 * 17));
        // Node a faces north (column 0): column c's mean is c + 12; node b faces east (3).
        for c in 0..12 {
            assert!((rows[c] - (c + 12) as f32).abs() < 1e-6, "{:?}", &rows[..f]);
            assert!((rows[f + c] - ((c + 3) % 12 + 12) as f32).abs() < 1e-6);
        }
        assert_eq!(headings_of(f, 1), Some(12));
        assert_eq!(headings_of(step_dim(472, 4), 472), Some(4));
        assert_eq!(headings_of(f + 1, 1), None);
    }
}
