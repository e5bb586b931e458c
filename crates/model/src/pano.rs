//! Panorama encoder (Sec. 3.2, Fig. 3): the 36 view features of a visited node with their
//! angles and navigability, through `n_pano` encoder layers; a node's embedding is the mean.

use crate::layer::{Activation, EncoderLayer, EncoderLayerConfig};
use burn::module::Module;
use burn::nn::{Embedding, EmbeddingConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;

/// Angle features per view: sin/cos heading, sin/cos elevation.
pub const ANGLE_DIM: usize = 4;
/// Navigability of a view: 0 = none, 1 = faces a navigable candidate, 2 = padding.
pub const NAV_TYPES: usize = 3;

#[derive(Config, Debug, PartialEq)]
pub struct PanoEncoderConfig {
    /// Width `F` of a view feature (80 for the `objects` features).
    pub view_dim: usize,
    pub hidden: usize,
    #[config(default = 2)]
    pub layers: usize,
    #[config(default = 12)]
    pub heads: usize,
    #[config(default = 0.1)]
    pub dropout: f64,
    #[config(default = "Activation::Gelu")]
    pub activation: Activation,
    /// LayerNorm the projected view features before the other terms join them (DUET's
    /// `img_layer_norm`): sparse object histograms would otherwise enter each view token at a
    /// few per cent of the angle and navigability terms' scale (measured on the first
    /// published R2R agent: a median 2.3 %, docs/RESULTS.md "Blindness").
    #[config(default = false)]
    pub view_norm: bool,
}

#[derive(Module, Debug)]
pub struct PanoEncoder {
    pub view: Linear,
    /// With [`PanoEncoderConfig::view_norm`].
    pub view_norm: Option<LayerNorm>,
    pub angle: Linear,
    pub nav_type: Embedding,
    pub norm: LayerNorm,
    pub layers: Vec<EncoderLayer>,
}

impl PanoEncoderConfig {
    pub fn init(&self, device: &Device) -> PanoEncoder {
        let layer = EncoderLayerConfig::new(self.hidden, self.heads, 4 * self.hidden)
            .with_dropout(self.dropout)
            .with_activation(self.activation);
        PanoEncoder {
            view: LinearConfig::new(self.view_dim, self.hidden).init(device),
            view_norm: self
                .view_norm
                .then(|| LayerNormConfig::new(self.hidden).init(device)),
            angle: LinearConfig::new(ANGLE_DIM, self.hidden).init(device),
            nav_type: EmbeddingConfig::new(NAV_TYPES, self.hidden).init(device),
            norm: LayerNormConfig::new(self.hidden).init(device),
            layers: (0..self.layers).map(|_| layer.init(device)).collect(),
        }
    }
}

impl PanoEncoder {
    /// `views`: `[B, 36, F]`; `angles`: `[B, 36, 4]`; `nav`: `[B, 36]` navigability types.
    /// Returns per-view embeddings `[B, 36, D]`.
    pub fn forward(&self, views: Tensor<3>, angles: Tensor<3>, nav: Tensor<2, Int>) -> Tensor<3> {
        let mut v = self.view.forward(views);
        if let Some(n) = &self.view_norm {
            v = n.forward(v);
        }
        let mut x = self
            .norm
            .forward(v + self.angle.forward(angles) + self.nav_type.forward(nav));
        for layer in &self.layers {
            x = layer.forward(x, None).0;
        }
        x
    }

    /// A visited node's embedding: the mean of its views, `[B, D]`.
    pub fn node_embedding(views: Tensor<3>) -> Tensor<2> {
        views.mean_dim(1).squeeze_dim(1)
    }
}
