//! Object grounding inside the loop (REVERIE and SOON, Sec. 3.4's `L_OG`): the current node's
//! objects as tokens for the grounding head, the target's index among them for the loss, and
//! the predicted object: its id for RGS / RGSPL, its box's direction for FSR / FSPL.

use burn::prelude::*;
use burn::tensor::TensorData;
use me_env::batch::{NamedObject, Observation};
use me_env::episode::{SoonBox, Target};
use me_env::geometry::{wrap_pi, wrap_tau};
use me_env::names::NameEmbeddings;
use me_env::objects::{Annotations, ObjectAnnot, ViewBox};
use me_env::score::{inside_soon_box, EpisodeScore, Prediction};
use me_env::word_match::{InstructionWords, MATCH_PARTS};
use me_env::Episode;
use me_model::agent::ObjectTokens;
use me_model::heads::OBJECT_GEOMETRY_DIM;
use me_sos::pano::{focal_length, pixel_angles, view_angles, IMAGE_HEIGHT, IMAGE_WIDTH};
use std::borrow::Borrow;
use std::collections::HashMap;
use std::f64::consts::{PI, TAU};

/// The objects visible from one viewpoint, in annotation order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodeObjects {
    pub ids: Vec<String>,
    /// mpcat40 index per object (0 = unmapped name).
    pub categories: Vec<i64>,
    /// `[O, 7]` row-major: see [`object_geometry`].
    pub geometry: Vec<f32>,
    /// `[O, E]` row-major name embeddings (empty without them; zeros for an unknown name).
    pub names: Vec<f32>,
    /// Absolute (heading, elevation) of each object ([`direction_of`]).
    pub directions: Vec<[f64; 2]>,
    /// `[O, MATCH_PARTS]` row-major: how well each object's name matches the instruction
    /// ([`InstructionWords::object_match`]; empty without word embeddings).
    pub matches: Vec<f32>,
}

impl NodeObjects {
    pub fn len(&self) -> usize {
        self.ids.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    /// Index of object `id` among the tokens.
    pub fn index_of(&self, id: &str) -> Option<usize> {
        self.ids.iter().position(|x| x == id)
    }

    /// Object `k` as the named target.
    pub fn named(&self, k: usize) -> NamedObject {
        NamedObject {
            id: self.ids[k].clone(),
            direction: self.directions[k],
        }
    }
}

/// The absolute direction (heading in `[0, 2 pi)`, elevation; radians, the simulator's
/// convention) of the centre of box `[x, y, w, h]` of view `view`: DUET's SOON agent's
/// `pred_obj_direction`, which DUET writes normalised to [0, 1) and we in radians.
pub fn object_direction(view: usize, bbox: [f64; 4]) -> [f64; 2] {
    let (vh, ve) = view_angles(view);
    let (dh, e) = pixel_angles(bbox[0] + bbox[2] / 2.0, bbox[1] + bbox[3] / 2.0, ve);
    [wrap_tau(vh + dh), e]
}

/// The largest box of an object (`None` for an object without boxes): where a token places it.
fn largest_box(o: &ObjectAnnot) -> Option<&ViewBox> {
    o.boxes
        .iter()
        .max_by(|a, b| (a.bbox[2] * a.bbox[3]).total_cmp(&(b.bbox[2] * b.bbox[3])))
}

/// The direction of an object: the centre of its box nearest its view's centre, the view that
/// looks most directly at it (a box clipped at the image edge has its centre off the object's).
pub fn direction_of(o: &ObjectAnnot) -> Option<[f64; 2]> {
    let off = |b: &ViewBox| {
        (b.bbox[0] + b.bbox[2] / 2.0 - IMAGE_WIDTH / 2.0)
            .hypot(b.bbox[1] + b.bbox[3] / 2.0 - IMAGE_HEIGHT / 2.0)
    };
    o.boxes
        .iter()
        .min_by(|a, b| off(a).total_cmp(&off(b)))
        .map(|b| object_direction(b.view as usize, b.bbox))
}

/// SOON's target among `objects` (one viewpoint's): the object whose direction
/// ([`direction_of`]) lies inside the target box, the nearest to its centre when several do.
/// SOON gives a box, not an object id, so this is the `L_OG` label and the object a perfect
/// agent would name.
pub fn soon_target<'a>(objects: &'a [ObjectAnnot], target: &SoonBox) -> Option<&'a ObjectAnnot> {
    objects
        .iter()
        .filter_map(|o| {
            let [h, e] = direction_of(o)?;
            inside_soon_box(target, h, e).then(|| {
                let dh = wrap_pi(h - target.center[0]);
                (o, dh.hypot(e - target.center[1]))
            })
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|x| x.0)
}

