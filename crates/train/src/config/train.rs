//! The `train` section: schedule, optimiser, DAgger and A2C settings, loss weights, the run
//! folder.

use crate::exploit::ExploitPolicy;
use crate::rl::RewardKind;
use crate::walk::StopRule;
use me_model::io::Precision;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LossWeights {
    pub mode: f64,
    pub progress: f64,
    pub corr: f64,
    pub il: f64,
    /// Within `L_IL`, the weight of the decisions whose expert label is stop (at a goal, or
    /// the rare decision with nothing left to explore; 1 = the paper's plain cross-entropy).
    /// The stop label comes once per episode against a move at every other decision, and the
    /// stop token shares one softmax with every frontier node.
    pub il_stop: f64,
    pub og: f64,
    /// `L_KD`: cross-entropy of the exploration logits against the mean probabilities of the
    /// `train.distill_from` teachers at the same decision (knowledge distillation, Hinton et
    /// al. 2015); only the sampled rollout's decisions carry those targets.
    pub distill: f64,
}

/// Algorithm 1's mode gate as the paper sets it (Sec. 3.2): exploit where `P_explore < 0.5`.
pub const PAPER_EXPLORE_GATE: f64 = 0.5;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    pub iters: usize,
    pub batch_size: usize,
    /// Data-parallel worker threads per iteration (the batch is split between them, the
    /// gradients summed): 2 uses both cores of a 2-core machine. A run repeats exactly for
    /// the same `seed` and `workers`.
    pub workers: usize,
    pub lr: f64,
    /// The language encoder's learning rate as a multiple of `lr` (on the same schedule): a
    /// pretrained encoder's layers that learn (`model.tune_language_layers`) usually want
    /// far less than layers trained from scratch, e.g. 0.1.
    pub language_lr_scale: f64,
    pub warmup_iters: usize,
    pub weight_decay: f64,
    /// Global gradient-norm clip.
    pub grad_clip: f64,
    /// Step budget `T` per episode (exploitation steps count too).
    pub max_steps: usize,
    /// Weight of the teacher-forced rollout: DAgger's, and A2C's imitation term `lambda L_IL`
    /// (VLN-HAMT: 0.2); the student rollout samples.
    pub ml_weight: f64,
    /// DAgger: weight of the sampled student rollout (DUET: 1).
    pub student_weight: f64,
    /// DAgger: iterations of teacher forcing alone before the student rollout joins (0 = from
    /// the first). A model from scratch learns fastest from the teacher; the student's own
    /// off-path states are what calibrate the mode selector.
    pub student_from: usize,
    pub loss: LossWeights,
    /// DAgger: the student rollout's own term weights (default: `loss`). E.g. `il = 0` lets the
    /// student's off-path states teach the mode selector and progress monitor without
    /// retraining the explorer on the expert's labels.
    pub student_loss: Option<LossWeights>,
    /// A2C finetuning after `iters` DAgger iterations.
    pub a2c_iters: usize,
    /// The first this many A2C iterations train the critic (and the other terms) but not the
    /// actor's `L_RL`: a DAgger checkpoint's critic is untrained, and advantages against it
    /// are noise that the policy would follow.
    pub a2c_critic_warmup: usize,
    pub gamma: f64,
    pub entropy: f64,
    /// A2C's reward recipe (`crate::rl`): `fidelity` (VLN-HAMT's) or `progress`.
    pub a2c_reward: RewardKind,
    pub exploit: ExploitPolicy,
    /// Where an evaluated episode ends once the agent stops or its budget runs out: `here`
    /// (Algorithm 1), `best_stop` (the visited node of highest stop probability, as DUET)
    /// or `best_progress` (of highest progress estimate). Training rollouts always stop
    /// where they stand.
    pub stop_rule: StopRule,
    /// Evaluation: the greedy agent also stops wherever its stop probability reaches this
    /// threshold, not only where the stop token wins the argmax (unset = argmax only). The
    /// stop token competes with every frontier node and rarely wins outright; pick the
    /// threshold on val_seen (`scripts/diagnose/stop_threshold.py` sweeps it from two
    /// evaluations). Training rollouts never use it.
    pub stop_threshold: Option<f64>,
    /// The mode gate of Algorithm 1 (Sec. 3.2): a policy other than `none` takes its local goal
    /// when `P_explore` falls below this. The paper's 0.5 by default; lower exploits only
    /// where the mode selector is surer the agent has gone wrong (0 never exploits). It
    /// calibrates one head, as the stop threshold does, and is chosen on val_seen the same way
    /// (`eval --explore-gate`); unlike the threshold it also applies to the student and A2C
    /// rollouts of training, so a run trains with the gate it sets.
    pub explore_gate: f64,
    /// Evaluation and validations: the greedy agent charges each choice this many nats per
    /// metre it would walk along the map, `argmax_j log p_j - travel_cost * d_j` (0 = the
    /// plain argmax; `me_train::travel`). The global action space jumps back to far frontier
    /// nodes, which SPL charges; choose it on val_seen (`eval --travel-cost`). Training
    /// rollouts, which sample, never use it.
    pub travel_cost: f64,
    /// Teacher rollouts leave the ground-truth path at a step with this probability
    /// (mode-selector demonstrations).
    pub detour: f64,
    /// Environmental dropout of the view-feature channels in training rollouts (per episode,
    /// the same channels in every view; 0 = off). See `RolloutOptions::feature_dropout`.
    pub feature_dropout: f64,
    /// The share of each batch drawn from `data.augment` (EnvDrop alternates real and
    /// augmented batches: 0.5); ignored without augmented data.
    pub augment_share: f64,
    /// Polyak averaging (`crate::ema`): the decay of an exponential moving average of the
    /// weights, which validation, `best.bpk` and the export's `ema.safetensors` use (0 = off;
    /// 0.999 averages about the last 1,000 updates).
    pub ema_decay: f64,
    /// With `ema_decay`, also validate the raw weights, logged as `<split>:raw`: what the
    /// average buys, measured in the same run.
    pub ema_validate_raw: bool,
    /// Weights to start from (`.bpk` of a run or exported `.safetensors`), e.g. the DAgger
    /// checkpoint that A2C finetunes.
    pub init: Option<PathBuf>,
    /// Teachers to distil (`L_KD`, weighted `loss.distill`): exported or run weights, each with
    /// the run config beside it, read forward-only at every decision of the sampled student
    /// rollout; their mean exploration probabilities are the targets. An ensemble's gain then
    /// lives in one agent, at one forward pass per decision.
    pub distill_from: Vec<PathBuf>,
    /// Checkpoint (and evaluate the val splits) every this many iterations.
    pub checkpoint_every: usize,
    /// The float type of the run's `export/` weights: `"f32"` (default) or `"f16"`, half the
    /// size, for a larger agent whose export must stay small enough to commit. Training,
    /// checkpoints and validation stay f32; `--resume-from` widens an f16 export back.
    pub export_precision: Precision,
    /// Episodes per val split evaluated during training (0 = all; `eval` always runs all).
    pub eval_episodes: usize,
    pub eval_batch: usize,
    /// The split whose SPL picks `best.bpk`.
    pub select_split: String,
    /// Run folder: checkpoints, metrics.jsonl, eval outputs.
    pub out: PathBuf,
}

