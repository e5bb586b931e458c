//! Navigation episodes: one instruction with its start pose and goal, whatever the data set.

use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// The data sets the loaders read. `Synth` is the built-in world (R2R rules).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dataset {
    R2r,
    Reverie,
    Soon,
}

impl Dataset {
    pub fn parse(s: &str) -> Option<Self> {
        match s.to_ascii_lowercase().as_str() {
            "r2r" => Some(Dataset::R2r),
            "reverie" => Some(Dataset::Reverie),
            "soon" => Some(Dataset::Soon),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Dataset::R2r => "r2r",
            Dataset::Reverie => "reverie",
            Dataset::Soon => "soon",
        }
    }
}

/// Success radius in metres for R2R and SOON (docs/DESIGN.md section 2).
pub const SUCCESS_RADIUS: f64 = 3.0;

/// A target object box of SOON at one goal viewpoint: angles of its centre and corners.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SoonBox {
    /// (heading, elevation) of centre, left-top, right-top, left-bottom, right-bottom.
    pub center: [f64; 2],
    pub left_top: [f64; 2],
    pub right_top: [f64; 2],
    pub left_bottom: [f64; 2],
    pub right_bottom: [f64; 2],
}

/// What an agent must find besides reaching the goal.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Target {
    #[default]
    None,
    /// REVERIE: the object id to ground.
    Object(String),
    /// SOON: the target's box seen from each goal viewpoint.
    SoonBoxes(HashMap<String, SoonBox>),
}

/// How success is decided.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SuccessRule {
    /// Stop within [`SUCCESS_RADIUS`] metres (geodesic) of the nearest goal (R2R).
    Radius,
    /// Stop at one of the goal viewpoints (REVERIE: where the target is visible).
    AtGoal,
    /// SOON's rule (the official `r2r_src/eval.py`, DUET's `soon/env.py`): the goal is the stop
    /// viewpoint when it carries a target box, else the reference path's end; success is a
    /// stop within [`SUCCESS_RADIUS`] metres of it, and SPL's shortest length runs to it. The
    /// oracle error is DUET's: from the visited node nearest the path's end to that goal.
    Soon,
}

impl SuccessRule {
    /// Whether a stop at geodesic distance `d` from the nearest goal succeeds, as the scorer
    /// decides it (`AtGoal`: standing on a goal, distance 0).
    pub fn succeeds(self, d: f64) -> bool {
        match self {
            SuccessRule::Radius | SuccessRule::Soon => d < SUCCESS_RADIUS,
            SuccessRule::AtGoal => d <= 1e-9,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    /// `"{path_id}_{j}"` for instruction j of a path (REVERIE: `"{id}_{j}"`).
    pub instr_id: String,
    pub dataset: Dataset,
    pub scan: String,
    pub path_id: String,
    /// Ground-truth path; only the start viewpoint for test splits.
    pub path: Vec<String>,
    /// Start heading in radians.
    pub heading: f64,
    pub instruction: String,
    /// Viewpoints that count as the goal (R2R: the path's end); empty when the split hides it.
    pub goals: Vec<String>,
    pub target: Target,
    pub rule: SuccessRule,
    /// The annotated path length in metres, where the file gives one (R2R's `distance`).
    pub distance: Option<f64>,
}

impl Episode {
    pub fn start(&self) -> &str {
        &self.path[0]
    }

    pub fn has_goal(&self) -> bool {
        !self.goals.is_empty()
    }
}
