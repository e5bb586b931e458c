//! The Meta-Explore agent loop (Algorithm 1 of the supplementary, DESIGN.md 4) over a batched
//! environment: the mode selector gates exploration (pick a node token or stop) against
//! exploitation (pick a local goal with the configured policy); either way the agent walks
//! the map's shortest path one edge per step, each edge counting toward the budget `T`
//! (`jump` excepted). The language is encoded once per episode and every node's panorama once,
//! on arrival.

use crate::batch::step_input;
use crate::error::{Result, TrainError};
use crate::expert::teacher_token;
use crate::exploit::{local_goal, ExploitPolicy, GoalContext};
use crate::map::{MapTokens, TopoMap};
use crate::record::{EpisodeRecord, Mode, StepRecord};
use crate::setup::EpisodeInfo;
use crate::spectra::NodeSpectra;
use crate::views::panorama_batch;
use burn::prelude::*;
use burn::tensor::activation::softmax;
use burn::tensor::TensorData;
use me_env::batch::{Action, BatchEnv, Observation};
use me_model::tokenizer::TokenBatch;
use me_model::{Agent, StepOutput};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::collections::{HashSet, VecDeque};

/// Who picks the exploration actions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// The expert's token (teacher forcing), with a detour off the ground-truth path at a
    /// step with probability `detour` (mode-selector demonstrations, DESIGN.md 5).
    Teacher { detour: f64 },
    /// Sampled from the policy (DAgger student, A2C).
    Sample,
    /// The most probable token (evaluation).
    Argmax,
}

#[derive(Debug, Clone, Copy)]
pub struct RolloutOptions {
    pub drive: Drive,
    pub exploit: ExploitPolicy,
    /// Step budget `T`.
    pub max_steps: usize,
}

/// The model's outputs at one decision step and who took them, for the losses.
pub struct DecisionStep {
    /// Episode index of each row.
    pub rows: Vec<usize>,
    pub out: StepOutput,
    pub tokens: Vec<MapTokens>,
    /// The expert's token of each row (`None` without goals).
    pub expert: Vec<Option<usize>>,
    /// Token taken by exploration (`None`: the row exploited or was forced).
    pub taken: Vec<Option<usize>>,
    /// Whether the row stood on the ground-truth path (the mode label).
    pub on_path: Vec<bool>,
    /// Geodesic distance to the goal at the decision.
    pub goal_distance: Vec<f64>,
    /// Real words of each row's instruction.
    pub words: Vec<usize>,
}

/// A finished rollout: per-episode records, the decisions (with tensors, for the losses) and
/// each episode's final goal distance and whether it stopped on its own.
pub struct Rollout {
    pub records: Vec<EpisodeRecord>,
    pub decisions: Vec<DecisionStep>,
    pub final_distance: Vec<f64>,
}

struct EpState {
    map: TopoMap,
    plan: VecDeque<usize>,
    /// The plan's moves count toward `T` (not for `jump`).
    plan_counts: bool,
    moves: usize,
    all_moves: usize,
    after_exploit: bool,
    chosen: HashSet<usize>,
    progress: Vec<(usize, f32)>,
    stop: bool,
    record: EpisodeRecord,
}

/// A tensor's values on the host, row-major.
pub fn host<const D: usize>(t: Tensor<D>) -> Vec<f32> {
    t.into_data()
        .convert::<f32>()
        .try_into_vec::<f32>()
        .unwrap_or_default()
}