/// Geometry of a box `[x, y, w, h]` of view `view` seen with the agent facing `heading`:
/// sin/cos of the box centre's heading relative to the agent, sin/cos of its elevation, and
/// its angular width, height and area as fractions of the panorama (360 x 180 degrees).
pub fn object_geometry(view: usize, bbox: [f64; 4], heading: f64) -> [f32; OBJECT_GEOMETRY_DIM] {
    let (vh, ve) = view_angles(view);
    let (dh, e) = pixel_angles(bbox[0] + bbox[2] / 2.0, bbox[1] + bbox[3] / 2.0, ve);
    let h = wrap_pi(vh + dh - heading);
    let f = focal_length();
    let (w, ht) = (
        (bbox[2].clamp(0.0, IMAGE_WIDTH) / f) / TAU,
        (bbox[3].clamp(0.0, IMAGE_HEIGHT) / f) / PI,
    );
    [
        h.sin() as f32,
        h.cos() as f32,
        e.sin() as f32,
        e.cos() as f32,
        w as f32,
        ht as f32,
        (w * ht) as f32,
    ]
}

/// The tokens of `obs`'s objects; each object is placed by its largest box and, with
/// `names`, carries its name's embedding and, with `words` too, its name's match against the
/// instruction.
pub fn node_objects(
    obs: &Observation,
    names: Option<&NameEmbeddings>,
    words: Option<&InstructionWords>,
) -> NodeObjects {
    let mut out = NodeObjects::default();
    for o in &obs.objects {
        let Some(b) = largest_box(o) else {
            continue;
        };
        out.directions
            .push(direction_of(o).expect("an object with a box"));
        out.ids.push(o.id.clone());
        out.categories.push(o.category as i64);
        out.geometry
            .extend(object_geometry(b.view as usize, b.bbox, obs.heading));
        if let Some(e) = names {
            let v = e.get(&o.name);
            match v {
                Some(v) => out.names.extend_from_slice(v),
                None => out.names.extend(std::iter::repeat_n(0.0, e.dim())),
            }
            if let Some(w) = words {
                let m = v.map_or([0.0; MATCH_PARTS], |v| w.object_match(v));
                out.matches.extend_from_slice(&m);
            }
        }
    }
    out
}

/// What the grounding head's object tokens carry besides category and geometry.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TokenParts {
    /// The width `E` of the name embeddings (`None`: tokens without names).
    pub name_dim: Option<usize>,
    /// The instruction match ([`NodeObjects::matches`]).
    pub matches: bool,
}

impl TokenParts {
    /// The parts a run's tokens carry: names with name embeddings, matches with word ones.
    pub fn of(names: Option<&NameEmbeddings>, words: Option<&NameEmbeddings>) -> Self {
        TokenParts {
            name_dim: names.map(NameEmbeddings::dim),
            matches: words.is_some(),
        }
    }
}

/// Padded tokens `[B, O]` of several nodes (`O` >= 1; a node without objects has none valid,
/// and its grounding logits are all masked).
pub fn object_tokens<N: Borrow<NodeObjects>>(
    nodes: &[N],
    parts: TokenParts,
    device: &Device,
) -> ObjectTokens {
    let name_dim = parts.name_dim;
    let b = nodes.len();
    let o = nodes
        .iter()
        .map(|n| n.borrow().len())
        .max()
        .unwrap_or(0)
        .max(1);
    let names = name_dim.map(|e| {
        let mut v = vec![0f32; b * o * e];
        for (r, n) in nodes.iter().enumerate() {
            let n = n.borrow();
            v[r * o * e..][..n.names.len()].copy_from_slice(&n.names);
        }
        Tensor::from_data(TensorData::new(v, [b, o, e]), device)
    });
    let matches = parts.matches.then(|| {
        let m = MATCH_PARTS;
        let mut v = vec![0f32; b * o * m];
        for (r, n) in nodes.iter().enumerate() {
            let n = n.borrow();
            v[r * o * m..][..n.matches.len()].copy_from_slice(&n.matches);
        }
        Tensor::from_data(TensorData::new(v, [b, o, m]), device)
    });
    let mut categories = vec![0i64; b * o];
    let mut geometry = vec![0f32; b * o * OBJECT_GEOMETRY_DIM];
    let mut mask = vec![false; b * o];
    for (r, n) in nodes.iter().enumerate() {
        let n = n.borrow();
        categories[r * o..r * o + n.len()].copy_from_slice(&n.categories);
        geometry[r * o * OBJECT_GEOMETRY_DIM..][..n.geometry.len()].copy_from_slice(&n.geometry);
        mask[r * o..r * o + n.len()].fill(true);
    }
    ObjectTokens {
        categories: Tensor::from_data(TensorData::new(categories, [b, o]), device),
        geometry: Tensor::from_data(
            TensorData::new(geometry, [b, o, OBJECT_GEOMETRY_DIM]),
            device,
        ),
        mask: Tensor::from_data(TensorData::new(mask, [b, o]), device),
        names,
        matches,
    }
}

