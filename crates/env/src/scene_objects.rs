//! Dense object annotations from `objpos.json` (the `objpos` feature source): the REVERIE
//! BBox files list a median of 2 objects per viewpoint, while `objpos.json` holds ~580 per
//! scan. Here every viewpoint sees, besides its own BBox objects (real boxes), every *named*
//! object of its scan (a name from any BBox file of the scan) that is
//!
//! - within [`ObjposConfig::radius`] metres, and
//! - not behind a wall, as far as the graph tells: the walk from the viewpoint to the
//!   viewpoint nearest the object is at most `detour` times the straight line plus `slack`
//!   metres (an object in the next room is reached through its door, a long way round;
//!   another floor is reached by the stairs).
//!
//! Each such object gets one box in the view its direction falls in (docs/DESIGN.md 2), centred
//! on its direction and as large as an object of [`NOMINAL_SIZE`] metres at its distance
//! looks: near objects weigh more in the area half of the `objects` features
//! ([`crate::features::object_view_features`]), and `objects_named`'s name means count them
//! alike.

use crate::geometry::{
    distance, elevation_of, focal_length, heading_of, sub, view_elevation, view_heading,
    view_index, wrap_pi, IMAGE_HEIGHT, IMAGE_WIDTH,
};
use crate::objects::{Annotations, ObjectAnnot, ViewBox};
use crate::world::World;
use crate::NavGraph;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};

/// Side of the square an `objpos` object is drawn as (metres): a chair or a table seen at
/// 1 m fills most of a view, at 4 m a tenth of its height.
pub const NOMINAL_SIZE: f64 = 1.0;

/// Knobs of the dense `objpos` objects (config section `[data.objpos]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ObjposConfig {
    /// Objects farther than this (metres, straight line) are not seen.
    pub radius: f64,
    /// Approximate occlusion from the graph (see the module doc); `false` sees through walls.
    pub occlusion: bool,
    /// Occlusion test: walk <= `detour` x straight line + `slack`.
    pub detour: f64,
    pub slack: f64,
}

impl Default for ObjposConfig {
    fn default() -> Self {
        ObjposConfig {
            radius: 5.0,
            occlusion: true,
            detour: 1.5,
            slack: 1.0,
        }
    }
}

impl ObjposConfig {
    /// Values no run can use, named by key.
    pub fn validate(&self) -> Result<(), String> {
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        if !(ok(self.radius) && self.radius > 0.0 && ok(self.detour) && ok(self.slack)) {
            return Err(format!(
                "data.objpos: radius ({}) must be > 0, detour ({}) and slack ({}) >= 0",
                self.radius, self.detour, self.slack
            ));
        }
        Ok(())
    }
}

/// One named object of a scan with a position.
#[derive(Debug, Clone)]
struct Placed<'a> {
    id: &'a str,
    name: &'a str,
    category: u8,
    position: [f64; 3],
    /// The graph node nearest the object.
    anchor: usize,
}

/// The named objects of `scan` that have a position, sorted by id.
fn placed_objects<'a>(ann: &'a Annotations, g: &NavGraph, scan: &str) -> Vec<Placed<'a>> {
    let Some(positions) = ann.objpos.get(scan) else {
        return Vec::new();
    };
    let mut named: BTreeMap<&str, (&str, u8)> = BTreeMap::new();
    for (_, objects) in ann.viewpoints(scan) {
        for o in objects {
            named.insert(&o.id, (&o.name, o.category));
        }
    }
    named
        .into_iter()
        .filter_map(|(id, (name, category))| {
            let &position = positions.get(id)?;
            let anchor = g.nearest(position)?;
            Some(Placed {
                id,
                name,
                category,
                position,
                anchor,
            })
        })
        .collect()
}

/// Whether an object anchored at graph node `anchor` is in sight from `node`, per the
/// module doc's walk test.
pub fn in_sight(g: &NavGraph, node: usize, anchor: usize, c: &ObjposConfig) -> bool {
    if !c.occlusion || node == anchor {
        return true;
    }
    let straight = distance(g.position(node), g.position(anchor));
    let walk = g.dist(node, anchor);
    walk.is_finite() && walk <= c.detour * straight + c.slack
}

/// The box `[x, y, w, h]` and view of an object at `position` seen from `here`: centred on
/// its direction in the view nearest it, [`NOMINAL_SIZE`] metres across at its distance,
/// clipped to the 640x480 image.
pub fn nominal_box(here: [f64; 3], position: [f64; 3]) -> ViewBox {
    let d = sub(position, here);
    let (h, e) = (heading_of(d), elevation_of(d));
    let v = view_index(h, e);
    let f = focal_length();
    let cx = IMAGE_WIDTH / 2.0 + f * wrap_pi(h - view_heading(v)).tan();
    let cy = IMAGE_HEIGHT / 2.0 - f * (e - view_elevation(v)).tan();
    let side = (f * NOMINAL_SIZE / distance(here, position).max(1e-3)).min(IMAGE_HEIGHT);
    let x0 = (cx - side / 2.0).clamp(0.0, IMAGE_WIDTH);
    let x1 = (cx + side / 2.0).clamp(0.0, IMAGE_WIDTH);
    let y0 = (cy - side / 2.0).clamp(0.0, IMAGE_HEIGHT);
    let y1 = (cy + side / 2.0).clamp(0.0, IMAGE_HEIGHT);
    ViewBox {
        view: v as u8,
        bbox: [x0, y0, (x1 - x0).max(1.0), (y1 - y0).max(1.0)],
    }
}

