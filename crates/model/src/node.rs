//! Node tokens of the topological map (docs/DESIGN.md 4): `[stop] + visited + observed`, each the
//! visual embedding + a location encoding + a step embedding; token 0 is the stop token.

use burn::module::{Module, Param};
use burn::nn::{Embedding, EmbeddingConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;

/// Location encoding relative to the current node: sin/cos heading, sin/cos elevation,
/// straight distance / 30, map distance / 30, map hops / 10 (built by `me-train`'s map).
pub const LOCATION_DIM: usize = 7;

#[derive(Config, Debug, PartialEq)]
pub struct NodeEmbeddingConfig {
    pub hidden: usize,
    /// Step ids run 0..max_steps (0 = never visited; larger ids are clamped by the caller).
    #[config(default = 32)]
    pub max_steps: usize,
}

#[derive(Module, Debug)]
pub struct NodeEmbedding {
    pub location: Linear,
    pub step: Embedding,
    /// The [stop] token's embedding, added to token 0.
    pub stop: Param<Tensor<1>>,
    pub norm: LayerNorm,
}

impl NodeEmbeddingConfig {
    pub fn init(&self, device: &Device) -> NodeEmbedding {
        NodeEmbedding {
            location: LinearConfig::new(LOCATION_DIM, self.hidden).init(device),
            step: EmbeddingConfig::new(self.max_steps, self.hidden).init(device),
            stop: Param::from_tensor(Tensor::random(
                [self.hidden],
                burn::tensor::Distribution::Normal(0.0, 0.02),
                device,
            )),
            norm: LayerNormConfig::new(self.hidden).init(device),
        }
    }
}

impl NodeEmbedding {
    /// `visual`: `[B, N, D]` (row 0, the stop slot, is ignored); `location`: `[B, N, 7]`;
    /// `steps`: `[B, N]`. Returns node tokens `[B, N, D]`.
    pub fn forward(
        &self,
        visual: Tensor<3>,
        location: Tensor<3>,
        steps: Tensor<2, Int>,
    ) -> Tensor<3> {
        let [_, n, d] = visual.dims();
        let device = visual.device();
        // Slot 0 carries the stop embedding instead of a visual one.
        let is_stop: Vec<f32> = (0..n).map(|i| if i == 0 { 1.0 } else { 0.0 }).collect();
        let is_stop = Tensor::<1>::from_floats(is_stop.as_slice(), &device).reshape([1, n, 1]);
        let stop = self.stop.val().reshape([1, 1, d]);
        let vis = visual * is_stop.clone().neg().add_scalar(1.0) + stop * is_stop;
        self.norm
            .forward(vis + self.location.forward(location) + self.step.forward(steps))
    }
}
