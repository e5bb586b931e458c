//! Deterministic random inputs of the right shapes, for tests and `bench model`.

use crate::agent::{AgentConfig, MapInput, ObjectTokens, StepInput};
use crate::heads::{OBJECT_CATEGORIES, OBJECT_GEOMETRY_DIM};
use crate::node::LOCATION_DIM;
use burn::prelude::*;
use burn::tensor::{Bool, Distribution, TensorData};

/// Sizes of a synthetic step: batch `b`, node tokens `n` (stop included), words `l`,
/// objects `o` (0 = no object tokens).
#[derive(Debug, Clone, Copy)]
pub struct StepShape {
    pub b: usize,
    pub n: usize,
    pub l: usize,
    pub o: usize,
}

fn lcg(seed: &mut u64) -> u64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    *seed >> 33
}

/// Word ids `[B, L]` and a mask whose rows have lengths from `L / 2` to `L`.
pub fn word_batch(
    vocab: usize,
    b: usize,
    l: usize,
    device: &Device,
) -> (Tensor<2, Int>, Tensor<2, Bool>) {
    let mut s = 7u64;
    let mut ids = Vec::with_capacity(b * l);
    let mut mask = Vec::with_capacity(b * l);
    for i in 0..b {
        let len = (l / 2 + (i * 7) % (l - l / 2 + 1)).clamp(1, l);
        for j in 0..l {
            ids.push(if j < len {
                (lcg(&mut s) % vocab as u64) as i64
            } else {
                0
            });
            mask.push(j < len);
        }
    }
    (
        Tensor::from_data(TensorData::new(ids, [b, l]), device),
        Tensor::from_data(TensorData::new(mask, [b, l]), device),
    )
}

/// A step input with random features; row `i` of the batch has `n - i % 3` real tokens, the
/// last real one is visited, the current node is token 1.
pub fn step_input(
    config: &AgentConfig,
    shape: StepShape,
    words: Tensor<3>,
    word_mask: Tensor<2, Bool>,
    device: &Device,
) -> StepInput {
    let StepShape { b, n, o, .. } = shape;
    let d = config.hidden();
    let normal = Distribution::Normal(0.0, 1.0);
    let mut node_mask = Vec::new();
    let mut allowed = Vec::new();
    let mut current = Vec::new();
    let mut steps = Vec::new();
    for i in 0..b {
        let real = (n - i % 3).max(2);
        for j in 0..n {
            node_mask.push(j < real);
            allowed.push(j < real && j != 1 && j != real - 1);
            current.push(if j == 1 { 1.0f32 } else { 0.0 });
            steps.push(((j * 3) % config.max_steps) as i64);
        }
    }
    let objects = (o > 0).then(|| {
        let cats: Vec<i64> = (0..b * o).map(|k| (k % OBJECT_CATEGORIES) as i64).collect();
        let mask: Vec<bool> = (0..b * o).map(|k| k % o < o.div_ceil(2) + 1).collect();
        ObjectTokens {
            categories: Tensor::from_data(TensorData::new(cats, [b, o]), device),
            geometry: Tensor::random([b, o, OBJECT_GEOMETRY_DIM], normal, device),
            mask: Tensor::from_data(TensorData::new(mask, [b, o]), device),
            names: None,
            matches: None,
        }
    });
    StepInput {
        words,
        word_mask,
        map: MapInput {
            node_visual: Tensor::random([b, n, d], normal, device),
            node_location: Tensor::random([b, n, LOCATION_DIM], normal, device),
            node_steps: Tensor::from_data(TensorData::new(steps, [b, n]), device),
            node_mask: Tensor::from_data(TensorData::new(node_mask, [b, n]), device),
            allowed: Tensor::from_data(TensorData::new(allowed, [b, n]), device),
            distances: Tensor::random([b, n, n], Distribution::Uniform(0.0, 10.0), device),
            current: Tensor::from_data(TensorData::new(current, [b, n]), device),
            objects,
            local: None,
        },
    }
}