impl LossWeights {
    /// Every weight finite and non-negative; `section` names the table in the error
    /// (`train.loss` or `train.student_loss`).
    pub fn validate(&self, section: &str) -> Result<(), String> {
        for (k, w) in [
            ("mode", self.mode),
            ("progress", self.progress),
            ("corr", self.corr),
            ("il", self.il),
            ("il_stop", self.il_stop),
            ("og", self.og),
            ("distill", self.distill),
        ] {
            if !(w.is_finite() && w >= 0.0) {
                return Err(format!("{section}.{k} = {w} must be a non-negative number"));
            }
        }
        Ok(())
    }
}

impl Default for LossWeights {
    fn default() -> Self {
        LossWeights {
            mode: 1.0,
            progress: 1.0,
            corr: 1.0,
            il: 1.0,
            il_stop: 1.0,
            og: 1.0,
            distill: 1.0,
        }
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            iters: 1000,
            batch_size: 8,
            workers: 1,
            lr: 1e-4,
            language_lr_scale: 1.0,
            warmup_iters: 100,
            weight_decay: 0.01,
            grad_clip: 2.0,
            max_steps: 15,
            ml_weight: 0.2,
            student_weight: 1.0,
            student_from: 0,
            loss: LossWeights::default(),
            student_loss: None,
            a2c_iters: 0,
            a2c_critic_warmup: 0,
            gamma: 0.9,
            entropy: 0.01,
            a2c_reward: RewardKind::Fidelity,
            exploit: ExploitPolicy::Spectral,
            stop_rule: StopRule::Here,
            stop_threshold: None,
            explore_gate: PAPER_EXPLORE_GATE,
            travel_cost: 0.0,
            detour: 0.2,
            feature_dropout: 0.0,
            augment_share: 0.5,
            ema_decay: 0.0,
            ema_validate_raw: true,
            init: None,
            distill_from: Vec::new(),
            checkpoint_every: 200,
            export_precision: Precision::F32,
            eval_episodes: 0,
            eval_batch: 16,
            select_split: "val_unseen".into(),
            out: PathBuf::from("checkpoints/run"),
        }
    }
}
