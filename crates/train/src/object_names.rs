//! Object-name embeddings for the `objects_named` features and the grounding head's name
//! tokens: every distinct raw box label, as text, through the pretrained language encoder
//! (mean-pooled, L2-normalised: sentence-transformers' MiniLM recipe). Made once per run.

use crate::error::Result;
use crate::tensors::host;
use me_env::names::{distinct_names, name_text, NameEmbeddings};
use me_env::objects::Annotations;
use me_model::lang::{BertConfig, BertEncoder};
use me_model::tokenizer::InstructionTokenizer;
use std::collections::HashMap;
use std::path::Path;

/// Names per encoder call; fixed so that runs batch (and round) alike.
const CHUNK: usize = 64;

/// Embeds every object name of `ann` with the BERT of `config` loaded from `weights`.
pub fn embed_object_names(
    ann: &Annotations,
    tokenizer: &InstructionTokenizer,
    config: &BertConfig,
    weights: &Path,
    device: &burn::prelude::Device,
) -> Result<NameEmbeddings> {
    let mut bert = config.init(device);
    bert.load_hf_safetensors(weights)?;
    let names = distinct_names(ann);
    let mut by_name = HashMap::with_capacity(names.len());
    for chunk in names.chunks(CHUNK) {
        let texts: Vec<String> = chunk.iter().map(|n| name_text(n)).collect();
        let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
        let (ids, mask) = tokenizer.encode_batch(&refs)?.tensors(device);
        let pooled = BertEncoder::mean_pool(bert.forward(ids, mask.clone()), mask);
        let norm = pooled
            .clone()
            .powf_scalar(2.0)
            .sum_dim(1)
            .sqrt()
            .clamp_min(1e-9);
        let v = host(pooled / norm);
        for (n, row) in chunk.iter().zip(v.chunks_exact(config.hidden)) {
            by_name.insert(n.clone(), row.to_vec());
        }
    }
    Ok(NameEmbeddings::new(config.hidden, by_name)?)
}
