//! The Meta-Explore agent loop (Algorithm 1 of the supplementary, DESIGN.md 4) over a batched
//! environment: the mode selector gates exploration (pick a node token or stop) against
//! exploitation (pick a local goal with the configured policy); either way the agent walks
//! the map's shortest path one edge per step, each edge counting toward the budget `T`
//! (`jump` excepted). The language is encoded once per episode and every node's panorama once,
//! on arrival.

use crate::decide::decide;
use crate::error::Result;
use crate::exploit::ExploitPolicy;
use crate::language::WordCache;
use crate::map::{MapTokens, TopoMap};
use crate::record::EpisodeRecord;
use crate::setup::EpisodeInfo;
use crate::spectra::NodeSpectra;
use crate::views::panorama_batch;
use burn::prelude::*;
use burn::tensor::TensorData;
use me_env::batch::{Action, BatchEnv, Observation};
use me_env::names::NameEmbeddings;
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
pub struct RolloutOptions<'a> {
    pub drive: Drive,
    pub exploit: ExploitPolicy,
    /// Step budget `T`.
    pub max_steps: usize,
    /// Name the target object at each decision (REVERIE): object tokens feed the grounding
    /// head, the last decision at the final node gives the prediction.
    pub ground: bool,
    /// Object-name embeddings for the grounding head's tokens (`objects_named` features).
    pub names: Option<&'a NameEmbeddings>,
    /// Environmental dropout (training only): each episode drops every view-feature channel
    /// with this probability, the same channels in every view it sees, and scales the rest
    /// by `1 / (1 - p)` (EnvDrop, Tan et al. 2019: an agent then cannot lean on a scan's
    /// exact object layout, which it would memorise on the seen scans).
    pub feature_dropout: f64,
}

/// Per episode, a mask over the `f` feature channels (see [`RolloutOptions::feature_dropout`]);
/// `None` without dropout.
pub fn feature_masks(b: usize, f: usize, p: f64, rng: &mut ChaCha8Rng) -> Option<Vec<Vec<f32>>> {
    (p > 0.0).then(|| {
        let scale = (1.0 / (1.0 - p)) as f32;
        (0..b)
            .map(|_| {
                (0..f)
                    .map(|_| if rng.gen::<f64>() < p { 0.0 } else { scale })
                    .collect()
            })
            .collect()
    })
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
    /// Index of the target object among the row's object tokens, at a goal that shows it
    /// (the `L_OG` label).
    pub object_target: Vec<Option<usize>>,
}

/// A finished rollout: per-episode records, the decisions (with tensors, for the losses) and
/// each episode's final goal distance and whether it stopped on its own.
pub struct Rollout {
    pub records: Vec<EpisodeRecord>,
    pub decisions: Vec<DecisionStep>,
    pub final_distance: Vec<f64>,
}

pub(crate) struct EpState {
    pub(crate) map: TopoMap,
    pub(crate) plan: VecDeque<usize>,
    /// The plan's moves count toward `T` (not for `jump`).
    pub(crate) plan_counts: bool,
    pub(crate) moves: usize,
    pub(crate) all_moves: usize,
    pub(crate) after_exploit: bool,
    pub(crate) chosen: HashSet<usize>,
    pub(crate) progress: Vec<(usize, f32)>,
    pub(crate) stop: bool,
    /// Out of budget: one last decision, which can only stop (grounding only).
    pub(crate) forced: bool,
    /// The object named at the latest grounded decision, and where.
    pub(crate) object: Option<(usize, String)>,
    pub(crate) record: EpisodeRecord,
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
    language: &WordCache,
    opts: RolloutOptions<'_>,
    rng: &mut ChaCha8Rng,
    device: &Device,
) -> Result<Rollout> {
    let b = env.len();
    let dim = agent.nodes.stop.val().dims()[0];
    let max_embed = agent.nodes.step.weight.val().dims()[0];
    let words_len: Vec<usize> = infos.iter().map(|i| i.tokens.len()).collect();
    let tokens: Vec<&[u32]> = infos.iter().map(|i| i.tokens.as_slice()).collect();
    let (words, _) = language.encode(agent, &tokens, device);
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
            forced: false,
            object: None,
            record: EpisodeRecord {
                instr_id: env.episodes()[i].instr_id.clone(),
                scan: env.episodes()[i].scan.clone(),
                steps: Vec::new(),
                counted_moves: 0,
                map: Vec::new(),
                stopped: false,
                object: None,
            },
        })
        .collect();
    let mut decisions = Vec::new();
    let cap = opts.max_steps * 4;
    let masks = feature_masks(b, env.feature_dim(), opts.feature_dropout, rng);
    loop {
        let live: Vec<usize> = (0..b).filter(|&i| !env.is_done(i)).collect();
        if live.is_empty() {
            break;
        }
        // Budget: an episode that has used T (or the cap) stops at this step.
        // With grounding, the last node gets one forced-stop decision so the agent names an
        // object where it ends (as DUET's last step does).
        for &i in &live {
            let s = &mut st[i];
            if !s.stop && !s.forced && (s.moves >= opts.max_steps || s.all_moves >= cap) {
                s.plan.clear();
                if opts.ground {
                    s.forced = true;
                } else {
                    s.stop = true;
                }
            }
        }
        // Observe only who needs it: a node not yet in the map (its panorama enters it) or a
        // decision; walking a plan through visited nodes needs no observation.
        let active: Vec<usize> = live
            .into_iter()
            .filter(|&i| {
                let s = &st[i];
                s.map.node(env.node(i)).is_none_or(|n| !n.visited) || (s.plan.is_empty() && !s.stop)
            })
            .collect();
        let mut obs: Vec<Observation> = active
            .iter()
            .map(|&i| env.observe_one(i))
            .collect::<me_env::Result<_>>()?;
        if let Some(m) = &masks {
            for (o, &i) in obs.iter_mut().zip(&active) {
                for (x, k) in o.features.iter_mut().zip(m[i].iter().cycle()) {
                    *x *= k;
                }
            }
        }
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
        let deciders: Vec<usize> = (0..active.len())
            .filter(|&k| st[active[k]].plan.is_empty() && !st[active[k]].stop)
            .collect();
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
                words.dims()[1],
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
    // An object is named where the episode ended, or not at all.
    for (i, s) in st.iter_mut().enumerate() {
        s.record.object = s
            .object
            .take()
            .filter(|(n, _)| *n == env.node(i))
            .map(|x| x.1);
        env.set_object(i, s.record.object.clone());
    }
    let records: Vec<EpisodeRecord> = st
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn feature_masks_drop_whole_channels_per_episode() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert!(feature_masks(3, 80, 0.0, &mut rng).is_none());
        let m = feature_masks(3, 80, 0.5, &mut rng).unwrap();
        assert_eq!((m.len(), m[0].len()), (3, 80));
        assert!(m.iter().flatten().all(|&x| x == 0.0 || x == 2.0));
        let kept = m.iter().flatten().filter(|&&x| x > 0.0).count();
        assert!((80..160).contains(&kept), "{kept} of 240 kept");
        assert_ne!(m[0], m[1], "each episode draws its own channels");
        let again = feature_masks(3, 80, 0.5, &mut ChaCha8Rng::seed_from_u64(1));
        assert_eq!(
            feature_masks(3, 80, 0.5, &mut ChaCha8Rng::seed_from_u64(1)),
            again
        );
    }
}
