//! Helpers shared by the export tests (`io.rs`, `export_options.rs`).

use burn::prelude::*;
use me_model::agent::AgentConfig;
use me_model::fixtures::{step_input, word_batch, StepShape};

/// The backend the export tests run on.
pub fn device() -> Device {
    me_model::DeviceKind::Ndarray.device(false)
}

/// A small agent without dropout, so its decisions are repeatable.
pub fn config() -> AgentConfig {
    AgentConfig::small(40).with_dropout(0.0)
}

/// The step logits of `agent` on a fixed two-episode input: equal logits, equal weights.
pub fn logits(agent: &me_model::Agent, c: &AgentConfig, dev: &Device) -> Vec<f32> {
    let shape = StepShape {
        b: 2,
        n: 5,
        l: 6,
        o: 3,
    };
    let (ids, mask) = word_batch(40, shape.b, shape.l, dev);
    let words = agent.encode_language(ids, mask.clone());
    // Same seed for the random features of both calls.
    burn::tensor::Tensor::<1>::zeros([1], dev);
    let mut input = step_input(c, shape, words, mask, dev);
    input.map.node_visual = input.map.node_visual.zeros_like().add_scalar(0.5);
    input.map.node_location = input.map.node_location.zeros_like().add_scalar(0.1);
    input.map.distances = input.map.distances.zeros_like().add_scalar(2.0);
    input.map.objects = None;
    agent.step(input).logits.into_data().try_to_vec().unwrap()
}
