//! LXMERT-style cross-modal layer over the topological map (Sec. 3.2, Fig. 4): node->word
//! cross-attention (probabilities kept for L_corr), node self-attention with the additive graph
//! bias `A * theta_e + b_e` over pairwise map distances, feed-forward; post-LN residuals as in
//! BERT. With `bidirectional`, words also attend to nodes (LXMERT's two-way layer).
//!
//! `b_e` is left out on purpose: one constant added to every score of a softmax row cancels,
//! so it never changes the output and its gradient is exactly zero (a test checks that every
//! parameter learns).

use crate::attention::{key_mask_bias, Attention, AttentionConfig, KeyValues};
use crate::layer::{feed_forward, Activation};
use burn::module::{Module, Param};
use burn::nn::{Dropout, DropoutConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::Bool;

#[derive(Config, Debug, PartialEq)]
pub struct CrossModalConfig {
    pub hidden: usize,
    #[config(default = 12)]
    pub heads: usize,
    #[config(default = 0.1)]
    pub dropout: f64,
    #[config(default = false)]
    pub bidirectional: bool,
    #[config(default = "Activation::Gelu")]
    pub activation: Activation,
}

#[derive(Module, Debug)]
pub struct CrossModalLayer {
    pub cross: Attention,
    pub cross_norm: LayerNorm,
    /// Word->node attention (LXMERT), only with `bidirectional`.
    pub lang_cross: Option<Attention>,
    pub lang_norm: Option<LayerNorm>,
    pub self_attn: Attention,
    pub self_norm: LayerNorm,
    /// `theta_e` of the graph bias, shape `[1]`.
    pub graph_theta: Param<Tensor<1>>,
    pub ffn_in: Linear,
    pub ffn_out: Linear,
    pub ffn_norm: LayerNorm,
    pub dropout: Dropout,
    #[module(skip)]
    pub activation: Activation,
}

impl CrossModalConfig {
    pub fn init(&self, device: &Device) -> CrossModalLayer {
        let att = || {
            AttentionConfig::new(self.hidden, self.heads)
                .with_dropout(self.dropout)
                .init(device)
        };
        let norm = || {
            LayerNormConfig::new(self.hidden)
                .with_epsilon(1e-12)
                .init(device)
        };
        CrossModalLayer {
            cross: att(),
            cross_norm: norm(),
            lang_cross: self.bidirectional.then(att),
            lang_norm: self.bidirectional.then(norm),
            self_attn: att(),
            self_norm: norm(),
            // Start near DUET's learnt value: farther nodes attend a little less.
            graph_theta: Param::from_tensor(Tensor::from_floats([-0.1f32], device)),
            ffn_in: LinearConfig::new(self.hidden, 4 * self.hidden).init(device),
            ffn_out: LinearConfig::new(4 * self.hidden, self.hidden).init(device),
            ffn_norm: norm(),
            dropout: DropoutConfig::new(self.dropout).init(),
            activation: self.activation,
        }
    }
}

/// What a cross-modal layer returns.
pub struct CrossModalOutput {
    /// `[B, N, D]`
    pub nodes: Tensor<3>,
    /// `[B, L, D]` (changed only with `bidirectional`)
    pub words: Tensor<3>,
    /// Node->word attention probabilities `[B, h, N, L]`.
    pub cross_attn: Tensor<4>,
}

/// The words a cross-modal layer attends to: their states, their key mask as an additive
/// bias and, when they are fixed for the episode, their precomputed keys and values.
pub struct WordContext<'a> {
    /// `[B, L, D]`
    pub words: Tensor<3>,
    /// `[B, 1, 1, L]` from [`key_mask_bias`].
    pub bias: Tensor<4>,
    /// This layer's word keys and values `[B, h, L, dk]` (see [`CrossModalLayer::word_keys`]).
    pub cached: Option<&'a KeyValues>,
}

impl CrossModalLayer {
    /// `nodes`: `[B, N, D]`; `words`: `[B, L, D]`; `word_mask`: `[B, L]`; `node_mask`:
    /// `[B, N]` (true = a real node); `distances`: pairwise map distances `[B, N, N]` (metres).
    pub fn forward(
        &self,
        nodes: Tensor<3>,
        words: Tensor<3>,
        word_mask: Tensor<2, Bool>,
        node_mask: Tensor<2, Bool>,
        distances: Tensor<3>,
    ) -> CrossModalOutput {
        let ctx = WordContext {
            words,
            bias: key_mask_bias(word_mask),
            cached: None,
        };
        self.forward_with(nodes, ctx, node_mask, distances)
    }

    /// The node->word attention's keys and values of `words` `[B, L, D]`: constant over an
    /// episode unless an earlier layer updates the words (`bidirectional`).
    pub fn word_keys(&self, words: Tensor<3>) -> KeyValues {
        self.cross.key_values(words)
    }

    /// [`CrossModalLayer::forward`] with the words as a [`WordContext`].
    pub fn forward_with(
        &self,
        nodes: Tensor<3>,
        ctx: WordContext<'_>,
        node_mask: Tensor<2, Bool>,
        distances: Tensor<3>,
    ) -> CrossModalOutput {
        let [b, n, _] = nodes.dims();
        let WordContext {
            words,
            bias,
            cached,
        } = ctx;
        let (c, cross_attn) = match cached {
            Some(kv) => self.cross.attend(nodes.clone(), kv, Some(bias)),
            None => self.cross.forward(nodes.clone(), words.clone(), Some(bias)),
        };
        let x = self
            .cross_norm
            .forward(nodes + crate::dropout::dropout(&self.dropout, c));
        let node_bias = key_mask_bias(node_mask);
        let words = match (&self.lang_cross, &self.lang_norm) {
            (Some(att), Some(norm)) => {
                let (w, _) = att.forward(words.clone(), x.clone(), Some(node_bias.clone()));
                norm.forward(words + crate::dropout::dropout(&self.dropout, w))
            }
            _ => words,
        };
        let theta = self.graph_theta.val().reshape([1, 1, 1]);
        let graph = (distances * theta).reshape([b, 1, n, n]);
        let (s, _) = self
            .self_attn
            .forward(x.clone(), x.clone(), Some(graph + node_bias));
        let x = self
            .self_norm
            .forward(x + crate::dropout::dropout(&self.dropout, s));
        let nodes = feed_forward(
            x,
            &self.ffn_in,
            &self.ffn_out,
            &self.ffn_norm,
            &self.dropout,
            self.activation,
        );
        CrossModalOutput {
            nodes,
            words,
            cross_attn,
        }
    }
}
