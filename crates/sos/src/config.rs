//! The knobs of the Scene Object Spectrum (docs/DESIGN.md section 3), as one typed config.

use crate::reference::ReferenceKind;
use serde::{Deserialize, Serialize};

/// Number of mpcat40 categories with a spectrum row (indices 1..=40, wall .. misc).
pub const NUM_CATEGORIES: usize = 40;

/// Full-resolution panorama the paper uses (supplementary 1.2): 2048 x 512 pixels spanning
/// 360 x 90 degrees.
pub const PANO_WIDTH: usize = 2048;
pub const PANO_HEIGHT: usize = 512;

/// SOS configuration (`[sos]` in a run config). Unknown keys are rejected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SosConfig {
    /// Full panorama width in pixels (360 degrees of heading).
    pub pano_width: usize,
    /// Full panorama height in pixels (elevation -45 .. +45 degrees).
    pub pano_height: usize,
    /// The masks are `pano_width / downsample` x `pano_height / downsample` cells.
    pub downsample: usize,
    /// Horizontal frequencies kept per category (the columns of the SOS matrix).
    pub eta: usize,
    /// mpcat40 indices (1..=40) that get a row, in row order; empty = all 40 in index order.
    pub categories: Vec<u8>,
    /// Where a viewpoint's boxes come from.
    pub boxes: BoxSource,
    /// `objpos` boxes: objects within this many metres of the viewpoint.
    pub objpos_radius: f64,
    /// How object tokens' reference SOS are made.
    pub reference: ReferenceKind,
    /// `objpos` boxes: drop objects the graph says are behind a wall (the walk test of
    /// `me_env::scene_objects::in_sight` with `ObjposConfig`'s default detour and slack, not a
    /// run's `[data.objpos]`). The paper has no occlusion: default `false`.
    pub occlusion: bool,
    /// Object tokens: also read room words as the objects that signal them ("bathroom" ->
    /// toilet; [`crate::tokens::ROOM_OBJECTS`]). The paper's parser does not: default `false`.
    pub room_objects: bool,
    /// The trajectory score the `spectral` policy ranks local goals by.
    pub score: ScoreKind,
    /// The fitted model of the `learned` policy (`analyze nav-score` writes one), if any; a
    /// relative path is read from the working directory. It must have been fitted on the same
    /// `boxes`, `occlusion` and `room_objects`.
    pub learned_model: Option<std::path::PathBuf>,
    /// `learned` exploitation returns to a node only when the model predicts its path's nDS
    /// above that of the path to the agent's node by this much; unset, it always returns
    /// (like `spectral`).
    pub learned_margin: Option<f64>,
}

/// Which trajectory score `spectral` uses (`sos.score`); issue 16's variants beside Eq. (1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScoreKind {
    /// The paper's `S_nav`, Eq. (1).
    #[default]
    Paper,
    /// [`crate::navigation::ordered_navigation_score`]: tokens aligned to nodes in order.
    Ordered,
}

/// Where the boxes of a viewpoint come from (`sos.boxes`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BoxSource {
    /// REVERIE's `BBox/` annotations: the boxes of the objects visible in each view.
    #[default]
    Bbox,
    /// Every object of `objpos.json` within `objpos_radius`, placed at its direction with its
    /// category's median size scaled by distance (denser than `BBox/`; ignores occlusion).
    Objpos,
}

impl Default for SosConfig {
    fn default() -> Self {
        SosConfig {
            pano_width: PANO_WIDTH,
            pano_height: PANO_HEIGHT,
            downsample: 4,
            eta: 32,
            categories: Vec::new(),
            boxes: BoxSource::Bbox,
            objpos_radius: 5.0,
            reference: ReferenceKind::Fft,
            occlusion: false,
            room_objects: false,
            score: ScoreKind::Paper,
            learned_model: None,
            learned_margin: None,
        }
    }
}

impl SosConfig {
    /// Mask width `W` in cells.
    pub fn width(&self) -> usize {
        self.pano_width / self.downsample.max(1)
    }

    /// Mask height `H` in cells.
    pub fn height(&self) -> usize {
        self.pano_height / self.downsample.max(1)
    }

    /// The mpcat40 index of every row, in order.
    pub fn rows(&self) -> Vec<u8> {
        if self.categories.is_empty() {
            (1..=NUM_CATEGORIES as u8).collect()
        } else {
            self.categories.clone()
        }
    }

    /// Row of an mpcat40 index, if it has one.
    pub fn row_of(&self, category: u8) -> Option<usize> {
        if self.categories.is_empty() {
            (1..=NUM_CATEGORIES as u8)
                .contains(&category)
                .then(|| category as usize - 1)
        } else {
            self.categories.iter().position(|&c| c == category)
        }
    }

    /// Rejects configs no spectrum can be computed with.
    pub fn validate(&self) -> Result<(), String> {
        if self.downsample == 0 || self.width() < 2 || self.height() < 1 {
            return Err(format!(
                "sos: pano {}x{} / downsample {} leaves no mask",
                self.pano_width, self.pano_height, self.downsample
            ));
        }
        if self.eta == 0 || self.eta > self.width() {
            return Err(format!(
                "sos.eta = {} must be in 1..={} (the mask width)",
                self.eta,
                self.width()
            ));
        }
        if let Some(c) = self
            .categories
            .iter()
            .find(|&&c| c == 0 || c as usize > NUM_CATEGORIES)
        {
            return Err(format!(
                "sos.categories: {c} is not an mpcat40 index 1..=40"
            ));
        }
        if self.learned_margin.is_some_and(|m| !m.is_finite()) {
            return Err("sos.learned_margin must be a finite number".to_string());
        }
        if self.learned_margin.is_some() && self.learned_model.is_none() {
            return Err("sos.learned_margin needs sos.learned_model (the model it gates)".into());
        }
        if self.occlusion && self.boxes != BoxSource::Objpos {
            return Err(
                "sos.occlusion = true needs sos.boxes = \"objpos\" (BBox boxes are \
                        what the camera saw)"
                    .into(),
            );
        }
        if self.objpos_radius.is_nan() || self.objpos_radius <= 0.0 {
            return Err(format!(
                "sos.objpos_radius = {} must be > 0",
                self.objpos_radius
            ));
        }
        Ok(())
    }
}

/// An SOS config that [`SosConfig::validate`] rejects, with the key and the reason.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct InvalidConfig(pub String);
