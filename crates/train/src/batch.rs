//! The one place where maps become the model's tensors: a batch of [`MapTokens`] (different
//! sizes) padded into a [`StepInput`].

use crate::map::MapTokens;
use burn::prelude::*;
use burn::tensor::{Bool, TensorData};
use me_model::node::LOCATION_DIM;
use me_model::{MapInput, StepInput};
use std::borrow::Borrow;

/// [`map_input`] with the words `[B, L, D]` and their mask `[B, L]`.
pub fn step_input(
    maps: &[MapTokens],
    dim: usize,
    words: Tensor<3>,
    word_mask: Tensor<2, Bool>,
    device: &Device,
) -> StepInput {
    StepInput {
        words,
        word_mask,
        map: map_input(maps, dim, device),
    }
}

/// Pads the maps to the largest token count `N`: padding tokens are masked out of attention
/// (`node_mask`) and of the policy (`allowed`). The visual embeddings are the maps' own
/// (host values, no gradient).
pub fn map_input<M: Borrow<MapTokens>>(maps: &[M], dim: usize, device: &Device) -> MapInput {
    let b = maps.len();
    let n = maps
        .iter()
        .map(|m| m.borrow().nodes.len())
        .max()
        .unwrap_or(1);
    let mut visual = vec![0.0f32; b * n * dim];
    let mut location = vec![0.0f32; b * n * LOCATION_DIM];
    let mut steps = vec![0i64; b * n];
    let mut node_mask = vec![false; b * n];
    let mut allowed = vec![false; b * n];
    let mut distances = vec![0.0f32; b * n * n];
    let mut current = vec![0.0f32; b * n];
    for (i, m) in maps.iter().enumerate() {
        let m = m.borrow();
        let t = m.nodes.len();
        visual[i * n * dim..(i * n + t) * dim].copy_from_slice(&m.visual);
        location[i * n * LOCATION_DIM..(i * n + t) * LOCATION_DIM].copy_from_slice(&m.location);
        for j in 0..t {
            steps[i * n + j] = m.steps[j] as i64;
            node_mask[i * n + j] = true;
            allowed[i * n + j] = m.allowed[j];
            let src = &m.distances[j * t..(j + 1) * t];
            distances[(i * n + j) * n..(i * n + j) * n + t].copy_from_slice(src);
        }
        current[i * n + m.current] = 1.0;
    }
    let f = |v: Vec<f32>, s: [usize; 3]| Tensor::<3>::from_data(TensorData::new(v, s), device);
    let bool2 = |v: Vec<bool>| Tensor::<2, Bool>::from_data(TensorData::new(v, [b, n]), device);
    MapInput {
        node_visual: f(visual, [b, n, dim]),
        node_location: f(location, [b, n, LOCATION_DIM]),
        node_steps: Tensor::from_data(TensorData::new(steps, [b, n]), device),
        node_mask: bool2(node_mask),
        allowed: bool2(allowed),
        distances: f(distances, [b, n, n]),
        current: Tensor::from_data(TensorData::new(current, [b, n]), device),
        objects: None,
        local: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::TopoMap;
    use burn::tensor::activation::softmax;
    use me_env::fixtures::line_graph;
    use me_model::agent::AgentConfig;
    use me_model::fixtures::word_batch;

    #[test]
    fn maps_of_different_sizes_pad_to_masked_tokens() {
        let g = line_graph();
        let c = AgentConfig::small(30).with_dropout(0.0);
        let d = c.hidden();
        let v = |x: f32| vec![x; d];
        let mut small = TopoMap::new(d);
        small.visit(&g, 0, 0, &v(1.0), &[(1, 0, &v(0.5))]);
        let mut big = TopoMap::new(d);
        big.visit(&g, 0, 0, &v(1.0), &[(1, 0, &v(0.5))]);
        big.visit(
            &g,
            1,
            1,
            &v(2.0),
            &[(0, 1, &v(0.1)), (2, 2, &v(0.2)), (5, 3, &v(0.3))],
        );
        let maps = [small.tokens(&g, 0, 0.0, 32), big.tokens(&g, 1, 0.0, 32)];
        assert_eq!((maps[0].nodes.len(), maps[1].nodes.len()), (3, 5));
        let dev = me_model::DeviceKind::Ndarray.device(false);
        let agent = c.init(&dev);
        let (ids, mask) = word_batch(30, 2, 6, &dev);
        let words = agent.encode_language(ids, mask.clone());
        let input = step_input(&maps, d, words, mask, &dev);
        assert_eq!(input.map.node_visual.dims(), [2, 5, d]);
        let nm: Vec<bool> = input
            .map
            .node_mask
            .clone()
            .into_data()
            .try_to_vec()
            .unwrap();
        assert_eq!(
            nm,
            vec![true, true, true, false, false, true, true, true, true, true]
        );
        let cur: Vec<f32> = input.map.current.clone().into_data().try_to_vec().unwrap();
        assert_eq!(cur, vec![0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        let out = agent.step(input);
        let p: Vec<f32> = softmax(out.logits, 1).into_data().try_to_vec().unwrap();
        // Row 0: only stop and the observed n1 may be chosen; padding and the visited n0 not.
        assert_eq!((p[1], p[3], p[4]), (0.0, 0.0, 0.0));
        assert!(p[0] > 0.0 && p[2] > 0.0);
        // Row 1: visited n0 and n1 (tokens 1, 2) are masked.
        assert_eq!((p[6], p[7]), (0.0, 0.0));
    }
}
