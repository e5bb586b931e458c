//! Host <-> tensor helpers shared by the loop, the batched pass and the objectives.

use burn::prelude::*;
use burn::tensor::{Bool, TensorData};

/// A tensor's values on the host, row-major.
pub fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .unwrap_or_default()
}

/// `[N]` floats.
pub fn floats(v: Vec<f32>, device: &Device) -> Tensor<1> {
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

/// `[N]` integers.
pub fn ints(v: Vec<i64>, device: &Device) -> Tensor<1, Int> {
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [n]), device)
}

/// `[N]` indices (for `select`).
pub fn indices(v: &[usize], device: &Device) -> Tensor<1, Int> {
    ints(v.iter().map(|&x| x as i64).collect(), device)
}

/// `[B, L]` mask of the real words.
pub fn word_mask(lens: &[usize], l: usize, device: &Device) -> Tensor<2, Bool> {
    let v: Vec<bool> = lens
        .iter()
        .flat_map(|&n| (0..l).map(move |j| j < n))
        .collect();
    Tensor::from_data(TensorData::new(v, [lens.len(), l]), device)
}
