//! DUET's fine-scale branch and its dynamic fusion (Chen et al., CVPR 2022, "Think Global,
//! Act Local", Sec. 3.3-3.4), an option beside the paper's map transformer (Sec. 3.2): the
//! current panorama's 36 views, and a token for the panorama as a whole, attend to the
//! instruction in their own cross-modal layers; their scores of the views that lead to
//! neighbouring map nodes, and of stopping, are fused with the map's scores per step by a
//! learnt weight.
//!
//! The map's token of a frontier node is the mean of the candidate views it was seen in, and
//! a visited node's the mean of its 36 views, so the map scores nodes with each panorama
//! averaged away. The branch reads the views one by one, the ones that lead nowhere too, and
//! adds a score for every node next to the agent. DUET measured the fusion above either
//! branch alone on R2R.
//!
//! Fusion (DUET eq. 12): `w = sigmoid(fuse([h_map_0; h_local_0]))`, and for token `j`
//! `s_j = w g_j + (1 - w) l_j`, where `g_j` is the map's logit and `l_j` the branch's logit of
//! the view leading to node `j`: the stop token takes the branch's stop logit, and a node
//! not next to the agent takes one learnt "elsewhere" logit of the step (DUET sums the
//! logits of the views leading back to visited nodes there; our map does not record those
//! views).

use crate::attention::KeyValues;
use crate::cross::{CrossModalConfig, CrossModalLayer, WordContext};
use crate::heads::{first_token, masked_logits, Ffn, FfnConfig};
use crate::layer::Activation;
use burn::module::{Module, Param};
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::sigmoid;
use burn::tensor::Bool;

/// What `w` starts at by default: the map's scores nearly alone, so a branch added to a
/// trained agent starts from that agent's choices and learns its share.
pub const INITIAL_MAP_WEIGHT: f64 = 0.95;

#[derive(Config, Debug)]
pub struct LocalBranchConfig {
    pub hidden: usize,
    #[config(default = 4)]
    pub heads: usize,
    /// Cross-modal layers over the views (DUET: 4, on a 768-wide model).
    #[config(default = 1)]
    pub layers: usize,
    #[config(default = 0.1)]
    pub dropout: f64,
    #[config(default = "Activation::Gelu")]
    pub activation: Activation,
    /// The fusion weight `w` of the map's scores at initialisation, in (0, 1).
    #[config(default = "INITIAL_MAP_WEIGHT")]
    pub map_weight: f64,
}

#[derive(Module, Debug)]
pub struct LocalBranch {
    pub layers: Vec<CrossModalLayer>,
    /// One logit per local token: slot 0 stops, slots `1..=36` go to the node a view faces.
    pub score: Ffn,
    /// The step's logit of a map node not next to the agent, from the local token 0.
    pub elsewhere: Linear,
    /// `[2D] -> 1`: the fusion weight's logit from both branches' token 0.
    pub fuse: Linear,
}

impl LocalBranchConfig {
    pub fn init(&self, device: &Device) -> LocalBranch {
        let d = self.hidden;
        let mut fuse = LinearConfig::new(2 * d, 1).init(device);
        // Start at w = map_weight whatever the states: a zero weight still learns, its
        // gradient is the states times the bias's.
        fuse.weight = Param::from_tensor(Tensor::zeros([2 * d, 1], device));
        let logit = (self.map_weight / (1.0 - self.map_weight)).ln() as f32;
        fuse.bias = Some(Param::from_tensor(Tensor::from_floats([logit], device)));
        LocalBranch {
            layers: (0..self.layers)
                .map(|_| {
                    CrossModalConfig::new(d)
                        .with_heads(self.heads)
                        .with_dropout(self.dropout)
                        .with_activation(self.activation)
                        .init(device)
                })
                .collect(),
            score: FfnConfig::new(d).init(device),
            elsewhere: LinearConfig::new(d, 1).init(device),
            fuse,
        }
    }
}

