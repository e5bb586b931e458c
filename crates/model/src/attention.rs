//! Multi-head attention with an additive bias, returning its probabilities — one
//! implementation for BERT self-attention, node->word cross-attention and the graph-aware node
//! self-attention (whose bias is `A * theta_e + b_e`). burn's `MultiHeadAttention` takes only
//! boolean masks and hides the probabilities L_corr needs.

use burn::module::Module;
use burn::nn::{Dropout, DropoutConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::softmax;
use burn::tensor::Bool;

/// Added to the scores of masked keys: `exp(-1e4)` is exactly 0 in f32 (BERT's convention).
pub const MASK_BIAS: f32 = -1.0e4;

#[derive(Config, Debug)]
pub struct AttentionConfig {
    pub d_model: usize,
    pub n_heads: usize,
    #[config(default = 0.1)]
    pub dropout: f64,
}

#[derive(Module, Debug)]
pub struct Attention {
    pub query: Linear,
    pub key: Linear,
    pub value: Linear,
    pub output: Linear,
    pub dropout: Dropout,
    pub n_heads: usize,
}

impl AttentionConfig {
    pub fn init(&self, device: &Device) -> Attention {
        assert!(
            self.d_model.is_multiple_of(self.n_heads),
            "d_model {} is not a multiple of n_heads {}",
            self.d_model,
            self.n_heads
        );
        let lin = || LinearConfig::new(self.d_model, self.d_model).init(device);
        Attention {
            query: lin(),
            key: lin(),
            value: lin(),
            output: lin(),
            dropout: DropoutConfig::new(self.dropout).init(),
            n_heads: self.n_heads,
        }
    }
}

/// Additive bias `[B, 1, 1, M]` from a key mask `[B, M]` (true = attend).
pub fn key_mask_bias(mask: Tensor<2, Bool>) -> Tensor<4> {
    let [b, m] = mask.dims();
    mask.bool_not()
        .float()
        .mul_scalar(MASK_BIAS)
        .reshape([b, 1, 1, m])
}

/// Keys and values of a context, in head layout `[B, h, M, D / h]`: computed once for words
/// that stay fixed over an episode ([`crate::LanguageCache`]) and reused at every step.
#[derive(Clone, Debug)]
pub struct KeyValues {
    pub keys: Tensor<4>,
    pub values: Tensor<4>,
}

impl KeyValues {
    /// The rows `rows` of the batch: `[R, h, M, dk]`.
    pub fn select(&self, rows: Tensor<1, Int>) -> KeyValues {
        KeyValues {
            keys: self.keys.clone().select(0, rows.clone()),
            values: self.values.clone().select(0, rows),
        }
    }
}

impl Attention {
    /// `[B, M, D]` -> the context's keys and values `[B, h, M, D / h]`.
    pub fn key_values(&self, ctx: Tensor<3>) -> KeyValues {
        let [b, m, d] = ctx.dims();
        let h = self.n_heads;
        let heads = |t: Tensor<3>| t.reshape([b, m, h, d / h]).swap_dims(1, 2);
        KeyValues {
            keys: heads(self.key.forward(ctx.clone())),
            values: heads(self.value.forward(ctx)),
        }
    }

    /// `x`: queries `[B, N, D]`; `ctx`: keys/values `[B, M, D]`; `bias`: added to the scores,
    /// broadcast to `[B, h, N, M]`. Returns the output `[B, N, D]` (before any residual) and
    /// the attention probabilities `[B, h, N, M]`.
    pub fn forward(
        &self,
        x: Tensor<3>,
        ctx: Tensor<3>,
        bias: Option<Tensor<4>>,
    ) -> (Tensor<3>, Tensor<4>) {
        let kv = self.key_values(ctx);
        self.attend(x, &kv, bias)
    }

    /// [`Attention::forward`] over precomputed keys and values.
    pub fn attend(
        &self,
        x: Tensor<3>,
        kv: &KeyValues,
        bias: Option<Tensor<4>>,
    ) -> (Tensor<3>, Tensor<4>) {
        let [b, n, d] = x.dims();
        let h = self.n_heads;
        let dk = d / h;
        let q = self.query.forward(x).reshape([b, n, h, dk]).swap_dims(1, 2);
        let mut scores = q
            .matmul(kv.keys.clone().transpose())
            .div_scalar((dk as f32).sqrt());
        if let Some(bias) = bias {
            scores = scores + bias;
        }
        let probs = softmax(scores, 3);
        let out = crate::dropout::dropout(&self.dropout, probs.clone())
            .matmul(kv.values.clone())
            .swap_dims(1, 2)
            .reshape([b, n, d]);
        (self.output.forward(out), probs)
    }
}
