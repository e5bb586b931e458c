//! The fine-scale branch's inputs ([`me_model::local`]) from a step's maps: the current
//! panorama's views, and which view each node token takes its local logit from. A map token
//! records the (panorama, view) pairs it was seen in ([`crate::map::MapNode::sources`]), so
//! a node next to the agent is one seen from the current panorama, through the view facing it.

use crate::map::{MapTokens, MEAN_VIEW, STOP_TOKEN};
use crate::tensors::{floats, ints};
use burn::prelude::*;
use me_env::geometry::VIEWS;
use me_model::local::LocalInput;

/// Local slots: the panorama's mean, then its 36 views.
pub const SLOTS: usize = VIEWS + 1;

/// The recorded panorama the agent stands on (the current node's, [`MEAN_VIEW`]).
pub fn current_panorama(t: &MapTokens) -> usize {
    t.sources[t.current]
        .first()
        .map(|&(pano, _)| pano)
        .expect("the current node is visited, so its token has its panorama as source")
}

/// Per token, the local slot whose logit it takes: the stop token slot 0, a node seen from
/// the current panorama `1 + ` the view facing it, others none.
pub fn token_slots(t: &MapTokens) -> Vec<Option<usize>> {
    let here = current_panorama(t);
    t.sources
        .iter()
        .enumerate()
        .map(|(j, src)| {
            if j == STOP_TOKEN {
                return Some(0);
            }
            src.iter()
                .find(|&&(pano, view)| pano == here && view < MEAN_VIEW)
                .map(|&(_, view)| 1 + view)
        })
        .collect()
}

/// `[B, N, SLOTS]` one-hot rows of [`token_slots`], padded to `n` tokens.
fn to_tokens(maps: &[&MapTokens], n: usize, device: &Device) -> Tensor<3> {
    let b = maps.len();
    let mut m = vec![0.0f32; b * n * SLOTS];
    for (i, t) in maps.iter().enumerate() {
        for (j, slot) in token_slots(t).into_iter().enumerate() {
            if let Some(s) = slot {
                m[(i * n + j) * SLOTS + s] = 1.0;
            }
        }
    }
    floats(m, device).reshape([b, n, SLOTS])
}

/// The branch's input in a rollout (forward-only): `views[i]` the `[36, D]` encoded views
/// of row `i`'s current panorama; slot 0 is that node's map embedding (their mean).
pub fn live_input(
    maps: &[&MapTokens],
    views: &[&[f32]],
    dim: usize,
    device: &Device,
) -> LocalInput {
    let b = maps.len();
    let n = maps.iter().map(|t| t.nodes.len()).max().unwrap_or(1);
    let mut v = Vec::with_capacity(b * SLOTS * dim);
    for (t, pano) in maps.iter().zip(views) {
        debug_assert_eq!(pano.len(), VIEWS * dim);
        let c = t.current;
        v.extend_from_slice(&t.visual[c * dim..(c + 1) * dim]);
        v.extend_from_slice(pano);
    }
    LocalInput {
        views: floats(v, device).reshape([b, SLOTS, dim]),
        to_tokens: to_tokens(maps, n, device),
    }
}

/// The same in the batched training pass, with gradients: `table` `[P * 37, D]` holds every
/// recorded panorama's 36 views then their mean ([`crate::replay`]), and row `i`'s panoramas
/// start at `offsets[i]`; padded to `n` tokens.
pub fn table_input(
    table: &Tensor<2>,
    maps: &[&MapTokens],
    offsets: &[usize],
    n: usize,
) -> LocalInput {
    let device = table.device();
    let dim = table.dims()[1];
    let b = maps.len();
    let mut idx = Vec::with_capacity(b * SLOTS);
    for (t, &offset) in maps.iter().zip(offsets) {
        let base = (offset + current_panorama(t)) * SLOTS;
        idx.push((base + MEAN_VIEW) as i64);
        idx.extend((0..VIEWS).map(|v| (base + v) as i64));
    }
    LocalInput {
        views: table
            .clone()
            .select(0, ints(idx, &device))
            .reshape([b, SLOTS, dim]),
        to_tokens: to_tokens(maps, n, &device),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use me_env::fixtures::line_graph;

    #[test]
    fn neighbours_read_the_view_facing_them() {
        let g = line_graph();
        let m = crate::map::walked_two_nodes(&g);
        // At n1 (panorama 1): tokens stop, n0, n1, n2, n5; n2 and n5 seen from panorama 1 in
        // views 1 and 2; n0 was seen from panorama 1 too, but is visited (its panorama).
        let t = m.tokens(&g, 1, 0.0, 32);
        assert_eq!(current_panorama(&t), 1);
        assert_eq!(token_slots(&t), vec![Some(0), None, None, Some(2), Some(3)]);
        let dev = me_model::DeviceKind::Ndarray.device(false);
        let views: Vec<f32> = (0..VIEWS).map(|v| v as f32).collect();
        let x = live_input(&[&t], &[&views[..]], 1, &dev);
        let got: Vec<f32> = x.views.into_data().try_to_vec().unwrap();
        assert_eq!(got[0], t.visual[t.current]);
        assert_eq!(&got[1..], &views[..]);
        let rows: Vec<f32> = x.to_tokens.into_data().try_to_vec().unwrap();
        assert_eq!(rows.len(), 5 * SLOTS);
        assert_eq!(rows[3 * SLOTS + 2], 1.0);
        assert_eq!(rows.iter().sum::<f32>(), 3.0);
        // From the table: panorama 1 of a rollout starting at offset 2 is rows (2 + 1) * 37...
        let table =
            floats((0..6 * SLOTS).map(|r| r as f32).collect(), &dev).reshape([6 * SLOTS, 1]);
        let x = table_input(&table, &[&t], &[2], 5);
        let got: Vec<f32> = x.views.into_data().try_to_vec().unwrap();
        assert_eq!(got[0], (3 * SLOTS + MEAN_VIEW) as f32);
        assert_eq!(got[1], (3 * SLOTS) as f32);
        assert_eq!(got[SLOTS - 1], (3 * SLOTS + VIEWS - 1) as f32);
    }
}
