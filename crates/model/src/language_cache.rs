//! The instruction's words as every step of an episode reads them (Sec. 3.2): encoded once,
//! with each cross-modal layer's word keys and values computed once per episode instead of
//! at every step.

use crate::agent::Agent;
use crate::attention::{key_mask_bias, KeyValues};
use burn::prelude::*;
use burn::tensor::Bool;

/// The language of a batch prepared for the map layers: the word states, their mask and
/// each cross-modal layer's word keys and values. The words are constant over an episode, so
/// their keys and values are computed once per episode ([`Agent::prepare_language`]), not
/// at every step; a step's rows pick their episode's with [`LanguageCache::select`].
#[derive(Clone)]
pub struct LanguageCache {
    /// `[B, L, D]`
    pub words: Tensor<3>,
    /// `[B, L]`
    pub mask: Tensor<2, Bool>,
    /// `[B, 1, 1, L]` additive key mask.
    pub(crate) bias: Tensor<4>,
    /// Per cross-modal layer; `None` from the first layer whose words an earlier
    /// bidirectional layer has changed.
    pub(crate) keys: Vec<Option<KeyValues>>,
    /// Per layer of the fine-scale branch, which always reads the words as encoded.
    pub(crate) local_keys: Vec<KeyValues>,
}

impl LanguageCache {
    /// The episodes `rows` (repeats allowed), in that order: `[R, ...]`.
    pub fn select(&self, rows: Tensor<1, Int>) -> LanguageCache {
        LanguageCache {
            words: self.words.clone().select(0, rows.clone()),
            mask: self.mask.clone().select(0, rows.clone()),
            bias: self.bias.clone().select(0, rows.clone()),
            keys: self
                .keys
                .iter()
                .map(|k| k.as_ref().map(|k| k.select(rows.clone())))
                .collect(),
            local_keys: self
                .local_keys
                .iter()
                .map(|k| k.select(rows.clone()))
                .collect(),
        }
    }
}

impl Agent {
    /// Words `[B, L, D]` and their mask `[B, L]` -> the cache every step of the episodes reads.
    pub fn prepare_language(&self, words: Tensor<3>, mask: Tensor<2, Bool>) -> LanguageCache {
        let mut fixed = true;
        let keys = self
            .cross
            .iter()
            .map(|layer| {
                let k = fixed.then(|| layer.word_keys(words.clone()));
                fixed &= layer.lang_cross.is_none();
                k
            })
            .collect();
        let local_keys = self
            .local
            .as_ref()
            .map_or_else(Vec::new, |b| b.word_keys(words.clone()));
        LanguageCache {
            bias: key_mask_bias(mask.clone()),
            words,
            mask,
            keys,
            local_keys,
        }
    }
}
