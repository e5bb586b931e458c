//! Learning-free agents that prove the environment and the metrics: `shortest` follows the
//! expert (the shortest path to the episode's goal) and must score SR = SPL = 100; `random`
//! is the R2R paper's Random row in graph form.

use crate::batch::{Action, BatchEnv};
use crate::error::{EnvError, Result};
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

/// The random walk: `steps` is drawn uniformly from `min_steps..=max_steps` per episode; each
/// move goes to a uniformly chosen neighbour other than the one just left (when there is
/// another), then the agent stops. The R2R paper's Random agent takes a random heading and 5
/// forward moves; the defaults (3..=7, mean 5) keep that mean with a random stop.
#[derive(Debug, Clone, Copy)]
pub struct RandomWalk {
    pub seed: u64,
    pub min_steps: usize,
    pub max_steps: usize,
}

impl Default for RandomWalk {
    fn default() -> Self {
        RandomWalk {
            seed: 0,
            min_steps: 3,
            max_steps: 7,
        }
    }
}

/// FNV-1a, so that each episode's random stream depends on the seed and its id only, not on
/// batch order.
fn id_hash(s: &str) -> u64 {
    s.bytes().fold(0xcbf29ce484222325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    })
}

/// Runs a baseline over a batch until every episode stops; returns its predictions.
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
    let mut previous: Vec<Option<usize>> = vec![None; n];
    let mut steps = vec![0usize; n];
    while !env.all_done() {
        let mut actions = Vec::with_capacity(n);
        for i in 0..n {
            let (g, cur, ep) = (env.graph(i), env.node(i), &env.episodes()[i]);
            let action = match agent {
                Baseline::Shortest => {
                    let goal = ep.path.last().filter(|_| ep.has_goal()).ok_or_else(|| {
                        EnvError::Invalid(format!(
                            "instr_id {}: no goal to follow (test split?)",
                            ep.instr_id
                        ))
                    })?;
                    let goal = g.require(goal)?;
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
                Baseline::Random => {
                    let mut options: Vec<usize> = g
                        .neighbors(cur)
                        .filter(|&v| Some(v) != previous[i])
                        .collect();
                    if options.is_empty() {
                        options = g.neighbors(cur).collect();
                    }
                    options.sort_unstable();
                    match options.choose(&mut rngs[i]) {
                        Some(&v) if steps[i] < budget[i] => Action::Move(v),
                        _ => Action::Stop,
                    }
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
    Ok(env.predictions())
}
