//! The heads on the cross-modal node states `H_t` (Sec. 3.2, docs/DESIGN.md 4): exploration policy,
//! mode selector, progress monitor, object grounding, critic.

use crate::attention::MASK_BIAS;
use burn::module::Module;
use burn::nn::{Embedding, EmbeddingConfig, LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::{relu, sigmoid};
use burn::tensor::Bool;

/// Box geometry of an object token: sin/cos heading, sin/cos elevation, width, height, area
/// (fractions of the panorama).
pub const OBJECT_GEOMETRY_DIM: usize = 7;
/// mpcat40 categories 0..=40 (0 = unknown).
pub const OBJECT_CATEGORIES: usize = 41;

/// A 2-layer FFN `D -> D -> out`: Linear, ReLU, LayerNorm, Linear.
#[derive(Config, Debug)]
pub struct FfnConfig {
    pub hidden: usize,
    #[config(default = 1)]
    pub out: usize,
}

#[derive(Module, Debug)]
pub struct Ffn {
    pub l1: Linear,
    pub norm: LayerNorm,
    pub l2: Linear,
}

impl FfnConfig {
    pub fn init(&self, device: &Device) -> Ffn {
        Ffn {
            l1: LinearConfig::new(self.hidden, self.hidden).init(device),
            norm: LayerNormConfig::new(self.hidden).init(device),
            l2: LinearConfig::new(self.hidden, self.out).init(device),
        }
    }
}

impl Ffn {
    /// `[..., D] -> [..., out]`
    pub fn forward<const K: usize>(&self, x: Tensor<K>) -> Tensor<K> {
        self.l2.forward(self.norm.forward(relu(self.l1.forward(x))))
    }
}

/// Masked logits: entries where `mask` is false get `MASK_BIAS`-scale negatives, so their
/// softmax probability is exactly zero.
pub fn masked_logits(logits: Tensor<2>, mask: Tensor<2, Bool>) -> Tensor<2> {
    logits.mask_fill(mask.bool_not(), 2.0 * MASK_BIAS)
}

/// The first token's state `[B, D]` of `[B, N, D]`.
pub fn first_token(h: Tensor<3>) -> Tensor<2> {
    let [b, _, d] = h.dims();
    h.slice([0..b, 0..1, 0..d]).reshape([b, d])
}

/// Exploration policy: one logit per node token, `[B, N]` (stop = token 0).
#[derive(Module, Debug)]
pub struct ExplorationHead {
    pub ffn: Ffn,
}

impl ExplorationHead {
    /// `h`: `[B, N, D]`; `allowed`: `[B, N]` (stop + observed, unvisited nodes). -> `[B, N]`.
    pub fn forward(&self, h: Tensor<3>, allowed: Tensor<2, Bool>) -> Tensor<2> {
        masked_logits(self.raw(h), allowed)
    }

    /// The logits before the mask, `[B, N]` (for the fine-scale fusion, [`crate::local`]).
    pub fn raw(&self, h: Tensor<3>) -> Tensor<2> {
        let [b, n, _] = h.dims();
        self.ffn.forward(h).reshape([b, n])
    }
}

/// A scalar head on token 0 with a sigmoid: mode selector (`S_mode`) and progress monitor.
#[derive(Module, Debug)]
pub struct ScalarHead {
    pub ffn: Ffn,
}

impl ScalarHead {
    /// `h`: `[B, N, D]` -> `[B]` in (0, 1).
    pub fn forward(&self, h: Tensor<3>) -> Tensor<1> {
        let b = h.dims()[0];
        sigmoid(self.ffn.forward(first_token(h)).reshape([b]))
    }

    /// The same without the sigmoid (the critic's value).
    pub fn forward_raw(&self, h: Tensor<3>) -> Tensor<1> {
        let b = h.dims()[0];
        self.ffn.forward(first_token(h)).reshape([b])
    }
}

/// Object grounding (REVERIE / SOON): scores the current node's object tokens, each a
/// category embedding + box geometry, against the current node's state.
#[derive(Module, Debug)]
pub struct GroundingHead {
    pub category: Embedding,
    pub geometry: Linear,
    /// Name embedding -> token, and -> a key matched against the node state.
    pub name: Option<Linear>,
    pub name_key: Option<Linear>,
    /// Per-object instruction match -> token, and -> a logit of its own.
    pub word_match: Option<Linear>,
    pub match_logit: Option<Linear>,
    pub norm: LayerNorm,
    pub ffn: Ffn,
}

#[derive(Config, Debug)]
pub struct GroundingConfig {
    pub hidden: usize,
    /// Width of the object-name embeddings, when the tokens carry them.
    #[config(default = "None")]
    pub name_dim: Option<usize>,
    /// Width `M` of the per-object instruction match (how well each object's name matches the
    /// instruction's words), when the tokens carry it.
    #[config(default = "None")]
    pub match_dim: Option<usize>,
}

impl GroundingConfig {
    pub fn init(&self, device: &Device) -> GroundingHead {
        GroundingHead {
            category: EmbeddingConfig::new(OBJECT_CATEGORIES, self.hidden).init(device),
            geometry: LinearConfig::new(OBJECT_GEOMETRY_DIM, self.hidden).init(device),
            name: self
                .name_dim
                .map(|e| LinearConfig::new(e, self.hidden).init(device)),
            name_key: self
                .name_dim
                .map(|e| LinearConfig::new(e, self.hidden).init(device)),
            word_match: self
                .match_dim
                .map(|m| LinearConfig::new(m, self.hidden).init(device)),
            match_logit: self.match_dim.map(|m| LinearConfig::new(m, 1).init(device)),
            norm: LayerNormConfig::new(self.hidden).init(device),
            ffn: FfnConfig::new(self.hidden).init(device),
        }
    }
}

impl GroundingHead {
    /// `state`: the current node's `[B, D]`; `categories`: `[B, O]`; `geometry`: `[B, O, 7]`;
    /// `names`: `[B, O, E]` (ignored by a head built without `name_dim`); `matches`:
    /// `[B, O, M]` (ignored without `match_dim`); `mask`: `[B, O]`.
    /// Returns masked logits `[B, O]`: an FFN of token + state, plus, with names, the scaled
    /// dot product of each name's key with the state (the instruction's object, as the
    /// cross-modal layers put it into the node, against each label), plus, with matches, a
    /// linear logit of the object's match against the instruction's words (grounding that
    /// reads the words directly, issue 14 item 4).
    pub fn forward(
        &self,
        state: Tensor<2>,
        categories: Tensor<2, Int>,
        geometry: Tensor<3>,
        names: Option<Tensor<3>>,
        matches: Option<Tensor<3>>,
        mask: Tensor<2, Bool>,
    ) -> Tensor<2> {
        let [b, o] = categories.dims();
        let d = state.dims()[1];
        let mut tokens = self.category.forward(categories) + self.geometry.forward(geometry);
        let mut matched = None;
        if let (Some(proj), Some(key), Some(n)) = (&self.name, &self.name_key, names) {
            tokens = tokens + proj.forward(n.clone());
            let k = key.forward(n);
            let q = state.clone().reshape([b, 1, d]);
            matched = Some((k * q).sum_dim(2).reshape([b, o]) / (d as f64).sqrt());
        }
        let mut direct = None;
        if let (Some(proj), Some(logit), Some(m)) = (&self.word_match, &self.match_logit, matches) {
            tokens = tokens + proj.forward(m.clone());
            direct = Some(logit.forward(m).reshape([b, o]));
        }
        let x = self.norm.forward(tokens) + state.reshape([b, 1, d]);
        let logits = self.ffn.forward(x).reshape([b, o]);
        let logits = match matched {
            Some(m) => logits + m,
            None => logits,
        };
        let logits = match direct {
            Some(m) => logits + m,
            None => logits,
        };
        masked_logits(logits, mask)
    }
}
