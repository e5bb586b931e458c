//! The training objectives of Sec. 3.4 (docs/DESIGN.md 5) over a finished [`Rollout`]: DAgger's
//! `L_mode + L_progress + L_corr + L_IL (+ L_OG) (+ L_KD)` and A2C's
//! `L_fine = L_mode + L_progress + L_RL + critic`. Sums over decisions, averaged per episode
//! (A2C's policy, entropy and critic terms: per decision; A2C's objective is in [`a2c`]).

use crate::config::LossWeights;
use crate::losses::{
    correlation_loss, distillation_loss, imitation_loss, mode_loss, progress_loss, progress_target,
    weighted_imitation_loss,
};
use crate::map::STOP_TOKEN;
use crate::rollout::{DecisionStep, Rollout};
use crate::tensors::{floats, ints};
use burn::prelude::*;
use me_model::StepOutput;
use std::collections::BTreeMap;

mod a2c;
pub use a2c::{a2c_objective, A2cSettings};

/// The terms an objective sums (docs/DESIGN.md 5). Each objective weighs every one of them by
/// an exhaustive match, so a new term cannot be silently weighted 1.0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Term {
    /// `L_mode` (Eq. 5).
    Mode,
    /// `L_progress` (Eq. 6).
    Progress,
    /// `L_corr` (Eq. 7).
    Corr,
    /// `L_IL` (Eq. 8).
    Il,
    /// `L_OG`, REVERIE's object grounding.
    Og,
    /// `L_KD`, distillation from `train.distill_from`'s teachers (not the paper's).
    Distill,
    /// A2C's policy gradient, `-log pi * advantage` (Eq. 9).
    Rl,
    /// Minus the policy's entropy (the entropy bonus).
    NegEntropy,
    /// The critic's squared error `0.5 (R - V)^2`.
    Critic,
}

impl Term {
    /// The term's key in `metrics.jsonl`.
    pub fn name(self) -> &'static str {
        match self {
            Term::Mode => "mode",
            Term::Progress => "progress",
            Term::Corr => "corr",
            Term::Il => "il",
            Term::Og => "og",
            Term::Distill => "distill",
            Term::Rl => "rl",
            Term::NegEntropy => "neg_entropy",
            Term::Critic => "critic",
        }
    }
}

/// A scalar objective `[1]` and its terms (unweighted, for the log), keyed by
/// [`Term::name`] (plus `return` for A2C).
pub struct Objective {
    pub total: Tensor<1>,
    pub parts: BTreeMap<String, f64>,
}

struct Acc {
    sums: BTreeMap<Term, Tensor<1>>,
}

impl Acc {
    fn new() -> Self {
        Acc {
            sums: BTreeMap::new(),
        }
    }

    fn add(&mut self, term: Term, t: Tensor<1>) {
        let e = self.sums.remove(&term);
        self.sums.insert(term, e.map_or(t.clone(), |s| s + t));
    }

    fn finish(self, weight: impl Fn(Term) -> f64) -> Option<Objective> {
        let mut total: Option<Tensor<1>> = None;
        let mut parts = BTreeMap::new();
        for (term, t) in self.sums {
            parts.insert(
                term.name().to_string(),
                t.clone().into_scalar::<f32>() as f64,
            );
            let t = t.mul_scalar(weight(term) as f32);
            total = Some(total.map_or(t.clone(), |s| s + t));
        }
        total.map(|total| Objective { total, parts })
    }
}

/// The mode, progress and correlation terms of one decision step, each a mean over its rows
/// scaled by `rows / batch`.
fn shared_terms(
    acc: &mut Acc,
    d: &DecisionStep,
    o: &StepOutput,
    d0: &[f64],
    batch: usize,
    device: &Device,
) {
    let n = d.rows.len();
    let frac = n as f32 / batch as f32;
    let gt = floats(d.on_path.iter().map(|&x| x as u8 as f32).collect(), device);
    acc.add(Term::Mode, mode_loss(o.p_explore(), gt).mul_scalar(frac));
    let target = d
        .rows
        .iter()
        .zip(&d.goal_distance)
        .map(|(&i, &dt)| progress_target(dt, d0[i]))
        .collect();
    acc.add(
        Term::Progress,
        progress_loss(o.progress.clone(), floats(target, device)).mul_scalar(frac),
    );
    if let Some(attn) = o.cross_attn.last() {
        let visited: Vec<Vec<usize>> = d
            .tokens
            .iter()
            .map(|t| (1..t.nodes.len()).filter(|&j| !t.allowed[j]).collect())
            .collect();
        let l = attn.dims()[3];
        let words: Vec<usize> = d.words.iter().map(|&w| w.min(l)).collect();
        acc.add(
            Term::Corr,
            correlation_loss(attn.clone(), &visited, &words).mul_scalar(frac),
        );
    }
}

