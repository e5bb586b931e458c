//! One backward pass reaches every parameter of the agent.

use burn::module::{Module, ModuleVisitor, Param};
use burn::prelude::*;
use burn::tensor::Gradients;
use me_model::agent::AgentConfig;
use me_model::fixtures::{step_input, word_batch, StepShape};

struct Check<'a> {
    grads: &'a Gradients,
    total: usize,
    zero: Vec<String>,
}

impl ModuleVisitor for Check<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        self.total += 1;
        let g = param.val().grad(self.grads);
        let nonzero = g.is_some_and(|g| g.abs().sum().into_scalar::<f32>() > 0.0);
        if !nonzero {
            self.zero
                .push(format!("{:?} {:?}", param.id, param.val().dims()));
        }
    }
}

#[test]
fn every_parameter_gets_a_gradient() {
    let dev = me_model::DeviceKind::Ndarray.device(true);
    let c = AgentConfig::small(50)
        .with_dropout(0.0)
        .with_bidirectional(true);
    let agent = c.init(&dev);
    let shape = StepShape {
        b: 3,
        n: 6,
        l: 8,
        o: 4,
    };
    let (ids, mask) = word_batch(50, shape.b, shape.l, &dev);
    let words = agent.encode_language(ids, mask.clone());
    let out = agent.step(step_input(&c, shape, words, mask, &dev));
    let mut loss = out.logits.clone().clamp_min(-10.0).sum()
        + out.s_mode.clone().sum()
        + out.progress.clone().sum()
        + out.value.clone().sum()
        + out.object_logits.clone().unwrap().clamp_min(-10.0).sum();
    loss = loss + out.states.clone().powi_scalar(2).mean();
    // The panorama encoder is used outside `step` (node embeddings come from it).
    let views = Tensor::<3>::random(
        [2, 36, 80],
        burn::tensor::Distribution::Normal(0.0, 1.0),
        &dev,
    );
    let angles = Tensor::<3>::random(
        [2, 36, 4],
        burn::tensor::Distribution::Normal(0.0, 1.0),
        &dev,
    );
    let nav = Tensor::<2, Int>::from_data(
        burn::tensor::TensorData::new((0..72).map(|i| (i % 3) as i64).collect::<Vec<_>>(), [2, 36]),
        &dev,
    );
    loss = loss
        + agent
            .encode_panorama(views, angles, nav)
            .powi_scalar(2)
            .mean();
    let grads = loss.backward();
    let mut check = Check {
        grads: &grads,
        total: 0,
        zero: Vec::new(),
    };
    agent.visit(&mut check);
    assert!(check.total > 50, "{} parameters", check.total);
    assert!(
        check.zero.is_empty(),
        "no gradient for {} of {}: {:?}",
        check.zero.len(),
        check.total,
        check.zero
    );
}
