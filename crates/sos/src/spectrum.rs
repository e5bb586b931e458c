//! The Scene Object Spectrum of a viewpoint (Sec. 3.3, docs/DESIGN.md 3.2-3.4): per category a
//! binary panorama mask, its 2D FFT, `ln(1 + |F|)`, the mean over vertical frequencies, the
//! first `eta` horizontal frequencies, divided by `ln(1 + W * H)`.

use crate::config::{InvalidConfig, SosConfig};
use crate::pano::{rect_cells, view_box_to_pano, BoxProblem, PanoRect};
use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};
use serde::Serialize;
use std::collections::HashMap;
use std::sync::Arc;

/// One object box seen in one discrete view: mpcat40 `category` (1..=40; 0 = unknown name),
/// `view` (0..36) and `[x, y, w, h]` in that view's 640 x 480 image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewBox {
    pub category: u8,
    pub view: usize,
    pub bbox: [f64; 4],
}

/// A SOS matrix `[K, eta]`, row-major; row `k` belongs to the config's `k`-th category.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Sos {
    pub rows: usize,
    pub eta: usize,
    pub data: Vec<f32>,
}

impl Sos {
    pub fn zeros(rows: usize, eta: usize) -> Self {
        Sos {
            rows,
            eta,
            data: vec![0.0; rows * eta],
        }
    }

    pub fn row(&self, k: usize) -> &[f32] {
        &self.data[k * self.eta..(k + 1) * self.eta]
    }

    /// Rows with a non-zero entry (the categories present).
    pub fn present(&self) -> Vec<usize> {
        (0..self.rows)
            .filter(|&k| self.row(k).iter().any(|&v| v != 0.0))
            .collect()
    }
}

/// Boxes left out of a spectrum, counted by reason (bad input is skipped, not fatal).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Skipped {
    pub not_finite: usize,
    pub not_positive: usize,
    pub outside_image: usize,
    pub bad_view: usize,
    /// Category 0 (a raw name with no mpcat40 class) or a category without a row.
    pub unknown_category: usize,
}

impl Skipped {
    pub fn total(&self) -> usize {
        self.not_finite
            + self.not_positive
            + self.outside_image
            + self.bad_view
            + self.unknown_category
    }

    pub fn add(&mut self, o: &Skipped) {
        self.not_finite += o.not_finite;
        self.not_positive += o.not_positive;
        self.outside_image += o.outside_image;
        self.bad_view += o.bad_view;
        self.unknown_category += o.unknown_category;
    }

    fn count(&mut self, p: BoxProblem) {
        match p {
            BoxProblem::NotFinite => self.not_finite += 1,
            BoxProblem::NotPositive => self.not_positive += 1,
            BoxProblem::OutsideImage => self.outside_image += 1,
            BoxProblem::BadView => self.bad_view += 1,
        }
    }
}

/// Computes spectra with FFT plans and buffers made once. Not `Sync`: use one per thread
/// (clones share the plans).
#[derive(Clone)]
pub struct SosExtractor {
    config: SosConfig,
    width: usize,
    height: usize,
    row_fft: Arc<dyn Fft<f64>>,
    col_fft: Arc<dyn Fft<f64>>,
    scratch: Vec<Complex<f64>>,
    norm: f64,
}

impl SosExtractor {
    /// Fails on a config that [`SosConfig::validate`] rejects.
    pub fn new(config: &SosConfig) -> Result<Self, InvalidConfig> {
        config.validate().map_err(InvalidConfig)?;
        let (width, height) = (config.width(), config.height());
        let mut planner = FftPlanner::new();
        let row_fft = planner.plan_fft_forward(width);
        let col_fft = planner.plan_fft_forward(height);
        let scratch_len = row_fft
            .get_inplace_scratch_len()
            .max(col_fft.get_inplace_scratch_len());
        Ok(SosExtractor {
            config: config.clone(),
            width,
            height,
            row_fft,
            col_fft,
            scratch: vec![Complex::default(); scratch_len],
            norm: (1.0 + (width * height) as f64).ln(),
        })
    }

    pub fn config(&self) -> &SosConfig {
        &self.config
    }

