//! The speaker of back-translation (Fried et al., NeurIPS 2018; EnvDrop, Zhang et al. /
//! Tan et al., NAACL 2019): it reads a path as a sequence of step features and writes the
//! instruction word by word. A transformer in place of EnvDrop's LSTMs: the path encoder is
//! a transformer encoder over the steps, the writer a causal transformer decoder that
//! attends to them. ReLU feed-forwards (GELU is slow on burn-flex, see [`crate::layer`]).

use crate::attention::{key_mask_bias, Attention, AttentionConfig, KeyValues, MASK_BIAS};
use crate::dropout::dropout;
use crate::layer::{feed_forward, Activation, EncoderLayer, EncoderLayerConfig};
use burn::module::Module;
use burn::nn::{
    Dropout, DropoutConfig, Embedding, EmbeddingConfig, LayerNorm, LayerNormConfig, Linear,
    LinearConfig,
};
use burn::prelude::*;
use burn::tensor::{Bool, Int, TensorData};

#[derive(Config, Debug)]
pub struct SpeakerNetConfig {
    /// Width `F` of one path step's features.
    pub step_dim: usize,
    /// Vocabulary size `V` (with the four special tokens).
    pub vocab: usize,
    #[config(default = 256)]
    pub hidden: usize,
    #[config(default = 4)]
    pub heads: usize,
    #[config(default = 2)]
    pub encoder_layers: usize,
    #[config(default = 3)]
    pub decoder_layers: usize,
    /// Dropout on the step features, the embeddings and every residual branch (EnvDrop's
    /// speaker drops 0.3 of the features and 0.25 of the hidden state); none on the attention
    /// weights of the writer, whose per-element masks would cost more than its layers.
    #[config(default = 0.3)]
    pub dropout: f64,
    /// Longest path, in steps.
    #[config(default = 16)]
    pub max_steps: usize,
    /// Longest instruction, in tokens with `<bos>` and `<eos>`.
    #[config(default = 80)]
    pub max_words: usize,
}

/// A post-LN transformer decoder layer: causal self-attention, attention to the path, and
/// the feed-forward block, each with its residual and LayerNorm.
#[derive(Module, Debug)]
pub struct WriterLayer {
    own: Attention,
    own_norm: LayerNorm,
    path: Attention,
    path_norm: LayerNorm,
    ffn_in: Linear,
    ffn_out: Linear,
    ffn_norm: LayerNorm,
    dropout: Dropout,
}

impl WriterLayer {
    fn new(h: usize, heads: usize, p: f64, device: &Device) -> Self {
        let attn = || {
            AttentionConfig::new(h, heads)
                .with_dropout(0.0)
                .init(device)
        };
        let norm = || LayerNormConfig::new(h).init(device);
        WriterLayer {
            own: attn(),
            own_norm: norm(),
            path: attn(),
            path_norm: norm(),
            ffn_in: LinearConfig::new(h, 4 * h).init(device),
            ffn_out: LinearConfig::new(4 * h, h).init(device),
            ffn_norm: norm(),
            dropout: DropoutConfig::new(p).init(),
        }
    }

    /// `x` `[B, L, H]` attending to `own` (its own keys and values, `[B, h, L', dk]`) under
    /// `own_bias`, then to the path's `memory` under `path_bias`.
    fn forward(
        &self,
        x: Tensor<3>,
        own: &KeyValues,
        own_bias: Option<Tensor<4>>,
        memory: &KeyValues,
        path_bias: Tensor<4>,
    ) -> Tensor<3> {
        let (a, _) = self.own.attend(x.clone(), own, own_bias);
        let x = self.own_norm.forward(x + dropout(&self.dropout, a));
        let (a, _) = self.path.attend(x.clone(), memory, Some(path_bias));
        let x = self.path_norm.forward(x + dropout(&self.dropout, a));
        feed_forward(
            x,
            &self.ffn_in,
            &self.ffn_out,
            &self.ffn_norm,
            &self.dropout,
            Activation::Relu,
        )
    }
}

