//! The whole network of one navigation step (Sec. 3.2): language encoder, panorama encoder,
//! node tokens, `n_x` cross-modal layers and the heads.

use crate::cross::{CrossModalConfig, CrossModalLayer, WordContext};
use crate::heads::{ExplorationHead, FfnConfig, GroundingConfig, GroundingHead, ScalarHead};
use crate::lang::{BertConfig, BertEncoder};
use crate::language_cache::LanguageCache;
use crate::layer::Activation;
use crate::local::{LocalBranch, LocalBranchConfig, LocalInput, LocalWords};
use crate::node::{NodeEmbedding, NodeEmbeddingConfig};
use crate::pano::{PanoEncoder, PanoEncoderConfig};
use burn::module::Module;
use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::Bool;

/// The agent's architecture. Serialised into every exported weights file.
#[derive(Config, Debug, PartialEq)]
pub struct AgentConfig {
    pub lang: BertConfig,
    /// Width `F` of the per-view features (80 for `objects`).
    #[config(default = 80)]
    pub view_dim: usize,
    /// Panorama encoder layers `n_pano`.
    #[config(default = 2)]
    pub pano_layers: usize,
    /// Cross-modal layers `n_x`.
    #[config(default = 4)]
    pub cross_layers: usize,
    #[config(default = 32)]
    pub max_steps: usize,
    /// LXMERT's two-way layers: words also attend to nodes (all layers but the last).
    #[config(default = false)]
    pub bidirectional: bool,
    #[config(default = 0.1)]
    pub dropout: f64,
    /// Width and heads of the map layers (panorama, nodes, cross-modal, heads); `None` = the
    /// language encoder's. A narrower map than MiniLM's 384 adds a word projection and cuts
    /// the cost of every step (the 80-wide `objects` features need far less than 384).
    #[config(default = "None")]
    pub map_hidden: Option<usize>,
    #[config(default = "None")]
    pub map_heads: Option<usize>,
    /// Feed-forward non-linearity of the map layers (panorama and cross-modal); `None` = GELU
    /// (an `Option` so weights files written before the field existed still load).
    #[config(default = "None")]
    pub activation: Option<Activation>,
    /// Width `E` of the object-name embeddings the grounding head reads (`None`: categories
    /// and geometry only).
    #[config(default = "None")]
    pub object_name_dim: Option<usize>,
    /// Width `M` of the per-object instruction match the grounding head reads (`None`: none).
    #[config(default = "None")]
    pub object_match_dim: Option<usize>,
    /// LayerNorm on the projected view features ([`PanoEncoderConfig::view_norm`]); `None` =
    /// off (an `Option` so weights files written before the field existed still load).
    #[config(default = "None")]
    pub view_norm: Option<bool>,
    /// Cross-modal layers of DUET's fine-scale branch over the current panorama
    /// ([`crate::local`]); `None` or 0 = the paper's map transformer alone.
    #[config(default = "None")]
    pub local_layers: Option<usize>,
    /// The fine-scale fusion's initial weight of the map's scores (`None`: 0.95); read at
    /// initialisation only, the weights then hold it.
    #[config(default = "None")]
    pub local_map_weight: Option<f64>,
}

impl AgentConfig {
    /// MiniLM-L6 language encoder (hidden 384, 12 heads) and the default map layers.
    pub fn minilm() -> Self {
        AgentConfig::new(BertConfig::new())
    }

    /// A small from-scratch model for the synthetic demo.
    pub fn small(vocab_size: usize) -> Self {
        AgentConfig::new(
            BertConfig::new()
                .with_vocab_size(vocab_size)
                .with_hidden(128)
                .with_layers(2)
                .with_heads(4)
                .with_intermediate(512)
                .with_max_position(128),
        )
        .with_pano_layers(1)
        .with_cross_layers(2)
    }

    /// Width `D` of the map layers (and of [`Agent::encode_language`]'s output).
    pub fn hidden(&self) -> usize {
        self.map_hidden.unwrap_or(self.lang.hidden)
    }

    pub fn heads(&self) -> usize {
        self.map_heads.unwrap_or(self.lang.heads)
    }

