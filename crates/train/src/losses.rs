//! The training losses of Sec. 3.4 (docs/DESIGN.md 5) as tensor functions, each a scalar `[1]`.

use burn::prelude::*;
use burn::tensor::activation::log_softmax;
use burn::tensor::TensorData;

/// The log-probability `[R]` of each row's target under the softmax of `logits` `[R, N]`.
fn target_log_probs(logits: Tensor<2>, targets: Tensor<1, Int>) -> Tensor<1> {
    let r = logits.dims()[0];
    log_softmax(logits, 1)
        .gather(1, targets.reshape([r, 1]))
        .reshape([r])
}

/// `L_IL`: cross-entropy of the (masked) exploration logits `[B, N]` against the expert's
/// tokens `[B]`, averaged over the batch.
pub fn imitation_loss(logits: Tensor<2>, targets: Tensor<1, Int>) -> Tensor<1> {
    target_log_probs(logits, targets).neg().mean()
}

/// `L_IL` with a weight per row: `sum_r w_r CE_r` of `logits` `[R, N]` against `targets`
/// `[R]`, weights `[R]` (a sum, not a mean: the caller normalises per episode).
pub fn weighted_imitation_loss(
    logits: Tensor<2>,
    targets: Tensor<1, Int>,
    weights: Tensor<1>,
) -> Tensor<1> {
    (target_log_probs(logits, targets) * weights).sum().neg()
}

/// `L_KD`: the cross-entropy `-sum_j q_j log p_j` of each row of `logits` `[R, N]` against
/// target probabilities `q` `[R, N]` (a teacher's; Hinton et al. 2015, at temperature 1),
/// summed over the rows (the caller normalises). It differs from the KL divergence by the
/// teachers' entropy, which has no gradient. Masked tokens carry finite logits and `q = 0`.
pub fn distillation_loss(logits: Tensor<2>, q: Tensor<2>) -> Tensor<1> {
    (log_softmax(logits, 1) * q).sum().neg()
}

/// `L_mode`: binary cross-entropy of `P_explore` `[B]` against `gt` `[B]` (1 on the
/// ground-truth path, else 0).
pub fn mode_loss(p_explore: Tensor<1>, gt: Tensor<1>) -> Tensor<1> {
    let p = p_explore.clamp(1e-6, 1.0 - 1e-6);
    let one = gt.clone().neg().add_scalar(1.0);
    (gt * p.clone().log() + one * p.neg().add_scalar(1.0).log())
        .neg()
        .mean()
}

/// The progress target `1 - d_t / d_0`, clipped to `[0, 1]`.
pub fn progress_target(d_t: f64, d_0: f64) -> f32 {
    if d_0 <= 0.0 {
        return 1.0;
    }
    (1.0 - d_t / d_0).clamp(0.0, 1.0) as f32
}

/// `L_progress`: mean squared error of the progress estimate `[B]`.
pub fn progress_loss(pred: Tensor<1>, target: Tensor<1>) -> Tensor<1> {
    (pred - target).powi_scalar(2).mean()
}

/// The word a visited node should attend: node `i` of `n` in visit order -> word
/// `floor((i + 0.5) * L / n)` of the `L` real words (the identity stretched to `n x L`).
pub fn monotonic_word(i: usize, n: usize, words: usize) -> usize {
    (((i as f64 + 0.5) * words as f64 / n as f64).floor() as usize).min(words.saturating_sub(1))
}

