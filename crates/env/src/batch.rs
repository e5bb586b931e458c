//! A batched navigation environment: many episodes stepping together over the graphs, the
//! role MatterSim's batch plays in R2R code. An observation carries what an agent may see:
//! the current viewpoint and pose, its navigable candidates, the per-view features and the
//! visible objects. Moves follow graph edges only; a move turns the agent toward the target,
//! as the simulator does when it moves to a navigable location.

use crate::episode::{Episode, Target};
use crate::error::{EnvError, Result};
use crate::features::FeatureSource;
use crate::geometry::{heading_of, sub};
use crate::graph::{Candidate, NavGraph};
use crate::objects::ObjectAnnot;
use crate::score::Prediction;
use crate::world::World;
use rayon::prelude::*;
use std::sync::Arc;

/// One agent's action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Move along an edge to this node of the episode's graph.
    Move(usize),
    /// End the episode here.
    Stop,
}

#[derive(Debug, Clone)]
pub struct Observation {
    /// Position of the episode in the batch.
    pub index: usize,
    pub instr_id: String,
    pub scan: String,
    pub viewpoint: String,
    pub node: usize,
    pub heading: f64,
    pub elevation: f64,
    pub candidates: Vec<Candidate>,
    /// `[36, D]` row-major view features.
    pub features: Vec<f32>,
    pub objects: Vec<ObjectAnnot>,
    /// Moves taken so far.
    pub steps: usize,
    pub done: bool,
}

/// The object an agent names as its target where it stops: REVERIE scores its id (RGS), SOON
/// the direction of its box (FSR: DUET's `pred_obj_direction`).
#[derive(Debug, Clone, PartialEq)]
pub struct NamedObject {
    pub id: String,
    /// (heading, elevation) in radians of its box nearest a view centre, seen from the stop.
    pub direction: [f64; 2],
}

#[derive(Debug, Clone)]
struct AgentState {
    graph: Arc<NavGraph>,
    node: usize,
    heading: f64,
    elevation: f64,
    trajectory: Vec<(String, f64, f64)>,
    done: bool,
    /// The object the agent names as the target (REVERIE's `pred_objid`, SOON's direction).
    object: Option<NamedObject>,
}

pub struct BatchEnv {
    world: Arc<World>,
    features: FeatureSource,
    episodes: Vec<Episode>,
    states: Vec<AgentState>,
}

impl BatchEnv {
    /// Places one agent at the start of every episode, facing the episode's heading.
    pub fn new(world: Arc<World>, features: FeatureSource, episodes: Vec<Episode>) -> Result<Self> {
        let states = episodes
            .iter()
            .map(|e| {
                let graph = world.graphs.get(&e.scan).cloned().ok_or_else(|| {
                    EnvError::Invalid(format!("instr_id {}: unknown scan {}", e.instr_id, e.scan))
                })?;
                let node = graph.require(e.start())?;
                Ok(AgentState {
                    graph,
                    node,
                    heading: e.heading,
                    elevation: 0.0,
                    trajectory: vec![(e.start().to_string(), e.heading, 0.0)],
                    done: false,
                    object: None,
                })
            })
            .collect::<Result<_>>()?;
        Ok(BatchEnv {
            world,
            features,
            episodes,
            states,
        })
    }

    pub fn len(&self) -> usize {
        self.states.len()
    }

    /// Width `D` of the per-view features.
    pub fn feature_dim(&self) -> usize {
        self.features.dim()
    }

    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn episodes(&self) -> &[Episode] {
        &self.episodes
    }

    pub fn graph(&self, i: usize) -> &NavGraph {
        &self.states[i].graph
    }

    pub fn node(&self, i: usize) -> usize {
        self.states[i].node
    }

    /// Episode `i` has stopped.
    pub fn is_done(&self, i: usize) -> bool {
        self.states[i].done
    }

    pub fn all_done(&self) -> bool {
        self.states.iter().all(|s| s.done)
    }

    /// The current observation of every episode (computed in parallel).
    pub fn observe(&self) -> Result<Vec<Observation>> {
        (0..self.states.len())
            .into_par_iter()
            .map(|i| self.observe_one(i))
            .collect()
    }

    pub fn observe_one(&self, i: usize) -> Result<Observation> {
        let (s, e) = (&self.states[i], &self.episodes[i]);
        let vp = s.graph.id(s.node);
        Ok(Observation {
            index: i,
            instr_id: e.instr_id.clone(),
            scan: e.scan.clone(),
            viewpoint: vp.to_string(),
            node: s.node,
            heading: s.heading,
            elevation: s.elevation,
            candidates: s.graph.candidates(s.node, s.heading),
            features: self.features.view_features(&e.scan, vp, &e.instruction)?,
            objects: self.world.annotations.objects(&e.scan, vp).to_vec(),
            steps: s.trajectory.len() - 1,
            done: s.done,
        })
    }

    /// Applies one action per episode; episodes already done ignore theirs. A move to a node
    /// that is not a neighbour is an error naming the episode.
    pub fn step(&mut self, actions: &[Action]) -> Result<()> {
        if actions.len() != self.states.len() {
            return Err(EnvError::Invalid(format!(
                "{} actions for a batch of {}",
                actions.len(),
                self.states.len()
            )));
        }
        for ((s, e), &a) in self.states.iter_mut().zip(&self.episodes).zip(actions) {
            if s.done {
                continue;
            }
            match a {
                Action::Stop => s.done = true,
                Action::Move(to) => {
                    if to >= s.graph.len() || !s.graph.is_edge(s.node, to) {
                        return Err(EnvError::Invalid(format!(
                            "instr_id {}: node {to} is not a neighbour of {}",
                            e.instr_id,
                            s.graph.id(s.node)
                        )));
                    }
                    let d = sub(s.graph.position(to), s.graph.position(s.node));
                    s.heading = heading_of(d);
                    s.elevation = 0.0;
                    s.node = to;
                    s.trajectory
                        .push((s.graph.id(to).to_string(), s.heading, s.elevation));
                }
            }
        }
        Ok(())
    }

    /// Names the object episode `i` predicts as its target (scored by RGS / RGSPL, or for
    /// SOON by FSR / FSPL through its direction).
    pub fn set_object(&mut self, i: usize, object: Option<NamedObject>) {
        if let Some(s) = self.states.get_mut(i) {
            s.object = object;
        }
    }

    /// The nodes episode `i` has stood on so far, from its start (`observe_one`'s `steps`
    /// indexes it).
    pub fn walked(&self, i: usize) -> Vec<usize> {
        let s = &self.states[i];
        s.trajectory
            .iter()
            .filter_map(|(v, _, _)| s.graph.node(v))
            .collect()
    }

    /// Leaderboard-format predictions of the trajectories so far; SOON episodes carry the
    /// named object's direction as `obj_heading` / `obj_elevation`.
    pub fn predictions(&self) -> Vec<Prediction> {
        self.states
            .iter()
            .zip(&self.episodes)
            .map(|(s, e)| {
                let soon = matches!(e.target, Target::SoonBoxes(_));
                let direction = s.object.as_ref().filter(|_| soon).map(|o| o.direction);
                Prediction {
                    instr_id: e.instr_id.clone(),
                    trajectory: s.trajectory.clone(),
                    pred_obj_id: s
                        .object
                        .as_ref()
                        .map(|o| serde_json::Value::String(o.id.clone())),
                    obj_heading: direction.map(|d| d[0]),
                    obj_elevation: direction.map(|d| d[1]),
                }
            })
            .collect()
    }
}
