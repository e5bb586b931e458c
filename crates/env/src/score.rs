//! Scoring leaderboard-format predictions against episodes: validation (every step an edge,
//! every episode predicted once) and the per-episode and aggregate metrics.

use crate::episode::{Episode, SoonBox, SuccessRule, Target, SUCCESS_RADIUS};
use crate::error::{read_json_records, EnvError, Result};
use crate::geometry::wrap_pi;
use crate::metrics::{cls, nav_error, ndtw, oracle_error, sdtw, spl, trajectory_length};
use crate::world::World;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;

/// One entry of a predictions file:
/// `{"instr_id": "...", "trajectory": [[viewpoint, heading, elevation], ...]}` plus, for
/// REVERIE, `predObjId`, and for SOON, `obj_heading` / `obj_elevation`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    pub instr_id: String,
    pub trajectory: Vec<(String, f64, f64)>,
    #[serde(rename = "predObjId", default, skip_serializing_if = "Option::is_none")]
    pub pred_obj_id: Option<serde_json::Value>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obj_heading: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obj_elevation: Option<f64>,
}

impl Prediction {
    pub fn viewpoints(&self) -> impl Iterator<Item = &str> {
        self.trajectory.iter().map(|s| s.0.as_str())
    }
}

/// Reads a predictions file; errors name the file and the record.
pub fn load_predictions(path: &Path) -> Result<Vec<Prediction>> {
    read_json_records(path, |v| v.get("instr_id").map(|x| x.to_string()))
}

/// Writes predictions atomically (temp file, then rename).
pub fn write_predictions(path: &Path, preds: &[Prediction]) -> Result<()> {
    let text = serde_json::to_string_pretty(preds).expect("predictions serialise");
    crate::io::write_atomic(path, text.as_bytes())
}

/// The metrics of one episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeScore {
    pub instr_id: String,
    pub trajectory_length: f64,
    pub nav_error: f64,
    pub oracle_error: f64,
    pub success: bool,
    pub oracle_success: bool,
    pub spl: f64,
    pub ndtw: f64,
    pub sdtw: f64,
    pub cls: f64,
    pub steps: usize,
    /// REVERIE: remote grounding success (stopped right and chose the target object).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rgs: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rgspl: Option<f64>,
    /// SOON: found success (stopped right and pointed inside the target box).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fsr: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fspl: Option<f64>,
}