/// The speaker network. Masks are `true` on real steps and words.
#[derive(Module, Debug)]
pub struct SpeakerNet {
    step_in: Linear,
    step_norm: LayerNorm,
    step_pos: Embedding,
    encoder: Vec<EncoderLayer>,
    word_emb: Embedding,
    word_pos: Embedding,
    word_norm: LayerNorm,
    writer: Vec<WriterLayer>,
    out: Linear,
    dropout: Dropout,
}

impl SpeakerNetConfig {
    pub fn init(&self, device: &Device) -> SpeakerNet {
        let h = self.hidden;
        let encoder = (0..self.encoder_layers)
            .map(|_| {
                EncoderLayerConfig::new(h, self.heads, 4 * h)
                    .with_dropout(self.dropout)
                    .with_layer_norm_eps(1e-5)
                    .with_activation(Activation::Relu)
                    .init(device)
            })
            .collect();
        SpeakerNet {
            step_in: LinearConfig::new(self.step_dim, h).init(device),
            step_norm: LayerNormConfig::new(h).init(device),
            step_pos: EmbeddingConfig::new(self.max_steps, h).init(device),
            encoder,
            word_emb: EmbeddingConfig::new(self.vocab, h).init(device),
            word_pos: EmbeddingConfig::new(self.max_words, h).init(device),
            word_norm: LayerNormConfig::new(h).init(device),
            writer: (0..self.decoder_layers)
                .map(|_| WriterLayer::new(h, self.heads, self.dropout, device))
                .collect(),
            out: LinearConfig::new(h, self.vocab).init(device),
            dropout: DropoutConfig::new(self.dropout).init(),
        }
    }
}

/// `[B, T]` positions `from..from + T` of every row.
fn positions(b: usize, t: usize, from: usize, device: &Device) -> Tensor<2, Int> {
    Tensor::<1, Int>::arange(from as i64..(from + t) as i64, device)
        .reshape([1, t])
        .repeat_dim(0, b)
}

/// `[1, 1, L, L]`: 0 where word `i` may see word `j <= i`, a large negative bias elsewhere.
fn causal_bias(l: usize, device: &Device) -> Tensor<4> {
    let v: Vec<f32> = (0..l * l)
        .map(|k| if k % l > k / l { MASK_BIAS } else { 0.0 })
        .collect();
    Tensor::from_data(TensorData::new(v, [1, 1, l, l]), device)
}

/// The path as each writer layer attends to it.
pub struct PathMemory {
    keys: Vec<KeyValues>,
    bias: Tensor<4>,
}

impl SpeakerNet {
    /// Steps `[B, T, F]` with their mask `[B, T]` -> the path's encoding `[B, T, H]`, with the
    /// keys and values every writer layer reads from it.
    pub fn encode(&self, steps: Tensor<3>, step_mask: Tensor<2, Bool>) -> PathMemory {
        let [b, t, _] = steps.dims();
        let device = steps.device();
        let x = self.step_in.forward(dropout(&self.dropout, steps));
        let x = self.step_norm.forward(x) + self.step_pos.forward(positions(b, t, 0, &device));
        let bias = key_mask_bias(step_mask);
        let mut x = dropout(&self.dropout, x);
        for layer in &self.encoder {
            x = layer.forward(x, Some(bias.clone())).0;
        }
        PathMemory {
            keys: self
                .writer
                .iter()
                .map(|w| w.path.key_values(x.clone()))
                .collect(),
            bias,
        }
    }

    /// Embedded words `[B, L, H]` at positions `from..`.
    fn embed(&self, words: Tensor<2, Int>, from: usize) -> Tensor<3> {
        let [b, l] = words.dims();
        let device = words.device();
        let x =
            self.word_emb.forward(words) + self.word_pos.forward(positions(b, l, from, &device));
        dropout(&self.dropout, self.word_norm.forward(x))
    }

