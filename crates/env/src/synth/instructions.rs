//! R2R-style instructions for synthetic paths: the first turn, the rooms entered in order
//! with a landmark passed in each, and the object to stop by at the goal.

use super::catalog::spoken;
use super::house::House;
use crate::geometry::{relative_heading, wrap_pi};
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The first action in words, from the start heading toward the first move.
fn first_turn(house: &House, path: &[usize], heading: f64) -> &'static str {
    let (a, b) = (
        house.viewpoints[path[0]].position,
        house.viewpoints[path[1]].position,
    );
    let rel = wrap_pi(relative_heading(a, b, heading));
    let deg = rel.to_degrees();
    if deg.abs() < 45.0 {
        "walk forward"
    } else if deg.abs() > 135.0 {
        "turn around"
    } else if deg > 0.0 {
        "turn right"
    } else {
        "turn left"
    }
}

/// Objects worth naming: not doors or windows, seen from the room.
fn landmarks(house: &House, room: usize) -> impl Iterator<Item = usize> + '_ {
    house
        .objects
        .iter()
        .enumerate()
        .filter(move |(_, o)| o.rooms == [room] && o.kind.category != 4 && o.kind.category != 9)
        .map(|(i, _)| i)
}

fn plan_distance(house: &House, obj: usize, node: usize) -> f64 {
    let (c, p) = (house.objects[obj].center, house.viewpoints[node].position);
    (c[0] - p[0]).hypot(c[1] - p[1])
}

/// The object in the room nearest to any of `nodes`, other than `except`.
fn nearest_object(
    house: &House,
    room: usize,
    nodes: &[usize],
    except: Option<usize>,
) -> Option<usize> {
    landmarks(house, room)
        .filter(|&o| Some(o) != except)
        .min_by(|&a, &b| {
            let d = |o| {
                nodes
                    .iter()
                    .map(|&n| plan_distance(house, o, n))
                    .fold(f64::INFINITY, f64::min)
            };
            d(a).total_cmp(&d(b))
        })
}

/// One instruction for `path` (node indices) starting at `heading`. `rng` picks the phrasing.
pub fn describe(house: &House, path: &[usize], heading: f64, rng: &mut ChaCha8Rng) -> String {
    // Runs of consecutive nodes in the same room.
    let mut runs: Vec<(usize, Vec<usize>)> = Vec::new();
    for &n in path {
        let r = house.room_of[n];
        match runs.last_mut() {
            Some((room, nodes)) if *room == r => nodes.push(n),
            _ => runs.push((r, vec![n])),
        }
    }
    let goal = *path.last().unwrap();
    let goal_room = house.room_of[goal];
    let target = nearest_object(house, goal_room, &[goal], None);
    let mut parts: Vec<String> = Vec::new();
    let start_room = house.rooms[runs[0].0].name();
    let opening = first_turn(house, path, heading);
    if runs.len() > 1 {
        let leave = ["exit the", "leave the", "walk out of the"]
            .choose(rng)
            .unwrap();
        match nearest_object(house, runs[0].0, &runs[0].1, target) {
            Some(o) if rng.gen_bool(0.6) => parts.push(format!(
                "{opening}, walk past the {} and {leave} {start_room}",
                spoken(house.objects[o].kind.name)
            )),
            _ => parts.push(format!("{opening} and {leave} {start_room}")),
        }
    } else {
        parts.push(opening.to_string());
    }
    for (i, (room, nodes)) in runs.iter().enumerate().skip(1) {
        let name = house.rooms[*room].name();
        let last = i + 1 == runs.len();
        let verb = if last {
            ["go into the", "enter the", "walk into the"]
                .choose(rng)
                .unwrap()
        } else {
            ["go through the", "walk through the", "cross the"]
                .choose(rng)
                .unwrap()
        };
        let mut s = format!("{verb} {name}");
        if !last {
            if let Some(o) =
                nearest_object(house, *room, nodes, target).filter(|_| rng.gen_bool(0.5))
            {
                s.push_str(&format!(" past the {}", spoken(house.objects[o].kind.name)));
            }
        }
        parts.push(s);
    }
    let stop = [
        "stop next to the",
        "wait by the",
        "stop in front of the",
        "stop near the",
    ]
    .choose(rng)
    .unwrap();
    match target {
        Some(o) => parts.push(format!("{stop} {}", spoken(house.objects[o].kind.name))),
        None => parts.push(format!("stop in the {}", house.rooms[goal_room].name())),
    }
    let mut text = parts.join(if rng.gen_bool(0.5) {
        ", then "
    } else {
        " and "
    });
    if let Some(c) = text.get(0..1) {
        text = c.to_uppercase() + &text[1..];
    }
    text.push('.');
    text
}
