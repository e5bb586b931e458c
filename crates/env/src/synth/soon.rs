//! A synthetic SOON task (Zhu et al., CVPR 2021) in the built-in houses: object-oriented
//! instructions that describe a target object by its attribute, a neighbouring object, its
//! room and the room next to it, with the target's box (heading and elevation of its centre
//! and corners) at every goal viewpoint, as DUET's preprocessed SOON files carry them.
//! Houses split as for R2R: train and val_seen share houses, val_unseen has its own.

use super::catalog::spoken;
use super::house::{House, Object3d};
use crate::episode::{Dataset, Episode, SoonBox, SuccessRule, Target};
use crate::geometry::{elevation_of, heading_of, sub, wrap_pi, wrap_tau};
use crate::graph::NavGraph;
use crate::objects::Annotations;
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;

/// A goal viewpoint sees the target from at most this far (metres, horizontally).
const GOAL_RADIUS: f64 = 3.5;

/// What an instruction says about the target, in SOON's parts (DUET's `instructions` keys).
#[derive(Debug, Clone, PartialEq)]
pub struct SoonText {
    /// "a wooden chair"
    pub attr: String,
    /// "next to the lamp" (empty without a neighbour)
    pub relation: String,
    /// "in the kitchen"
    pub region: String,
    /// "the kitchen is next to the hallway" (empty without a neighbouring room)
    pub nb_region: String,
    /// The whole instruction: what the agent reads.
    pub full: String,
}

/// One SOON path: a start, the shortest path to the nearest goal, and the target box at each
/// goal viewpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct SoonPath {
    pub path_id: String,
    pub scan: String,
    pub path: Vec<String>,
    pub heading: f64,
    /// Raw name of the target (SOON's `obj_name`).
    pub obj_name: String,
    /// The target's object id (the synthetic world knows it; SOON files do not carry it).
    pub obj_id: String,
    pub instructions: Vec<SoonText>,
    /// (goal viewpoint, target box), sorted by viewpoint.
    pub boxes: Vec<(String, SoonBox)>,
}

impl SoonPath {
    /// Its episodes, as `load_soon` reads them back from the written file.
    pub fn episodes(&self) -> Vec<Episode> {
        let boxes: HashMap<String, SoonBox> = self.boxes.iter().cloned().collect();
        let goals: Vec<String> = self.boxes.iter().map(|(v, _)| v.clone()).collect();
        self.instructions
            .iter()
            .enumerate()
            .map(|(j, t)| Episode {
                instr_id: format!("{}_{j}", self.path_id),
                dataset: Dataset::Soon,
                scan: self.scan.clone(),
                path_id: self.path_id.clone(),
                path: self.path.clone(),
                heading: self.heading,
                instruction: t.full.clone(),
                goals: goals.clone(),
                target: Target::SoonBoxes(boxes.clone()),
                rule: SuccessRule::Soon,
                distance: None,
            })
            .collect()
    }
}

/// The box of `o` seen from `cam`: the direction of its centre, and its corners at the
/// extreme headings (relative to the centre) and elevations of its eight 3D corners.
pub fn target_box(cam: [f64; 3], o: &Object3d) -> SoonBox {
    let c = sub(o.center, cam);
    let (ch, ce) = (heading_of(c), elevation_of(c));
    let (mut h0, mut h1, mut e0, mut e1) = (0f64, 0f64, ce, ce);
    for k in 0..8 {
        let s = |bit: usize| if k >> bit & 1 == 1 { 0.5 } else { -0.5 };
        let p = [
            c[0] + s(0) * o.extent[0],
            c[1] + s(1) * o.extent[1],
            c[2] + s(2) * o.extent[2],
        ];
        let rel = wrap_pi(heading_of(p) - ch);
        (h0, h1) = (h0.min(rel), h1.max(rel));
        let e = elevation_of(p);
        (e0, e1) = (e0.min(e), e1.max(e));
    }
    let at = |h: f64, e: f64| [wrap_tau(ch + h), e];
    SoonBox {
        center: [ch, ce],
        left_top: at(h0, e1),
        right_top: at(h1, e1),
        left_bottom: at(h0, e0),
        right_bottom: at(h1, e0),
    }
}

const ATTRIBUTES: &[&str] = &[
    "wooden", "white", "black", "grey", "brown", "blue", "old", "modern", "round", "tall",
];

/// A stable attribute per object (its id picks it), so every instruction agrees.
fn attribute(o: &Object3d) -> &'static str {
    let h =
        o.id.bytes()
            .fold(0usize, |a, b| a.wrapping_mul(31).wrapping_add(b as usize));
    ATTRIBUTES[h % ATTRIBUTES.len()]
}

/// Objects an instruction may name: furniture, not doors or windows.
fn nameable(o: &Object3d) -> bool {
    o.kind.category != 4 && o.kind.category != 9 && o.rooms.len() == 1
}

