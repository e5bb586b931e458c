//! A BERT / post-LN transformer encoder layer: self-attention, residual + LayerNorm,
//! feed-forward (GELU), residual + LayerNorm. Used by the language encoder and the panorama
//! encoder.

use crate::attention::{Attention, AttentionConfig};
use burn::module::Module;
use burn::nn::{Dropout, DropoutConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::gelu;

#[derive(Config, Debug)]
pub struct EncoderLayerConfig {
    pub d_model: usize,
    pub n_heads: usize,
    pub d_ff: usize,
    #[config(default = 0.1)]
    pub dropout: f64,
    #[config(default = 1e-12)]
    pub layer_norm_eps: f64,
}

#[derive(Module, Debug)]
pub struct EncoderLayer {
    pub attn: Attention,
    pub attn_norm: LayerNorm,
    pub ffn_in: Linear,
    pub ffn_out: Linear,
    pub ffn_norm: LayerNorm,
    pub dropout: Dropout,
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
) -> Tensor<3> {
    let y = ffn_out.forward(gelu(ffn_in.forward(x.clone())));
    norm.forward(x + dropout.forward(y))
}

impl EncoderLayer {
    /// `x`: `[B, N, D]`; `bias`: additive attention bias broadcast to `[B, h, N, N]` (masks).
    /// Returns `[B, N, D]` and the attention probabilities `[B, h, N, N]`.
    pub fn forward(&self, x: Tensor<3>, bias: Option<Tensor<4>>) -> (Tensor<3>, Tensor<4>) {
        let (a, probs) = self.attn.forward(x.clone(), x.clone(), bias);
        let x = self.attn_norm.forward(x + self.dropout.forward(a));
        let x = feed_forward(
            x,
            &self.ffn_in,
            &self.ffn_out,
            &self.ffn_norm,
            &self.dropout,
        );
        (x, probs)
    }
}