    /// Sizes `init` can build (the config is read from weights files and `agent.json`, so
    /// it is checked before use); the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        use crate::lang::{check_dropout, in_range, MAX_LAYERS, MAX_ROWS, MAX_WIDTH};
        self.lang.validate().map_err(|e| format!("lang.{e}"))?;
        let (d, heads) = (self.hidden(), self.heads());
        in_range("map_hidden", d, MAX_WIDTH)?;
        in_range("map_heads", heads, d)?;
        if !d.is_multiple_of(heads) {
            return Err(format!(
                "map_hidden = {d} is not a multiple of map_heads = {heads}"
            ));
        }
        in_range("view_dim", self.view_dim, MAX_WIDTH)?;
        in_range("max_steps", self.max_steps, MAX_ROWS)?;
        if let Some(e) = self.object_name_dim {
            in_range("object_name_dim", e, MAX_WIDTH)?;
        }
        if let Some(m) = self.object_match_dim {
            in_range("object_match_dim", m, MAX_WIDTH)?;
        }
        for (name, n) in [
            ("pano_layers", self.pano_layers),
            ("cross_layers", self.cross_layers),
            ("local_layers", self.local_layers.unwrap_or(0)),
        ] {
            if n > MAX_LAYERS {
                return Err(format!("{name} = {n} is above {MAX_LAYERS}"));
            }
        }
        if let Some(w) = self.local_map_weight {
            if !(w > 0.0 && w < 1.0) {
                return Err(format!("local_map_weight = {w} must lie in (0, 1)"));
            }
        }
        check_dropout("dropout", self.dropout)
    }

    pub fn init(&self, device: &Device) -> Agent {
        let d = self.hidden();
        let heads = self.heads();
        let ffn = FfnConfig::new(d);
        let activation = self.activation.unwrap_or_default();
        Agent {
            lang: self.lang.init(device),
            word_proj: (d != self.lang.hidden)
                .then(|| LinearConfig::new(self.lang.hidden, d).init(device)),
            pano: PanoEncoderConfig::new(self.view_dim, d)
                .with_layers(self.pano_layers)
                .with_heads(heads)
                .with_dropout(self.dropout)
                .with_activation(activation)
                .with_view_norm(self.view_norm.unwrap_or(false))
                .init(device),
            nodes: NodeEmbeddingConfig::new(d)
                .with_max_steps(self.max_steps)
                .init(device),
            // The last layer's word states would be unused: no word->node attention there.
            cross: (0..self.cross_layers)
                .map(|i| {
                    CrossModalConfig::new(d)
                        .with_heads(heads)
                        .with_dropout(self.dropout)
                        .with_bidirectional(self.bidirectional && i + 1 < self.cross_layers)
                        .with_activation(activation)
                        .init(device)
                })
                .collect(),
            explore: ExplorationHead {
                ffn: ffn.init(device),
            },
            mode: ScalarHead {
                ffn: ffn.init(device),
            },
            progress: ScalarHead {
                ffn: ffn.init(device),
            },
            critic: ScalarHead {
                ffn: ffn.init(device),
            },
            grounding: GroundingConfig::new(d)
                .with_name_dim(self.object_name_dim)
                .with_match_dim(self.object_match_dim)
                .init(device),
            local: self.local_layers.filter(|&n| n > 0).map(|n| {
                LocalBranchConfig::new(d)
                    .with_heads(heads)
                    .with_layers(n)
                    .with_dropout(self.dropout)
                    .with_activation(activation)
                    .with_map_weight(
                        self.local_map_weight
                            .unwrap_or(crate::local::INITIAL_MAP_WEIGHT),
                    )
                    .init(device)
            }),
        }
    }
}

#[derive(Module, Debug)]
pub struct Agent {
    pub lang: BertEncoder,
    /// Language width -> map width, when they differ.
    pub word_proj: Option<Linear>,
    pub pano: PanoEncoder,
    pub nodes: NodeEmbedding,
    pub cross: Vec<CrossModalLayer>,
    pub explore: ExplorationHead,
    pub mode: ScalarHead,
    pub progress: ScalarHead,
    pub critic: ScalarHead,
    pub grounding: GroundingHead,
    /// DUET's fine-scale branch, fused into the exploration logits (with
    /// [`AgentConfig::local_layers`]).
    pub local: Option<LocalBranch>,
}

/// The current node's object tokens (REVERIE / SOON).
#[derive(Clone)]
pub struct ObjectTokens {
    /// `[B, O]` mpcat40 indices.
    pub categories: Tensor<2, Int>,
    /// `[B, O, 7]`
    pub geometry: Tensor<3>,
    /// `[B, O]`
    pub mask: Tensor<2, Bool>,
    /// `[B, O, E]` object-name embeddings (with [`AgentConfig::object_name_dim`]).
    pub names: Option<Tensor<3>>,
    /// `[B, O, M]` per-object instruction match (with [`AgentConfig::object_match_dim`]).
    pub matches: Option<Tensor<3>>,
}

/// One navigation step's inputs; the language is encoded once per episode.
pub struct StepInput {
    /// `[B, L, D]` from [`Agent::encode_language`].
    pub words: Tensor<3>,
    /// `[B, L]`
    pub word_mask: Tensor<2, Bool>,
    pub map: MapInput,
}