    /// Words `[B, L]` (from `<bos>`) with their mask `[B, L]`, written for `memory` -> logits
    /// `[B, L, V]` of each next word; position `i` sees words `0..=i`.
    pub fn decode(
        &self,
        words: Tensor<2, Int>,
        word_mask: Tensor<2, Bool>,
        memory: &PathMemory,
    ) -> Tensor<3> {
        let l = words.dims()[1];
        let device = words.device();
        let own_bias = causal_bias(l, &device) + key_mask_bias(word_mask);
        let mut x = self.embed(words, 0);
        for (layer, path) in self.writer.iter().zip(&memory.keys) {
            let own = layer.own.key_values(x.clone());
            x = layer.forward(x, &own, Some(own_bias.clone()), path, memory.bias.clone());
        }
        self.out.forward(x)
    }

    /// Writes an instruction for each path: token ids after `<bos>`, up to and without
    /// `<eos>` (at most `max_len - 1` tokens), one word at a time with each layer's keys and
    /// values of the words so far kept. `temperature` 0 takes the likeliest word; above 0 it
    /// samples from the softened distribution with `uniform` draws in [0, 1) (one per word
    /// and row, so a seed makes it repeatable).
    pub fn write(
        &self,
        steps: Tensor<3>,
        step_mask: Tensor<2, Bool>,
        (bos, eos, max_len): (usize, usize, usize),
        temperature: f64,
        uniform: &mut dyn FnMut() -> f64,
    ) -> Vec<Vec<usize>> {
        let [b, _, _] = steps.dims();
        let device = steps.device();
        let memory = self.encode(steps, step_mask);
        let mut own: Vec<Option<KeyValues>> = vec![None; self.writer.len()];
        let mut ids = vec![vec![bos]; b];
        let mut done = vec![false; b];
        for pos in 0..max_len.saturating_sub(1) {
            let last: Vec<i64> = ids.iter().map(|w| *w.last().unwrap() as i64).collect();
            let word = Tensor::<2, Int>::from_data(TensorData::new(last, [b, 1]), &device);
            let mut x = self.embed(word, pos);
            for (k, (layer, path)) in self.writer.iter().zip(&memory.keys).enumerate() {
                let new = layer.own.key_values(x.clone());
                let kv = match own[k].take() {
                    Some(old) => KeyValues {
                        keys: Tensor::cat(vec![old.keys, new.keys], 2),
                        values: Tensor::cat(vec![old.values, new.values], 2),
                    },
                    None => new,
                };
                x = layer.forward(x, &kv, None, path, memory.bias.clone());
                own[k] = Some(kv);
            }
            let logits: Vec<f32> = self
                .out
                .forward(x)
                .into_data()
                .try_to_vec::<f32>()
                .expect("f32 logits");
            let v = logits.len() / b;
            for (r, row) in logits.chunks(v).enumerate() {
                let next = if done[r] {
                    eos
                } else {
                    pick(row, temperature, uniform())
                };
                done[r] |= next == eos;
                ids[r].push(next);
            }
            if done.iter().all(|&d| d) {
                break;
            }
        }
        ids.into_iter()
            .map(|w| w[1..].iter().copied().take_while(|&i| i != eos).collect())
            .collect()
    }
}

