//! Reference SOS of an object token (Sec. 3.3 "navigation score", supplementary 1.2): the SOS
//! of one box of the category's median panorama size, alone in the category's row.

use crate::config::{SosConfig, NUM_CATEGORIES, PANO_WIDTH};
use crate::pano::PanoRect;
use crate::spectrum::{Sos, SosExtractor};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Median panorama box size of one category, in full-resolution panorama pixels
/// (2048 x 512 for 360 x 90 degrees), over the training scans' boxes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CategoryStats {
    pub category: u8,
    /// Boxes the medians are taken over.
    pub boxes: usize,
    pub median_width: f64,
    pub median_height: f64,
    /// Median distance (metres) from the viewpoint to the object's 3D position, over the
    /// boxes whose object has one (`objpos.json`); `None` without positions.
    pub median_distance: Option<f64>,
}

/// Per-category box statistics, built once from the training scans and saved as JSON.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SosStats {
    /// Where the boxes came from, e.g. "REVERIE BBox/, 61 training scans".
    pub source: String,
    pub categories: Vec<CategoryStats>,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Collects box sizes per category, then takes medians.
#[derive(Debug, Clone)]
pub struct StatsBuilder {
    sizes: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)>,
}

impl Default for StatsBuilder {
    fn default() -> Self {
        StatsBuilder {
            sizes: vec![Default::default(); NUM_CATEGORIES + 1],
        }
    }
}

impl StatsBuilder {
    /// Adds one box, as a panorama rectangle computed at `pano_width` columns.
    pub fn add(&mut self, category: u8, rect: &PanoRect, pano_width: usize, distance: Option<f64>) {
        let Some(s) = self
            .sizes
            .get_mut(category as usize)
            .filter(|_| category > 0)
        else {
            return;
        };
        // Back to full-resolution pixels so the statistics do not depend on `downsample`.
        let scale = PANO_WIDTH as f64 / pano_width as f64;
        s.0.push((rect.u1 - rect.u0) * scale);
        s.1.push((rect.r1 - rect.r0) * scale);
        if let Some(d) = distance.filter(|d| d.is_finite()) {
            s.2.push(d);
        }
    }

    /// Merges another builder (per-thread builders join at the end).
    pub fn merge(mut self, other: StatsBuilder) -> StatsBuilder {
        for (a, b) in self.sizes.iter_mut().zip(other.sizes) {
            a.0.extend(b.0);
            a.1.extend(b.1);
            a.2.extend(b.2);
        }
        self
    }

    pub fn finish(mut self, source: &str) -> SosStats {
        let mut categories = Vec::new();
        for (k, (w, h, d)) in self.sizes.iter_mut().enumerate() {
            if w.is_empty() {
                continue;
            }
            categories.push(CategoryStats {
                category: k as u8,
                boxes: w.len(),
                median_width: median(w),
                median_height: median(h),
                median_distance: (!d.is_empty()).then(|| median(d)),
            });
        }
        SosStats {
            source: source.to_string(),
            categories,
        }
    }
}

impl SosStats {
    pub fn get(&self, category: u8) -> Option<&CategoryStats> {
        self.categories.iter().find(|c| c.category == category)
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("stats serialise")
    }

    pub fn from_json(text: &str) -> Result<Self, serde_json::Error> {
        serde_json::from_str(text)
    }
}

/// How a reference SOS is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceKind {
    /// docs/DESIGN.md 3.5: the SOS of one median-size box (default).
    #[default]
    Fft,
    /// The paper's closed form `1(k = i) * lambda * sinc(j/2 - eta/4)` with lambda the median
    /// width as a fraction of the panorama.
    Sinc,
}

/// Reference SOS `delta_hat(w)` of an object token of mpcat40 `category`: `None` when the
/// category has no row or no statistics.
pub fn reference_sos(
    category: u8,
    stats: &SosStats,
    kind: ReferenceKind,
    extractor: &mut SosExtractor,
) -> Option<Sos> {
    let config: &SosConfig = extractor.config();
    let row = config.row_of(category)?;
    let st = stats.get(category)?;
    let (rows, eta) = (config.rows().len(), config.eta);
    match kind {
        ReferenceKind::Fft => {
            let (w, h) = extractor.size();
            let scale = w as f64 / PANO_WIDTH as f64;
            let rect = PanoRect {
                u0: 0.0,
                u1: (st.median_width * scale).min(w as f64),
                r0: 0.0,
                r1: (st.median_height * scale).min(h as f64),
            };
            let mut rects = vec![Vec::new(); rows];
            rects[row].push(rect);
            Some(extractor.from_rects(&rects))
        }
        ReferenceKind::Sinc => {
            let lambda = st.median_width / PANO_WIDTH as f64;
            let mut sos = Sos::zeros(rows, eta);
            for j in 0..eta {
                let x = j as f64 / 2.0 - eta as f64 / 4.0;
                let sinc = if x == 0.0 {
                    1.0
                } else {
                    (PI * x).sin() / (PI * x)
                };
                sos.data[row * eta + j] = (lambda * sinc) as f32;
            }
            Some(sos)
        }
    }
}