fn describe(house: &House, target: usize, rng: &mut ChaCha8Rng) -> SoonText {
    let o = &house.objects[target];
    let room = o.rooms[0];
    let name = spoken(o.kind.name);
    let neighbour = house
        .objects
        .iter()
        .enumerate()
        .filter(|&(i, n)| i != target && nameable(n) && n.rooms == o.rooms)
        .map(|(_, n)| n)
        .min_by(|a, b| {
            let d = |n: &Object3d| (n.center[0] - o.center[0]).hypot(n.center[1] - o.center[1]);
            d(a).total_cmp(&d(b))
        });
    let mut next_rooms: Vec<usize> = house
        .edges
        .iter()
        .filter_map(|&(a, b)| {
            let (ra, rb) = (house.room_of[a], house.room_of[b]);
            match (ra == room, rb == room) {
                (true, false) => Some(rb),
                (false, true) => Some(ra),
                _ => None,
            }
        })
        .collect();
    next_rooms.sort();
    next_rooms.dedup();
    let room_name = house.rooms[room].name();
    let adjective = attribute(o);
    let article = if adjective.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    };
    let attr = format!("{article} {adjective} {name}");
    let relation = neighbour
        .map(|n| {
            let near = ["next to the", "near the", "beside the"]
                .choose(rng)
                .unwrap();
            format!("{near} {}", spoken(n.kind.name))
        })
        .unwrap_or_default();
    let region = format!("in the {room_name}");
    let nb_region = next_rooms
        .choose(rng)
        .map(|&r| format!("the {room_name} is next to the {}", house.rooms[r].name()))
        .unwrap_or_default();
    let verb = ["Find", "Go to", "Look for", "Search for"]
        .choose(rng)
        .unwrap();
    let mut full = format!("{verb} {attr} {region}");
    if !relation.is_empty() {
        full.push_str(&format!(", {relation}"));
    }
    full.push('.');
    if !nb_region.is_empty() && rng.gen_bool(0.7) {
        let mut s = nb_region.clone();
        s[..1].make_ascii_uppercase();
        full.push_str(&format!(" {s}."));
    }
    SoonText {
        attr,
        relation,
        region,
        nb_region,
        full,
    }
}

/// Up to `count` SOON paths in `house`: a random nameable target annotated (boxed) at one
/// viewpoint or more within [`GOAL_RADIUS`], a start 3 to 7 edges from its nearest goal.
/// `next_id` numbers the paths across houses.
pub fn sample_soon_paths(
    house: &House,
    g: &NavGraph,
    ann: &Annotations,
    rng: &mut ChaCha8Rng,
    count: usize,
    per_path: usize,
    next_id: &mut usize,
) -> Vec<SoonPath> {
    let mut out = Vec::new();
    let targets: Vec<usize> = (0..house.objects.len())
        .filter(|&i| nameable(&house.objects[i]))
        .collect();
    let mut tries = 0;
    while out.len() < count && tries < count * 100 && !targets.is_empty() {
        tries += 1;
        let t = *targets.choose(rng).unwrap();
        let o = &house.objects[t];
        let goals: Vec<usize> = house.rooms[o.rooms[0]]
            .viewpoints
            .iter()
            .copied()
            .filter(|&v| {
                let p = house.viewpoints[v].position;
                (p[0] - o.center[0]).hypot(p[1] - o.center[1]) <= GOAL_RADIUS
                    && ann
                        .objects(&house.scan, g.id(v))
                        .iter()
                        .any(|x| x.id == o.id)
            })
            .collect();
        if goals.is_empty() {
            continue;
        }
        let start = rng.gen_range(0..g.len());
        let Some(&goal) = goals
            .iter()
            .min_by(|&&a, &&b| g.dist(start, a).total_cmp(&g.dist(start, b)))
        else {
            continue;
        };
        let Some(p) = g.paths.path(start, goal) else {
            continue;
        };
        if !(4..=8).contains(&p.len()) {
            continue;
        }
        let mut boxes: Vec<(String, SoonBox)> = goals
            .iter()
            .map(|&v| {
                (
                    g.id(v).to_string(),
                    target_box(house.viewpoints[v].position, o),
                )
            })
            .collect();
        boxes.sort_by(|a, b| a.0.cmp(&b.0));
        out.push(SoonPath {
            path_id: next_id.to_string(),
            scan: house.scan.clone(),
            path: p.iter().map(|&v| g.id(v).to_string()).collect(),
            heading: rng.gen_range(0.0..std::f64::consts::TAU),
            obj_name: o.kind.name.to_string(),
            obj_id: o.id.clone(),
            instructions: (0..per_path).map(|_| describe(house, t, rng)).collect(),
            boxes,
        });
        *next_id += 1;
    }
    out
}
