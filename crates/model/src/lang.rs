//! The language encoder (Sec. 3.2): BERT — word + position + token-type embeddings,
//! LayerNorm, `n_l` post-LN encoder layers. Loads pretrained Hugging Face BERT weights
//! (all-MiniLM-L6-v2: 6 layers, hidden 384, 12 heads) by name.

use crate::attention::key_mask_bias;
use crate::error::ModelError;
use crate::layer::{Activation, EncoderLayer, EncoderLayerConfig};
use burn::module::Module;
use burn::nn::{Dropout, DropoutConfig, Embedding, EmbeddingConfig, LayerNorm, LayerNormConfig};
use burn::prelude::*;
use burn::store::{KeyRemapper, PyTorchToBurnAdapter, SafetensorsStore};
use burn::tensor::Bool;
use std::path::Path;

#[derive(Config, Debug, PartialEq)]
pub struct BertConfig {
    #[config(default = 30522)]
    pub vocab_size: usize,
    #[config(default = 384)]
    pub hidden: usize,
    #[config(default = 6)]
    pub layers: usize,
    #[config(default = 12)]
    pub heads: usize,
    #[config(default = 1536)]
    pub intermediate: usize,
    #[config(default = 512)]
    pub max_position: usize,
    #[config(default = 2)]
    pub type_vocab: usize,
    #[config(default = 1e-12)]
    pub layer_norm_eps: f64,
    #[config(default = 0.1)]
    pub dropout: f64,
    /// Feed-forward non-linearity; `None` = GELU (BERT's `hidden_act`; an `Option` so
    /// weights files written before the field existed still load).
    #[config(default = "None")]
    pub activation: Option<Activation>,
}

/// Upper bounds on what a config file may ask [`BertConfig::init`] and
/// [`crate::agent::AgentConfig::init`] to build: far above any real model, low enough that a
/// corrupt file cannot make `init` loop for ever or overflow a capacity.
pub const MAX_WIDTH: usize = 1 << 16;
pub const MAX_LAYERS: usize = 256;
pub const MAX_ROWS: usize = 1 << 24;

/// Our field names -> Hugging Face's `config.json` keys.
const HF_KEYS: &[(&str, &str)] = &[
    ("vocab_size", "vocab_size"),
    ("hidden", "hidden_size"),
    ("layers", "num_hidden_layers"),
    ("heads", "num_attention_heads"),
    ("intermediate", "intermediate_size"),
    ("max_position", "max_position_embeddings"),
    ("type_vocab", "type_vocab_size"),
    ("layer_norm_eps", "layer_norm_eps"),
    ("dropout", "hidden_dropout_prob"),
];

/// `name` lies in `1..=max`.
pub(crate) fn in_range(name: &str, x: usize, max: usize) -> Result<(), String> {
    if (1..=max).contains(&x) {
        Ok(())
    } else {
        Err(format!("{name} = {x} must lie in 1..={max}"))
    }
}

/// A dropout probability burn accepts: finite, in `[0, 1)`.
pub(crate) fn check_dropout(name: &str, p: f64) -> Result<(), String> {
    if p.is_finite() && (0.0..1.0).contains(&p) {
        Ok(())
    } else {
        Err(format!("{name} = {p} must lie in [0, 1)"))
    }
}

