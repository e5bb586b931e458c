//! Polyak averaging of the trained weights (`train.ema_decay`): an exponential moving average
//! `avg <- d * avg + (1 - d) * w` of every trainable parameter after each optimiser step,
//! with the usual warm-up `d_t = min(d, (1 + t) / (10 + t))` over the average's `t` updates so
//! that it leaves its starting weights quickly. Validation, `best.bpk` and the export's
//! `ema.safetensors` use the average; training continues on the raw weights.
//!
//! Why: with batch 8, checkpoints 500 iterations apart differ by up to 8 SR on the selection
//! split (docs/RESULTS.md, "A longer DAgger run"); an average over the last ~1/(1-d) updates
//! trades that noise for a lag.

use crate::checkpoint::{RunDir, RunState};
use crate::error::Result;
use crate::trainer::Start;
use burn::module::{Module, ModuleMapper, ModuleVisitor, Param, ParamId};
use burn::prelude::*;
use me_model::io::{load_checkpoint, load_weights};
use me_model::Agent;
use std::collections::HashMap;

/// The running average: a detached copy of the agent (no autodiff) and how many updates it
/// has averaged.
pub struct Ema {
    pub agent: Agent,
    pub decay: f64,
    pub updates: usize,
}

/// Flattened copies of the trainable parameters (frozen ones, e.g. a frozen MiniLM, never
/// change and are left out).
struct Trainable {
    weights: HashMap<ParamId, Tensor<1>>,
}

impl ModuleVisitor for Trainable {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let t = param.val();
        if t.is_require_grad() {
            self.weights
                .insert(param.id, t.inner().flatten::<1>(0, D - 1));
        }
    }
}

/// `avg <- d * avg + (1 - d) * w` for each parameter `w` holds.
struct Blend {
    weights: HashMap<ParamId, Tensor<1>>,
    decay: f32,
}

impl ModuleMapper for Blend {
    fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
        let Some(w) = self.weights.remove(&param.id) else {
            return param;
        };
        let d = self.decay;
        param.map(|avg| {
            let w = w.reshape(avg.shape());
            avg.mul_scalar(d).add(w.mul_scalar(1.0 - d))
        })
    }
}

/// The decay of update `t` (0-based): `min(decay, (1 + t) / (10 + t))`.
pub fn warmed_decay(decay: f64, t: usize) -> f64 {
    decay.min((1 + t) as f64 / (10 + t) as f64)
}

impl Ema {
    /// An average that starts at `agent`'s weights.
    pub fn new(agent: &Agent, decay: f64) -> Ema {
        Ema {
            agent: agent.valid(),
            decay,
            updates: 0,
        }
    }

    /// The average a run continues with (`agent` already loaded per `start`): `Resume` reloads
    /// the checkpoint `state.ema` names, `FromExport` the export's `ema.safetensors` when it
    /// has one; anything else starts a new average at `agent`.
    pub fn open(
        run: &RunDir,
        start: &Start,
        agent: &Agent,
        state: &RunState,
        decay: f64,
    ) -> Result<Ema> {
        let mut ema = Ema::new(agent, decay);
        let saved = |dir: &std::path::Path| dir.join(crate::checkpoint::EMA_EXPORT);
        let loaded = match (start, &state.ema) {
            (Start::Resume, Some(name)) => {
                load_checkpoint(&mut ema.agent, &run.path(name))?;
                true
            }
            (Start::FromExport(dir), _) if saved(dir).exists() => {
                load_weights(&mut ema.agent, &saved(dir))?;
                true
            }
            _ => false,
        };
        if loaded {
            ema.updates = state.ema_updates;
        }
        Ok(ema)
    }

    /// Points the run state at the average's checkpoint after `iter` iterations.
    pub fn record(&self, state: &mut RunState, iter: usize) {
        state.ema = Some(format!("iter-{iter:06}.ema.bpk"));
        state.ema_updates = self.updates;
    }

