//! Instruction-object match channels (`data.word_match`, docs/RESULTS.md "Blindness"): for each
//! view, how well the names of the objects seen in it match the content words of the
//! episode's instruction, as cosine similarities of their text embeddings.
//!
//! The `objects_named` features give each view the mean embedding of its names and leave the
//! matching against the words to the cross-modal layers; trained on real R2R they learn little
//! of it (the blindness check costs a few SR points). These channels hand the agent the match
//! itself, in the spirit of the paper's S_nav (Eq. 1) but open-vocabulary and per view. They
//! come from the views, so `eval --blind` zeroes them with the rest (the grounding head's
//! per-object matches, [`InstructionWords::object_match`], are object tokens and stay).
//!
//! Layout per view, [`WORD_MATCH_DIM`] = 2 x [`MATCH_PARTS`] values: for each part of the
//! instruction's content words (all of them, then the first, middle and last third, so that
//! the agent can tell "the chair at the start" from "the sink at the end"):
//! - the best similarity of any name in the view to any word of the part (0 without names);
//! - the number of distinct names whose best similarity reaches [`STRONG_MATCH`], over 4,
//!   clamped to 1.

use crate::geometry::VIEWS;
use crate::names::{names_by_view, NameEmbeddings};
use crate::objects::ObjectAnnot;
use std::collections::BTreeSet;

/// The whole instruction, then its three thirds.
pub const MATCH_PARTS: usize = 4;
/// Channels per view.
pub const WORD_MATCH_DIM: usize = 2 * MATCH_PARTS;
/// A name and a word this similar are taken to say the same thing. With MiniLM-L6, the view
/// that shows a REVERIE target reaches it at the goal in 93% of val_seen episodes, and some
/// view at the start in 11% (test `reverie_targets_match_their_instructions`).
pub const STRONG_MATCH: f32 = 0.7;

/// Words that carry no object: directions, motion, counting and function words. Kept short:
/// a word that slips through only adds a weak, noisy similarity.
const STOPWORDS: &[&str] = &[
    "the",
    "and",
    "then",
    "turn",
    "left",
    "right",
    "walk",
    "go",
    "stop",
    "wait",
    "into",
    "onto",
    "out",
    "from",
    "with",
    "through",
    "past",
    "towards",
    "toward",
    "until",
    "once",
    "you",
    "your",
    "are",
    "will",
    "take",
    "make",
    "head",
    "move",
    "enter",
    "exit",
    "leave",
    "continue",
    "straight",
    "forward",
    "ahead",
    "down",
    "up",
    "near",
    "next",
    "front",
    "behind",
    "before",
    "after",
    "between",
    "around",
    "across",
    "along",
    "first",
    "second",
    "third",
    "last",
    "other",
    "side",
    "end",
    "top",
    "bottom",
    "all",
    "way",
    "few",
    "steps",
    "step",
    "feet",
    "there",
    "here",
    "this",
    "that",
    "these",
    "those",
    "where",
    "which",
    "slightly",
    "just",
    "again",
    "keep",
    "reach",
    "get",
    "see",
    "stand",
    "facing",
    "face",
    "over",
    "under",
    "inside",
    "outside",
    "off",
    "for",
    "its",
    "has",
    "have",
    "one",
    "two",
    "three",
    "back",
    "open",
    "opposite",
    "immediately",
    "follow",
    "pass",
    "use",
    "cross",
    "large",
    "small",
    "big",
    "little",
    "white",
    "black",
    "brown",
    "red",
    "blue",
    "green",
];

/// The content words of an instruction in order: lowercase alphabetic runs of three letters
/// or more that are not [`STOPWORDS`].
pub fn content_words(instruction: &str) -> Vec<String> {
    instruction
        .split(|c: char| !c.is_ascii_alphabetic())
        .filter(|w| w.len() >= 3)
        .map(str::to_ascii_lowercase)
        .filter(|w| !STOPWORDS.contains(&w.as_str()))
        .collect()
}

/// Every distinct content word of the instructions, sorted (the order they are embedded in).
pub fn vocabulary<'a>(instructions: impl IntoIterator<Item = &'a str>) -> Vec<String> {
    let mut words = BTreeSet::new();
    for i in instructions {
        words.extend(content_words(i));
    }
    words.into_iter().collect()
}

/// An instruction's content words with embeddings, each with its part (1, 2, 3: the thirds).
pub struct InstructionWords<'a>(Vec<(usize, &'a [f32])>);

impl<'a> InstructionWords<'a> {
    pub fn new(instruction: &str, words: &'a NameEmbeddings) -> Self {
        let content = content_words(instruction);
        let n = content.len().max(1);
        InstructionWords(
            content
                .iter()
                .enumerate()
                .filter_map(|(i, w)| words.get(w).map(|v| (1 + 3 * i / n, v)))
                .collect(),
        )
    }

