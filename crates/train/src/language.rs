//! The instruction encodings of a batch, `[B, L, D]`. A language encoder that does not learn
//! (frozen MiniLM in training, any agent in evaluation) gives every instruction the same
//! output every time, so [`WordCache`] keeps each one after its first encoding: MiniLM runs
//! once per instruction per run instead of once per rollout. A frozen encoder runs in
//! evaluation mode, without a tape and without dropout, in training as in evaluation: the
//! words a trained agent learnt from are the words it is evaluated on. The cache is shared
//! by the data-parallel workers of an iteration (behind a lock). An encoder whose top layers
//! learn on top of a frozen rest caches the rest's output and runs the top layers per batch.

use crate::tensors::host;
use crate::threads::in_turn;
use burn::prelude::*;
use burn::tensor::{Bool, TensorData};
use me_model::tokenizer::TokenBatch;
use me_model::Agent;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::sync::Mutex;

/// Instructions per encoder call of [`WordCache::prefill`].
pub const PREFILL_CHUNK: usize = 32;

/// Encoder outputs `[len, D_lang]` by token ids; `None` = encode every batch afresh (a
/// language encoder that learns). With `top` > 0 it keeps the output below the encoder's
/// top `top` layers (`model.tune_language_layers`), which learn and run on every batch.
pub struct WordCache {
    cache: Option<Mutex<HashMap<Vec<u32>, Vec<f32>>>>,
    top: usize,
}

impl WordCache {
    /// No caching: the encoder's weights change between rollouts.
    pub fn off() -> Self {
        WordCache {
            cache: None,
            top: 0,
        }
    }

    /// Caching: the encoder's weights stay fixed while this cache lives.
    pub fn frozen() -> Self {
        Self::frozen_below(0)
    }

    /// Caching of the encoder's output below its top `top` layers: the rest of its weights
    /// stay fixed while this cache lives, and the top layers run on every batch (with
    /// their gradients, on a training device).
    pub fn frozen_below(top: usize) -> Self {
        WordCache {
            cache: Some(Mutex::new(HashMap::new())),
            top,
        }
    }

    /// The encoder's top layers run on every batch, not cached.
    pub fn top_layers(&self) -> usize {
        self.top
    }

    /// Whether encodings are kept (the encoder does not learn).
    pub fn caches(&self) -> bool {
        self.cache.is_some()
    }