/// The objects seen from graph node `node`: its BBox objects, then every other placed object
/// within the radius and in sight, with its nominal box.
fn seen_from(
    ann: &Annotations,
    g: &NavGraph,
    placed: &[Placed],
    node: usize,
    c: &ObjposConfig,
) -> Vec<ObjectAnnot> {
    let vp = g.id(node);
    let mut out: Vec<ObjectAnnot> = ann.objects(&g.scan, vp).to_vec();
    let known: HashSet<String> = out.iter().map(|o| o.id.clone()).collect();
    let here = g.position(node);
    for p in placed {
        let d = distance(here, p.position);
        if known.contains(p.id) || d > c.radius || d < 1e-6 || !in_sight(g, node, p.anchor, c) {
            continue;
        }
        out.push(ObjectAnnot {
            id: p.id.to_string(),
            name: p.name.to_string(),
            category: p.category,
            boxes: vec![nominal_box(here, p.position)],
        })
    }
    out
}

/// A viewpoint id and the objects seen from it.
type Seen = (String, Vec<ObjectAnnot>);

/// Dense annotations for every viewpoint of every scan of `world` with object positions
/// (see the module doc). Scans without `objpos` entries keep their BBox objects.
pub fn dense_annotations(world: &World, c: &ObjposConfig) -> Annotations {
    let ann = &world.annotations;
    let per_scan: Vec<(String, Vec<Seen>)> = world
        .graphs
        .par_iter()
        .map(|(scan, g)| {
            let placed = placed_objects(ann, g, scan);
            let vps = (0..g.len())
                .map(|n| (g.id(n).to_string(), seen_from(ann, g, &placed, n, c)))
                .collect();
            (scan.clone(), vps)
        })
        .collect();
    let mut out = Annotations::default();
    out.objpos = ann.objpos.clone();
    out.unknown_names = ann.unknown_names.clone();
    out.files = ann.files;
    for (scan, vps) in per_scan {
        for (vp, objects) in vps {
            if !objects.is_empty() {
                out.insert(&scan, &vp, objects);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::line_graph;

    #[test]
    fn a_box_faces_its_object_and_shrinks_with_distance() {
        // An object 2 m east of the camera, level: view 15 (heading 90 deg, level), centred.
        let b = nominal_box([0.0, 0.0, 0.0], [2.0, 0.0, 0.0]);
        assert_eq!(b.view, 15);
        let [x, y, w, h] = b.bbox;
        assert!((x + w / 2.0 - 320.0).abs() < 1e-6 && (y + h / 2.0 - 240.0).abs() < 1e-6);
        // 1 m across at 2 m: half the focal length.
        assert!((w - focal_length() / 2.0).abs() < 1e-6, "{w}");
        let far = nominal_box([0.0, 0.0, 0.0], [4.0, 0.0, 0.0]);
        assert!((far.bbox[2] - w / 2.0).abs() < 1e-6);
        // 15 degrees right of north lands in view 12 or 13, off centre to the right.
        let t = 15f64.to_radians();
        let r = nominal_box([0.0; 3], [3.0 * t.sin(), 3.0 * t.cos(), 0.0]);
        assert!(r.view == 12 || r.view == 13);
        // A box larger than the image is clipped to it.
        let near = nominal_box([0.0; 3], [0.0, 0.2, 0.0]);
        assert!(near.bbox[3] <= IMAGE_HEIGHT && near.bbox[1] >= 0.0);
    }

    #[test]
    fn dense_objects_keep_the_boxes_and_add_what_is_in_sight() {
        let synth = crate::synth::SynthWorld::generate(&crate::synth::SynthConfig::default());
        let w = &synth.world;
        let c = ObjposConfig::default();
        let dense = dense_annotations(w, &c);
        let open = dense_annotations(
            w,
            &ObjposConfig {
                occlusion: false,
                ..c.clone()
            },
        );
        let (mut boxes, mut dense_n, mut open_n) = (0, 0, 0);
        for (scan, g) in &w.graphs {
            for n in 0..g.len() {
                let vp = g.id(n);
                let real = w.annotations.objects(scan, vp);
                let d = dense.objects(scan, vp);
                // Every BBox object stays, with its real boxes.
                assert!(real.iter().all(|o| d.contains(o)));
                for o in d.iter().filter(|o| !real.contains(o)) {
                    let p = w.annotations.objpos[scan.as_str()][&o.id];
                    assert!(distance(g.position(n), p) <= c.radius);
                    assert_eq!(o.boxes.len(), 1);
                }
                boxes += real.len();
                dense_n += d.len();
                open_n += open.objects(scan, vp).len();
            }
        }
        // Denser than the boxes; walls hide some of what the radius alone would show.
        assert!(
            dense_n > boxes && open_n > dense_n,
            "{boxes} {dense_n} {open_n}"
        );
    }

    #[test]
    fn the_walk_test_hides_objects_round_a_corner() {
        // line_graph: n0..n4 north 2 m apart, spur n1 - n5 3 m east.
        let g = line_graph();
        let c = ObjposConfig::default();
        assert!(in_sight(&g, 0, 2, &c), "straight down the corridor");
        // n0 -> n5: straight sqrt(4 + 9) = 3.61 m, walk 2 + 3 = 5 m <= 1.5 * 3.61 + 1.
        assert!(in_sight(&g, 0, 5, &c));
        let strict = ObjposConfig {
            detour: 1.0,
            slack: 0.5,
            ..c.clone()
        };
        assert!(
            !in_sight(&g, 0, 5, &strict),
            "5 m of walk for 3.6 m of sight"
        );
        assert!(in_sight(&g, 0, 2, &strict));
        let through = ObjposConfig {
            occlusion: false,
            ..strict
        };
        assert!(in_sight(&g, 0, 5, &through));
    }
}