/// The grounding score (RGS for REVERIE, FSR for SOON, in per cent) of an agent that stops
/// where this one did and names one of the objects there uniformly at random: the chance level
/// the grounding head must beat. `None` when no episode has a target object or box.
pub fn chance_grounding(
    ann: &Annotations,
    episodes: &[Episode],
    predictions: &[Prediction],
    scores: &[EpisodeScore],
) -> Option<f64> {
    let stops: HashMap<&str, &str> = predictions
        .iter()
        .filter_map(|p| Some((p.instr_id.as_str(), p.viewpoints().last()?)))
        .collect();
    let success: HashMap<&str, bool> = scores
        .iter()
        .map(|s| (s.instr_id.as_str(), s.success))
        .collect();
    let (mut any, mut scored) = (false, 0usize);
    let mut total = 0.0;
    for e in episodes {
        let id = e.instr_id.as_str();
        let (Some(&stop), Some(&ok)) = (stops.get(id), success.get(id)) else {
            continue;
        };
        scored += 1;
        // The objects the agent can name: those with a box ([`node_objects`]).
        let objects: Vec<&ObjectAnnot> = ann
            .objects(&e.scan, stop)
            .iter()
            .filter(|o| !o.boxes.is_empty())
            .collect();
        let right = match &e.target {
            Target::Object(id) => objects.iter().filter(|o| &o.id == id).count(),
            Target::SoonBoxes(boxes) => match boxes.get(stop) {
                Some(b) => objects
                    .iter()
                    .filter_map(|o| direction_of(o))
                    .filter(|d| inside_soon_box(b, d[0], d[1]))
                    .count(),
                None => 0,
            },
            Target::None => continue,
        };
        any = true;
        if ok && !objects.is_empty() {
            total += right as f64 / objects.len() as f64;
        }
    }
    // Over every scored episode, as the scorer averages RGS / FSR.
    any.then(|| 100.0 * total / scored.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_centred_box_of_the_facing_view_lies_straight_ahead() {
        // View 13: heading 30 degrees, elevation 0; the agent faces 30 degrees.
        let g = object_geometry(13, [270.0, 190.0, 100.0, 100.0], PI / 6.0);
        assert!(g[0].abs() < 1e-6 && (g[1] - 1.0).abs() < 1e-6, "{g:?}");
        assert!(g[2].abs() < 1e-6 && (g[3] - 1.0).abs() < 1e-6, "{g:?}");
        // 100 px at f = 415.7 px: 0.2406 rad of 2 pi, of pi.
        assert!(
            (g[4] - 0.038_29).abs() < 1e-4 && (g[5] - 0.076_58).abs() < 1e-4,
            "{g:?}"
        );
        assert!((g[6] - g[4] * g[5]).abs() < 1e-7);
        // Facing 90 degrees further right, the same box lies 90 degrees to the left.
        let l = object_geometry(13, [270.0, 190.0, 100.0, 100.0], PI / 6.0 + PI / 2.0);
        assert!((l[0] + 1.0).abs() < 1e-6 && l[1].abs() < 1e-6, "{l:?}");
    }

    #[test]
    fn tokens_pad_to_the_largest_node_and_mask_the_rest() {
        let dev = me_model::DeviceKind::Ndarray.device(false);
        let one = NodeObjects {
            ids: vec!["7".into()],
            categories: vec![3],
            geometry: vec![0.5; OBJECT_GEOMETRY_DIM],
            names: vec![1.0, 2.0],
            directions: vec![[0.0, 0.0]],
            matches: vec![0.9, 0.1, 0.2, 0.8],
        };
        let parts = TokenParts {
            name_dim: Some(2),
            matches: true,
        };
        let t = object_tokens(&[one.clone(), NodeObjects::default()], parts, &dev);
        let m: Vec<f32> = t.matches.unwrap().into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(m, vec![0.9, 0.1, 0.2, 0.8, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(t.categories.dims(), [2, 1]);
        let names: Vec<f32> = t.names.unwrap().into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(names, vec![1.0, 2.0, 0.0, 0.0]);
        let mask: Vec<bool> = t.mask.into_data().try_to_vec::<bool>().unwrap();
        assert_eq!(mask, vec![true, false]);
        assert_eq!(one.index_of("7"), Some(0));
        assert_eq!(one.index_of("8"), None);
    }

    /// The synthetic SOON boxes (from the 3D boxes) and the directions of the annotated view
    /// boxes agree: the label rule finds the true target at nearly every goal viewpoint.
    #[test]
    fn synthetic_soon_boxes_hold_their_target() {
        let cfg = me_env::synth::SynthConfig {
            train_houses: 4,
            unseen_houses: 1,
            train_paths_per_house: 10,
            ..Default::default()
        };
        let w = me_env::synth::SynthWorld::generate(&cfg);
        let ann = &w.world.annotations;
        let (mut hit, mut n) = (0, 0);
        for p in w.soon.values().flatten() {
            assert!(p.instructions[0].full.contains(&p.instructions[0].attr));
            for (vp, b) in &p.boxes {
                n += 1;
                let found = soon_target(ann.objects(&p.scan, vp), b);
                hit += usize::from(found.is_some_and(|o| o.id == p.obj_id));
            }
        }
        assert!(n >= 100, "{n} goal boxes");
        assert!(hit as f64 >= 0.95 * n as f64, "{hit} of {n}");
    }
}