    /// Folds the weights of `agent` (the same parameters, after an optimiser step) into the
    /// average.
    pub fn update(&mut self, agent: &Agent) {
        let mut t = Trainable {
            weights: HashMap::new(),
        };
        agent.visit(&mut t);
        let mut blend = Blend {
            weights: t.weights,
            decay: warmed_decay(self.decay, self.updates) as f32,
        };
        self.agent = self.agent.clone().map(&mut blend);
        self.updates += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_decay_warms_up_then_holds() {
        assert!((warmed_decay(0.999, 0) - 0.1).abs() < 1e-12);
        assert!((warmed_decay(0.999, 8) - 0.5).abs() < 1e-12);
        assert_eq!(warmed_decay(0.9, 1000), 0.9);
        assert_eq!(warmed_decay(0.0, 5), 0.0);
    }

    /// Every float parameter, flattened, trainable or not.
    struct All(HashMap<ParamId, Tensor<1>>);
    impl ModuleVisitor for All {
        fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
            let t = param.val().inner().flatten::<1>(0, D - 1);
            self.0.insert(param.id, t);
        }
    }

    /// Mean absolute difference between the float parameters of two agents.
    fn distance(a: &Agent, b: &Agent) -> f32 {
        let collect = |m: &Agent| {
            let mut v = All(HashMap::new());
            m.visit(&mut v);
            v.0
        };
        let (wa, wb) = (collect(a), collect(b));
        assert_eq!(wa.len(), wb.len());
        let (mut sum, mut n) = (0.0, 0);
        for (id, x) in &wa {
            let y = wb[id].clone().to_device(&x.device());
            sum += (x.clone() - y).abs().sum().into_scalar::<f32>();
            n += x.dims()[0];
        }
        sum / n as f32
    }

    /// Adds 1 to every float parameter (same ids), as an optimiser step does: a new leaf
    /// that keeps whether it requires a gradient.
    struct Shift;
    impl ModuleMapper for Shift {
        fn map_float<const D: usize>(&mut self, param: Param<Tensor<D>>) -> Param<Tensor<D>> {
            param.map(|t| {
                let trainable = t.is_require_grad();
                let moved = Tensor::from_inner(t.inner().add_scalar(1.0));
                if trainable {
                    moved.require_grad()
                } else {
                    moved
                }
            })
        }
    }

    #[test]
    fn the_average_lies_between_its_start_and_the_new_weights() {
        let dev = me_model::DeviceKind::Ndarray.device(true);
        let bert = me_model::lang::BertConfig::new()
            .with_vocab_size(40)
            .with_hidden(16)
            .with_layers(1)
            .with_heads(2)
            .with_intermediate(32)
            .with_max_position(16);
        let start = me_model::AgentConfig::new(bert)
            .with_pano_layers(1)
            .with_cross_layers(1)
            .init(&dev);
        let moved = start.clone().map(&mut Shift);
        assert!((distance(&start, &moved) - 1.0).abs() < 1e-5);
        let mut ema = Ema::new(&start, 0.5);
        // Warm-up: the first update uses d = 0.1, so the average moves 90% of the way.
        ema.update(&moved);
        let left = distance(&ema.agent, &moved);
        assert!((left - 0.1).abs() < 1e-4, "{left} left after one update");
        assert_eq!(ema.updates, 1);
        // The second uses d = 2 / 11.
        ema.update(&moved);
        let want = 0.1 * 2.0 / 11.0;
        assert!((distance(&ema.agent, &moved) - want).abs() < 1e-4);
        // Frozen parameters are not averaged: a frozen copy's weights stay where they were.
        let mut frozen = Ema::new(&start.clone().no_grad(), 0.5);
        frozen.update(&moved.clone().no_grad());
        assert!((distance(&frozen.agent, &moved) - 1.0).abs() < 1e-5);
    }
}
