//! Why `S_nav` does or does not track path fidelity (issue 16, item 1): which instruction words
//! the token parser misses, which categories the ground-truth path's spectra carry, how often
//! an instruction's objects are there at all, and the episodes where a random walk outscores
//! the ground truth.

use crate::nav_analysis::{EpisodeResult, Prepared};
use me_env::categories::MPCAT40;
use me_env::word_match::content_words;
use me_env::Episode;
use me_sos::{ObjectVocab, SosConfig, TokenOrder};
use serde::Serialize;
use std::collections::HashMap;

/// Words of navigation itself (verbs, directions, counts) that are no object; left out of the
/// unmatched-word list so that the nouns the parser misses stand out.
const NAVIGATION_WORDS: &[&str] = &[
    "head",
    "continue",
    "enter",
    "exit",
    "take",
    "make",
    "stand",
    "straight",
    "forward",
    "ahead",
    "down",
    "up",
    "around",
    "near",
    "next",
    "reach",
    "step",
    "leave",
    "pass",
    "keep",
    "follow",
    "back",
    "across",
    "inside",
    "outside",
    "front",
    "side",
    "behind",
    "between",
    "end",
    "first",
    "second",
    "third",
    "two",
    "one",
    "three",
    "slight",
    "slightly",
    "top",
    "bottom",
    "middle",
    "just",
    "other",
    "far",
    "another",
    "before",
    "after",
    "along",
    "facing",
    "face",
    "move",
    "over",
    "under",
    "opposite",
    "beside",
    "away",
    "all",
    "way",
    "immediately",
    "last",
    "large",
    "big",
    "small",
    "long",
    "white",
    "black",
    "brown",
    "open",
    "entrance",
    "level",
    "bear",
    "veer",
    "hard",
    "several",
    "few",
    "feet",
    "degrees",
    "use",
    "get",
    "there",
    "here",
    "where",
    "when",
];

/// One mpcat40 category as the instructions name it and the path spectra show it.
#[derive(Debug, Clone, Serialize)]
pub struct CategoryRow {
    pub category: String,
    /// Object tokens of this category over the analysed instructions.
    pub tokens: usize,
    /// Of those, the fraction whose category shows in some node of the ground-truth path.
    pub found_on_path: f64,
    /// Fraction of all ground-truth path nodes whose spectrum holds this category.
    pub path_nodes: f64,
}

/// An episode where a same-length random walk outscores the ground truth (worst first).
#[derive(Debug, Clone, Serialize)]
pub struct Failure {
    pub instr_id: String,
    pub instruction: String,
    pub tokens: Vec<String>,
    /// Categories each ground-truth node's spectrum holds.
    pub path_categories: Vec<Vec<String>>,
    pub gt_minus_random: f64,
}

#[derive(Debug, Clone, Serialize, Default)]
pub struct Diagnosis {
    /// The most frequent content words that no object or room phrase consumes, with counts.
    pub unmatched_words: Vec<(String, usize)>,
    /// Fraction of object tokens whose category shows somewhere on the ground-truth path.
    pub tokens_found_on_path: f64,
    /// Fraction of episodes all of whose tokens show somewhere on the path.
    pub episodes_all_found: f64,
    /// Categories by token count (categories no token names come last, by path share).
    pub categories: Vec<CategoryRow>,
    pub failures: Vec<Failure>,
}

fn shows(p: &Prepared, node: usize, row: usize) -> bool {
    p.node_sos[node]
        .as_ref()
        .is_some_and(|s| s.row(row).iter().any(|&v| v != 0.0))
}

fn name(config: &SosConfig, row: usize) -> String {
    MPCAT40[config.rows()[row] as usize].to_string()
}

