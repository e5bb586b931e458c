//! Optimisation helpers (docs/DESIGN.md 5): global-norm gradient clipping — burn's
//! `GradientClippingConfig::Norm` clips each tensor on its own — and warm-up + linear decay.

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::prelude::*;

struct SquaredNorm<'a> {
    grads: &'a GradientsParams,
    sum: f64,
}

impl ModuleVisitor for SquaredNorm<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.get::<D>(param.id) {
            self.sum += g.powi_scalar(2).sum().into_scalar::<f32>() as f64;
        }
    }
}

struct Scale<'a> {
    grads: &'a mut GradientsParams,
    factor: f32,
}

impl ModuleVisitor for Scale<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.grads.remove::<D>(param.id) {
            self.grads.register(param.id, g.mul_scalar(self.factor));
        }
    }
}

struct Take<'a> {
    from: &'a mut GradientsParams,
    into: GradientsParams,
}

impl ModuleVisitor for Take<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if let Some(g) = self.from.remove::<D>(param.id) {
            self.into.register(param.id, g);
        }
    }
}

/// Moves the gradients of `part`'s parameters out of `grads`, for a step of their own at
/// another learning rate (`train.language_lr_scale`).
pub fn take_grads<M: Module>(part: &M, grads: &mut GradientsParams) -> GradientsParams {
    let mut t = Take {
        from: grads,
        into: GradientsParams::new(),
    };
    part.visit(&mut t);
    t.into
}

/// The L2 norm of all gradients of `module` together.
pub fn global_grad_norm<M: Module>(module: &M, grads: &GradientsParams) -> f64 {
    let mut v = SquaredNorm { grads, sum: 0.0 };
    module.visit(&mut v);
    v.sum.sqrt()
}

/// Scales every gradient by `max_norm / norm` when the global norm exceeds `max_norm`;
/// returns the norm before clipping (for the log).
pub fn clip_global_norm<M: Module>(module: &M, grads: &mut GradientsParams, max_norm: f64) -> f64 {
    let norm = global_grad_norm(module, grads);
    if norm > max_norm && norm.is_finite() {
        let mut s = Scale {
            grads,
            factor: (max_norm / norm) as f32,
        };
        module.visit(&mut s);
    }
    norm
}

/// Learning rate at iteration `it` (0-based): linear warm-up over `warmup` iterations to
/// `peak`, then linear decay to 0 at `total`.
pub fn learning_rate(it: usize, warmup: usize, total: usize, peak: f64) -> f64 {
    if warmup > 0 && it < warmup {
        return peak * (it + 1) as f64 / warmup as f64;
    }
    let rest = total.saturating_sub(warmup).max(1) as f64;
    peak * (1.0 - (it.saturating_sub(warmup)) as f64 / rest).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::LinearConfig;

    #[test]
    fn clipping_is_global_not_per_tensor() {
        let dev = me_model::DeviceKind::Ndarray.device(true);
        let lin = LinearConfig::new(3, 2).init(&dev);
        let x = Tensor::<2>::from_floats([[1.0, 2.0, 3.0]], &dev);
        let loss = lin.forward(x).sum().mul_scalar(10.0);
        let mut grads = GradientsParams::from_grads(loss.backward(), &lin);
        // d loss / d W = 10 * x for each output column, d / d b = 10: norm^2 = 100 * (2 * 14 + 2).
        let want = (100.0f64 * 30.0).sqrt();
        assert!((global_grad_norm(&lin, &grads) - want).abs() < 1e-3);
        let before = clip_global_norm(&lin, &mut grads, 1.0);
        assert!((before - want).abs() < 1e-3);
        assert!(
            (global_grad_norm(&lin, &grads) - 1.0).abs() < 1e-5,
            "clipped to norm 1"
        );
        // Under the limit nothing changes.
        assert!((clip_global_norm(&lin, &mut grads, 5.0) - 1.0).abs() < 1e-5);
        assert!((global_grad_norm(&lin, &grads) - 1.0).abs() < 1e-5);
    }

    #[test]
    fn taking_a_parts_gradients_leaves_the_rest() {
        let dev = me_model::DeviceKind::Ndarray.device(true);
        let (a, b) = (
            LinearConfig::new(3, 2).init(&dev),
            LinearConfig::new(2, 1).init(&dev),
        );
        let x = Tensor::<2>::from_floats([[1.0, 2.0, 3.0]], &dev);
        let loss = b.forward(a.forward(x)).sum();
        let mut grads = GradientsParams::from_grads(loss.backward(), &vec![a.clone(), b.clone()]);
        assert_eq!(grads.len(), 4);
        let of_a = take_grads(&a, &mut grads);
        assert_eq!((of_a.len(), grads.len()), (2, 2));
        assert!(of_a.get::<2>(a.weight.id).is_some() && grads.get::<2>(a.weight.id).is_none());
        assert!(grads.get::<2>(b.weight.id).is_some());
    }

    #[test]
    fn warm_up_then_linear_decay() {
        assert_eq!(learning_rate(0, 4, 12, 1.0), 0.25);
        assert_eq!(learning_rate(3, 4, 12, 1.0), 1.0);
        assert_eq!(learning_rate(4, 4, 12, 1.0), 1.0);
        assert_eq!(learning_rate(8, 4, 12, 1.0), 0.5);
        assert_eq!(learning_rate(12, 4, 12, 1.0), 0.0);
        assert_eq!(learning_rate(20, 4, 12, 1.0), 0.0);
        assert_eq!(learning_rate(0, 0, 10, 2.0), 2.0);
    }
}