/// Cross-entropy of the labelled rows of `logits` `[R, K]`, each row weighted by
/// `weight(label)`, summed and divided by `batch`: `L_IL` with the expert's tokens, `L_OG`
/// with the target object's index.
fn labelled_ce(
    logits: &Tensor<2>,
    labels: &[Option<usize>],
    weight: impl Fn(usize) -> f32,
    batch: usize,
    device: &Device,
) -> Option<Tensor<1>> {
    let rows: Vec<usize> = (0..labels.len()).filter(|&r| labels[r].is_some()).collect();
    if rows.is_empty() {
        return None;
    }
    let picked_labels: Vec<usize> = rows.iter().map(|&r| labels[r].unwrap()).collect();
    let targets = ints(picked_labels.iter().map(|&l| l as i64).collect(), device);
    let picked = logits
        .clone()
        .select(0, ints(rows.iter().map(|&r| r as i64).collect(), device));
    let weights: Vec<f32> = picked_labels.iter().map(|&l| weight(l)).collect();
    // Unweighted: the mean as before, so that runs at `il_stop = 1` repeat bit for bit.
    if weights.iter().all(|&w| w == 1.0) {
        return Some(imitation_loss(picked, targets).mul_scalar(rows.len() as f32 / batch as f32));
    }
    Some(
        weighted_imitation_loss(picked, targets, floats(weights, device))
            .mul_scalar(1.0 / batch as f32),
    )
}

/// `L_IL` of the rows the expert labelled, stop labels ([`STOP_TOKEN`]) weighted `il_stop`.
fn imitation_term(
    d: &DecisionStep,
    o: &StepOutput,
    il_stop: f64,
    batch: usize,
    device: &Device,
) -> Option<Tensor<1>> {
    let weight = |token: usize| {
        if token == STOP_TOKEN {
            il_stop as f32
        } else {
            1.0
        }
    };
    labelled_ce(&o.logits, &d.expert, weight, batch, device)
}

/// `L_OG` of the rows standing at a goal that shows the target object (REVERIE).
fn grounding_term(
    d: &DecisionStep,
    o: &StepOutput,
    batch: usize,
    device: &Device,
) -> Option<Tensor<1>> {
    labelled_ce(
        o.object_logits.as_ref()?,
        &d.object_target,
        |_| 1.0,
        batch,
        device,
    )
}

/// `L_KD` of a decision step whose rows carry the teachers' probabilities
/// ([`DecisionStep::soft`]): each row's cross-entropy against them, summed and divided by
/// `batch` (as `L_IL`: a mean over the step's rows scaled by `rows / batch`).
fn distillation_term(
    d: &DecisionStep,
    o: &StepOutput,
    batch: usize,
    device: &Device,
) -> Option<Tensor<1>> {
    if d.soft.is_empty() || d.soft.len() != d.rows.len() {
        return None;
    }
    let [r, n] = o.logits.dims();
    let mut target = vec![0.0f32; r * n];
    for (row, soft) in d.soft.iter().enumerate() {
        target[row * n..row * n + soft.len()].copy_from_slice(soft);
    }
    let target = floats(target, device).reshape([r, n]);
    Some(distillation_loss(o.logits.clone(), target).mul_scalar(1.0 / batch as f32))
}

/// DAgger's objective (docs/DESIGN.md 5) of one rollout, from the model's outputs `outs` at its
/// decisions ([`crate::replay`]). `d0`: each episode's start distance.
pub fn dagger_objective(
    r: &Rollout,
    outs: &[StepOutput],
    w: &LossWeights,
    d0: &[f64],
    batch: usize,
    device: &Device,
) -> Option<Objective> {
    let mut acc = Acc::new();
    for (d, o) in r.decisions.iter().zip(outs) {
        shared_terms(&mut acc, d, o, d0, batch, device);
        if let Some(t) = imitation_term(d, o, w.il_stop, batch, device) {
            acc.add(Term::Il, t);
        }
        if let Some(t) = grounding_term(d, o, batch, device) {
            acc.add(Term::Og, t);
        }
        if let Some(t) = distillation_term(d, o, batch, device) {
            acc.add(Term::Distill, t);
        }
    }
    acc.finish(|t| match t {
        Term::Mode => w.mode,
        Term::Progress => w.progress,
        Term::Corr => w.corr,
        Term::Il => w.il,
        Term::Og => w.og,
        Term::Distill => w.distill,
        // DAgger adds no reinforcement terms.
        Term::Rl | Term::NegEntropy | Term::Critic => 0.0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar(t: Tensor<1>) -> f64 {
        t.into_scalar::<f32>() as f64
    }

    #[test]
    fn stop_labels_weigh_il_stop_and_unlabelled_rows_nothing() {
        let d = me_model::DeviceKind::Ndarray.device(false);
        // Row 0 labelled stop with p = 1/2, row 1 unlabelled, row 2 labelled token 1 with
        // p = 3/4; a batch of 2 episodes.
        let logits = Tensor::<2>::from_floats([[0.0, 0.0], [5.0, -5.0], [0.0, 3.0f32.ln()]], &d);
        let labels = [Some(STOP_TOKEN), None, Some(1)];
        let (ce_stop, ce_move) = (2.0f64.ln(), (4.0f64 / 3.0).ln());
        let stop3 = |t: usize| if t == STOP_TOKEN { 3.0 } else { 1.0 };
        let plain = labelled_ce(&logits, &labels, |_| 1.0, 2, &d).unwrap();
        let weighted = labelled_ce(&logits, &labels, stop3, 2, &d).unwrap();
        assert!((scalar(plain) - (ce_stop + ce_move) / 2.0).abs() < 1e-5);
        assert!((scalar(weighted) - (3.0 * ce_stop + ce_move) / 2.0).abs() < 1e-5);
        assert!(labelled_ce(&logits, &[None, None, None], stop3, 2, &d).is_none());
    }
}
