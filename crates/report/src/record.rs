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
    /// The agent stopped (not the budget), at a decision whose stop probability was at least
    /// `p`: with `train.stop_threshold = p`, the episodes the threshold (or a stop that would
    /// also have won the argmax) ended.
    pub fn stopped_with(&self, p: f32) -> bool {
        self.stopped
            && self
                .steps
                .last()
                .is_some_and(|s| s.target.is_none() && s.p_stop >= p)
    }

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

/// The % of `records` for which `pred` holds (0 for none).
fn percent(records: &[EpisodeRecord], pred: impl Fn(&EpisodeRecord) -> bool) -> f64 {
    let n = records.iter().filter(|r| pred(r)).count();
    100.0 * n as f64 / records.len().max(1) as f64
}

/// With a stop threshold `p`, the % of `records` that [`EpisodeRecord::stopped_with`] `p`: the
/// threshold's stops and the argmax stops that also reached it.
pub fn stopped_at_threshold(records: &[EpisodeRecord], p: f32) -> f64 {
    percent(records, |r| r.stopped_with(p))
}

/// The % of `records` that took at least one local goal (an exploitation decision): how often
/// the mode gate (`train.explore_gate`) opened and the policy found a goal.
pub fn exploited_share(records: &[EpisodeRecord]) -> f64 {
    percent(records, |r| r.steps.iter().any(|s| s.mode == Mode::Exploit))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(stopped: bool, last: StepRecord) -> EpisodeRecord {
        EpisodeRecord {
            instr_id: "1_0".into(),
            scan: "s".into(),
            steps: vec![StepRecord::explore(0, "a", 1.0, 0.0, 0.9), last],
            counted_moves: 1,
            map: vec![],
            stopped,
            object: None,
            ended_at: None,
        }
    }

    #[test]
    fn stopped_with_reads_the_last_decision_of_an_own_stop() {
        let stop = StepRecord::explore(1, "b", 1.0, 0.0, 0.3);
        assert!(episode(true, stop.clone()).stopped_with(0.3));
        assert!(!episode(true, stop.clone()).stopped_with(0.31));
        assert!(
            !episode(false, stop).stopped_with(0.1),
            "the budget ended it"
        );
        let mut moved = StepRecord::explore(1, "b", 1.0, 0.0, 0.3);
        moved.target = Some("c".into());
        assert!(
            !episode(true, moved).stopped_with(0.1),
            "its last decision moved on"
        );
        let stop = StepRecord::explore(1, "b", 1.0, 0.0, 0.3);
        let two = [episode(true, stop.clone()), episode(false, stop)];
        assert_eq!(stopped_at_threshold(&two, 0.2), 50.0);
        assert_eq!(stopped_at_threshold(&[], 0.2), 0.0);
    }

    #[test]
    fn the_exploited_share_counts_episodes_with_a_local_goal() {
        let explore = StepRecord::explore(1, "b", 0.9, 0.0, 0.1);
        let mut exploit = StepRecord::explore(1, "b", 0.2, 0.0, 0.1);
        exploit.mode = Mode::Exploit;
        exploit.target = Some("c".into());
        exploit.goal_score = Some(0.4);
        let eps = [
            episode(true, explore.clone()),
            episode(true, exploit),
            episode(false, explore.clone()),
            episode(true, explore),
        ];
        assert_eq!(exploited_share(&eps), 25.0);
        assert_eq!(exploited_share(&eps[..1]), 0.0);
        assert_eq!(exploited_share(&[]), 0.0);
    }
}
