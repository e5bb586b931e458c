//! One synthetic house: rooms on a grid joined by doors, viewpoints on a jittered grid in each
//! room, and furniture with 3D boxes projected into the 36 views with the simulator's camera.

use super::catalog::{Kind, Place, DOOR, ROOMS, WINDOW};
use crate::geometry::{
    focal_length, view_elevation, view_heading, IMAGE_HEIGHT, IMAGE_WIDTH, VIEWS,
};
use crate::graph::Viewpoint;
use crate::objects::{ObjectAnnot, ViewBox};
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Side of a grid cell (one room) in metres.
const CELL: f64 = 5.0;
const GRID: i32 = 3;
/// Camera height above the floor, as in Matterport captures.
pub const CAMERA_HEIGHT: f64 = 1.5;

#[derive(Debug, Clone)]
pub struct Room {
    /// Index into [`ROOMS`].
    pub kind: usize,
    pub min: [f64; 2],
    pub max: [f64; 2],
    pub viewpoints: Vec<usize>,
}

impl Room {
    pub fn name(&self) -> &'static str {
        ROOMS[self.kind].name
    }
}

#[derive(Debug, Clone)]
pub struct Object3d {
    pub id: String,
    pub kind: Kind,
    pub center: [f64; 3],
    /// Axis-aligned extents along x, y, z.
    pub extent: [f64; 3],
    /// Rooms it is seen from (a door belongs to both of its rooms).
    pub rooms: Vec<usize>,
}

#[derive(Debug, Clone)]
pub struct House {
    pub scan: String,
    pub rooms: Vec<Room>,
    pub viewpoints: Vec<Viewpoint>,
    pub room_of: Vec<usize>,
    pub edges: Vec<(usize, usize)>,
    pub objects: Vec<Object3d>,
}

/// A random id of 32 hex digits, like Matterport's viewpoint ids.
pub fn hex_id(rng: &mut ChaCha8Rng) -> String {
    format!("{:016x}{:016x}", rng.gen::<u64>(), rng.gen::<u64>())
}

/// Room cells on the house grid, and doors as pairs of indices into them.
type Layout = (Vec<(i32, i32)>, Vec<(usize, usize)>);

/// Grows a connected set of cells from the middle; returns the cells and the tree of doors.
fn layout(rng: &mut ChaCha8Rng, n: usize) -> Layout {
    let mut cells = vec![(1, 1)];
    let mut doors = Vec::new();
    while cells.len() < n {
        let from = rng.gen_range(0..cells.len());
        let (x, y) = cells[from];
        let dirs = [(1, 0), (-1, 0), (0, 1), (0, -1)];
        let (dx, dy) = *dirs.choose(rng).unwrap();
        let c = (x + dx, y + dy);
        if (0..GRID).contains(&c.0) && (0..GRID).contains(&c.1) && !cells.contains(&c) {
            cells.push(c);
            doors.push((from, cells.len() - 1));
        }
    }
    // A few loops, as real houses have more than one way round.
    for a in 0..cells.len() {
        for b in (a + 1)..cells.len() {
            let adjacent = (cells[a].0 - cells[b].0).abs() + (cells[a].1 - cells[b].1).abs() == 1;
            if adjacent
                && !doors.contains(&(a, b))
                && !doors.contains(&(b, a))
                && rng.gen_bool(0.25)
            {
                doors.push((a, b));
            }
        }
    }
    (cells, doors)
}

fn place(rng: &mut ChaCha8Rng, room: &Room, kind: Kind) -> ([f64; 3], [f64; 3]) {
    let [w, d, h] = kind.size;
    let (lo, hi) = (room.min, room.max);
    let mid = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let z = match kind.place {
        Place::High => 1.3 + h / 2.0,
        _ => h / 2.0,
    };
    if kind.place == Place::Middle {
        let c = [
            mid[0] + rng.gen_range(-1.0..1.0),
            mid[1] + rng.gen_range(-1.0..1.0),
            z,
        ];
        return (c, [w, d, h]);
    }
    let along = |rng: &mut ChaCha8Rng, a: f64, b: f64| {
        let (a, b) = (a + w / 2.0 + 0.2, b - w / 2.0 - 0.2);
        if a < b {
            rng.gen_range(a..b)
        } else {
            (a + b) / 2.0
        }
    };
    match rng.gen_range(0..4) {
        0 => ([along(rng, lo[0], hi[0]), hi[1] - d / 2.0, z], [w, d, h]),
        1 => ([along(rng, lo[0], hi[0]), lo[1] + d / 2.0, z], [w, d, h]),
        2 => ([hi[0] - d / 2.0, along(rng, lo[1], hi[1]), z], [d, w, h]),
        _ => ([lo[0] + d / 2.0, along(rng, lo[1], hi[1]), z], [d, w, h]),
    }
}