/// The diagnosis of one analysis: `episodes` all analysed instructions (for the word counts),
/// `prepared` and `results` the scored ones, in the same order.
pub fn diagnose(
    episodes: &[Episode],
    prepared: &[Prepared],
    results: &[EpisodeResult],
    vocab: &ObjectVocab,
    config: &SosConfig,
) -> Diagnosis {
    let (categories, tokens_found_on_path, episodes_all_found) = categories(prepared, config);
    Diagnosis {
        unmatched_words: unmatched_words(episodes, vocab),
        tokens_found_on_path,
        episodes_all_found,
        categories,
        failures: failures(prepared, results, vocab, config),
    }
}

/// The 40 most frequent content words no phrase consumes, navigation words left out.
fn unmatched_words(episodes: &[Episode], vocab: &ObjectVocab) -> Vec<(String, usize)> {
    let mut words: HashMap<String, usize> = HashMap::new();
    for e in episodes {
        let unmatched = vocab.unmatched_words(&e.instruction).join(" ");
        for w in content_words(&unmatched) {
            if !NAVIGATION_WORDS.contains(&w.as_str()) {
                *words.entry(w).or_default() += 1;
            }
        }
    }
    let mut out: Vec<(String, usize)> = words.into_iter().collect();
    out.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    out.truncate(40);
    out
}

/// Per category, tokens and where they show; and the fractions of tokens found on their path
/// and of episodes with every token found.
fn categories(prepared: &[Prepared], config: &SosConfig) -> (Vec<CategoryRow>, f64, f64) {
    let rows = config.rows().len();
    let (mut tokens, mut found) = (vec![0usize; rows], vec![0usize; rows]);
    let mut on_path = vec![0usize; rows];
    let (mut path_nodes, mut all_found) = (0usize, 0usize);
    for p in prepared {
        let mut all = true;
        for &r in &p.token_rows {
            tokens[r] += 1;
            let hit = p.path.iter().any(|&n| shows(p, n, r));
            found[r] += hit as usize;
            all &= hit;
        }
        all_found += all as usize;
        path_nodes += p.path.len();
        for &n in &p.path {
            for (r, c) in on_path.iter_mut().enumerate() {
                *c += shows(p, n, r) as usize;
            }
        }
    }
    let mut out: Vec<CategoryRow> = (0..rows)
        .map(|r| CategoryRow {
            category: name(config, r),
            tokens: tokens[r],
            found_on_path: found[r] as f64 / tokens[r].max(1) as f64,
            path_nodes: on_path[r] as f64 / path_nodes.max(1) as f64,
        })
        .collect();
    out.sort_by(|a, b| {
        b.tokens
            .cmp(&a.tokens)
            .then(b.path_nodes.total_cmp(&a.path_nodes))
    });
    let n_tokens: usize = tokens.iter().sum();
    (
        out,
        found.iter().sum::<usize>() as f64 / n_tokens.max(1) as f64,
        all_found as f64 / prepared.len().max(1) as f64,
    )
}

/// The five episodes where a random walk beats the ground truth by most.
fn failures(
    prepared: &[Prepared],
    results: &[EpisodeResult],
    vocab: &ObjectVocab,
    config: &SosConfig,
) -> Vec<Failure> {
    let rows = config.rows().len();
    let mut worst: Vec<(usize, f64)> = results
        .iter()
        .enumerate()
        .map(|(i, r)| (i, r.gt_minus_random()))
        .filter(|x| x.1 < 0.0)
        .collect();
    worst.sort_by(|a, b| a.1.total_cmp(&b.1));
    worst
        .iter()
        .take(5)
        .map(|&(i, m)| {
            let p = &prepared[i];
            Failure {
                instr_id: p.episode.instr_id.clone(),
                instruction: p.episode.instruction.clone(),
                tokens: vocab
                    .object_tokens(&p.episode.instruction, TokenOrder::Appearance)
                    .into_iter()
                    .map(|t| format!("{} ({})", t.phrase, MPCAT40[t.category as usize]))
                    .collect(),
                path_categories: p
                    .path
                    .iter()
                    .map(|&n| {
                        (0..rows)
                            .filter(|&r| shows(p, n, r))
                            .map(|r| name(config, r))
                            .collect()
                    })
                    .collect(),
                gt_minus_random: m,
            }
        })
        .collect()
}