impl BertConfig {
    /// Sizes `init` can build (read from files, so checked before use): every width and
    /// count positive and bounded, `hidden` a multiple of `heads`.
    pub fn validate(&self) -> Result<(), String> {
        in_range("hidden", self.hidden, MAX_WIDTH)?;
        in_range("heads", self.heads, self.hidden)?;
        if !self.hidden.is_multiple_of(self.heads) {
            return Err(format!(
                "hidden = {} is not a multiple of heads = {}",
                self.hidden, self.heads
            ));
        }
        in_range("intermediate", self.intermediate, 4 * MAX_WIDTH)?;
        in_range("vocab_size", self.vocab_size, MAX_ROWS)?;
        in_range("max_position", self.max_position, MAX_ROWS)?;
        in_range("type_vocab", self.type_vocab, MAX_ROWS)?;
        if self.layers > MAX_LAYERS {
            return Err(format!("layers = {} is above {MAX_LAYERS}", self.layers));
        }
        if !(self.layer_norm_eps.is_finite() && self.layer_norm_eps >= 0.0) {
            return Err(format!(
                "layer_norm_eps = {} must be >= 0",
                self.layer_norm_eps
            ));
        }
        check_dropout("dropout", self.dropout)
    }

    /// Reads a Hugging Face `config.json` of a BERT model.
    pub fn from_hf_json(path: &Path) -> crate::Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::io(path, e))?;
        let v: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| ModelError::Invalid(format!("{}: {e}", path.display())))?;
        let get = |k: &str| {
            v[k].as_u64().map(|x| x as usize).ok_or_else(|| {
                ModelError::Invalid(format!(
                    "{}: field `{k}` is missing or not a number",
                    path.display()
                ))
            })
        };
        let activation = match v["hidden_act"].as_str().unwrap_or("gelu") {
            "gelu" => None,
            "relu" => Some(Activation::Relu),
            other => {
                return Err(ModelError::Invalid(format!(
                    "{}: field `hidden_act` is {other:?}; supported: \"gelu\", \"relu\"",
                    path.display()
                )))
            }
        };
        let c = BertConfig {
            vocab_size: get("vocab_size")?,
            hidden: get("hidden_size")?,
            layers: get("num_hidden_layers")?,
            heads: get("num_attention_heads")?,
            intermediate: get("intermediate_size")?,
            max_position: get("max_position_embeddings")?,
            type_vocab: get("type_vocab_size")?,
            layer_norm_eps: v["layer_norm_eps"].as_f64().unwrap_or(1e-12),
            dropout: v["hidden_dropout_prob"].as_f64().unwrap_or(0.1),
            activation,
        };
        c.validate().map_err(|e| {
            // Name the key as the file spells it.
            let e = HF_KEYS
                .iter()
                .find(|(ours, _)| e.starts_with(&format!("{ours} ")))
                .map_or(e.clone(), |(ours, hf)| e.replacen(ours, hf, 1));
            ModelError::Invalid(format!("{}: {e}", path.display()))
        })?;
        Ok(c)
    }

    pub fn init(&self, device: &Device) -> BertEncoder {
        let layer = EncoderLayerConfig::new(self.hidden, self.heads, self.intermediate)
            .with_dropout(self.dropout)
            .with_layer_norm_eps(self.layer_norm_eps)
            .with_activation(self.activation.unwrap_or_default());
        BertEncoder {
            word: EmbeddingConfig::new(self.vocab_size, self.hidden).init(device),
            position: EmbeddingConfig::new(self.max_position, self.hidden).init(device),
            token_type: EmbeddingConfig::new(self.type_vocab, self.hidden).init(device),
            norm: LayerNormConfig::new(self.hidden)
                .with_epsilon(self.layer_norm_eps)
                .init(device),
            layers: (0..self.layers).map(|_| layer.init(device)).collect(),
            dropout: DropoutConfig::new(self.dropout).init(),
        }
    }
}

#[derive(Module, Debug)]
pub struct BertEncoder {
    pub word: Embedding,
    pub position: Embedding,
    pub token_type: Embedding,
    pub norm: LayerNorm,
    pub layers: Vec<EncoderLayer>,
    pub dropout: Dropout,
}