/// Runs every episode of `env` to its end. `words`: the language of the batch encoded once.
#[allow(clippy::too_many_arguments)]
pub fn rollout(
    agent: &Agent,
    env: &mut BatchEnv,
    infos: &[EpisodeInfo],
    spectra: &NodeSpectra,
    opts: RolloutOptions,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Result<Rollout> {
    let b = env.len();
    let dim = agent.nodes.stop.val().dims()[0];
    let max_embed = agent.nodes.step.weight.val().dims()[0];
    let batch = TokenBatch {
        ids: infos.iter().map(|i| i.tokens.clone()).collect(),
        len: infos
            .iter()
            .map(|i| i.tokens.len())
            .max()
            .unwrap_or(1)
            .max(1),
    };
    let (ids, _) = batch.tensors(device);
    let words_len: Vec<usize> = infos.iter().map(|i| i.tokens.len()).collect();
    let all_mask = word_mask(&words_len, batch.len, device);
    let words = agent.encode_language(ids, all_mask);
    let mut st: Vec<EpState> = (0..b)
        .map(|i| EpState {
            map: TopoMap::new(dim),
            plan: VecDeque::new(),
            plan_counts: true,
            moves: 0,
            all_moves: 0,
            after_exploit: false,
            chosen: HashSet::new(),
            progress: Vec::new(),
            stop: false,
            record: EpisodeRecord {
                instr_id: env.episodes()[i].instr_id.clone(),
                scan: env.episodes()[i].scan.clone(),
                steps: Vec::new(),
                counted_moves: 0,
                map: Vec::new(),
                stopped: false,
            },
        })
        .collect();
    let mut decisions = Vec::new();
    let cap = opts.max_steps * 4;
    loop {
        let active: Vec<usize> = (0..b).filter(|&i| !env_done(env, i)).collect();
        if active.is_empty() {
            break;
        }
        let obs: Vec<Observation> = active
            .iter()
            .map(|&i| env.observe_one(i))
            .collect::<me_env::Result<_>>()?;
        // Every node stood on enters the map with its panorama, once.
        let fresh: Vec<usize> = (0..active.len())
            .filter(|&k| {
                let i = active[k];
                st[i].map.node(obs[k].node).is_none_or(|n| !n.visited)
            })
            .collect();
        let mut fresh_rows: Vec<Option<usize>> = vec![None; active.len()];
        let mut fresh_emb = None;
        if !fresh.is_empty() {
            let refs: Vec<&Observation> = fresh.iter().map(|&k| &obs[k]).collect();
            let pb = panorama_batch(&refs, env_dim(&obs), device);
            let views = agent.encode_panorama(pb.views, pb.angles, pb.nav);
            let v = host(views.clone().reshape([fresh.len() * 36, dim]));
            for (r, &k) in fresh.iter().enumerate() {
                let i = active[k];
                let o = &obs[k];
                let pano = &v[r * 36 * dim..(r + 1) * 36 * dim];
                let mean: Vec<f32> = (0..dim)
                    .map(|j| (0..36).map(|x| pano[x * dim + j]).sum::<f32>() / 36.0)
                    .collect();
                let cands: Vec<(usize, &[f32])> = o
                    .candidates
                    .iter()
                    .map(|c| (c.node, &pano[c.view_index * dim..(c.view_index + 1) * dim]))
                    .collect();
                st[i].map.visit(env.graph(i), o.node, &mean, &cands);
                fresh_rows[k] = Some(r);
            }
            fresh_emb = Some(views);
        }
        // Who decides now: not walking a plan, budget left.
        let mut deciders = Vec::new();
        for (k, &i) in active.iter().enumerate() {
            let s = &mut st[i];
            if s.moves >= opts.max_steps || s.all_moves >= cap {
                s.stop = true;
            } else if s.plan.is_empty() {
                deciders.push(k);
            }
        }
        if !deciders.is_empty() {
            let d = decide(
                agent,
                env,
                infos,
                spectra,
                opts,
                rng,
                device,
                &obs,
                &active,
                &deciders,
                &mut st,
                &words,
                &words_len,
                batch.len,
                &fresh_rows,
                &fresh_emb,
                dim,
                max_embed,
            )?;
            decisions.push(d);
        }
        let actions: Vec<Action> = (0..b)
            .map(|i| {
                let s = &mut st[i];
                if s.stop {
                    return Action::Stop;
                }
                match s.plan.pop_front() {
                    Some(n) => {
                        s.all_moves += 1;
                        if s.plan_counts {
                            s.moves += 1;
                        }
                        Action::Move(n)
                    }
                    None => Action::Stop,
                }
            })
            .collect();
        env.step(&actions)?;
    }
    let final_distance = (0..b)
        .map(|i| infos[i].goal_distance(env.graph(i), env.node(i)))
        .collect();
    let records = st
        .into_iter()
        .enumerate()
        .map(|(i, mut s)| {
            let g = env.graph(i);
            s.record.counted_moves = s.moves;
            s.record.map = s
                .map
                .nodes()
                .map(|n| (g.id(n.node).to_string(), n.visited))
                .collect();
            s.record
        })
        .collect();
    Ok(Rollout {
        records,
        decisions,
        final_distance,
    })
}

fn env_done(env: &BatchEnv, i: usize) -> bool {
    env.is_done(i)
}

fn env_dim(obs: &[Observation]) -> usize {
    obs.first().map_or(0, |o| o.features.len() / 36)
}

/// `[B, L]` mask of the real words.
pub fn word_mask(lens: &[usize], l: usize, device: &Device) -> Tensor<2, Bool> {
    let v: Vec<bool> = lens
        .iter()
        .flat_map(|&n| (0..l).map(move |j| j < n))
        .collect();
    Tensor::from_data(TensorData::new(v, [lens.len(), l]), device)
}

/// One batched model step for the deciding episodes, then each one's choice.
#[allow(clippy::too_many_arguments)]
fn decide(
    agent: &Agent,
    env: &BatchEnv,
    infos: &[EpisodeInfo],
    spectra: &NodeSpectra,
    opts: RolloutOptions,
    rng: &mut ChaCha8Rng,
    device: &Device,
    obs: &[Observation],
    active: &[usize],
    deciders: &[usize],
    st: &mut [EpState],
    words: &Tensor<3>,
    words_len: &[usize],
    l: usize,
    fresh_rows: &[Option<usize>],
    fresh_emb: &Option<Tensor<3>>,
    dim: usize,
    max_embed: usize,
) -> Result<DecisionStep> {
    let rows: Vec<usize> = deciders.iter().map(|&k| active[k]).collect();
    let tokens: Vec<MapTokens> = deciders
        .iter()
        .map(|&k| {
            let i = active[k];
            st[i]
                .map
                .tokens(env.graph(i), obs[k].node, obs[k].heading, max_embed)
        })
        .collect();
    let idx = |v: &[usize]| {
        Tensor::<1, Int>::from_data(
            TensorData::new(v.iter().map(|&x| x as i64).collect::<Vec<_>>(), [v.len()]),
            device,
        )
    };
    let w = words.clone().select(0, idx(&rows));
    let lens: Vec<usize> = rows.iter().map(|&i| words_len[i]).collect();
    let mut input = step_input(&tokens, dim, w, word_mask(&lens, l, device), device);

    // The panorama encoder learns through this step's fresh views: the current node's
    // embedding is their mean and each candidate's running mean holds its view with weight
    // 1 / seen. `S @ (v - detach(v))` adds exactly those paths: zero in value, the right
    // gradient.
    if let Some(views) = fresh_emb {
        let n = rows.len();
        let tn = tokens.iter().map(|t| t.nodes.len()).max().unwrap_or(1);
        let mut sel = vec![0.0f32; n * tn * 36];
        let mut pick = vec![0usize; n];
        for (r, (&k, tok)) in deciders.iter().zip(&tokens).enumerate() {
            let Some(row) = fresh_rows[k] else { continue };
            pick[r] = row;
            let m = &st[active[k]].map;
            let base = r * tn * 36;
            sel[base + tok.current * 36..base + (tok.current + 1) * 36].fill(1.0 / 36.0);
            for c in &obs[k].candidates {
                let (Some(j), Some(mn)) = (
                    tok.nodes.iter().position(|&x| x == Some(c.node)),
                    m.node(c.node),
                ) else {
                    continue;
                };
                if !mn.visited && mn.seen() > 0 {
                    sel[base + j * 36 + c.view_index] += 1.0 / mn.seen() as f32;
                }
            }
        }
        let e = views.clone().select(0, idx(&pick));
        let s = Tensor::<3>::from_data(TensorData::new(sel, [n, tn, 36]), device);
        input.node_visual = input.node_visual + s.matmul(e.clone() - e.detach());
    }
    let out = agent.step(input);
    let probs = host(softmax(out.logits.clone(), 1));
    let tn = tokens.iter().map(|t| t.nodes.len()).max().unwrap_or(1);
    let p_explore = host(out.p_explore());
    let progress = host(out.progress.clone());
    let mut expert = Vec::with_capacity(rows.len());
    let mut taken = Vec::with_capacity(rows.len());
    let mut on_path = Vec::with_capacity(rows.len());
    let mut goal_distance = Vec::with_capacity(rows.len());
    for (r, (&k, tok)) in deciders.iter().zip(&tokens).enumerate() {
        let i = active[k];
        let g = env.graph(i);
        let info = &infos[i];
        let here = obs[k].node;
        let s = &mut st[i];
        let e = (!info.goals.is_empty()).then(|| teacher_token(g, tok, here, &info.goals));
        expert.push(e);
        on_path.push(info.path.contains(&here));
        goal_distance.push(info.goal_distance(g, here));
        match s.progress.iter_mut().find(|(v, _)| *v == here) {
            Some(p) => p.1 = progress[r],
            None => s.progress.push((here, progress[r])),
        }
        let mut step = StepRecord {
            t: s.moves,
            viewpoint: g.id(here).to_string(),
            mode: Mode::Explore,
            p_explore: p_explore[r],
            progress: progress[r],
            target: None,
            goal_score: None,
        };
        let gated = !matches!(opts.drive, Drive::Teacher { .. })
            && opts.exploit != ExploitPolicy::None
            && !s.after_exploit
            && p_explore[r] < 0.5;
        let goal = if gated {
            let ctx = GoalContext {
                graph: g,
                map: &s.map,
                start: info.start,
                current: here,
                progress: &s.progress,
                spectra: spectra.get(&obs[k].scan).map_or(&[], |v| v.as_slice()),
                references: &info.references,
                chosen: &s.chosen,
                goals: &info.goals,
            };
            local_goal(opts.exploit, &ctx, rng)
        } else {
            None
        };
        let row = &probs[r * tn..r * tn + tok.nodes.len()];
        let target = match goal {
            Some(lg) => {
                s.chosen.insert(lg.node);
                s.after_exploit = true;
                s.plan_counts = opts.exploit != ExploitPolicy::Jump;
                step.mode = Mode::Exploit;
                step.goal_score = Some(lg.score);
                taken.push(None);
                Some(lg.node)
            }
            None => {
                s.after_exploit = false;
                s.plan_counts = true;
                let t = match opts.drive {
                    Drive::Teacher { detour } => {
                        let e = e.unwrap_or(0);
                        let off: Vec<usize> = (1..tok.nodes.len())
                            .filter(|&j| {
                                tok.allowed[j]
                                    && tok.nodes[j].is_some_and(|v| !info.path.contains(&v))
                            })
                            .collect();
                        if e != 0 && !off.is_empty() && rng.gen::<f64>() < detour {
                            off[rng.gen_range(0..off.len())]
                        } else {
                            e
                        }
                    }
                    Drive::Sample => sample(row, rng),
                    Drive::Argmax => argmax(row),
                };
                taken.push(Some(t));
                tok.nodes[t]
            }
        };
        match target {
            None => s.stop = true,
            Some(v) => {
                let path = s.map.shortest_path(here, v).ok_or_else(|| {
                    TrainError::Invalid(format!("no path in the map to node {v}"))
                })?;
                s.plan = path.into_iter().skip(1).collect();
                if s.plan.is_empty() {
                    s.stop = true;
                }
            }
        }
        s.record.stopped = s.stop;
        step.target = target.map(|v| g.id(v).to_string());
        s.record.steps.push(step);
    }
    Ok(DecisionStep {
        rows,
        out,
        tokens,
        expert,
        taken,
        on_path,
        goal_distance,
        words: lens,
    })
}

/// Index of the largest probability (the first on ties).
pub fn argmax(p: &[f32]) -> usize {
    let mut best = 0;
    for (j, &x) in p.iter().enumerate() {
        if x > p[best] {
            best = j;
        }
    }
    best
}

/// A draw from the categorical distribution `p` (sums to ~1).
pub fn sample(p: &[f32], rng: &mut ChaCha8Rng) -> usize {
    let total: f32 = p.iter().sum();
    let mut u = rng.gen::<f32>() * total;
    for (j, &x) in p.iter().enumerate() {
        if u < x {
            return j;
        }
        u -= x;
    }
    argmax(p)
}