fn json_id(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// True when (heading, elevation) lies strictly inside a SOON box: the quadrilateral of its
/// corners (left-top, right-top, right-bottom, left-bottom) in (heading, elevation), as the
/// official evaluation's `Polygon.contains` decides it (a point on the edge is outside).
/// Headings are compared relative to the box centre, so a box across heading 0 works, where
/// the official code (its own TODO says so) would miss it.
pub fn inside_soon_box(b: &SoonBox, heading: f64, elevation: f64) -> bool {
    let at = |p: [f64; 2]| [wrap_pi(p[0] - b.center[0]), p[1]];
    let quad = [
        at(b.left_top),
        at(b.right_top),
        at(b.right_bottom),
        at(b.left_bottom),
    ];
    let p = [wrap_pi(heading - b.center[0]), elevation];
    let sides: Vec<f64> = (0..4)
        .map(|i| {
            let (a, c) = (quad[i], quad[(i + 1) % 4]);
            (c[0] - a[0]) * (p[1] - a[1]) - (c[1] - a[1]) * (p[0] - a[0])
        })
        .collect();
    sides.iter().all(|&s| s > 0.0) || sides.iter().all(|&s| s < 0.0)
}

/// Scores one prediction. Fails when the episode has no goal (a test split), when a
/// viewpoint is unknown, when the trajectory does not start at the episode's start, or when
/// a step is not a graph edge; the error names the instruction and the step.
pub fn score_episode(world: &World, ep: &Episode, pred: &Prediction) -> Result<EpisodeScore> {
    let id = &ep.instr_id;
    let bad = |msg: String| EnvError::Invalid(format!("instr_id {id}: {msg}"));
    if !ep.has_goal() {
        return Err(bad(
            "the episode has no goal (test split?): it cannot be scored".into(),
        ));
    }
    let g = world.graph(&ep.scan)?;
    if pred.trajectory.is_empty() {
        return Err(bad("empty trajectory".into()));
    }
    let mut path: Vec<usize> = Vec::with_capacity(pred.trajectory.len());
    for (i, (vp, h, e)) in pred.trajectory.iter().enumerate() {
        let node = g.node(vp).ok_or_else(|| {
            bad(format!(
                "step {i}: viewpoint {vp} is not in scan {}",
                ep.scan
            ))
        })?;
        if !h.is_finite() || !e.is_finite() {
            return Err(bad(format!("step {i}: heading/elevation is not finite")));
        }
        if let Some(&prev) = path.last() {
            if prev == node {
                continue; // turning in place
            }
            if !g.is_edge(prev, node) {
                return Err(bad(format!(
                    "step {i}: {} -> {vp} is not an edge of scan {}",
                    g.id(prev),
                    ep.scan
                )));
            }
        } else if vp != ep.start() {
            return Err(bad(format!(
                "step 0: starts at {vp}, the episode starts at {}",
                ep.start()
            )));
        }
        path.push(node);
    }
    let goals = g.require_path(&ep.goals)?;
    let reference = g.require_path(&ep.path)?;
    let last = *path.last().unwrap();
    let end = *reference.last().unwrap();
    let (ne, oe, shortest) = match ep.rule {
        SuccessRule::Soon => {
            let goal = if goals.contains(&last) { last } else { end };
            // DUET's oracle: the visited node nearest the reference end, measured to the goal.
            let nearest = path
                .iter()
                .copied()
                .min_by(|&a, &b| g.dist(a, end).total_cmp(&g.dist(b, end)))
                .unwrap_or(last);
            (
                g.dist(last, goal),
                g.dist(nearest, goal),
                g.dist(reference[0], goal),
            )
        }
        SuccessRule::Radius | SuccessRule::AtGoal => (
            nav_error(g, &path, &goals),
            oracle_error(g, &path, &goals),
            g.dist(reference[0], end),
        ),
    };
    let (success, oracle_success) = match ep.rule {
        SuccessRule::Radius | SuccessRule::Soon => (ep.rule.succeeds(ne), ep.rule.succeeds(oe)),
        SuccessRule::AtGoal => (
            goals.contains(&last),
            path.iter().any(|p| goals.contains(p)),
        ),
    };
    let tl = trajectory_length(g, &path);
    let spl_v = spl(success, shortest, tl);
    let nd = ndtw(g, &path, &reference, SUCCESS_RADIUS);
    let (mut rgs, mut rgspl, mut fsr, mut fspl) = (None, None, None, None);
    match &ep.target {
        Target::Object(obj) => {
            let hit = success
                && pred
                    .pred_obj_id
                    .as_ref()
                    .is_some_and(|p| json_id(p) == *obj);
            rgs = Some(hit);
            rgspl = Some(if hit { spl_v } else { 0.0 });
        }
        Target::SoonBoxes(boxes) => {
            let found = match (pred.obj_heading, pred.obj_elevation, boxes.get(g.id(last))) {
                (Some(h), Some(e), Some(b)) => inside_soon_box(b, h, e),
                _ => false,
            };
            let hit = success && found;
            fsr = Some(hit);
            fspl = Some(if hit { spl_v } else { 0.0 });
        }
        Target::None => {}
    }
    Ok(EpisodeScore {
        instr_id: id.clone(),
        trajectory_length: tl,
        nav_error: ne,
        oracle_error: oe,
        success,
        oracle_success,
        spl: spl_v,
        ndtw: nd,
        sdtw: sdtw(success, nd),
        cls: cls(g, &path, &reference, SUCCESS_RADIUS),
        steps: path.len() - 1,
        rgs,
        rgspl,
        fsr,
        fspl,
    })
}

/// Means over a split: lengths in metres, rates and SPL-like scores in percent.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub struct Summary {
    pub episodes: usize,
    pub tl: f64,
    pub ne: f64,
    pub sr: f64,
    pub osr: f64,
    pub spl: f64,
    pub ndtw: f64,
    pub sdtw: f64,
    pub cls: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rgs: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rgspl: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fsr: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fspl: Option<f64>,
}