/// Hugging Face BERT names -> ours (applied with PyTorch's Linear / LayerNorm conventions).
const HF_NAMES: &[(&str, &str)] = &[
    (r"^(bert\.)?embeddings\.word_embeddings\.", "word."),
    (r"^(bert\.)?embeddings\.position_embeddings\.", "position."),
    (
        r"^(bert\.)?embeddings\.token_type_embeddings\.",
        "token_type.",
    ),
    (r"^(bert\.)?embeddings\.LayerNorm\.", "norm."),
    (
        r"^(bert\.)?encoder\.layer\.(\d+)\.attention\.self\.(query|key|value)\.",
        "layers.$2.attn.$3.",
    ),
    (
        r"^(bert\.)?encoder\.layer\.(\d+)\.attention\.output\.dense\.",
        "layers.$2.attn.output.",
    ),
    (
        r"^(bert\.)?encoder\.layer\.(\d+)\.attention\.output\.LayerNorm\.",
        "layers.$2.attn_norm.",
    ),
    (
        r"^(bert\.)?encoder\.layer\.(\d+)\.intermediate\.dense\.",
        "layers.$2.ffn_in.",
    ),
    (
        r"^(bert\.)?encoder\.layer\.(\d+)\.output\.dense\.",
        "layers.$2.ffn_out.",
    ),
    (
        r"^(bert\.)?encoder\.layer\.(\d+)\.output\.LayerNorm\.",
        "layers.$2.ffn_norm.",
    ),
];

/// Tensors of a BERT checkpoint the encoder does not use.
fn ignorable(name: &str) -> bool {
    name.contains("pooler.") || name.ends_with("position_ids") || name.starts_with("cls.")
}

impl BertEncoder {
    /// `ids`: `[B, L]` token ids; `mask`: `[B, L]`, true for real tokens. Returns `[B, L, D]`.
    /// Padding positions get zero attention from every token.
    pub fn forward(&self, ids: Tensor<2, Int>, mask: Tensor<2, Bool>) -> Tensor<3> {
        let x = self.forward_lower(ids, mask.clone(), 0);
        self.forward_upper(x, mask, 0)
    }

    /// The embeddings and every layer but the top `top`: `[B, L]` -> `[B, L, D]`. With
    /// [`BertEncoder::forward_upper`] this is [`BertEncoder::forward`], split where a frozen
    /// encoder's fixed part ends and its trained top layers begin.
    pub fn forward_lower(
        &self,
        ids: Tensor<2, Int>,
        mask: Tensor<2, Bool>,
        top: usize,
    ) -> Tensor<3> {
        let l = ids.dims()[1];
        let d = self.norm.gamma.dims()[0];
        let pos = self
            .position
            .weight
            .val()
            .narrow(0, 0, l)
            .reshape([1, l, d]);
        let typ = self
            .token_type
            .weight
            .val()
            .narrow(0, 0, 1)
            .reshape([1, 1, d]);
        let mut x = self.norm.forward(self.word.forward(ids) + pos + typ);
        x = crate::dropout::dropout(&self.dropout, x);
        self.run_layers(x, mask, 0..self.top_range(top).start)
    }

    /// The top `top` layers over [`BertEncoder::forward_lower`]'s output: `[B, L, D]`.
    pub fn forward_upper(&self, x: Tensor<3>, mask: Tensor<2, Bool>, top: usize) -> Tensor<3> {
        self.run_layers(x, mask, self.top_range(top))
    }

    /// This encoder with every weight fixed but the top `top` layers' (none fixed: `top` at
    /// least the layer count). The fixed part then runs without a tape.
    pub fn freeze_below(mut self, top: usize) -> Self {
        let split = self.top_range(top).start;
        self.word = self.word.no_grad();
        self.position = self.position.no_grad();
        self.token_type = self.token_type.no_grad();
        self.norm = self.norm.no_grad();
        self.layers = self
            .layers
            .into_iter()
            .enumerate()
            .map(|(i, l)| if i < split { l.no_grad() } else { l })
            .collect();
        self
    }

    /// Indices of the top `top` layers (all of them when `top` is at least the layer count).
    pub fn top_range(&self, top: usize) -> std::ops::Range<usize> {
        self.layers.len().saturating_sub(top)..self.layers.len()
    }

