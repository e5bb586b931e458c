//! The Meta-Explore agent loop (Algorithm 1 of the supplementary, docs/DESIGN.md 4) over a batched
//! environment, forward-only: the mode selector gates exploration (pick a node token or stop)
//! against exploitation (pick a local goal with the configured policy); either way the agent
//! walks the map's shortest path one edge per step, each edge counting toward the budget `T`
//! (`jump` excepted). The language is prepared once per rollout and every node's panorama
//! encoded once, on arrival. Each decision's inputs and labels are recorded; training computes
//! the losses over all of them in one batched pass with gradients ([`crate::replay`]).

use crate::decide::Deciders;
use crate::ensemble::{columns, map_width, Member};
use crate::error::{Result, TrainError};
use crate::exploit::{ExploitPolicy, PathScorer};
use crate::grounding::NodeObjects;
use crate::language::WordCache;
use crate::map::MapTokens;
use crate::setup::EpisodeInfo;
use crate::walk::{StopRule, Walk};
use burn::prelude::*;
use me_env::batch::{Action, BatchEnv, Observation};
use me_env::names::NameEmbeddings;
use me_env::word_match::InstructionWords;
use me_model::{Agent, LanguageCache};
use me_report::record::EpisodeRecord;
use me_report::spectra::NodeSpectra;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Who picks the exploration actions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// The expert's token (teacher forcing), with a detour off the ground-truth path at a
    /// step with probability `detour` (mode-selector demonstrations, docs/DESIGN.md 5).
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
    /// Instruction-word embeddings (`data.word_match`): the tokens then carry each object's
    /// match against the instruction, for an agent with `object_match_dim`.
    pub words: Option<&'a NameEmbeddings>,
    /// Environmental dropout (training only): each episode drops every view-feature channel
    /// with this probability, the same channels in every view it sees, and scales the rest
    /// by `1 / (1 - p)` (EnvDrop, Tan et al. 2019: an agent then cannot lean on a scan's
    /// exact object layout, which it would memorise on the seen scans).
    pub feature_dropout: f64,
    /// The path score of the `spectral` and `learned` policies.
    pub scorer: PathScorer<'a>,
    /// Where an episode ends once it stops (evaluation's `train.stop_rule`; training
    /// rollouts stop where they stand: the walk to another node makes no decision to learn
    /// from, and A2C rewards the agent's own stop).
    pub stop_rule: StopRule,
    /// Greedy rollouts ([`Drive::Argmax`]) also stop where the stop token's probability
    /// reaches this (evaluation's `train.stop_threshold`; `None` = the argmax alone).
    pub stop_threshold: Option<f32>,
    /// Algorithm 1's mode gate (`train.explore_gate`): the policy's local goal replaces
    /// exploration when `P_explore` falls below this.
    pub explore_gate: f32,
    /// Greedy rollouts charge each choice this many nats per metre it walks
    /// (evaluation's `train.travel_cost`; 0 = the plain argmax; [`crate::travel`]).
    pub travel_cost: f32,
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

/// One decision step of a rollout as recorded for the losses: the deciding rows' inputs
/// (map tokens with their panorama sources, object tokens) and labels. The batched training
/// pass ([`crate::replay`]) turns them into the model's outputs with gradients.
#[derive(Debug, Clone, Default)]
pub struct DecisionStep {
    /// Episode index of each row.
    pub rows: Vec<usize>,
    pub tokens: Vec<MapTokens>,
    /// The current node's objects per row (grounding only; else empty).
    pub objects: Vec<NodeObjects>,
    /// The expert's token of each row (`None` without goals).
    pub expert: Vec<Option<usize>>,
    /// Token taken by exploration (`None`: the row exploited or was forced).
    pub taken: Vec<Option<usize>>,
    /// Whether the row stood on the ground-truth path (the mode label).
    pub on_path: Vec<bool>,
    /// Geodesic distance to the goal at the decision.
    pub goal_distance: Vec<f64>,
    /// Moves walked before the decision: its node's index in [`Rollout::paths`].
    pub moves: Vec<usize>,
    /// Real words of each row's instruction.
    pub words: Vec<usize>,
    /// Index of the target object among the row's object tokens, at a goal that shows it
    /// (the `L_OG` label).
    pub object_target: Vec<Option<usize>>,
    /// The distillation teachers' mean exploration probabilities of each row, over its
    /// tokens (the `L_KD` targets; empty without [`RolloutInputs::teachers`]).
    pub soft: Vec<Vec<f32>>,
}