impl Summary {
    pub fn of(scores: &[EpisodeScore]) -> Summary {
        let n = scores.len().max(1) as f64;
        let mean = |f: &dyn Fn(&EpisodeScore) -> f64| scores.iter().map(f).sum::<f64>() / n;
        let pct = |f: &dyn Fn(&EpisodeScore) -> f64| 100.0 * mean(f);
        let opt = |f: &dyn Fn(&EpisodeScore) -> Option<f64>| {
            scores
                .iter()
                .all(|s| f(s).is_some())
                .then(|| pct(&|s| f(s).unwrap_or(0.0)))
        };
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        let any = !scores.is_empty();
        Summary {
            episodes: scores.len(),
            tl: mean(&|s| s.trajectory_length),
            ne: mean(&|s| s.nav_error),
            sr: pct(&|s| b(s.success)),
            osr: pct(&|s| b(s.oracle_success)),
            spl: pct(&|s| s.spl),
            ndtw: pct(&|s| s.ndtw),
            sdtw: pct(&|s| s.sdtw),
            cls: pct(&|s| s.cls),
            rgs: opt(&|s| s.rgs.map(b)).filter(|_| any),
            rgspl: opt(&|s| s.rgspl).filter(|_| any),
            fsr: opt(&|s| s.fsr.map(b)).filter(|_| any),
            fspl: opt(&|s| s.fspl).filter(|_| any),
        }
    }

    /// (column, value) pairs in the order tables print them.
    pub fn columns(&self) -> Vec<(&'static str, f64)> {
        let mut v = vec![
            ("TL", self.tl),
            ("NE", self.ne),
            ("SR", self.sr),
            ("OSR", self.osr),
            ("SPL", self.spl),
            ("nDTW", self.ndtw),
            ("SDTW", self.sdtw),
            ("CLS", self.cls),
        ];
        for (k, x) in [
            ("RGS", self.rgs),
            ("RGSPL", self.rgspl),
            ("FSR", self.fsr),
            ("FSPL", self.fspl),
        ] {
            if let Some(x) = x {
                v.push((k, x));
            }
        }
        v
    }
}

/// Scores a whole split: every episode must be predicted exactly once and no prediction may
/// name an unknown instruction. `source` names the predictions file in errors.
pub fn score_split(
    world: &World,
    episodes: &[Episode],
    preds: &[Prediction],
    source: &Path,
) -> Result<(Summary, Vec<EpisodeScore>)> {
    let mut by_id: HashMap<&str, &Prediction> = HashMap::with_capacity(preds.len());
    for (i, p) in preds.iter().enumerate() {
        if by_id.insert(p.instr_id.as_str(), p).is_some() {
            return Err(EnvError::data(source, "duplicated instr_id")
                .record(format!("#{i} ({})", p.instr_id))
                .field("instr_id"));
        }
    }
    let known: HashMap<&str, &Episode> =
        episodes.iter().map(|e| (e.instr_id.as_str(), e)).collect();
    if let Some((i, p)) = preds
        .iter()
        .enumerate()
        .find(|(_, p)| !known.contains_key(p.instr_id.as_str()))
    {
        return Err(
            EnvError::data(source, "instr_id is not an episode of this split")
                .record(format!("#{i} ({})", p.instr_id))
                .field("instr_id"),
        );
    }
    let missing: Vec<&str> = episodes
        .iter()
        .map(|e| e.instr_id.as_str())
        .filter(|id| !by_id.contains_key(id))
        .collect();
    if !missing.is_empty() {
        let shown: Vec<&str> = missing.iter().take(5).copied().collect();
        return Err(EnvError::data(
            source,
            format!(
                "{} episodes have no prediction, e.g. instr_id {}",
                missing.len(),
                shown.join(", ")
            ),
        )
        .field("instr_id"));
    }
    let scores: Vec<EpisodeScore> = episodes
        .par_iter()
        .map(|e| {
            score_episode(world, e, by_id[e.instr_id.as_str()]).map_err(|err| match err {
                EnvError::Invalid(m) => EnvError::data(source, m)
                    .record(&e.instr_id)
                    .field("trajectory"),
                other => other,
            })
        })
        .collect::<Result<_>>()?;
    Ok((Summary::of(&scores), scores))
}
