//! A split's paths as the speaker reads them and its instructions as token ids, in padded
//! batches.

use super::steps::{path_steps, step_dim};
use super::vocab::{words, Vocab, PAD};
use crate::error::{Result, TrainError};
use crate::setup::Setup;
use burn::prelude::*;
use burn::tensor::{Bool, Int, TensorData};
use me_env::Episode;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use std::collections::BTreeMap;

/// The longest path the speaker reads, in nodes.
pub const MAX_NODES: usize = 16;

/// The paths of a split as speaker rows, and their instructions.
pub struct Corpus {
    /// `[T, F]` rows of each path.
    pub paths: Vec<Vec<f32>>,
    /// `(path, token ids)` of every instruction.
    pub instructions: Vec<(usize, Vec<usize>)>,
    /// Each path's instructions as words (the BLEU references).
    pub references: Vec<Vec<Vec<String>>>,
    pub step_dim: usize,
}

/// The `data.features` the speaker reads, with their width: recorded in the speaker file.
pub fn features_name(setup: &Setup) -> String {
    let kind = serde_json::to_value(setup.config.data.features).expect("features serialise");
    format!("{}/{}", kind.as_str().unwrap_or("?"), setup.features.dim())
}

/// `[T, F]` speaker rows of a path given by its nodes, reading `headings` directions.
pub fn rows(
    setup: &Setup,
    scan: &str,
    nodes: &[usize],
    (heading, headings): (f64, usize),
) -> Result<Vec<f32>> {
    let g = setup.loaded.world.graph(scan)?;
    let dim = setup.features.dim();
    // No instruction: the word-match channels, if any, read as no match.
    let mut views = |n: usize| setup.features.view_features(scan, g.id(n), "");
    Ok(path_steps(g, nodes, (heading, headings), dim, &mut views)?)
}

impl Corpus {
    pub fn new(
        setup: &Setup,
        episodes: &[Episode],
        vocab: &Vocab,
        (max_words, headings): (usize, usize),
    ) -> Result<Self> {
        let mut by_path: BTreeMap<(String, String), usize> = BTreeMap::new();
        let mut out = Corpus {
            paths: Vec::new(),
            instructions: Vec::new(),
            references: Vec::new(),
            step_dim: step_dim(setup.features.dim(), headings),
        };
        for e in episodes {
            if e.path.len() > MAX_NODES {
                return Err(TrainError::Invalid(format!(
                    "episode {}: its path has {} nodes; the speaker reads at most {MAX_NODES}",
                    e.instr_id,
                    e.path.len()
                )));
            }
            let key = (e.scan.clone(), e.path_id.clone());
            let p = match by_path.get(&key) {
                Some(&p) => p,
                None => {
                    let g = setup.loaded.world.graph(&e.scan)?;
                    let nodes = g.require_path(&e.path)?;
                    out.paths
                        .push(rows(setup, &e.scan, &nodes, (e.heading, headings))?);
                    out.references.push(Vec::new());
                    by_path.insert(key, out.paths.len() - 1);
                    out.paths.len() - 1
                }
            };
            out.instructions
                .push((p, vocab.encode(&e.instruction, max_words)));
            out.references[p].push(words(&e.instruction));
        }
        Ok(out)
    }
}

/// A padded batch: rows `[B, T, F]`, their mask `[B, T]` (true on real steps), input words
/// `[B, L]` from `<bos>`, their mask, and the next words `[B * L]` (`<pad>` where there is
/// none).
pub struct SpeakerBatch {
    pub steps: Tensor<3>,
    pub step_mask: Tensor<2, Bool>,
    pub words: Tensor<2, Int>,
    pub word_mask: Tensor<2, Bool>,
    pub targets: Tensor<1, Int>,
}

/// Rows `[B, T, F]` and mask `[B, T]` (true on real steps) of some paths.
pub fn path_batch(paths: &[&[f32]], f: usize, device: &Device) -> (Tensor<3>, Tensor<2, Bool>) {
    let b = paths.len();
    let t = paths.iter().map(|p| p.len() / f).max().unwrap_or(1).max(1);
    let mut x = vec![0f32; b * t * f];
    let mut real = vec![false; b * t];
    for (i, p) in paths.iter().enumerate() {
        x[i * t * f..i * t * f + p.len()].copy_from_slice(p);
        real[i * t..i * t + p.len() / f].fill(true);
    }
    (
        Tensor::from_data(TensorData::new(x, [b, t, f]), device),
        Tensor::from_data(TensorData::new(real, [b, t]), device),
    )
}

