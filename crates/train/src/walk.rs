//! One episode's state in the agent loop (Algorithm 1): its map, the plan it walks, its
//! budget, what a decision does to them ([`Walk::apply`]), and where it ends ([`StopRule`]).

use crate::error::{Result, TrainError};
use crate::map::TopoMap;
use me_env::batch::{Action, NamedObject};
use me_env::Episode;
use me_report::record::{EpisodeRecord, Mode, StepRecord};
use serde::{Deserialize, Serialize};
use std::collections::{HashSet, VecDeque};

/// Where an episode ends once it stops or runs out of budget.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopRule {
    /// Where the agent stands (the paper's Algorithm 1).
    #[default]
    Here,
    /// The visited node where the agent's stop probability was highest, reached along the
    /// map's shortest path (DUET's end of episode, Chen et al. 2022: an agent that walks
    /// past the goal still stops at it when it recognised it there).
    BestStop,
    /// The visited node with the highest progress estimate (the progress monitor, Ma et
    /// al. 2019), reached the same way.
    BestProgress,
}

impl StopRule {
    /// The node to end at, of the visited nodes' latest `(node, stop probability, progress)`
    /// scores (the first of ties); `None` for [`StopRule::Here`] or without scores.
    pub fn end_node(self, scores: &[NodeScore]) -> Option<usize> {
        let key: fn(&NodeScore) -> f32 = match self {
            StopRule::Here => return None,
            StopRule::BestStop => |s| s.p_stop,
            StopRule::BestProgress => |s| s.progress,
        };
        scores
            .iter()
            .fold(None, |best: Option<&NodeScore>, s| match best {
                Some(b) if key(b) >= key(s) => Some(b),
                _ => Some(s),
            })
            .map(|s| s.node)
    }
}

/// The model's latest estimates at a node where the episode decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NodeScore {
    pub node: usize,
    /// The stop token's exploration probability.
    pub p_stop: f32,
    pub progress: f32,
}

/// What one decision of an episode chose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Choice {
    /// Out of budget: the last decision can only stop (grounding only).
    Forced,
    /// Exploration picked node token `token` (`None`: its node; token 0 = stop).
    Explore { token: usize, node: Option<usize> },
    /// Exploitation picked a local goal (Sec. 3.3) with this score.
    Exploit {
        node: usize,
        score: f64,
        counts: bool,
    },
}

pub(crate) struct Walk {
    pub(crate) map: TopoMap,
    pub(crate) plan: VecDeque<usize>,
    /// The plan's moves count toward `T` (not for `jump`).
    plan_counts: bool,
    pub(crate) moves: usize,
    all_moves: usize,
    /// The previous decision exploited: the next one explores (Algorithm 1).
    pub(crate) after_exploit: bool,
    /// Local goals chosen so far (never chosen twice).
    pub(crate) chosen: HashSet<usize>,
    /// The latest estimates at each node where the episode decided.
    pub(crate) scores: Vec<NodeScore>,
    pub(crate) stop: bool,
    /// Out of budget: one last decision, which can only stop (grounding only).
    pub(crate) forced: bool,
    rule: StopRule,
    /// Stopped, and walking to this node, which the stop rule chose: no more decisions.
    pub(crate) finishing: Option<usize>,
    /// The object named at the latest grounded decision at each node.
    pub(crate) objects: Vec<(usize, NamedObject)>,
    pub(crate) record: EpisodeRecord,
}

impl Walk {
    pub(crate) fn new(episode: &Episode, dim: usize, rule: StopRule) -> Self {
        Walk {
            map: TopoMap::new(dim),
            plan: VecDeque::new(),
            plan_counts: true,
            moves: 0,
            all_moves: 0,
            after_exploit: false,
            chosen: HashSet::new(),
            scores: Vec::new(),
            stop: false,
            forced: false,
            rule,
            finishing: None,
            objects: Vec::new(),
            record: EpisodeRecord {
                instr_id: episode.instr_id.clone(),
                scan: episode.scan.clone(),
                steps: Vec::new(),
                counted_moves: 0,
                map: Vec::new(),
                stopped: false,
                object: None,
                ended_at: None,
            },
        }
    }