impl DecisionStep {
    /// A row's episode and labels: the expert's token, whether it stands on the ground-truth
    /// path and its goal distance.
    pub fn push_labels(&mut self, row: usize, expert: Option<usize>, on_path: bool, d: f64) {
        self.rows.push(row);
        self.expert.push(expert);
        self.on_path.push(on_path);
        self.goal_distance.push(d);
    }

    pub fn with_capacity(n: usize) -> Self {
        DecisionStep {
            rows: Vec::with_capacity(n),
            expert: Vec::with_capacity(n),
            taken: Vec::with_capacity(n),
            on_path: Vec::with_capacity(n),
            goal_distance: Vec::with_capacity(n),
            moves: Vec::with_capacity(n),
            words: Vec::with_capacity(n),
            object_target: Vec::with_capacity(n),
            ..Default::default()
        }
    }
}

/// A panorama the rollout observed, as the panorama encoder reads it (after feature
/// dropout); [`crate::map::MapNode::sources`] refer to it by its index in
/// [`Rollout::panoramas`].
#[derive(Debug, Clone)]
pub struct PanoramaRecord {
    /// `[36, F]`
    pub features: Vec<f32>,
    /// The agent's heading on arrival (view angles are relative to it).
    pub heading: f64,
    /// `[36]` navigability types.
    pub nav: Vec<i64>,
    /// `[36, D]` the views as the panorama encoder gave them on the way (forward-only), kept
    /// for an agent with the fine-scale branch, which reads them at every later step there;
    /// empty otherwise, and when the teacher drives.
    pub views: Vec<f32>,
}

/// A finished rollout: per-episode records, the recorded decisions, the panoramas they
/// refer to and each episode's final goal distance.
pub struct Rollout {
    pub records: Vec<EpisodeRecord>,
    pub decisions: Vec<DecisionStep>,
    pub panoramas: Vec<PanoramaRecord>,
    pub final_distance: Vec<f64>,
    /// Each episode's walked nodes, from its start.
    pub paths: Vec<Vec<usize>>,
}

/// What a rollout reads besides the environment: its inputs and, when the model runs (not
/// for the teacher), the batch's language prepared once per rollout.
pub(crate) struct Looper<'a> {
    pub x: RolloutInputs<'a>,
    pub language: Option<LanguageCache>,
    /// The same for each of [`RolloutInputs::ensemble`], then of [`RolloutInputs::teachers`]
    /// (empty without the model).
    pub ensemble_language: Vec<LanguageCache>,
    /// Each agent's columns of the map embeddings (the agent's, the ensemble's, then the
    /// teachers'; [`crate::ensemble`]).
    pub columns: Vec<(usize, usize)>,
    /// The step embeddings of the agents.
    pub max_embed: usize,
    /// Each episode's instruction words for the grounding head's match (with
    /// [`RolloutOptions::words`]; else empty), parsed once per rollout.
    pub words: Vec<InstructionWords<'a>>,
}

/// What a rollout needs: the agent, forward-only (evaluation's, or `Agent::valid` of the
/// training one), the episodes' facts, the language cache and the options.
#[derive(Clone, Copy)]
pub struct RolloutInputs<'a> {
    pub agent: &'a Agent,
    /// More agents whose outputs are averaged with `agent`'s at every decision (evaluation's
    /// `--ensemble`; empty for one agent).
    pub ensemble: &'a [Member<'a>],
    /// Agents that only watch (training's `train.distill_from`): at every decision their mean
    /// exploration probabilities are recorded as [`DecisionStep::soft`], and nothing they
    /// output steers the walk. Each reads its own columns of the map, as a member does.
    pub teachers: &'a [Member<'a>],
    pub infos: &'a [EpisodeInfo],
    pub spectra: &'a NodeSpectra,
    pub language: &'a WordCache,
    pub opts: RolloutOptions<'a>,
    /// The agent's device (no autodiff).
    pub device: &'a Device,
}