/// Generates a house with `4..=7` rooms.
pub fn generate_house(rng: &mut ChaCha8Rng, scan: &str) -> House {
    let n_rooms = rng.gen_range(4..=7);
    let (cells, doors) = layout(rng, n_rooms);
    // Room types: no repeats but bedrooms and bathrooms; the first room is a living room or
    // hallway so every house has a hub.
    let mut kinds: Vec<usize> = (0..ROOMS.len()).collect();
    kinds.shuffle(rng);
    kinds.retain(|&k| k != 0 && k != 6);
    kinds.insert(0, if rng.gen_bool(0.5) { 0 } else { 6 });
    kinds.extend([2, 3, 2]);
    let mut rooms = Vec::new();
    let mut viewpoints = Vec::new();
    let mut room_of = Vec::new();
    let mut edges = Vec::new();
    for (r, &(cx, cy)) in cells.iter().enumerate() {
        let min = [cx as f64 * CELL, cy as f64 * CELL];
        let max = [min[0] + CELL, min[1] + CELL];
        let (nx, ny) = (rng.gen_range(2..=3), rng.gen_range(2..=3));
        let first = viewpoints.len();
        for j in 0..ny {
            for i in 0..nx {
                let x = min[0] + (i as f64 + 0.5) * CELL / nx as f64 + rng.gen_range(-0.3..0.3);
                let y = min[1] + (j as f64 + 0.5) * CELL / ny as f64 + rng.gen_range(-0.3..0.3);
                let z = CAMERA_HEIGHT + rng.gen_range(-0.05..0.05);
                viewpoints.push(Viewpoint {
                    id: hex_id(rng),
                    position: [x, y, z],
                    height: CAMERA_HEIGHT,
                });
                room_of.push(r);
                let me = viewpoints.len() - 1;
                if i > 0 {
                    edges.push((me - 1, me));
                }
                if j > 0 {
                    edges.push((me - nx, me));
                    if i > 0 && rng.gen_bool(0.5) {
                        edges.push((me - nx - 1, me));
                    }
                }
            }
        }
        rooms.push(Room {
            kind: kinds[r],
            min,
            max,
            viewpoints: (first..viewpoints.len()).collect(),
        });
    }
    let mut objects = Vec::new();
    let mut next_id = 0usize;
    let mut push = |objects: &mut Vec<Object3d>, kind: Kind, center, extent, rooms: Vec<usize>| {
        objects.push(Object3d {
            id: next_id.to_string(),
            kind,
            center,
            extent,
            rooms,
        });
        next_id += 1;
    };
    for &(a, b) in &doors {
        // The door joins the closest pair of viewpoints across the shared wall.
        let (mut best, mut pair) = (f64::INFINITY, (0, 0));
        for &u in &rooms[a].viewpoints {
            for &v in &rooms[b].viewpoints {
                let d = crate::geometry::distance(viewpoints[u].position, viewpoints[v].position);
                if d < best {
                    (best, pair) = (d, (u, v));
                }
            }
        }
        edges.push(pair);
        let (pu, pv) = (viewpoints[pair.0].position, viewpoints[pair.1].position);
        let vertical_wall = cells[a].0 != cells[b].0;
        let wall = if vertical_wall {
            cells[a].0.max(cells[b].0) as f64 * CELL
        } else {
            cells[a].1.max(cells[b].1) as f64 * CELL
        };
        let [w, d, h] = DOOR.size;
        let (center, extent) = if vertical_wall {
            ([wall, (pu[1] + pv[1]) / 2.0, h / 2.0], [d, w, h])
        } else {
            ([(pu[0] + pv[0]) / 2.0, wall, h / 2.0], [w, d, h])
        };
        push(&mut objects, DOOR, center, extent, vec![a, b]);
    }
    for (r, room) in rooms.iter().enumerate() {
        for (i, &(kind, max)) in ROOMS[room.kind].furniture.iter().enumerate() {
            let count = if i == 0 {
                1
            } else if rng.gen_bool(0.7) {
                rng.gen_range(1..=max)
            } else {
                0
            };
            for _ in 0..count {
                let (c, e) = place(rng, room, kind);
                push(&mut objects, kind, c, e, vec![r]);
            }
        }
        if rng.gen_bool(0.5) {
            let (c, e) = place(rng, room, WINDOW);
            push(&mut objects, WINDOW, c, e, vec![r]);
        }
    }
    House {
        scan: scan.to_string(),
        rooms,
        viewpoints,
        room_of,
        edges,
        objects,
    }
}

