//! One episode's state in the agent loop (Algorithm 1): its map, the plan it walks, its
//! budget, and what a decision does to them ([`Walk::apply`]).

use crate::error::{Result, TrainError};
use crate::map::TopoMap;
use me_env::batch::{Action, NamedObject};
use me_env::Episode;
use me_report::record::{EpisodeRecord, Mode, StepRecord};
use std::collections::{HashSet, VecDeque};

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
    /// Progress estimate of each visited node (graph node, estimate).
    pub(crate) progress: Vec<(usize, f32)>,
    pub(crate) stop: bool,
    /// Out of budget: one last decision, which can only stop (grounding only).
    pub(crate) forced: bool,
    /// The object named at the latest grounded decision, and where.
    pub(crate) object: Option<(usize, NamedObject)>,
    pub(crate) record: EpisodeRecord,
}

impl Walk {
    pub(crate) fn new(episode: &Episode, dim: usize) -> Self {
        Walk {
            map: TopoMap::new(dim),
            plan: VecDeque::new(),
            plan_counts: true,
            moves: 0,
            all_moves: 0,
            after_exploit: false,
            chosen: HashSet::new(),
            progress: Vec::new(),
            stop: false,
            forced: false,
            object: None,
            record: EpisodeRecord {
                instr_id: episode.instr_id.clone(),
                scan: episode.scan.clone(),
                steps: Vec::new(),
                counted_moves: 0,
                map: Vec::new(),
                stopped: false,
                object: None,
            },
        }
    }

    /// An episode that has used `T` moves (or `cap` in all) stops at this step; with
    /// grounding its last node gets one forced-stop decision, so the agent names an object
    /// where it ends (as DUET's last step does).
    pub(crate) fn check_budget(&mut self, max_steps: usize, cap: usize, ground: bool) {
        if !self.stop && !self.forced && (self.moves >= max_steps || self.all_moves >= cap) {
            self.plan.clear();
            if ground {
                self.forced = true;
            } else {
                self.stop = true;
            }
        }
    }

    /// Whether the episode decides at this step: not walking a plan, not stopped.
    pub(crate) fn decides(&self) -> bool {
        self.plan.is_empty() && !self.stop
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
                self.stop = true;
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
        match target {
            None => self.stop = true,
            Some(v) => {
                let path = self.map.shortest_path(here, v).ok_or_else(|| {
                    TrainError::Invalid(format!("no path in the map to node {v}"))
                })?;
                self.plan = path.into_iter().skip(1).collect();
                if self.plan.is_empty() {
                    self.stop = true;
                }
            }
        }
        self.record.stopped = self.stop;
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
            None => Action::Stop,
        }
    }

    /// Remembers the progress estimate of the node `here` (its latest).
    pub(crate) fn note_progress(&mut self, here: usize, p: f32) {
        match self.progress.iter_mut().find(|(v, _)| *v == here) {
            Some(x) => x.1 = p,
            None => self.progress.push((here, p)),
        }
    }
}
