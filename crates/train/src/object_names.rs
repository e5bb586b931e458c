//! Object-name embeddings for the `objects_named` features and the grounding head's name
//! tokens: every distinct raw box label, as text, through the pretrained language encoder
//! (mean-pooled, L2-normalised: sentence-transformers' MiniLM recipe). Made once per run, as
//! are the instruction-word embeddings of `data.word_match`.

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

/// The pretrained language encoder as a text embedder: mean-pooled, L2-normalised sentence
/// vectors of short texts (object names, instruction words).
pub struct TextEmbedder<'a> {
    bert: BertEncoder,
    tokenizer: &'a InstructionTokenizer,
    hidden: usize,
    device: burn::prelude::Device,
}

impl<'a> TextEmbedder<'a> {
    /// Loads the BERT of `config` from `weights`.
    pub fn load(
        tokenizer: &'a InstructionTokenizer,
        config: &BertConfig,
        weights: &Path,
        device: &burn::prelude::Device,
    ) -> Result<Self> {
        let mut bert = config.init(device);
        bert.load_hf_safetensors(weights)?;
        Ok(TextEmbedder {
            bert,
            tokenizer,
            hidden: config.hidden,
            device: device.clone(),
        })
    }

    /// One vector per key, embedding `text(key)`.
    pub fn embed(&self, keys: &[String], text: impl Fn(&str) -> String) -> Result<NameEmbeddings> {
        let mut by_key = HashMap::with_capacity(keys.len());
        for chunk in keys.chunks(CHUNK) {
            let texts: Vec<String> = chunk.iter().map(|k| text(k)).collect();
            let refs: Vec<&str> = texts.iter().map(String::as_str).collect();
            let (ids, mask) = self.tokenizer.encode_batch(&refs)?.tensors(&self.device);
            let pooled = BertEncoder::mean_pool(self.bert.forward(ids, mask.clone()), mask);
            let norm = pooled
                .clone()
                .powf_scalar(2.0)
                .sum_dim(1)
                .sqrt()
                .clamp_min(1e-9);
            let v = host(pooled / norm);
            for (k, row) in chunk.iter().zip(v.chunks_exact(self.hidden)) {
                by_key.insert(k.clone(), row.to_vec());
            }
        }
        Ok(NameEmbeddings::new(self.hidden, by_key)?)
    }

    /// Every object name of `ann`.
    pub fn object_names(&self, ann: &Annotations) -> Result<NameEmbeddings> {
        self.embed(&distinct_names(ann), name_text)
    }
}
