//! A BERT / post-LN transformer encoder layer: self-attention, residual + LayerNorm,
//! feed-forward (GELU or ReLU), residual + LayerNorm. Used by the language encoder and the
//! panorama encoder.

use crate::attention::{Attention, AttentionConfig};
use burn::module::Module;
use burn::nn::{Dropout, DropoutConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{gelu, relu};
use serde::{Deserialize, Serialize};

/// The feed-forward non-linearity. GELU is BERT's (MiniLM's pretrained layers keep it);
/// ReLU trains as well from scratch and costs far less on CPU: burn-flex evaluates GELU's
/// `erf` one element at a time (libm's scalar `erff`); ReLU made a demo training iteration
/// 1.17x faster.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    #[default]
    Gelu,
    Relu,
}

impl Activation {
    pub fn forward<const D: usize>(self, x: Tensor<D>) -> Tensor<D> {
        match self {
            Activation::Gelu => gelu(x),
            Activation::Relu => relu(x),
        }
    }
}

#[derive(Config, Debug)]
pub struct EncoderLayerConfig {
    pub d_model: usize,
    pub n_heads: usize,
    pub d_ff: usize,
    #[config(default = 0.1)]
    pub dropout: f64,
    #[config(default = 1e-12)]
    pub layer_norm_eps: f64,
    #[config(default = "Activation::Gelu")]
    pub activation: Activation,
}

#[derive(Module, Debug)]
pub struct EncoderLayer {
    pub attn: Attention,
    pub attn_norm: LayerNorm,
    pub ffn_in: Linear,
    pub ffn_out: Linear,
    pub ffn_norm: LayerNorm,
    pub dropout: Dropout,
    #[module(skip)]
    pub activation: Activation,
}

impl EncoderLayerConfig {
    pub fn init(&self, device: &Device) -> EncoderLayer {
        let norm = || {
            LayerNormConfig::new(self.d_model)
                .with_epsilon(self.layer_norm_eps)
                .init(device)
        };
        EncoderLayer {
            attn: AttentionConfig::new(self.d_model, self.n_heads)
                .with_dropout(self.dropout)
                .init(device),
            attn_norm: norm(),
            ffn_in: LinearConfig::new(self.d_model, self.d_ff).init(device),
            ffn_out: LinearConfig::new(self.d_ff, self.d_model).init(device),
            ffn_norm: norm(),
            dropout: DropoutConfig::new(self.dropout).init(),
            activation: self.activation,
        }
    }
}

/// The feed-forward block with its residual and LayerNorm, shared with the cross-modal layer.
pub fn feed_forward(
    x: Tensor<3>,
    ffn_in: &Linear,
    ffn_out: &Linear,
    norm: &LayerNorm,
    dropout: &Dropout,
    activation: Activation,
) -> Tensor<3> {
    let y = ffn_out.forward(activation.forward(ffn_in.forward(x.clone())));
    norm.forward(x + crate::dropout::dropout(dropout, y))
}

impl EncoderLayer {
    /// `x`: `[B, N, D]`; `bias`: additive attention bias broadcast to `[B, h, N, N]` (masks).
    /// Returns `[B, N, D]` and the attention probabilities `[B, h, N, N]`.
    pub fn forward(&self, x: Tensor<3>, bias: Option<Tensor<4>>) -> (Tensor<3>, Tensor<4>) {
        let (a, probs) = self.attn.forward(x.clone(), x.clone(), bias);
        let x = self
            .attn_norm
            .forward(x + crate::dropout::dropout(&self.dropout, a));
        let x = feed_forward(
            x,
            &self.ffn_in,
            &self.ffn_out,
            &self.ffn_norm,
            &self.dropout,
            self.activation,
        );
        (x, probs)
    }
}
