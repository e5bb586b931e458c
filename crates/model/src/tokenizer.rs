//! Instruction tokenizer: a Hugging Face `tokenizer.json` (bert-base-uncased WordPiece for
//! MiniLM) or the committed word-level vocabulary of the synthetic demo.

use crate::error::{ModelError, Result};
use burn::prelude::*;
use burn::tensor::{Bool, TensorData};
use std::path::Path;

pub struct InstructionTokenizer {
    inner: tokenizers::Tokenizer,
    pad_id: u32,
    max_len: usize,
}

/// A padded batch: ids `[B, L]` and mask `[B, L]` (true = real token), `L` = longest.
pub struct TokenBatch {
    pub ids: Vec<Vec<u32>>,
    pub len: usize,
}

impl TokenBatch {
    pub fn tensors(&self, device: &Device) -> (Tensor<2, Int>, Tensor<2, Bool>) {
        let b = self.ids.len();
        let (mut ids, mut mask) = (
            Vec::with_capacity(b * self.len),
            Vec::with_capacity(b * self.len),
        );
        for row in &self.ids {
            for i in 0..self.len {
                ids.push(row.get(i).copied().unwrap_or(0) as i64);
                mask.push(i < row.len());
            }
        }
        (
            Tensor::from_data(TensorData::new(ids, [b, self.len]), device),
            Tensor::from_data(TensorData::new(mask, [b, self.len]), device),
        )
    }
}

impl InstructionTokenizer {
    /// Loads `tokenizer.json`; sequences are cut to `max_len` tokens ([CLS] ... [SEP]).
    pub fn from_file(path: &Path, max_len: usize) -> Result<Self> {
        let mut inner = tokenizers::Tokenizer::from_file(path)
            .map_err(|e| ModelError::Invalid(format!("{}: {e}", path.display())))?;
        inner.with_padding(None);
        inner
            .with_truncation(Some(tokenizers::TruncationParams {
                max_length: max_len,
                ..Default::default()
            }))
            .map_err(|e| ModelError::Invalid(format!("{}: {e}", path.display())))?;
        let pad_id = inner.token_to_id("[PAD]").unwrap_or(0);
        Ok(InstructionTokenizer {
            inner,
            pad_id,
            max_len,
        })
    }

    pub fn vocab_size(&self) -> usize {
        self.inner.get_vocab_size(true)
    }

    pub fn pad_id(&self) -> u32 {
        self.pad_id
    }

    pub fn max_len(&self) -> usize {
        self.max_len
    }

    pub fn encode(&self, text: &str) -> Result<Vec<u32>> {
        let enc = self
            .inner
            .encode(text, true)
            .map_err(|e| ModelError::Invalid(format!("cannot tokenize {text:?}: {e}")))?;
        Ok(enc.get_ids().to_vec())
    }

    pub fn encode_batch(&self, texts: &[&str]) -> Result<TokenBatch> {
        let ids: Vec<Vec<u32>> = texts
            .iter()
            .map(|t| self.encode(t))
            .collect::<Result<_>>()?;
        let len = ids.iter().map(Vec::len).max().unwrap_or(0).max(1);
        Ok(TokenBatch { ids, len })
    }
}