/// The map side of a step: node tokens, masks and distances (the language is in a
/// [`LanguageCache`]).
#[derive(Clone)]
pub struct MapInput {
    /// `[B, N, D]`: node visual embeddings (row 0 = stop slot, ignored).
    pub node_visual: Tensor<3>,
    /// `[B, N, 7]`
    pub node_location: Tensor<3>,
    /// `[B, N]`
    pub node_steps: Tensor<2, Int>,
    /// `[B, N]`: real tokens (stop + map nodes), false for padding.
    pub node_mask: Tensor<2, Bool>,
    /// `[B, N]`: tokens the exploration policy may choose (stop + unvisited observed nodes).
    pub allowed: Tensor<2, Bool>,
    /// `[B, N, N]`: pairwise map distances (metres).
    pub distances: Tensor<3>,
    /// `[B, N]`: one-hot of the current node (for object grounding).
    pub current: Tensor<2>,
    pub objects: Option<ObjectTokens>,
    /// The current panorama for the fine-scale branch (required when the agent has one).
    pub local: Option<LocalInput>,
}

pub struct StepOutput {
    /// `[B, N]` masked exploration logits.
    pub logits: Tensor<2>,
    /// `[B]` `S_mode`; `P_explore = 1 - S_mode`.
    pub s_mode: Tensor<1>,
    /// `[B]` progress estimate.
    pub progress: Tensor<1>,
    /// `[B]` critic value.
    pub value: Tensor<1>,
    /// `[B, O]` masked object logits, with object tokens.
    pub object_logits: Option<Tensor<2>>,
    /// Per layer, node->word attention `[B, h, N, L]`.
    pub cross_attn: Vec<Tensor<4>>,
    /// `[B, N, D]` final node states `H_t`.
    pub states: Tensor<3>,
}

impl StepOutput {
    pub fn p_explore(&self) -> Tensor<1> {
        self.s_mode.clone().neg().add_scalar(1.0)
    }
}

impl Agent {
    /// `ids`, `mask`: `[B, L]` -> words `[B, L, D]` (map width).
    pub fn encode_language(&self, ids: Tensor<2, Int>, mask: Tensor<2, Bool>) -> Tensor<3> {
        self.project_words(self.lang.forward(ids, mask))
    }

    /// `[B, L, D_lang]` -> `[B, L, D]`: identity unless the map is narrower.
    pub fn project_words(&self, words: Tensor<3>) -> Tensor<3> {
        match &self.word_proj {
            Some(p) => p.forward(words),
            None => words,
        }
    }

    /// `[B, 36, F]`, `[B, 36, 4]`, `[B, 36]` -> per-view embeddings `[B, 36, D]`.
    pub fn encode_panorama(
        &self,
        views: Tensor<3>,
        angles: Tensor<3>,
        nav: Tensor<2, Int>,
    ) -> Tensor<3> {
        self.pano.forward(views, angles, nav)
    }

    /// One step (Sec. 3.2, Fig. 4) with the language prepared on the spot.
    pub fn step(&self, x: StepInput) -> StepOutput {
        let lang = self.prepare_language(x.words, x.word_mask);
        self.step_map(&lang, x.map)
    }

    /// One step over `lang` (one row per row of `x`): node tokens, `n_x` cross-modal layers
    /// and the heads.
    pub fn step_map(&self, lang: &LanguageCache, x: MapInput) -> StepOutput {
        let mut h = self
            .nodes
            .forward(x.node_visual, x.node_location, x.node_steps);
        let mut words = lang.words.clone();
        let mut cross_attn = Vec::with_capacity(self.cross.len());
        for (layer, cached) in self.cross.iter().zip(&lang.keys) {
            let ctx = WordContext {
                words,
                bias: lang.bias.clone(),
                cached: cached.as_ref(),
            };
            let o = layer.forward_with(h, ctx, x.node_mask.clone(), x.distances.clone());
            h = o.nodes;
            words = o.words;
            cross_attn.push(o.cross_attn);
        }
        let object_logits = x.objects.map(|o| {
            let [b, n, d] = h.dims();
            let state = (h.clone() * x.current.clone().reshape([b, n, 1]))
                .sum_dim(1)
                .reshape([b, d]);
            self.grounding
                .forward(state, o.categories, o.geometry, o.names, o.matches, o.mask)
        });
        let logits = match (&self.local, x.local) {
            (Some(branch), Some(local)) => branch.forward(
                local,
                LocalWords {
                    words: lang.words.clone(),
                    bias: lang.bias.clone(),
                    keys: &lang.local_keys,
                },
                self.explore.raw(h.clone()),
                h.clone(),
                x.allowed,
            ),
            (Some(_), None) => panic!("an agent with the fine-scale branch needs MapInput::local"),
            (None, _) => self.explore.forward(h.clone(), x.allowed),
        };
        StepOutput {
            logits,
            s_mode: self.mode.forward(h.clone()),
            progress: self.progress.forward(h.clone()),
            value: self.critic.forward_raw(h.clone()),
            object_logits,
            cross_attn,
            states: h,
        }
    }
}