/// Projects an axis-aligned 3D box into view `view` of a camera at `cam`: the pixel box
/// `[x, y, w, h]` (integers, clipped to the 640x480 image) around its eight corners, or
/// `None` when a corner is behind the camera or the box misses the image.
pub fn project_box(
    cam: [f64; 3],
    view: usize,
    center: [f64; 3],
    extent: [f64; 3],
) -> Option<[f64; 4]> {
    let (th, ph) = (view_heading(view), view_elevation(view));
    let fwd = [th.sin() * ph.cos(), th.cos() * ph.cos(), ph.sin()];
    let right = [th.cos(), -th.sin(), 0.0];
    let up = [-th.sin() * ph.sin(), -th.cos() * ph.sin(), ph.cos()];
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let f = focal_length();
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for c in 0..8 {
        let sign = |bit: usize| if c >> bit & 1 == 1 { 0.5 } else { -0.5 };
        let p = [
            center[0] + sign(0) * extent[0] - cam[0],
            center[1] + sign(1) * extent[1] - cam[1],
            center[2] + sign(2) * extent[2] - cam[2],
        ];
        let z = dot(p, fwd);
        if z < 0.05 {
            return None;
        }
        let px = IMAGE_WIDTH / 2.0 + f * dot(p, right) / z;
        let py = IMAGE_HEIGHT / 2.0 - f * dot(p, up) / z;
        (x0, y0, x1, y1) = (x0.min(px), y0.min(py), x1.max(px), y1.max(py));
    }
    let (x0, y0) = (x0.max(0.0).round(), y0.max(0.0).round());
    let (x1, y1) = (x1.min(IMAGE_WIDTH).round(), y1.min(IMAGE_HEIGHT).round());
    (x1 - x0 >= 2.0 && y1 - y0 >= 2.0).then_some([x0, y0, x1 - x0, y1 - y0])
}

/// The BBox-style annotations of every viewpoint: the objects of its room, one box per view
/// they project into.
pub fn annotate(house: &House) -> Vec<(String, Vec<ObjectAnnot>)> {
    house
        .viewpoints
        .iter()
        .enumerate()
        .map(|(v, vp)| {
            let objects = house
                .objects
                .iter()
                .filter(|o| o.rooms.contains(&house.room_of[v]))
                .filter_map(|o| {
                    let boxes: Vec<ViewBox> = (0..VIEWS)
                        .filter_map(|view| {
                            project_box(vp.position, view, o.center, o.extent).map(|bbox| ViewBox {
                                view: view as u8,
                                bbox,
                            })
                        })
                        .collect();
                    (!boxes.is_empty()).then(|| ObjectAnnot {
                        id: o.id.clone(),
                        name: o.kind.name.to_string(),
                        category: o.kind.category,
                        boxes,
                    })
                })
                .collect();
            (vp.id.clone(), objects)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_box_straight_ahead_is_centred() {
        // 1 m wide, 1 m tall box 4 m north of the camera, seen in view 12 (heading 0, level).
        let b = project_box([0.0, 0.0, 1.5], 12, [0.0, 4.0, 1.5], [1.0, 0.01, 1.0]).unwrap();
        let half = (focal_length() * 0.5 / 4.0).round();
        assert!((b[0] - (320.0 - half)).abs() <= 1.0 && (b[2] - 2.0 * half).abs() <= 2.0);
        assert!((b[1] - (240.0 - half)).abs() <= 1.0);
        // Behind the camera in view 18 (heading 180).
        assert!(project_box([0.0, 0.0, 1.5], 18, [0.0, 4.0, 1.5], [1.0, 0.01, 1.0]).is_none());
        // Seen 90 degrees right (east) in view 15.
        assert!(project_box([0.0, 0.0, 1.5], 15, [4.0, 0.0, 1.5], [0.01, 1.0, 1.0]).is_some());
    }
}