/// `L_corr`: L1 between the node->word attention of the visited nodes (mean over heads; rows
/// are already normalised by the softmax) and the monotonic target, averaged over each
/// item's visited rows, then over the `B` items (so that, like the other terms, the loss of
/// a batch is the mean of its items' and shards of a batch add up). `attn`: `[B, h, N, L]`;
/// `visited[b]`: token indices of the visited nodes in visit order; `words[b]`: real
/// (unpadded) words of item `b`.
pub fn correlation_loss(attn: Tensor<4>, visited: &[Vec<usize>], words: &[usize]) -> Tensor<1> {
    let [b, _, n, l] = attn.dims();
    let device = attn.device();
    let mean = attn.mean_dim(1).reshape([b, n, l]);
    let mut target = vec![0.0f32; b * n * l];
    let mut weight = vec![0.0f32; b * n * l];
    for (i, rows_i) in visited.iter().enumerate() {
        for (k, &tok) in rows_i.iter().enumerate() {
            let w = monotonic_word(k, rows_i.len(), words[i]);
            target[(i * n + tok) * l + w] = 1.0;
            weight[(i * n + tok) * l..(i * n + tok + 1) * l].fill(1.0 / rows_i.len() as f32);
        }
    }
    let t = Tensor::<3>::from_data(TensorData::new(target, [b, n, l]), &device);
    let m = Tensor::<3>::from_data(TensorData::new(weight, [b, n, l]), &device);
    ((mean - t).abs() * m).sum().div_scalar(b.max(1) as f32)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dev() -> Device {
        me_model::DeviceKind::Ndarray.device(false)
    }

    fn scalar(t: Tensor<1>) -> f64 {
        t.into_scalar::<f32>() as f64
    }

    #[test]
    fn cross_entropies_by_hand() {
        let d = dev();
        // logits (0, ln 3): p(token 1) = 3/4 -> -ln(3/4).
        let logits = Tensor::<2>::from_floats([[0.0, 3.0f32.ln()]], &d);
        let t = Tensor::<1, Int>::from_data(TensorData::new(vec![1i64], [1]), &d);
        assert!((scalar(imitation_loss(logits, t)) - (4.0f64 / 3.0).ln()).abs() < 1e-5);
        // BCE: p = 0.8 with gt 1 and p = 0.3 with gt 0 -> (-ln 0.8 - ln 0.7) / 2.
        let p = Tensor::<1>::from_floats([0.8, 0.3], &d);
        let gt = Tensor::<1>::from_floats([1.0, 0.0], &d);
        let want = -(0.8f64.ln() + 0.7f64.ln()) / 2.0;
        assert!((scalar(mode_loss(p, gt)) - want).abs() < 1e-5);
        let mse = progress_loss(
            Tensor::from_floats([0.5, 1.0], &d),
            Tensor::from_floats([1.0, 1.0], &d),
        );
        assert!((scalar(mse) - 0.125).abs() < 1e-6);
        assert_eq!(progress_target(3.0, 12.0), 0.75);
        assert_eq!(progress_target(20.0, 12.0), 0.0);
    }

    #[test]
    fn the_distillation_loss_is_the_cross_entropy_against_soft_targets() {
        let d = dev();
        // Row 0: p = (1/4, 3/4) against q = (1/2, 1/2); row 1: p = (1/2, 1/2) against a
        // one-hot q, where it equals L_IL's cross-entropy.
        let logits = Tensor::<2>::from_floats([[0.0, 3.0f32.ln()], [0.0, 0.0]], &d);
        let q = Tensor::<2>::from_floats([[0.5, 0.5], [0.0, 1.0]], &d);
        let row0 = -(0.5 * 0.25f64.ln() + 0.5 * 0.75f64.ln());
        let want = row0 + 2.0f64.ln();
        assert!((scalar(distillation_loss(logits, q)) - want).abs() < 1e-5);
        // A masked token (`masked_logits` fills -2e4) with q = 0 adds nothing, and stays
        // finite.
        let masked = Tensor::<2>::from_floats([[0.0, 0.0, -2e4]], &d);
        let q = Tensor::<2>::from_floats([[0.5, 0.5, 0.0]], &d);
        assert!((scalar(distillation_loss(masked, q)) - 2.0f64.ln()).abs() < 1e-5);
    }

    #[test]
    fn the_weighted_imitation_loss_sums_weighted_cross_entropies() {
        let d = dev();
        // Row 0: p(token 1) = 3/4; row 1: p(token 0) = 1/2. Weights 1 and 3.
        let logits = Tensor::<2>::from_floats([[0.0, 3.0f32.ln()], [0.0, 0.0]], &d);
        let t = Tensor::<1, Int>::from_data(TensorData::new(vec![1i64, 0], [2]), &d);
        let w = Tensor::<1>::from_floats([1.0, 3.0], &d);
        let want = (4.0f64 / 3.0).ln() + 3.0 * 2.0f64.ln();
        assert!((scalar(weighted_imitation_loss(logits, t, w)) - want).abs() < 1e-5);
    }

    #[test]
    fn correlation_loss_is_zero_on_the_target_and_known_on_uniform_attention() {
        let d = dev();
        // One item, 1 head, 3 tokens (stop, two visited), 4 words all real.
        assert_eq!((monotonic_word(0, 2, 4), monotonic_word(1, 2, 4)), (1, 3));
        let mut perfect = vec![0.0f32; 3 * 4];
        perfect[4 + 1] = 1.0;
        perfect[2 * 4 + 3] = 1.0;
        let a = Tensor::<4>::from_data(TensorData::new(perfect, [1, 1, 3, 4]), &d);
        let visited = vec![vec![1, 2]];
        assert!(scalar(correlation_loss(a, &visited, &[4])).abs() < 1e-7);
        // Uniform rows: |1/4 - 1| + 3 * 1/4 = 1.5 per row.
        let a = Tensor::<4>::from_data(TensorData::new(vec![0.25f32; 12], [1, 1, 3, 4]), &d);
        assert!((scalar(correlation_loss(a, &visited, &[4])) - 1.5).abs() < 1e-6);
        // Two items: uniform rows (1.5 each) and one perfect row: the items' means, averaged.
        let mut two = vec![0.25f32; 12];
        two.extend([0.0f32; 12]);
        two[12 + 4] = 1.0;
        let a = Tensor::<4>::from_data(TensorData::new(two, [2, 1, 3, 4]), &d);
        let visited = vec![vec![1, 2], vec![1]];
        let got = scalar(correlation_loss(a, &visited, &[4, 1]));
        assert!((got - 0.75).abs() < 1e-6, "{got}");
    }
}