    fn run_layers(
        &self,
        mut x: Tensor<3>,
        mask: Tensor<2, Bool>,
        range: std::ops::Range<usize>,
    ) -> Tensor<3> {
        if range.is_empty() {
            return x;
        }
        let bias = key_mask_bias(mask);
        for layer in &self.layers[range] {
            x = layer.forward(x, Some(bias.clone())).0;
        }
        x
    }

    /// Mean of the real tokens' embeddings (sentence-transformers' pooling): `[B, D]`.
    pub fn mean_pool(x: Tensor<3>, mask: Tensor<2, Bool>) -> Tensor<2> {
        let [b, l, _] = x.dims();
        let m = mask.float().reshape([b, l, 1]);
        let sum = (x * m.clone()).sum_dim(1).squeeze_dim(1);
        sum / m.sum_dim(1).squeeze_dim(1).clamp_min(1e-9)
    }

    /// Loads Hugging Face BERT weights (`model.safetensors`) by name, transposing Linear
    /// weights. Fails, listing them, on missing or unexpected tensors and shape or dtype
    /// mismatches; the pooler and `position_ids` are ignored.
    pub fn load_hf_safetensors(&mut self, path: &Path) -> crate::Result<()> {
        let remap = KeyRemapper::from_patterns(HF_NAMES.to_vec())
            .map_err(|e| ModelError::Invalid(format!("name patterns: {e}")))?;
        let mut store = SafetensorsStore::from_file(path)
            .with_from_adapter(PyTorchToBurnAdapter)
            .remap(remap)
            .allow_partial(true)
            .validate(true);
        crate::io::load_store(self, path, &mut store, ignorable, |_| false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DeviceKind;

    fn encoder(device: &Device) -> BertEncoder {
        BertConfig::new()
            .with_vocab_size(20)
            .with_hidden(16)
            .with_layers(3)
            .with_heads(2)
            .with_intermediate(32)
            .with_max_position(16)
            .with_dropout(0.0)
            .init(device)
    }

    fn input(device: &Device) -> (Tensor<2, Int>, Tensor<2, Bool>) {
        let ids = Tensor::<2, Int>::from_data(
            TensorData::new(vec![1i64, 4, 7, 2, 1, 9, 2, 0], [2, 4]),
            device,
        );
        let mask = Tensor::<2, Bool>::from_data(
            TensorData::new(
                vec![true, true, true, true, true, true, true, false],
                [2, 4],
            ),
            device,
        );
        (ids, mask)
    }

    #[test]
    fn the_lower_and_upper_parts_compose_to_the_whole_encoder() {
        let dev = DeviceKind::Ndarray.device(false);
        let enc = encoder(&dev);
        let (ids, mask) = input(&dev);
        let whole = enc.forward(ids.clone(), mask.clone());
        for top in 0..=4 {
            let lower = enc.forward_lower(ids.clone(), mask.clone(), top);
            let split = enc.forward_upper(lower, mask.clone(), top);
            assert_eq!(split.into_data(), whole.clone().into_data(), "top {top}");
        }
    }

    #[test]
    fn freezing_below_the_top_layers_leaves_only_those_trainable() {
        let dev = DeviceKind::Ndarray.device(true);
        let enc = encoder(&dev).freeze_below(1);
        let (ids, mask) = input(&dev);
        let out = enc.forward(ids, mask);
        let grads = out.sum().backward();
        let top = &enc.layers[2].ffn_out.weight;
        assert!(top.is_require_grad() && top.grad(&grads).is_some());
        for w in [&enc.layers[0].ffn_out.weight, &enc.layers[1].ffn_out.weight] {
            assert!(!w.is_require_grad() && w.grad(&grads).is_none());
        }
        assert!(enc.word.weight.grad(&grads).is_none());
    }
}
