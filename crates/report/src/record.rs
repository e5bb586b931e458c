//! What a rollout leaves behind per episode (issue 4, item 2): every decision with its mode,
//! `P_explore`, progress estimate and the local goals chosen with their scores. Written by
//! `eval` as `episodes.jsonl` and drawn by `viz`.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    Explore,
    Exploit,
}

/// One decision of the agent (walking a planned path takes no decisions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    /// Moves counted toward the budget `T` before this decision.
    pub t: usize,
    pub viewpoint: String,
    pub mode: Mode,
    pub p_explore: f32,
    pub progress: f32,
    /// The stop token's exploration probability (0 when the teacher drives).
    #[serde(default)]
    pub p_stop: f32,
    /// Node the decision heads for (`None` = stop).
    pub target: Option<String>,
    /// Exploitation only: the local goal's score under the policy (S_nav for `spectral`).
    pub goal_score: Option<f64>,
}

impl StepRecord {
    /// A decision at `viewpoint` after `t` moves, recorded as exploration until the choice
    /// sets its mode and target.
    pub fn explore(t: usize, viewpoint: &str, p_explore: f32, progress: f32, p_stop: f32) -> Self {
        StepRecord {
            t,
            viewpoint: viewpoint.to_string(),
            mode: Mode::Explore,
            p_explore,
            progress,
            p_stop,
            target: None,
            goal_score: None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    pub instr_id: String,
    pub scan: String,
    pub steps: Vec<StepRecord>,
    /// Moves counted toward `T` (all moves but `jump`'s).
    pub counted_moves: usize,
    /// Every node of the final map: (viewpoint, visited).
    pub map: Vec<(String, bool)>,
    /// The stop was the agent's (false: the budget ran out).
    pub stopped: bool,
    /// The object named as the target at the final node (REVERIE), by its id.
    #[serde(default)]
    pub object: Option<String>,
    /// The node the stop rule walked to after the agent stopped (`train.stop_rule`), when it
    /// was not where the agent stood.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ended_at: Option<String>,
}

impl EpisodeRecord {
    /// The local goals chosen, with their scores.
    pub fn local_goals(&self) -> impl Iterator<Item = (&str, f64)> {
        self.steps
            .iter()
            .filter_map(|s| match (&s.target, s.goal_score) {
                (Some(t), Some(score)) if s.mode == Mode::Exploit => Some((t.as_str(), score)),
                _ => None,
            })
    }
}
