//! The speaker's word vocabulary: lower-cased words and the punctuation R2R writers use,
//! counted over the training instructions (EnvDrop keeps words seen at least 5 times).

use serde::{Deserialize, Serialize};
use std::collections::HashMap;

pub const PAD: usize = 0;
pub const BOS: usize = 1;
pub const EOS: usize = 2;
pub const UNK: usize = 3;
const SPECIALS: [&str; 4] = ["<pad>", "<bos>", "<eos>", "<unk>"];

/// An instruction's tokens: lower-cased runs of letters, digits and apostrophes, and each
/// `.`, `,`, `;`, `:`, `!` or `?` on its own.
pub fn words(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    for c in text.chars() {
        if c.is_alphanumeric() || c == '\'' {
            cur.extend(c.to_lowercase());
            continue;
        }
        if !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
        if ".,;:!?".contains(c) {
            out.push(c.to_string());
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Tokens back to text: words joined by spaces, punctuation attached to the word before.
pub fn join(tokens: &[String]) -> String {
    let mut out = String::new();
    for t in tokens {
        let punct = t.len() == 1 && ".,;:!?".contains(t.as_str());
        if !out.is_empty() && !punct {
            out.push(' ');
        }
        out.push_str(t);
    }
    out
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Vocab {
    /// Index -> word; the first four are `<pad>`, `<bos>`, `<eos>`, `<unk>`.
    pub words: Vec<String>,
    #[serde(skip)]
    index: HashMap<String, usize>,
}

impl Vocab {
    /// Words seen at least `min_count` times, most frequent first (ties alphabetical), so the
    /// same instructions always give the same indices.
    pub fn build<'a>(instructions: impl IntoIterator<Item = &'a str>, min_count: usize) -> Self {
        let mut counts: HashMap<String, usize> = HashMap::new();
        for i in instructions {
            for w in words(i) {
                *counts.entry(w).or_default() += 1;
            }
        }
        let mut kept: Vec<(String, usize)> = counts
            .into_iter()
            .filter(|(_, n)| *n >= min_count.max(1))
            .collect();
        kept.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
        let words = SPECIALS
            .iter()
            .map(|s| s.to_string())
            .chain(kept.into_iter().map(|(w, _)| w))
            .collect();
        Self::from_words(words)
    }

    /// A vocabulary read back from its word list (the speaker file's metadata).
    pub fn from_words(words: Vec<String>) -> Self {
        let index = words
            .iter()
            .enumerate()
            .map(|(i, w)| (w.clone(), i))
            .collect();
        Vocab { words, index }
    }

    pub fn len(&self) -> usize {
        self.words.len()
    }

    pub fn is_empty(&self) -> bool {
        self.words.len() <= SPECIALS.len()
    }

    /// `<bos> w1 .. wn <eos>`, cut to `max_len` tokens in all (the `<eos>` kept); unknown words
    /// become `<unk>`.
    pub fn encode(&self, text: &str, max_len: usize) -> Vec<usize> {
        let mut ids = vec![BOS];
        ids.extend(
            words(text)
                .iter()
                .map(|w| self.index.get(w).copied().unwrap_or(UNK))
                .take(max_len.saturating_sub(2)),
        );
        ids.push(EOS);
        ids
    }

    /// Ids to text, up to the first `<eos>`; specials are dropped.
    pub fn decode(&self, ids: &[usize]) -> String {
        let toks: Vec<String> = ids
            .iter()
            .take_while(|&&i| i != EOS)
            .filter(|&&i| i > UNK && i < self.words.len())
            .map(|&i| self.words[i].clone())
            .collect();
        join(&toks)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_split_punctuation_and_lower_case() {
        assert_eq!(
            words("Walk past the bed, then STOP. Don't go."),
            ["walk", "past", "the", "bed", ",", "then", "stop", ".", "don't", "go", "."]
        );
        assert_eq!(
            join(&words("Turn left, then stop.")),
            "turn left, then stop."
        );
    }

    #[test]
    fn vocabulary_orders_by_count_and_round_trips() {
        let v = Vocab::build(["go left. go right.", "go left"], 2);
        // go: 3, then "." and left: 2 (ties alphabetical); right: 1 (dropped).
        assert_eq!(&v.words[4..], ["go", ".", "left"]);
        let ids = v.encode("Go right left.", 80);
        assert_eq!(ids, [BOS, 4, UNK, 6, 5, EOS]);
        assert_eq!(v.decode(&ids[1..]), "go left.");
        assert_eq!(v.encode("go go go go", 4), [BOS, 4, 4, EOS]);
        let back = Vocab::from_words(v.words.clone());
        assert_eq!(back.encode("left", 8), v.encode("left", 8));
    }
}