/// Runs every episode of `env` to its end without a tape. The teacher's rollouts do not run
/// the model at all: its choices depend only on the map, and the batched pass computes the
/// losses.
pub fn rollout(x: RolloutInputs<'_>, env: &mut BatchEnv, rng: &mut ChaCha8Rng) -> Result<Rollout> {
    let b = env.len();
    let agent = x.agent;
    if agents(&x).count() > 1 && agents(&x).any(|a| a.local.is_some()) {
        return Err(TrainError::Invalid(
            "an ensemble of agents, or distillation teachers, with the fine-scale branch \
             (model.local_layers) is not supported"
                .into(),
        ));
    }
    let tokens: Vec<&[u32]> = x.infos.iter().map(|i| i.tokens.as_slice()).collect();
    let prepare = |a: &Agent, cache: &WordCache| {
        let (words, mask) = cache.encode(a, &tokens, x.device);
        a.prepare_language(words, mask)
    };
    let runs_model = !matches!(x.opts.drive, Drive::Teacher { .. });
    let language = runs_model.then(|| prepare(agent, x.language));
    let ensemble_language = match runs_model {
        true => x
            .ensemble
            .iter()
            .chain(x.teachers)
            .map(|m| prepare(m.agent, m.language))
            .collect(),
        false => Vec::new(),
    };
    let columns = columns(&agents(&x).map(map_width).collect::<Vec<_>>());
    let words = match x.opts.words.filter(|_| x.opts.ground) {
        Some(w) => env
            .episodes()
            .iter()
            .map(|e| InstructionWords::new(&e.instruction, w))
            .collect(),
        None => Vec::new(),
    };
    let looper = Looper {
        x,
        language,
        ensemble_language,
        words,
        columns,
        max_embed: agents(&x)
            .map(|a| a.nodes.step.weight.val().dims()[0])
            .min()
            .unwrap_or(1),
    };
    let mut walks: Vec<Walk> = env
        .episodes()
        .iter()
        .map(|e| Walk::new(e, looper.map_dim(), x.opts.stop_rule))
        .collect();
    let mut decisions = Vec::new();
    let mut panoramas = Vec::new();
    let cap = x.opts.max_steps * 4;
    let masks = feature_masks(b, env.feature_dim(), x.opts.feature_dropout, rng);
    loop {
        let live: Vec<usize> = (0..b).filter(|&i| !env.is_done(i)).collect();
        if live.is_empty() {
            break;
        }
        for &i in &live {
            walks[i].check_budget(env.node(i), x.opts.max_steps, cap, x.opts.ground);
        }
        // Observe only who needs it: walking a plan through visited nodes needs nothing.
        let active: Vec<usize> = live
            .into_iter()
            .filter(|&i| walks[i].observes(env.node(i)))
            .collect();
        let mut obs: Vec<Observation> = active
            .iter()
            .map(|&i| env.observe_one(i))
            .collect::<me_env::Result<_>>()?;
        if let Some(m) = &masks {
            for (o, &i) in obs.iter_mut().zip(&active) {
                for (v, k) in o.features.iter_mut().zip(m[i].iter().cycle()) {
                    *v *= k;
                }
            }
        }
        looper.enter_panoramas(env, &active, &obs, &mut walks, &mut panoramas);
        let (rows, seen): (Vec<usize>, Vec<&Observation>) = active
            .iter()
            .zip(&obs)
            .filter(|(&i, _)| walks[i].decides())
            .map(|(&i, o)| (i, o))
            .unzip();
        if !rows.is_empty() {
            let d = Deciders { rows, obs: seen };
            decisions.push(looper.decide(env, d, &mut walks, &panoramas, rng)?);
        }
        let actions: Vec<Action> = walks.iter_mut().map(Walk::next_action).collect();
        env.step(&actions)?;
    }
    Ok(finish(env, walks, decisions, panoramas, x.infos))
}

impl Looper<'_> {
    /// Map width: the agent's `D`, or the members' side by side.
    pub(crate) fn map_dim(&self) -> usize {
        self.columns.iter().map(|c| c.1).sum()
    }
}

/// The agent, then the ensemble's members, then the teachers.
pub(crate) fn agents<'a>(x: &RolloutInputs<'a>) -> impl Iterator<Item = &'a Agent> {
    let members = x.ensemble.iter().chain(x.teachers);
    std::iter::once(x.agent).chain(members.map(|m| m.agent))
}

/// The rollout's end: final distances, the object named where each episode ended (or none),
/// the records with their maps.
fn finish(
    env: &mut BatchEnv,
    walks: Vec<Walk>,
    decisions: Vec<DecisionStep>,
    panoramas: Vec<PanoramaRecord>,
    infos: &[EpisodeInfo],
) -> Rollout {
    let final_distance = (0..env.len())
        .map(|i| infos[i].goal_distance(env.graph(i), env.node(i)))
        .collect();
    let paths = (0..env.len()).map(|i| env.walked(i)).collect();
    let records = walks
        .into_iter()
        .enumerate()
        .map(|(i, mut w)| {
            let named = w.object_at(env.node(i));
            w.record.object = named.as_ref().map(|o| o.id.clone());
            env.set_object(i, named);
            let g = env.graph(i);
            w.record.ended_at = w.finishing.map(|v| g.id(v).to_string());
            w.record.counted_moves = w.moves;
            w.record.map = w
                .map
                .nodes()
                .map(|n| (g.id(n.node).to_string(), n.visited))
                .collect();
            w.record
        })
        .collect();
    Rollout {
        records,
        decisions,
        panoramas,
        final_distance,
        paths,
    }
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