/// The branch's inputs at one step.
#[derive(Clone)]
pub struct LocalInput {
    /// `[B, V, D]`: slot 0 the current panorama's mean (the current node's map embedding),
    /// then its 36 encoded views.
    pub views: Tensor<3>,
    /// `[B, N, V]`: row `j` one-hot on the slot whose logit node token `j` takes (the stop
    /// token: slot 0; a node next to the agent: the view facing it), zeros for a node
    /// elsewhere and for padding.
    pub to_tokens: Tensor<3>,
}

/// The instruction as the branch's layers read it.
pub struct LocalWords<'a> {
    /// `[B, L, D]`
    pub words: Tensor<3>,
    /// `[B, 1, 1, L]` additive key mask (see `key_mask_bias`).
    pub bias: Tensor<4>,
    /// Each layer's keys and values of `words`, from [`LocalBranch::word_keys`].
    pub keys: &'a [KeyValues],
}

impl LocalBranch {
    /// Each layer's keys and values of the words `[B, L, D]`: constant over an episode, so
    /// computed once per batch (`Agent::prepare_language` keeps them).
    pub fn word_keys(&self, words: Tensor<3>) -> Vec<KeyValues> {
        self.layers
            .iter()
            .map(|l| l.word_keys(words.clone()))
            .collect()
    }