impl Corpus {
    pub fn batch(&self, items: &[usize], device: &Device) -> SpeakerBatch {
        let paths: Vec<&[f32]> = items
            .iter()
            .map(|&i| self.paths[self.instructions[i].0].as_slice())
            .collect();
        let (steps, step_mask) = path_batch(&paths, self.step_dim, device);
        let b = items.len();
        let l = items
            .iter()
            .map(|&i| self.instructions[i].1.len() - 1)
            .max()
            .unwrap_or(1);
        let mut input = vec![PAD as i64; b * l];
        let mut target = vec![PAD as i64; b * l];
        let mut mask = vec![false; b * l];
        for (r, &i) in items.iter().enumerate() {
            let ids = &self.instructions[i].1;
            for k in 0..ids.len() - 1 {
                input[r * l + k] = ids[k] as i64;
                target[r * l + k] = ids[k + 1] as i64;
                mask[r * l + k] = true;
            }
        }
        SpeakerBatch {
            steps,
            step_mask,
            words: Tensor::from_data(TensorData::new(input, [b, l]), device),
            word_mask: Tensor::from_data(TensorData::new(mask, [b, l]), device),
            targets: Tensor::from_data(TensorData::new(target, [b * l]), device),
        }
    }
}

impl Corpus {
    /// Words to predict (targets that are not padding) of instruction `i`.
    pub fn targets(&self, i: usize) -> usize {
        self.instructions[i].1.len() - 1
    }

    /// An epoch's batches: the instructions shuffled, then in pools of 32 batches sorted by
    /// length so that a batch pads little, and the batches shuffled.
    pub fn epoch_batches(&self, b: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<usize>> {
        let mut order: Vec<usize> = (0..self.instructions.len()).collect();
        order.shuffle(rng);
        let mut batches = Vec::new();
        for pool in order.chunks_mut(32 * b) {
            pool.sort_by_key(|&i| self.targets(i));
            batches.extend(pool.chunks(b).map(<[usize]>::to_vec));
        }
        batches.shuffle(rng);
        batches
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use me_model::speaker::SpeakerNetConfig;

    /// A short path reads the same alone as padded next to a longer one: the mask must hide
    /// the padding, not the steps (it hid the steps until this test: every path shorter
    /// than its batch's longest was read as padding only).
    #[test]
    fn padding_is_masked_and_changes_nothing() {
        let device = Device::default();
        device.seed(3);
        let f = 3;
        let short: Vec<f32> = (0..2 * f).map(|i| (i as f32 * 0.7).sin()).collect();
        let long: Vec<f32> = (0..4 * f).map(|i| (i as f32 * 1.3).cos()).collect();
        let (_, mask) = path_batch(&[&short, &long], f, &device);
        let mask: Vec<bool> = mask.into_data().try_to_vec::<bool>().unwrap();
        assert_eq!(mask, [true, true, false, false, true, true, true, true]);

        let net = SpeakerNetConfig::new(f, 12)
            .with_hidden(16)
            .with_heads(2)
            .with_encoder_layers(1)
            .with_decoder_layers(1)
            .with_dropout(0.0)
            .init(&device);
        let words = |b: usize| {
            let ids: Vec<i64> = (0..b).flat_map(|_| [1, 5, 7]).collect();
            (
                Tensor::<2, Int>::from_data(TensorData::new(ids, [b, 3]), &device),
                Tensor::<2, Bool>::from_data(TensorData::new(vec![true; 3 * b], [b, 3]), &device),
            )
        };
        let logits = |paths: &[&[f32]]| -> Vec<f32> {
            let (steps, mask) = path_batch(paths, f, &device);
            let (w, wm) = words(paths.len());
            let memory = net.encode(steps, mask);
            let out = net.decode(w, wm, &memory);
            out.slice([0..1, 0..3, 0..12])
                .into_data()
                .try_to_vec::<f32>()
                .unwrap()
        };
        let alone = logits(&[&short]);
        let padded = logits(&[&short, &long]);
        for (a, p) in alone.iter().zip(&padded) {
            assert!((a - p).abs() < 1e-4, "alone {alone:?}\npadded {padded:?}");
        }
        // And the path is read at all: another short path gives other logits.
        let other: Vec<f32> = short.iter().map(|x| -x).collect();
        let moved = logits(&[&other, &long]);
        assert!(moved.iter().zip(&padded).any(|(a, b)| (a - b).abs() > 1e-3));
    }
}
