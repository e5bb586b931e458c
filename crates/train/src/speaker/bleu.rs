//! Corpus BLEU-4 (Papineni et al., ACL 2002), the speaker metric of Fried et al. (NeurIPS
//! 2018) and EnvDrop: clipped n-gram precisions against several references, their geometric
//! mean, and the brevity penalty against the reference length closest to each candidate.

use std::collections::HashMap;

fn ngrams(tokens: &[String], n: usize) -> HashMap<&[String], usize> {
    let mut out = HashMap::new();
    if tokens.len() >= n {
        for w in tokens.windows(n) {
            *out.entry(w).or_default() += 1;
        }
    }
    out
}

/// Corpus BLEU-4 in [0, 1] of `candidates[i]` against `references[i]` (one or more each).
/// Zero when any n-gram order has no match, as in the original definition (no smoothing).
pub fn corpus_bleu(candidates: &[Vec<String>], references: &[Vec<Vec<String>>]) -> f64 {
    assert_eq!(
        candidates.len(),
        references.len(),
        "one reference set per candidate"
    );
    let mut matched = [0usize; 4];
    let mut total = [0usize; 4];
    let (mut cand_len, mut ref_len) = (0usize, 0usize);
    for (c, refs) in candidates.iter().zip(references) {
        cand_len += c.len();
        // The closest reference length, the shorter on ties.
        ref_len += refs
            .iter()
            .map(|r| r.len())
            .min_by_key(|&l| (l.abs_diff(c.len()), l))
            .unwrap_or(0);
        for n in 1..=4 {
            let mut best: HashMap<&[String], usize> = HashMap::new();
            for r in refs {
                for (g, k) in ngrams(r, n) {
                    let e = best.entry(g).or_default();
                    *e = (*e).max(k);
                }
            }
            for (g, k) in ngrams(c, n) {
                matched[n - 1] += k.min(best.get(g).copied().unwrap_or(0));
                total[n - 1] += k;
            }
        }
    }
    if matched.contains(&0) || cand_len == 0 {
        return 0.0;
    }
    let log_p: f64 = (0..4)
        .map(|i| (matched[i] as f64 / total[i] as f64).ln())
        .sum::<f64>()
        / 4.0;
    let bp = if cand_len >= ref_len {
        1.0
    } else {
        (1.0 - ref_len as f64 / cand_len as f64).exp()
    };
    bp * log_p.exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(s: &str) -> Vec<String> {
        s.split_whitespace().map(str::to_string).collect()
    }

    #[test]
    fn identical_text_scores_one() {
        let c = vec![t("walk past the bed and stop at the door")];
        let r = vec![vec![c[0].clone(), t("go")]];
        assert!((corpus_bleu(&c, &r) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn hand_computed_case() {
        // Candidate "a b c d e" against reference "a b c d f g": 1-gram 4/5, 2-gram 3/4,
        // 3-gram 2/3, 4-gram 1/2; brevity penalty exp(1 - 6/5).
        let c = vec![t("a b c d e")];
        let r = vec![vec![t("a b c d f g")]];
        let want = (0.8f64 * 0.75 * (2.0 / 3.0) * 0.5).powf(0.25) * (1.0f64 - 1.2).exp();
        assert!((corpus_bleu(&c, &r) - want).abs() < 1e-12);
    }

    #[test]
    fn counts_are_clipped_and_missing_orders_give_zero() {
        // "the the the the" matches "the" at most twice (the reference count).
        let c = vec![t("the the the the")];
        let r = vec![vec![t("the cat the mat")]];
        assert_eq!(corpus_bleu(&c, &r), 0.0); // no 2-gram match
        let c = vec![t("a b c d a b c d")];
        let r = vec![vec![t("a b c d")]];
        // 1-gram 4/8, 2-gram 3/7, 3-gram 2/6, 4-gram 1/5; no brevity penalty.
        let want = (0.5f64 * (3.0 / 7.0) * (2.0 / 6.0) * 0.2).powf(0.25);
        assert!((corpus_bleu(&c, &r) - want).abs() < 1e-12);
    }
}
