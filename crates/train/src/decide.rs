//! One decision of Algorithm 1 for every deciding episode of a batch: a batched model step,
//! then per episode the mode gate, the local-goal search or the exploration choice (teacher,
//! sample or argmax), and the plan to walk.

use crate::batch::step_input;
use crate::error::{Result, TrainError};
use crate::expert::teacher_token;
use crate::exploit::{local_goal, ExploitPolicy, GoalContext};
use crate::grounding::{node_objects, object_tokens, NodeObjects};
use crate::map::MapTokens;
use crate::record::{Mode, StepRecord};
use crate::rollout::{host, word_mask, DecisionStep, Drive, EpState, RolloutOptions};
use crate::setup::EpisodeInfo;
use crate::spectra::NodeSpectra;
use burn::prelude::*;
use burn::tensor::activation::softmax;
use burn::tensor::TensorData;
use me_env::batch::{BatchEnv, Observation};
use me_env::names::NameEmbeddings;
use me_model::Agent;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// One batched model step for the deciding episodes, then each one's choice.
#[allow(clippy::too_many_arguments)]
pub(crate) fn decide(
    agent: &Agent,
    env: &BatchEnv,
    infos: &[EpisodeInfo],
    spectra: &NodeSpectra,
    opts: RolloutOptions<'_>,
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
    let objects: Vec<NodeObjects> = deciders
        .iter()
        .filter(|_| opts.ground)
        .map(|&k| node_objects(&obs[k], opts.names))
        .collect();
    input.objects = opts
        .ground
        .then(|| object_tokens(&objects, opts.names.map(NameEmbeddings::dim), device));

    // The panorama encoder learns through this step's fresh views: the current node's
    // embedding is their mean and each candidate's running mean holds its view with weight
    // 1 / seen. `S @ (v - detach(v))` adds exactly those paths: zero in value, the right
    // gradient. `tn`: the padded token count N of this step.
    let tn = tokens.iter().map(|t| t.nodes.len()).max().unwrap_or(1);
    if let Some(views) = fresh_emb {
        let n = rows.len();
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

    let p_explore = host(out.p_explore());
    let progress = host(out.progress.clone());
    let object_logits = out
        .object_logits
        .as_ref()
        .map(|o| (o.dims()[1], host(o.clone())));
    let mut object_target = vec![None; rows.len()];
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
        if let (Some((width, ol)), Some(objs)) = (&object_logits, objects.get(r)) {
            if !objs.is_empty() {
                let best = argmax(&ol[r * width..r * width + objs.len()]);
                s.object = Some((here, objs.ids[best].clone()));
            }
            if info.goals.contains(&here) {
                object_target[r] = info.target_object.as_deref().and_then(|t| objs.index_of(t));
            }
        }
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
        if s.forced {
            s.stop = true;
            s.record.stopped = false;
            taken.push(None);
            s.record.steps.push(step);
            continue;
        }
        let gated = !matches!(opts.drive, Drive::Teacher { .. })
            && opts.exploit != ExploitPolicy::None
            && !s.after_exploit
            && p_explore[r] < 0.5;
        let row = &probs[r * tn..r * tn + tok.nodes.len()];
        let goal = if gated {
            let explore: Vec<(usize, f32)> = (1..tok.nodes.len())
                .filter(|&j| tok.allowed[j])
                .filter_map(|j| Some((tok.nodes[j]?, row[j])))
                .collect();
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
                explore: &explore,
            };
            local_goal(opts.exploit, &ctx, rng)
        } else {
            None
        };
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
        object_target,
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