    /// Instructions cached so far.
    pub fn len(&self) -> usize {
        self.cache.as_ref().map_or(0, |c| lock(c).len())
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Encodes every instruction of `tokens` not cached yet (no-op without a cache), up to
    /// [`PREFILL_CHUNK`] instructions of the same length per encoder call. Equal lengths need
    /// no padding and every row of the encoder is computed on its own (per-row matmuls,
    /// softmax and LayerNorm), so an encoding does not depend on which instructions shared
    /// its call (resumed runs see the same numbers); `eval` prefills a whole split at once.
    /// The encoder runs in evaluation mode on the inner backend (no dropout, no tape).
    pub fn prefill(&self, agent: &Agent, tokens: &[&[u32]], device: &Device) {
        self.prefill_on(agent, tokens, device, 1);
    }

    /// [`WordCache::prefill`] with the encoder calls spread over `workers` threads.
    pub fn prefill_on(&self, agent: &Agent, tokens: &[&[u32]], device: &Device, workers: usize) {
        let Some(cache) = &self.cache else {
            return;
        };
        let jobs: Vec<TokenBatch> = {
            let cache = lock(cache);
            let mut by_len: BTreeMap<usize, Vec<&[u32]>> = BTreeMap::new();
            let mut queued = HashSet::new();
            for &t in tokens {
                if !cache.contains_key(t) && queued.insert(t) {
                    by_len.entry(t.len()).or_default().push(t);
                }
            }
            by_len
                .into_iter()
                .flat_map(|(len, group)| {
                    group
                        .chunks(PREFILL_CHUNK)
                        .map(|chunk| TokenBatch {
                            ids: chunk.iter().map(|t| t.to_vec()).collect(),
                            len: len.max(1),
                        })
                        .collect::<Vec<_>>()
                })
                .collect()
        };
        if jobs.is_empty() {
            return;
        }
        let inner = device.clone().without_autodiff();
        let lang = agent.lang.valid();
        let encode = |one: &TokenBatch| -> Vec<f32> {
            let (i, m) = one.tensors(&inner);
            host(lang.forward_lower(i, m, self.top))
        };
        let outs = in_turn(jobs.len(), workers, |k| encode(&jobs[k]));
        let mut cache = lock(cache);
        for (one, out) in jobs.into_iter().zip(outs) {
            let per = out.len() / one.ids.len();
            for (t, enc) in one.ids.into_iter().zip(out.chunks_exact(per)) {
                cache.insert(t, enc.to_vec());
            }
        }
    }

    /// Words `[B, L, D]` (map width, gradients reach the word projection and the encoder's
    /// uncached top layers) and their mask
    /// `[B, L]`, `L` the longest instruction of the batch.
    pub fn encode(
        &self,
        agent: &Agent,
        tokens: &[&[u32]],
        device: &Device,
    ) -> (Tensor<3>, Tensor<2, Bool>) {
        let batch = TokenBatch {
            ids: tokens.iter().map(|t| t.to_vec()).collect(),
            len: tokens.iter().map(|t| t.len()).max().unwrap_or(1).max(1),
        };
        let (ids, mask) = batch.tensors(device);
        let Some(cache) = &self.cache else {
            return (agent.encode_language(ids, mask.clone()), mask);
        };
        self.prefill(agent, tokens, device);
        let d = agent.lang.word.weight.val().dims()[1];
        let cache = lock(cache);
        let mut padded = vec![0f32; batch.ids.len() * batch.len * d];
        for (row, tokens) in batch.ids.iter().enumerate() {
            let enc = &cache[tokens];
            let start = row * batch.len * d;
            padded[start..start + enc.len()].copy_from_slice(enc);
        }
        let words = Tensor::<3>::from_data(
            TensorData::new(padded, [batch.ids.len(), batch.len, d]),
            device,
        );
        // Cached padding rows are zero, not the encoder's: the top layers never attend to them.
        let words = agent.lang.forward_upper(words, mask.clone(), self.top);
        (agent.project_words(words), mask)
    }
}

/// The cache, even if a worker panicked while holding it (entries are inserted whole).
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use me_model::agent::AgentConfig;

    fn max_diff(a: Tensor<3>, b: Tensor<3>) -> f32 {
        (a - b).abs().max().into_scalar()
    }

    #[test]
    fn cached_words_equal_the_batched_encoding_and_each_instruction_is_encoded_once() {
        let dev = me_model::DeviceKind::Ndarray.device(false);
        // A map narrower than the language: the projection runs on cached words too.
        let agent = AgentConfig::small(30)
            .with_dropout(0.0)
            .with_map_hidden(Some(32))
            .with_map_heads(Some(4))
            .init(&dev);
        let (a, b, c): (&[u32], &[u32], &[u32]) = (&[1, 5, 7, 2], &[1, 9, 2], &[1, 4, 4, 4, 6, 2]);
        let off = WordCache::off();
        let cache = WordCache::frozen();
        let (w0, m0) = off.encode(&agent, &[a, b], &dev);
        let (w1, m1) = cache.encode(&agent, &[a, b], &dev);
        assert_eq!(w1.dims(), [2, 4, 32]);
        assert_eq!(m0.into_data(), m1.into_data());
        // Real words agree; padded rows are zero in the cache (masked downstream either way).
        let mask = |w: Tensor<3>| w.slice([0..1, 0..4, 0..32]);
        assert!(max_diff(mask(w0.clone()), mask(w1.clone())) < 1e-4);
        assert!(
            max_diff(
                w0.slice([1..2, 0..3, 0..32]),
                w1.clone().slice([1..2, 0..3, 0..32])
            ) < 1e-4
        );
        assert_eq!(cache.len(), 2);
        // Met again in another batch (other padding): the same numbers, no new entry for `b`.
        let (w2, _) = cache.encode(&agent, &[c, b], &dev);
        assert_eq!(cache.len(), 3);
        assert_eq!(
            w2.slice([1..2, 0..3, 0..32]).into_data(),
            w1.slice([1..2, 0..3, 0..32]).into_data()
        );
        assert_eq!(off.len(), 0);
    }