    /// The best similarity of a name's embedding `e` to the words of each part (all, then the
    /// thirds); `None` for a part without words.
    pub fn best(&self, e: &[f32]) -> [Option<f32>; MATCH_PARTS] {
        let mut best = [None::<f32>; MATCH_PARTS];
        for &(part, w) in &self.0 {
            let s = dot(e, w);
            for p in [0, part] {
                best[p] = Some(best[p].map_or(s, |b| b.max(s)));
            }
        }
        best
    }

    /// [`Self::best`] with 0 for a part without words or below 0: the grounding head's
    /// per-object match (an object whose name the instruction says scores near 1).
    pub fn object_match(&self, e: &[f32]) -> [f32; MATCH_PARTS] {
        self.best(e).map(|b| b.unwrap_or(0.0).max(0.0))
    }
}

/// `[36, WORD_MATCH_DIM]` row-major match channels of one viewpoint's `objects` for
/// `instruction`. Names or words without an embedding take no part.
pub fn match_channels(
    instruction: &str,
    objects: &[ObjectAnnot],
    names: &NameEmbeddings,
    words: &NameEmbeddings,
) -> Vec<f32> {
    let words = InstructionWords::new(instruction, words);
    let mut out = vec![0f32; VIEWS * WORD_MATCH_DIM];
    for (v, view_names) in names_by_view(objects).iter().enumerate() {
        let row = &mut out[v * WORD_MATCH_DIM..(v + 1) * WORD_MATCH_DIM];
        for e in view_names.iter().filter_map(|n| names.get(n)) {
            for (p, b) in words.best(e).into_iter().enumerate() {
                let Some(b) = b else { continue };
                row[p] = row[p].max(b);
                if b >= STRONG_MATCH {
                    row[MATCH_PARTS + p] = (row[MATCH_PARTS + p] + 0.25).min(1.0);
                }
            }
        }
    }
    out
}

/// Cosine similarity of two L2-normalised vectors.
fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objects::ViewBox;
    use std::collections::HashMap;

    fn obj(name: &str, views: &[u8]) -> ObjectAnnot {
        ObjectAnnot {
            id: name.into(),
            name: name.into(),
            category: 0,
            boxes: views
                .iter()
                .map(|&view| ViewBox {
                    view,
                    bbox: [0.0, 0.0, 10.0, 10.0],
                })
                .collect(),
        }
    }

    fn emb(pairs: &[(&str, [f32; 2])]) -> NameEmbeddings {
        let m: HashMap<String, Vec<f32>> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_vec()))
            .collect();
        NameEmbeddings::new(2, m).unwrap()
    }

    #[test]
    fn content_words_drop_directions_and_short_words() {
        assert_eq!(
            content_words("Walk past the Sofa, turn left at the lamp and stop by it."),
            vec!["sofa", "lamp"]
        );
        assert_eq!(
            vocabulary(["a sofa", "the lamp, a sofa"]),
            vec!["lamp", "sofa"]
        );
    }

    #[test]
    fn channels_by_hand() {
        // Words in order: sofa (first third), lamp (middle), sink (last).
        let words = emb(&[
            ("sofa", [1.0, 0.0]),
            ("lamp", [0.0, 1.0]),
            ("sink", [0.6, 0.8]),
        ]);
        let names = emb(&[("couch", [1.0, 0.0]), ("light", [0.8, 0.6])]);
        let objects = [
            obj("couch", &[3]),
            obj("light", &[3, 5]),
            obj("unknown", &[7]),
        ];
        let c = match_channels("sofa lamp sink", &objects, &names, &words);
        let row = |v: usize| &c[v * WORD_MATCH_DIM..(v + 1) * WORD_MATCH_DIM];
        // View 3: couch matches sofa (1.0) and sink (0.6); light matches sofa 0.8, lamp 0.6,
        // sink 0.96. Strong (>= 0.7) best matches: couch 1.0 (all, first), light 0.96 (all,
        // last), light 0.8 (first).
        let want3 = [1.0, 1.0, 0.6, 0.96, 0.5, 0.5, 0.0, 0.25];
        for (a, b) in row(3).iter().zip(want3) {
            assert!((a - b).abs() < 1e-6, "{:?}", row(3));
        }
        // View 5: only the light.
        let want5 = [0.96, 0.8, 0.6, 0.96, 0.25, 0.25, 0.0, 0.25];
        for (a, b) in row(5).iter().zip(want5) {
            assert!((a - b).abs() < 1e-6, "{:?}", row(5));
        }
        // A name without an embedding and a view without objects give zeros.
        assert!(row(7).iter().chain(row(0)).all(|&x| x == 0.0));
    }
}