/// The next word from one row of logits: the argmax at temperature 0, else a draw (`u` in
/// [0, 1)) from `softmax(logits / temperature)`. Special tokens below `<eos>` (pad, bos)
/// are never written.
pub fn pick(logits: &[f32], temperature: f64, u: f64) -> usize {
    const FIRST_WRITABLE: usize = 2;
    let row = &logits[FIRST_WRITABLE..];
    if temperature <= 0.0 {
        let best =
            row.iter().enumerate().fold(
                (0, f32::NEG_INFINITY),
                |b, (i, &x)| if x > b.1 { (i, x) } else { b },
            );
        return FIRST_WRITABLE + best.0;
    }
    let m = row.iter().copied().fold(f32::NEG_INFINITY, f32::max) as f64;
    let w: Vec<f64> = row
        .iter()
        .map(|&x| ((x as f64 - m) / temperature).exp())
        .collect();
    let mut target = u * w.iter().sum::<f64>();
    for (i, x) in w.iter().enumerate() {
        if target < *x {
            return FIRST_WRITABLE + i;
        }
        target -= x;
    }
    FIRST_WRITABLE + w.len() - 1
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pick_takes_the_argmax_or_samples_by_weight() {
        // pad and bos are never written even when they score highest.
        let row = [9.0, 9.0, 0.0, 2.0, 1.0];
        assert_eq!(pick(&row, 0.0, 0.5), 3);
        // At temperature 1 the weights are e^0, e^2, e^1 (sum 11.107): u below 1/11.107
        // gives index 2, just above it index 3, at the top index 4.
        assert_eq!(pick(&row, 1.0, 0.05), 2);
        assert_eq!(pick(&row, 1.0, 0.10), 3);
        assert_eq!(pick(&row, 1.0, 0.99), 4);
    }

    #[test]
    fn shapes_causality_and_cached_writing() {
        let device = Device::default();
        device.seed(0);
        let net = SpeakerNetConfig::new(6, 10)
            .with_hidden(16)
            .with_heads(2)
            .with_encoder_layers(1)
            .with_decoder_layers(2)
            .with_dropout(0.0)
            .init(&device);
        let steps = Tensor::<3>::random([2, 3, 6], burn::tensor::Distribution::Default, &device);
        let step_mask = Tensor::<2, Bool>::from_data(
            TensorData::new(vec![true, true, false, true, true, true], [2, 3]),
            &device,
        );
        let memory = net.encode(steps.clone(), step_mask.clone());
        let ids = |v: Vec<i64>| Tensor::<2, Int>::from_data(TensorData::new(v, [2, 4]), &device);
        let all = Tensor::<2, Bool>::from_data(TensorData::new(vec![true; 8], [2, 4]), &device);
        let a = net.decode(ids(vec![1, 4, 5, 6, 1, 7, 8, 9]), all.clone(), &memory);
        let b = net.decode(ids(vec![1, 4, 9, 9, 1, 7, 3, 3]), all, &memory);
        assert_eq!(a.dims(), [2, 4, 10]);
        let rows = |t: Tensor<3>, r: std::ops::Range<usize>| {
            t.slice([0..1, r, 0..10])
                .into_data()
                .try_to_vec::<f32>()
                .unwrap()
        };
        // Positions 0 and 1 of row 0 see the same words in both, so the same logits.
        let (ha, hb) = (rows(a.clone(), 0..2), rows(b.clone(), 0..2));
        assert!(ha.iter().zip(&hb).all(|(x, y)| (x - y).abs() < 1e-5));
        assert!(rows(a, 2..3)
            .iter()
            .zip(&rows(b, 2..3))
            .any(|(x, y)| (x - y).abs() > 1e-4));
        // Writing word by word with kept keys equals decoding the written words at once.
        let mut u = || 0.5;
        let written = net.write(steps, step_mask, (1, 2, 6), 0.0, &mut u);
        assert_eq!(written.len(), 2);
        for (r, w) in written.iter().enumerate() {
            assert!(w.len() <= 5 && !w.contains(&2));
            let mut input = vec![1i64];
            input.extend(w.iter().map(|&i| i as i64));
            let l = input.len();
            let words = Tensor::<2, Int>::from_data(TensorData::new(input, [1, l]), &device);
            let mask =
                Tensor::<2, Bool>::from_data(TensorData::new(vec![true; l], [1, l]), &device);
            let mem = PathMemory {
                keys: memory
                    .keys
                    .iter()
                    .map(|kv| KeyValues {
                        keys: kv.keys.clone().narrow(0, r, 1),
                        values: kv.values.clone().narrow(0, r, 1),
                    })
                    .collect(),
                bias: memory.bias.clone().narrow(0, r, 1),
            };
            let logits = net.decode(words, mask, &mem);
            let data = logits.into_data().try_to_vec::<f32>().unwrap();
            for (k, &id) in w.iter().enumerate() {
                assert_eq!(
                    pick(&data[k * 10..(k + 1) * 10], 0.0, 0.0),
                    id,
                    "row {r} word {k}"
                );
            }
        }
    }
}
