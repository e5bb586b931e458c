//! Object grounding inside the loop (REVERIE, Sec. 3.4's `L_OG`): the current node's objects
//! as tokens for the grounding head, the target's index among them for the loss, and the
//! predicted object id that RGS / RGSPL score.

use burn::prelude::*;
use burn::tensor::TensorData;
use me_env::batch::Observation;
use me_env::geometry::wrap_pi;
use me_env::names::NameEmbeddings;
use me_model::agent::ObjectTokens;
use me_model::heads::OBJECT_GEOMETRY_DIM;
use me_sos::pano::{focal_length, pixel_angles, view_angles, IMAGE_HEIGHT, IMAGE_WIDTH};
use std::borrow::Borrow;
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
/// `names`, carries its name's embedding.
pub fn node_objects(obs: &Observation, names: Option<&NameEmbeddings>) -> NodeObjects {
    let mut out = NodeObjects::default();
    for o in &obs.objects {
        let Some(b) = o
            .boxes
            .iter()
            .max_by(|a, b| (a.bbox[2] * a.bbox[3]).total_cmp(&(b.bbox[2] * b.bbox[3])))
        else {
            continue;
        };
        out.ids.push(o.id.clone());
        out.categories.push(o.category as i64);
        out.geometry
            .extend(object_geometry(b.view as usize, b.bbox, obs.heading));
        if let Some(e) = names {
            match e.get(&o.name) {
                Some(v) => out.names.extend_from_slice(v),
                None => out.names.extend(std::iter::repeat_n(0.0, e.dim())),
            }
        }
    }
    out
}

/// Padded tokens `[B, O]` of several nodes (`O` >= 1; a node without objects has none valid,
/// and its grounding logits are all masked).
/// `name_dim`: the width `E` of the name embeddings (`None`: tokens without names).
pub fn object_tokens<N: Borrow<NodeObjects>>(
    nodes: &[N],
    name_dim: Option<usize>,
    device: &Device,
) -> ObjectTokens {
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
    }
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
        };
        let t = object_tokens(&[one.clone(), NodeObjects::default()], Some(2), &dev);
        assert_eq!(t.categories.dims(), [2, 1]);
        let names: Vec<f32> = t.names.unwrap().into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(names, vec![1.0, 2.0, 0.0, 0.0]);
        let mask: Vec<bool> = t.mask.into_data().try_to_vec::<bool>().unwrap();
        assert_eq!(mask, vec![true, false]);
        assert_eq!(one.index_of("7"), Some(0));
        assert_eq!(one.index_of("8"), None);
    }
}