    /// An episode at `here` that has used `T` moves (or `cap` in all) stops at this step;
    /// with grounding its last node gets one forced-stop decision, so the agent names an
    /// object where it ends (as DUET's last step does).
    pub(crate) fn check_budget(&mut self, here: usize, max_steps: usize, cap: usize, ground: bool) {
        let spent = self.moves >= max_steps || self.all_moves >= cap;
        if !self.stop && !self.forced && self.finishing.is_none() && spent {
            self.plan.clear();
            if ground {
                self.forced = true;
            } else {
                self.end(here);
            }
        }
    }

    /// The episode stops at `here`, or walks to the node its [`StopRule`] picks first.
    fn end(&mut self, here: usize) {
        let to = self.rule.end_node(&self.scores).filter(|&v| v != here);
        match to.and_then(|v| self.map.shortest_path(here, v)) {
            Some(path) => {
                self.plan = path.into_iter().skip(1).collect();
                // The walk to the end node is no exploration: it does not count toward `T`.
                self.plan_counts = false;
                self.finishing = to;
            }
            None => self.stop = true,
        }
    }

    /// Whether the episode decides at this step: not walking a plan, not stopped.
    pub(crate) fn decides(&self) -> bool {
        self.plan.is_empty() && !self.stop && self.finishing.is_none()
    }

    /// Whether standing on `node` needs an observation: a node not yet visited (its
    /// panorama enters the map) or a decision.
    pub(crate) fn observes(&self, node: usize) -> bool {
        self.map.node(node).is_none_or(|n| !n.visited) || self.decides()
    }

    /// Applies a decision taken at `here`: the plan to walk (the map's shortest path to the
    /// chosen node) or the stop, and the step's record.
    pub(crate) fn apply(
        &mut self,
        choice: Choice,
        here: usize,
        mut step: StepRecord,
        id: impl Fn(usize) -> String,
    ) -> Result<()> {
        let target = match choice {
            Choice::Forced => {
                self.end(here);
                self.record.stopped = false;
                self.record.steps.push(step);
                return Ok(());
            }
            Choice::Exploit {
                node,
                score,
                counts,
            } => {
                self.chosen.insert(node);
                self.after_exploit = true;
                self.plan_counts = counts;
                step.mode = Mode::Exploit;
                step.goal_score = Some(score);
                Some(node)
            }
            Choice::Explore { node, .. } => {
                self.after_exploit = false;
                self.plan_counts = true;
                node
            }
        };
        let path = match target {
            None => Vec::new(),
            Some(v) => self
                .map
                .shortest_path(here, v)
                .ok_or_else(|| TrainError::Invalid(format!("no path in the map to node {v}")))?,
        };
        self.plan = path.into_iter().skip(1).collect();
        if self.plan.is_empty() {
            self.record.stopped = true;
            self.end(here);
        }
        step.target = target.map(id);
        self.record.steps.push(step);
        Ok(())
    }

    /// The move of this step: the plan's next node, or the stop.
    pub(crate) fn next_action(&mut self) -> Action {
        if self.stop {
            return Action::Stop;
        }
        match self.plan.pop_front() {
            Some(n) => {
                self.all_moves += 1;
                if self.plan_counts {
                    self.moves += 1;
                }
                Action::Move(n)
            }
            None => {
                self.stop = true;
                Action::Stop
            }
        }
    }

    /// Remembers the model's estimates at the node `here` (its latest).
    pub(crate) fn note_scores(&mut self, s: NodeScore) {
        match self.scores.iter_mut().find(|x| x.node == s.node) {
            Some(x) => *x = s,
            None => self.scores.push(s),
        }
    }

    /// Remembers the object named at `here` (its latest).
    pub(crate) fn note_object(&mut self, here: usize, o: NamedObject) {
        match self.objects.iter_mut().find(|(v, _)| *v == here) {
            Some(x) => x.1 = o,
            None => self.objects.push((here, o)),
        }
    }