    #[test]
    fn a_frozen_encoder_is_cached_without_dropout_on_a_training_device() {
        let dev = me_model::DeviceKind::Ndarray.device(true);
        // Dropout 0.5 everywhere: a training-mode encoding would differ from the clean one.
        let agent = AgentConfig::small(30).with_dropout(0.5).init(&dev);
        let t: &[u32] = &[1, 5, 7, 2];
        let cache = WordCache::frozen();
        let (w, _) = cache.encode(&agent, &[t], &dev);
        let valid = agent.valid();
        let inner = me_model::DeviceKind::Ndarray.device(false);
        let (ids, mask) = TokenBatch {
            ids: vec![t.to_vec()],
            len: 4,
        }
        .tensors(&inner);
        let clean = valid.encode_language(ids, mask);
        assert!(max_diff(w.inner(), clean) < 1e-5);
    }

    #[test]
    fn an_encoding_does_not_depend_on_the_instructions_prefilled_with_it() {
        let dev = me_model::DeviceKind::Ndarray.device(false);
        let agent = AgentConfig::small(30).with_dropout(0.0).init(&dev);
        let same_len: Vec<Vec<u32>> = (0..5u32).map(|k| vec![1, 3 + k, 7, 2 + k % 2]).collect();
        let refs: Vec<&[u32]> = same_len.iter().map(Vec::as_slice).collect();
        let together = WordCache::frozen();
        together.prefill(&agent, &refs, &dev);
        assert_eq!(together.len(), 5);
        for t in &refs {
            let alone = WordCache::frozen();
            let (a, _) = alone.encode(&agent, &[t], &dev);
            let (b, _) = together.encode(&agent, &[t], &dev);
            assert_eq!(a.into_data(), b.into_data(), "{t:?}");
        }
        assert_eq!(
            together.len(),
            5,
            "prefilled instructions are not encoded again"
        );
    }

    #[test]
    fn a_cache_below_the_top_layer_encodes_as_the_whole_encoder_and_trains_only_that_layer() {
        let dev = me_model::DeviceKind::Ndarray.device(true);
        let mut config = AgentConfig::small(30).with_dropout(0.0);
        // The top layer runs in training mode here: without dropout it computes what the
        // cached whole encoder computed.
        config.lang.dropout = 0.0;
        let mut agent = config.init(&dev);
        agent.lang = agent.lang.freeze_below(1);
        let (a, b): (&[u32], &[u32]) = (&[1, 5, 7, 2], &[1, 9, 2]);
        let whole = WordCache::frozen();
        let below = WordCache::frozen_below(1);
        assert_eq!((whole.top_layers(), below.top_layers()), (0, 1));
        let (w0, _) = whole.encode(&agent, &[a, b], &dev);
        let (w1, _) = below.encode(&agent, &[a, b], &dev);
        let real = |w: Tensor<3>| w.slice([0..1, 0..4]);
        let diff = max_diff(real(w0.clone()), real(w1.clone()));
        assert!(diff < 1e-4, "{diff}");
        let grads = w1.sum().backward();
        let top = &agent.lang.layers[1].ffn_out.weight;
        assert!(top.grad(&grads).is_some(), "the top layer learns");
        assert!(agent.lang.layers[0].ffn_out.weight.grad(&grads).is_none());
    }
}
