//! Learning-free agents that prove the environment and the metrics: `shortest` follows the
//! expert (the shortest path to the nearest goal) and must score SR = SPL = 100; `random` is
//! the paper's Random row in graph form.

use crate::batch::{Action, BatchEnv};
use crate::episode::Target;
use crate::error::{EnvError, Result};
use crate::geometry::{relative_heading, wrap_tau, VIEW_STEP};
use crate::graph::NavGraph;
use crate::score::Prediction;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Baseline {
    Shortest,
    Random,
}

impl Baseline {
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "shortest" => Some(Baseline::Shortest),
            "random" => Some(Baseline::Random),
            _ => None,
        }
    }
}

/// How the random agent picks its moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WalkMode {
    /// R2R's Random agent (Anderson et al. 2018): a random start heading, then "forward" moves
    /// to the neighbour nearest the centre of view when one lies inside the camera's horizontal
    /// field of view, otherwise turn right 30 degrees and look again. The heading is kept
    /// while moving, as the simulator does.
    Forward,
    /// A uniform random neighbour at each move, other than the one just left when possible.
    Uniform,
}

/// The random agent: `steps` is drawn uniformly from `min_steps..=max_steps` per episode, then
/// the agent stops. R2R's agent takes exactly 5 moves (`min = max = 5`).
#[derive(Debug, Clone, Copy)]
pub struct RandomWalk {
    pub seed: u64,
    pub min_steps: usize,
    pub max_steps: usize,
    pub mode: WalkMode,
}

impl Default for RandomWalk {
    fn default() -> Self {
        RandomWalk {
            seed: 0,
            min_steps: 5,
            max_steps: 5,
            mode: WalkMode::Forward,
        }
    }
}

/// Half the horizontal field of view of the 640x480 camera with a 60 degree vertical FOV.
fn half_hfov() -> f64 {
    ((VIEW_STEP).tan() * 640.0 / 480.0).atan()
}

/// FNV-1a, so that each episode's random stream depends on the seed and its id only, not on
/// batch order.
pub fn id_hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf29ce484222325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    })
}

fn nearest_goal(g: &NavGraph, cur: usize, goals: &[String], id: &str) -> Result<usize> {
    goals
        .iter()
        .filter_map(|v| g.node(v))
        .min_by(|&a, &b| g.dist(cur, a).total_cmp(&g.dist(cur, b)))
        .ok_or_else(|| EnvError::Invalid(format!("instr_id {id}: no goal to follow (test split?)")))
}

/// The forward move of R2R's random agent from `cur` facing `heading`: the neighbour nearest
/// the view centre, turning right until one is in view (`None` with no neighbours).
fn forward_move(g: &NavGraph, cur: usize, heading: &mut f64) -> Option<usize> {
    for _ in 0..12 {
        let from = g.position(cur);
        let best = g
            .neighbors(cur)
            .map(|v| (v, relative_heading(from, g.position(v), *heading).abs()))
            .filter(|&(_, a)| a <= half_hfov())
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        if let Some((v, _)) = best {
            return Some(v);
        }
        *heading = wrap_tau(*heading + VIEW_STEP);
    }
    None
}

/// Runs a baseline over a batch until every episode stops; returns its predictions. The
/// shortest agent names the REVERIE target object; the random one a random visible object.
pub fn run_baseline(
    env: &mut BatchEnv,
    agent: Baseline,
    walk: RandomWalk,
) -> Result<Vec<Prediction>> {
    let n = env.len();
    let mut rngs: Vec<ChaCha8Rng> = env
        .episodes()
        .iter()
        .map(|e| ChaCha8Rng::seed_from_u64(walk.seed ^ id_hash(&e.instr_id)))
        .collect();
    let budget: Vec<usize> = rngs
        .iter_mut()
        .map(|r| r.gen_range(walk.min_steps..=walk.max_steps))
        .collect();
    let mut headings: Vec<f64> = rngs
        .iter_mut()
        .map(|r| r.gen_range(0.0..std::f64::consts::TAU))
        .collect();
    let mut previous: Vec<Option<usize>> = vec![None; n];
    let mut steps = vec![0usize; n];
    while !env.all_done() {
        let mut actions = Vec::with_capacity(n);
        for i in 0..n {
            let (g, cur, ep) = (env.graph(i), env.node(i), &env.episodes()[i]);
            let action = match agent {
                Baseline::Shortest => {
                    let goal = nearest_goal(g, cur, &ep.goals, &ep.instr_id)?;
                    match g.paths.path(cur, goal) {
                        Some(p) if p.len() > 1 => Action::Move(p[1]),
                        Some(_) => Action::Stop,
                        None => {
                            return Err(EnvError::Invalid(format!(
                                "instr_id {}: goal unreachable",
                                ep.instr_id
                            )))
                        }
                    }
                }
                Baseline::Random if steps[i] >= budget[i] => Action::Stop,
                Baseline::Random => {
                    let next = match walk.mode {
                        WalkMode::Forward => forward_move(g, cur, &mut headings[i]),
                        WalkMode::Uniform => {
                            let mut options: Vec<usize> = g
                                .neighbors(cur)
                                .filter(|&v| Some(v) != previous[i])
                                .collect();
                            if options.is_empty() {
                                options = g.neighbors(cur).collect();
                            }
                            options.sort_unstable();
                            options.choose(&mut rngs[i]).copied()
                        }
                    };
                    next.map_or(Action::Stop, Action::Move)
                }
            };
            if let Action::Move(_) = action {
                previous[i] = Some(cur);
                steps[i] += 1;
            }
            actions.push(action);
        }
        env.step(&actions)?;
    }
    let mut preds = env.predictions();
    for (i, p) in preds.iter_mut().enumerate() {
        let ep = &env.episodes()[i];
        let Target::Object(obj) = &ep.target else {
            continue;
        };
        p.pred_obj_id = match agent {
            Baseline::Shortest => Some(serde_json::Value::String(obj.clone())),
            Baseline::Random => {
                let last = &p.trajectory.last().expect("trajectories start non-empty").0;
                let objects = env.world().annotations.objects(&ep.scan, last);
                objects
                    .choose(&mut rngs[i])
                    .map(|o| serde_json::Value::String(o.id.clone()))
            }
        };
    }
    Ok(preds)
}