    /// Fused exploration logits `[B, N]`, masked by `allowed` `[B, N]`.
    /// `map_logits`: the map head's unmasked logits `[B, N]`; `map_states`: `H_t` `[B, N, D]`.
    pub fn forward(
        &self,
        x: LocalInput,
        words: LocalWords<'_>,
        map_logits: Tensor<2>,
        map_states: Tensor<3>,
        allowed: Tensor<2, Bool>,
    ) -> Tensor<2> {
        let [b, v, _] = x.views.dims();
        let device = x.views.device();
        let mask = Tensor::<2, Bool>::full([b, v], true, &device);
        let flat = Tensor::<3>::zeros([b, v, v], &device);
        let mut h = x.views;
        for (layer, kv) in self.layers.iter().zip(words.keys) {
            let ctx = WordContext {
                words: words.words.clone(),
                bias: words.bias.clone(),
                cached: Some(kv),
            };
            h = layer.forward_with(h, ctx, mask.clone(), flat.clone()).nodes;
        }
        let local0 = first_token(h.clone());
        let slots = self.score.forward(h).reshape([b, v, 1]);
        // [B, N, V] x [B, V, 1] -> the logit of each token's slot (0 where none).
        let picked = x
            .to_tokens
            .clone()
            .matmul(slots)
            .reshape([b, map_logits.dims()[1]]);
        let near = x.to_tokens.sum_dim(2).squeeze_dim::<2>(2);
        let elsewhere = self.elsewhere.forward(local0.clone()); // [B, 1]
        let local = picked + (near.neg().add_scalar(1.0)) * elsewhere;
        let w = sigmoid(
            self.fuse
                .forward(Tensor::cat(vec![first_token(map_states), local0], 1)),
        ); // [B, 1]
        let fused = map_logits * w.clone() + local * w.neg().add_scalar(1.0);
        masked_logits(fused, allowed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn device() -> Device {
        crate::DeviceKind::Ndarray.device(false)
    }

    /// Two rows, tokens [stop, visited, near (slot 2), far]; 3 local slots.
    fn input(dev: &Device) -> (LocalInput, Tensor<3>, Tensor<4>, Tensor<2>, Tensor<3>) {
        let d = 8;
        let normal = burn::tensor::Distribution::Normal(0.0, 1.0);
        let mut t = vec![0.0f32; 2 * 4 * 3];
        for r in 0..2 {
            t[r * 12] = 1.0; // stop -> slot 0
            t[r * 12 + 2 * 3 + 2] = 1.0; // token 2 -> slot 2
        }
        let x = LocalInput {
            views: Tensor::random([2, 3, d], normal, dev),
            to_tokens: Tensor::from_data(TensorData::new(t, [2, 4, 3]), dev),
        };
        let words = Tensor::random([2, 5, d], normal, dev);
        let bias = Tensor::zeros([2, 1, 1, 5], dev);
        let logits = Tensor::random([2, 4], normal, dev);
        let states = Tensor::random([2, 4, d], normal, dev);
        (x, words, bias, logits, states)
    }

    #[test]
    fn starts_near_the_map_scores_and_masks_what_the_map_masks() {
        let dev = device();
        let b = LocalBranchConfig::new(8)
            .with_heads(2)
            .with_dropout(0.0)
            .init(&dev);
        let (x, words, bias, logits, states) = input(&dev);
        let allowed = Tensor::<2, Bool>::from_data(
            TensorData::new(
                vec![true, false, true, true, true, false, true, true],
                [2, 4],
            ),
            &dev,
        );
        let kv = b.word_keys(words.clone());
        let lw = LocalWords {
            words,
            bias,
            keys: &kv,
        };
        let out = b.forward(x, lw, logits.clone(), states, allowed);
        let out: Vec<f32> = out.into_data().try_to_vec().unwrap();
        let map: Vec<f32> = logits.into_data().try_to_vec().unwrap();
        for (k, (&o, &m)) in out.iter().zip(&map).enumerate() {
            if k % 4 == 1 {
                assert!(o < -1.0e3, "the visited token stays masked: {o}");
            } else {
                // 0.95 of the map's logit plus 0.05 of a local logit of order one.
                assert!(
                    (o - INITIAL_MAP_WEIGHT as f32 * m).abs() < 0.5,
                    "{k}: {o} vs {m}"
                );
            }
        }
    }

    #[test]
    fn far_tokens_share_one_logit_and_near_ones_read_their_view() {
        let dev = device();
        let mut b = LocalBranchConfig::new(8)
            .with_heads(2)
            .with_dropout(0.0)
            .init(&dev);
        // All weight on the branch: w = sigmoid(-30) ~ 0.
        b.fuse.bias = Some(Param::from_tensor(Tensor::from_floats([-30.0f32], &dev)));
        let (x, words, bias, logits, states) = input(&dev);
        let allowed = Tensor::<2, Bool>::full([2, 4], true, &dev);
        let kv = b.word_keys(words.clone());
        let out: Vec<f32> = b
            .forward(
                x.clone(),
                LocalWords {
                    words: words.clone(),
                    bias: bias.clone(),
                    keys: &kv,
                },
                logits,
                states,
                allowed,
            )
            .into_data()
            .try_to_vec()
            .unwrap();
        // Tokens 1 and 3 are both elsewhere: one logit.
        for r in 0..2 {
            assert!((out[r * 4 + 1] - out[r * 4 + 3]).abs() < 1e-5, "{out:?}");
            assert!((out[r * 4] - out[r * 4 + 2]).abs() > 1e-6, "{out:?}");
        }
        // The view a near token reads moves its logit.
        let mut views: Vec<f32> = x.views.clone().into_data().try_to_vec().unwrap();
        for e in &mut views[2 * 8..3 * 8] {
            *e += 1.0;
        }
        let moved = LocalInput {
            views: Tensor::from_data(TensorData::new(views, [2, 3, 8]), &dev),
            ..x
        };
        let again: Vec<f32> = b
            .forward(
                moved,
                LocalWords {
                    words,
                    bias,
                    keys: &kv,
                },
                Tensor::zeros([2, 4], &dev),
                Tensor::zeros([2, 4, 8], &dev),
                Tensor::<2, Bool>::full([2, 4], true, &dev),
            )
            .into_data()
            .try_to_vec()
            .unwrap();
        assert!((again[2] - out[2]).abs() > 1e-6, "token 2 reads slot 2");
    }
}
