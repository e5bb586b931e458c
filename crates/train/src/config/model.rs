//! The `model` section: the language encoder and the map layers' shape.

use me_model::layer::Activation;
use me_model::DeviceKind;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// The language encoder (`model.size`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelSize {
    /// A small encoder trained from scratch with `model.tokenizer` (the synthetic demo).
    #[default]
    Small,
    /// The pretrained MiniLM-L6 from `model.pretrained`.
    Minilm,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    pub device: DeviceKind,
    pub size: ModelSize,
    /// Folder with `model.safetensors`, `config.json` and `tokenizer.json` (size `minilm`).
    pub pretrained: Option<PathBuf>,
    /// `tokenizer.json` (size `small`).
    pub tokenizer: PathBuf,
    /// Size `small` only: width, attention heads and layers of the language encoder (the map
    /// layers share width and heads; MiniLM fixes them at 384 / 12 / 6).
    pub hidden: usize,
    pub heads: usize,
    pub lang_layers: usize,
    /// Cross-modal layers `n_x` and panorama layers `n_pano`.
    pub cross_layers: usize,
    pub pano_layers: usize,
    pub max_words: usize,
    /// Dropout of the layers trained from scratch (the `small` language encoder's too; MiniLM
    /// keeps its own `hidden_dropout_prob`, and a frozen encoder runs without any).
    pub dropout: f64,
    /// Keep the language encoder's weights fixed (the pretrained MiniLM): much cheaper
    /// backward and optimiser steps.
    pub freeze_language: bool,
    /// With `freeze_language`: the language encoder's top layers that learn all the same
    /// (0 = none). The fixed rest is encoded once per instruction and cached; the top layers
    /// run on every batch and are exported with the agent (MiniLM-L6: about 1.8M weights,
    /// 7 MB, a layer).
    pub tune_language_layers: usize,
    /// Width and heads of the map layers (panorama encoder, node tokens, cross-modal layers,
    /// heads), set together; 0 = the language encoder's (384 / 12 for MiniLM). A narrower map
    /// adds a learnt word projection and makes every navigation step several times cheaper.
    pub map_hidden: usize,
    pub map_heads: usize,
    /// Feed-forward non-linearity of the layers trained from scratch (map layers, and the
    /// `small` language encoder): `gelu` (BERT's) or `relu` (far cheaper on CPU). MiniLM keeps
    /// its own GELU.
    pub activation: Activation,
    /// A LayerNorm on the projected view features before the angle and navigability terms
    /// join them (as DUET's `img_layer_norm`): the sparse object histograms then enter each
    /// view token at the scale of the other terms instead of a few per cent of it.
    pub view_norm: bool,
    /// Cross-modal layers of DUET's fine-scale branch over the current panorama, whose scores
    /// of stopping and of the nodes next to the agent are fused with the map's
    /// (`me_model::local`); 0 = the paper's map transformer alone. New in an agent started from
    /// one without it (`train.init`), where it starts at 5% of the scores.
    pub local_layers: usize,
    /// With `local_layers`: the fusion's initial weight of the map's scores, in (0, 1)
    /// (default 0.95; the branch's share starts at one minus it).
    pub local_map_weight: f64,
}

impl Default for ModelConfig {
    fn default() -> Self {
        ModelConfig {
            device: DeviceKind::Ndarray,
            size: ModelSize::Small,
            pretrained: None,
            tokenizer: PathBuf::from("configs/synth_tokenizer.json"),
            hidden: 128,
            heads: 4,
            lang_layers: 2,
            cross_layers: 4,
            pano_layers: 2,
            max_words: 80,
            dropout: 0.1,
            freeze_language: false,
            tune_language_layers: 0,
            map_hidden: 0,
            map_heads: 0,
            activation: Activation::Gelu,
            view_norm: false,
            local_layers: 0,
            local_map_weight: me_model::local::INITIAL_MAP_WEIGHT,
        }
    }
}