    /// The object named where the episode ends (`node`), if it decided there.
    pub(crate) fn object_at(&mut self, node: usize) -> Option<NamedObject> {
        let k = self.objects.iter().position(|(v, _)| *v == node)?;
        Some(self.objects.swap_remove(k).1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use me_env::episode::{SuccessRule, Target};
    use me_env::fixtures::line_graph;
    use me_env::{Dataset, NavGraph};

    fn score(node: usize, p_stop: f32, progress: f32) -> NodeScore {
        NodeScore {
            node,
            p_stop,
            progress,
        }
    }

    #[test]
    fn the_stop_rules_pick_the_best_visited_node_by_hand() {
        let s = [score(0, 0.1, 0.9), score(1, 0.7, 0.3), score(2, 0.7, 0.5)];
        assert_eq!(StopRule::Here.end_node(&s), None);
        assert_eq!(
            StopRule::BestStop.end_node(&s),
            Some(1),
            "the first of ties"
        );
        assert_eq!(StopRule::BestProgress.end_node(&s), Some(0));
        assert_eq!(StopRule::BestStop.end_node(&[]), None);
    }

    /// A walk n0 -> n1 -> n2 up the line graph that decided at each node with these stop
    /// probabilities.
    fn walked(g: &NavGraph, rule: StopRule, p_stop: [f32; 3]) -> Walk {
        let e = Episode {
            instr_id: "p_0".into(),
            dataset: Dataset::R2r,
            scan: "s".into(),
            path_id: "p".into(),
            path: vec![g.id(0).into()],
            heading: 0.0,
            instruction: String::new(),
            goals: vec![],
            target: Target::None,
            rule: SuccessRule::Radius,
            distance: None,
        };
        let mut w = Walk::new(&e, 1, rule);
        for (v, next) in [(0, 1), (1, 2), (2, 3)] {
            let back: &[f32] = &[0.0];
            let mut cands = vec![(next, 0, back)];
            if v > 0 {
                cands.push((v - 1, 1, back));
            }
            w.map.visit(g, v, v, &[0.0], &cands);
            w.note_scores(score(v, p_stop[v], 0.0));
        }
        w
    }

    fn step(g: &NavGraph, here: usize) -> StepRecord {
        StepRecord::explore(2, g.id(here), 1.0, 0.0, 0.0)
    }

    fn walk_to_end(w: &mut Walk) -> Vec<Action> {
        let mut acts = Vec::new();
        loop {
            assert!(!w.decides(), "no decision after the stop");
            let a = w.next_action();
            acts.push(a);
            if a == Action::Stop {
                return acts;
            }
        }
    }

    #[test]
    fn best_stop_walks_back_to_the_node_it_recognised_and_here_stays() {
        let g = line_graph();
        let stop = Choice::Explore {
            token: 0,
            node: None,
        };
        let id = |v: usize| v.to_string();
        let mut here = walked(&g, StopRule::Here, [0.1, 0.7, 0.2]);
        here.apply(stop, 2, step(&g, 2), id).unwrap();
        assert_eq!(walk_to_end(&mut here), vec![Action::Stop]);
        assert!(here.record.stopped);

        let mut best = walked(&g, StopRule::BestStop, [0.1, 0.7, 0.2]);
        best.apply(stop, 2, step(&g, 2), id).unwrap();
        assert_eq!(best.finishing, Some(1));
        assert_eq!(walk_to_end(&mut best), vec![Action::Move(1), Action::Stop]);
        assert!(best.record.stopped);
        assert_eq!(best.moves, 0, "the walk back is not counted toward T");

        let mut at_best = walked(&g, StopRule::BestStop, [0.1, 0.2, 0.7]);
        at_best.apply(stop, 2, step(&g, 2), id).unwrap();
        assert_eq!(at_best.finishing, None);
        assert_eq!(walk_to_end(&mut at_best), vec![Action::Stop]);
    }

    #[test]
    fn an_exhausted_budget_ends_by_the_rule_and_is_not_the_agents_stop() {
        let g = line_graph();
        let mut w = walked(&g, StopRule::BestStop, [0.6, 0.2, 0.1]);
        w.moves = 15;
        w.check_budget(2, 15, 60, false);
        assert_eq!(w.finishing, Some(0));
        assert_eq!(
            walk_to_end(&mut w),
            vec![Action::Move(1), Action::Move(0), Action::Stop]
        );
        assert!(!w.record.stopped);
        // With grounding the budget first forces one last decision, which then ends the walk.
        let mut g_w = walked(&g, StopRule::BestStop, [0.6, 0.2, 0.1]);
        g_w.moves = 15;
        g_w.check_budget(2, 15, 60, true);
        assert!(g_w.forced && g_w.finishing.is_none() && g_w.decides());
        g_w.apply(Choice::Forced, 2, step(&g, 2), |v| v.to_string())
            .unwrap();
        assert_eq!(g_w.finishing, Some(0));
        assert!(!g_w.record.stopped);
    }
}