    /// Mask size `(W, H)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// The SOS of one viewpoint from its view boxes; bad boxes are skipped and counted.
    pub fn spectrum(&mut self, boxes: &[ViewBox]) -> (Sos, Skipped) {
        let mut skipped = Skipped::default();
        let mut rects: Vec<Vec<PanoRect>> = vec![Vec::new(); self.config.rows().len()];
        for b in boxes {
            let Some(row) = self.config.row_of(b.category) else {
                skipped.unknown_category += 1;
                continue;
            };
            match view_box_to_pano(b.view, b.bbox, self.width, self.height) {
                Ok(r) => rects[row].push(r),
                Err(p) => skipped.count(p),
            }
        }
        (self.from_rects(&rects), skipped)
    }

    /// The SOS of panorama rectangles given per row (used for references and synthetic
    /// placements too).
    pub fn from_rects(&mut self, rects: &[Vec<PanoRect>]) -> Sos {
        let eta = self.config.eta;
        let mut sos = Sos::zeros(rects.len(), eta);
        for (k, rs) in rects.iter().enumerate() {
            if !rs.is_empty() {
                let mask = self.mask(rs);
                let row = self.row_spectrum(&mask);
                sos.data[k * eta..(k + 1) * eta].copy_from_slice(&row);
            }
        }
        sos
    }

    /// The union of the rectangles as a `H x W` bit mask, one `Vec<bool>` per row.
    fn mask(&self, rects: &[PanoRect]) -> Vec<Vec<bool>> {
        let (w, h) = (self.width, self.height);
        let mut m = vec![vec![false; w]; h];
        for r in rects {
            let (c0, ncols, r0, r1) = rect_cells(r, w, h);
            for row in &mut m[r0..=r1] {
                for i in 0..ncols {
                    row[(c0 + i as i64).rem_euclid(w as i64) as usize] = true;
                }
            }
        }
        m
    }

    /// `mean_v ln(1 + |FFT2(mask)|)` over the first `eta` horizontal frequencies, normalised.
    /// A mask is a union of rectangles, so most rows repeat: each distinct row is transformed
    /// once, and only the `eta` kept columns get the vertical transform.
    fn row_spectrum(&mut self, mask: &[Vec<bool>]) -> Vec<f32> {
        let (w, h, eta) = (self.width, self.height, self.config.eta);
        let mut distinct: HashMap<&[bool], usize> = HashMap::new();
        let mut spectra: Vec<Vec<Complex<f64>>> = Vec::new();
        let mut which: Vec<Option<usize>> = Vec::with_capacity(h);
        for row in mask {
            if !row.iter().any(|&b| b) {
                which.push(None);
                continue;
            }
            let next = spectra.len();
            let id = *distinct.entry(row.as_slice()).or_insert(next);
            if id == next {
                let mut buf: Vec<Complex<f64>> = row
                    .iter()
                    .map(|&b| Complex::new(if b { 1.0 } else { 0.0 }, 0.0))
                    .collect();
                self.row_fft
                    .process_with_scratch(&mut buf, &mut self.scratch[..]);
                buf.truncate(eta);
                spectra.push(buf);
            }
            which.push(Some(id));
        }
        let mut col = vec![Complex::default(); h];
        let mut out = vec![0.0f32; eta];
        debug_assert!(eta <= w);
        for (j, o) in out.iter_mut().enumerate() {
            for (c, id) in col.iter_mut().zip(&which) {
                *c = id.map_or(Complex::default(), |i| spectra[i][j]);
            }
            self.col_fft
                .process_with_scratch(&mut col, &mut self.scratch[..]);
            let sum: f64 = col.iter().map(|z| (1.0 + z.norm_sqr().sqrt()).ln()).sum();
            *o = (sum / h as f64 / self.norm) as f32;
        }
        out
    }
}

/// `scene_object_spectrum(boxes, config)`: the SOS of one viewpoint (Sec. 3.3). For many
/// viewpoints keep one [`SosExtractor`] per thread instead, so FFT plans are reused.
pub fn scene_object_spectrum(
    boxes: &[ViewBox],
    config: &SosConfig,
) -> Result<(Sos, Skipped), InvalidConfig> {
    Ok(SosExtractor::new(config)?.spectrum(boxes))
}
