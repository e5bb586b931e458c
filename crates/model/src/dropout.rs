//! Dropout with masks from a generator of the calling thread, so that data-parallel training
//! workers (one thread each) draw reproducible masks: burn's `Dropout::forward` draws from
//! the backend's one process-wide generator, where two workers' draws would interleave in
//! whatever order the threads run. The layers keep burn's `Dropout` as their field (its
//! probability and training flag; weights files are unchanged) and call [`dropout`].
//!
//! [`seed_dropout`] seeds the calling thread's generator; the trainer seeds each worker from
//! (`seed`, iteration, worker), which makes a run a function of its seed and worker count.

use burn::nn::Dropout;
use burn::prelude::*;
use burn::tensor::TensorData;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::cell::RefCell;

thread_local! {
    /// The calling thread's mask generator (seeded by [`seed_dropout`], else from 0).
    static MASKS: RefCell<ChaCha8Rng> = RefCell::new(ChaCha8Rng::seed_from_u64(0));
}

/// Seeds the calling thread's dropout masks.
pub fn seed_dropout(seed: u64) {
    MASKS.with(|m| *m.borrow_mut() = ChaCha8Rng::seed_from_u64(seed));
}

/// `x` with each element kept with probability `1 - p` and scaled by `1 / (1 - p)`, when
/// `d` is training on a device that records gradients (as burn's `Dropout::forward`); `x`
/// unchanged otherwise.
pub fn dropout<const D: usize>(d: &Dropout, x: Tensor<D>) -> Tensor<D> {
    if !d.training.is_enabled() || !x.device().is_autodiff() || d.prob == 0.0 {
        return x;
    }
    let keep = 1.0 - d.prob;
    let scale = (1.0 / keep) as f32;
    let shape = x.shape();
    let n = shape.num_elements();
    let mask: Vec<f32> = MASKS.with(|m| {
        let mut m = m.borrow_mut();
        (0..n)
            .map(|_| if m.gen::<f64>() < keep { scale } else { 0.0 })
            .collect()
    });
    let mask = Tensor::<D>::from_data(TensorData::new(mask, shape), &x.device());
    x * mask
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::DropoutConfig;

    #[test]
    fn masks_repeat_per_seed_and_scale_the_kept_values() {
        let dev = crate::DeviceKind::Ndarray.device(true);
        let d = DropoutConfig::new(0.25).init();
        let x = Tensor::<2>::ones([16, 32], &dev);
        let draw = |seed| {
            seed_dropout(seed);
            dropout(&d, x.clone())
                .into_data()
                .try_to_vec::<f32>()
                .unwrap()
        };
        let (a, b, c) = (draw(3), draw(3), draw(4));
        assert_eq!(a, b);
        assert_ne!(a, c);
        let kept = a.iter().filter(|&&v| v > 0.0).count() as f64 / a.len() as f64;
        assert!((kept - 0.75).abs() < 0.08, "{kept}");
        assert!(a.iter().all(|&v| v == 0.0 || (v - 4.0 / 3.0).abs() < 1e-6));
        // Another thread's draws do not move this thread's generator.
        seed_dropout(3);
        let (d2, x2) = (d.clone(), x.clone());
        std::thread::spawn(move || {
            seed_dropout(9);
            dropout(&d2, x2)
        })
        .join()
        .unwrap();
        assert_eq!(
            dropout(&d, x.clone())
                .into_data()
                .try_to_vec::<f32>()
                .unwrap(),
            a
        );
        // Evaluation devices pass values through.
        let inner = crate::DeviceKind::Ndarray.device(false);
        let y = Tensor::<2>::ones([2, 2], &inner);
        assert_eq!(
            dropout(&d, y).into_data().try_to_vec::<f32>().unwrap(),
            vec![1.0; 4]
        );
    }
}
