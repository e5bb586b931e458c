//! The panorama encoder's inputs from a batch of observations (Sec. 3.2, Fig. 3): the 36 view
//! features, their angles relative to the agent's heading and their navigability.

use crate::rollout::PanoramaRecord;
use burn::prelude::*;
use burn::tensor::TensorData;
use me_env::batch::Observation;
use me_env::geometry::{view_elevation, view_heading, VIEWS};
use me_model::pano::ANGLE_DIM;

/// Tensors of one panorama batch: views `[B, 36, F]`, angles `[B, 36, 4]`, nav types `[B, 36]`.
pub struct PanoramaBatch {
    pub views: Tensor<3>,
    pub angles: Tensor<3>,
    pub nav: Tensor<2, Int>,
}

/// `[36, 4]` sin/cos of each view's heading relative to `heading`, sin/cos of its elevation.
pub fn view_angles(heading: f64) -> Vec<f32> {
    let mut out = Vec::with_capacity(VIEWS * ANGLE_DIM);
    for v in 0..VIEWS {
        let (h, e) = (view_heading(v) - heading, view_elevation(v));
        out.extend_from_slice(&[
            h.sin() as f32,
            h.cos() as f32,
            e.sin() as f32,
            e.cos() as f32,
        ]);
    }
    out
}

/// `[36]` navigability: 1 for a view facing a navigable candidate, else 0.
pub fn nav_types(obs: &Observation) -> Vec<i64> {
    let mut nav = vec![0i64; VIEWS];
    for c in &obs.candidates {
        nav[c.view_index] = 1;
    }
    nav
}

/// The panorama inputs of `obs` (all with the same feature width `f`).
pub fn panorama_batch(obs: &[&Observation], f: usize, device: &Device) -> PanoramaBatch {
    let items = obs
        .iter()
        .map(|o| (o.features.as_slice(), o.heading, nav_types(o)));
    batch(items, obs.len(), f, device)
}

/// The panorama inputs of recorded panoramas (the batched training pass).
pub fn recorded_batch(p: &[&PanoramaRecord], f: usize, device: &Device) -> PanoramaBatch {
    let items = p
        .iter()
        .map(|r| (r.features.as_slice(), r.heading, r.nav.clone()));
    batch(items, p.len(), f, device)
}

/// `b` panoramas of (features `[36, F]`, heading, navigability) as tensors.
fn batch<'a>(
    items: impl Iterator<Item = (&'a [f32], f64, Vec<i64>)>,
    b: usize,
    f: usize,
    device: &Device,
) -> PanoramaBatch {
    let mut views = Vec::with_capacity(b * VIEWS * f);
    let mut angles = Vec::with_capacity(b * VIEWS * ANGLE_DIM);
    let mut nav = Vec::with_capacity(b * VIEWS);
    for (features, heading, types) in items {
        debug_assert_eq!(features.len(), VIEWS * f);
        views.extend_from_slice(features);
        angles.extend(view_angles(heading));
        nav.extend(types);
    }
    PanoramaBatch {
        views: Tensor::from_data(TensorData::new(views, [b, VIEWS, f]), device),
        angles: Tensor::from_data(TensorData::new(angles, [b, VIEWS, ANGLE_DIM]), device),
        nav: Tensor::from_data(TensorData::new(nav, [b, VIEWS]), device),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_are_relative_to_the_heading() {
        // Facing east (pi/2): view 15 (east, level) is straight ahead.
        let a = view_angles(std::f64::consts::FRAC_PI_2);
        let v = &a[15 * 4..16 * 4];
        assert!(v[0].abs() < 1e-6 && (v[1] - 1.0).abs() < 1e-6, "{v:?}");
        assert!(v[2].abs() < 1e-6 && (v[3] - 1.0).abs() < 1e-6);
        // View 3 is east looking down 30 degrees.
        let d = &a[3 * 4..4 * 4];
        assert!((d[2] + 0.5).abs() < 1e-6, "{d:?}");
    }
}
