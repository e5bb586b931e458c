//! One decision of Algorithm 1 for every deciding episode of a batch: a forward-only model
//! step, then per episode the mode gate, the local-goal search or the exploration choice
//! (teacher, sample or argmax) as a [`Choice`], which the episode's [`Walk`] applies. The
//! decision's inputs and labels are recorded for the batched training pass.

use crate::ensemble::member_tokens;
use crate::error::Result;
use crate::expert::teacher_token;
use crate::exploit::{local_goal, ExploitPolicy, GoalContext};
use crate::grounding::{node_objects, NodeObjects};
use crate::map::MapTokens;
use crate::model_step::RowOutputs;
use crate::rollout::{DecisionStep, Drive, Looper, PanoramaRecord};
use crate::setup::EpisodeInfo;
use crate::travel::travel_argmax;
use crate::walk::{Choice, NodeScore, Walk};
use me_env::batch::{BatchEnv, Observation};
use me_report::record::StepRecord;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The deciding rows of one step: who they are and what they see.
pub(crate) struct Deciders<'a> {
    /// Episode index of each row.
    pub rows: Vec<usize>,
    pub obs: Vec<&'a Observation>,
}

impl Looper<'_> {
    /// One decision for every row of `d`: the model step (none for the teacher, whose
    /// choices do not depend on it), each row's [`Choice`] applied to its walk.
    pub(crate) fn decide(
        &self,
        env: &BatchEnv,
        d: Deciders<'_>,
        walks: &mut [Walk],
        panoramas: &[PanoramaRecord],
        rng: &mut ChaCha8Rng,
    ) -> Result<DecisionStep> {
        let tokens: Vec<MapTokens> = d
            .rows
            .iter()
            .zip(&d.obs)
            .map(|(&i, o)| {
                walks[i]
                    .map
                    .tokens(env.graph(i), o.node, o.heading, self.max_embed)
            })
            .collect();
        let objects: Vec<_> = d
            .obs
            .iter()
            .filter(|_| self.x.opts.ground)
            .map(|o| node_objects(o, self.x.opts.names, self.words.get(o.index)))
            .collect();
        let outs = self.model_outputs(&d.rows, &tokens, &objects, panoramas);
        let mut step = DecisionStep::with_capacity(d.rows.len());
        for (r, (&i, o)) in d.rows.iter().zip(&d.obs).enumerate() {
            let (g, info, here) = (env.graph(i), &self.x.infos[i], o.node);
            let tok = &tokens[r];
            let walk = &mut walks[i];
            let expert = (!info.goals.is_empty()).then(|| teacher_token(g, tok, here, &info.goals));
            let out = RowOutputs::of(outs.as_ref(), r, tok.nodes.len());
            let object_target = objects.get(r).and_then(|objs| {
                let logits = out.objects.map(|l| &l[..objs.len()]);
                ground_row(walk, objs, logits, here, info)
            });
            let (p_explore, progress, probs) = (out.p_explore, out.progress, out.probs);
            if let Some(soft) = out.soft {
                step.soft.push(soft.to_vec());
            }
            let p_stop = probs.first().copied().unwrap_or(0.0);
            walk.note_scores(NodeScore {
                node: here,
                p_stop,
                progress,
            });
            let record = StepRecord::explore(walk.moves, g.id(here), p_explore, progress, p_stop);
            let choice = self.choose(
                ChoiceInputs {
                    walk,
                    info,
                    env,
                    episode: i,
                    obs: o,
                    tokens: tok,
                    probs,
                    p_explore,
                    expert,
                },
                rng,
            );
            step.taken.push(match choice {
                Choice::Explore { token, .. } => Some(token),
                _ => None,
            });
            walk.apply(choice, here, record, |v| g.id(v).to_string())?;
            step.push_labels(
                i,
                expert,
                info.path.contains(&here),
                info.goal_distance(g, here),
            );
            step.moves.push(o.steps);
            step.words.push(info.tokens.len());
            step.object_target.push(object_target);
        }
        // The batched pass of training reads the agent's own columns of the map.
        step.tokens = match self.x.teachers.is_empty() {
            true => tokens,
            false => member_tokens(&tokens, self.columns[0]),
        };
        step.objects = objects;
        Ok(step)
    }

    /// One row's choice (Algorithm 1): the forced stop; else, when the mode gate opens
    /// (`P_explore` below `train.explore_gate`, 0.5 in the paper; not right after an
    /// exploitation, not under the teacher), the policy's local goal; else the exploration
    /// token of the drive.
    fn choose(&self, x: ChoiceInputs<'_>, rng: &mut ChaCha8Rng) -> Choice {
        if x.walk.forced {
            return Choice::Forced;
        }
        // The threshold stop comes before the mode gate: a recognised goal ends the episode
        // whichever mode the agent is in.
        if matches!(self.x.opts.drive, Drive::Argmax)
            && stop_reached(x.probs, self.x.opts.stop_threshold)
        {
            return Choice::Explore {
                token: 0,
                node: x.tokens.nodes[0],
            };
        }
        let exploit = self.x.opts.exploit;
        let gated = !matches!(self.x.opts.drive, Drive::Teacher { .. })
            && exploit != ExploitPolicy::None
            && !x.walk.after_exploit
            && x.p_explore < self.x.opts.explore_gate;
        if gated {
            let explore: Vec<(usize, f32)> = (1..x.tokens.nodes.len())
                .filter(|&j| x.tokens.allowed[j])
                .filter_map(|j| Some((x.tokens.nodes[j]?, x.probs[j])))
                .collect();
            let progress: Vec<(usize, f32)> =
                x.walk.scores.iter().map(|s| (s.node, s.progress)).collect();
            let ctx = GoalContext {
                graph: x.env.graph(x.episode),
                map: &x.walk.map,
                start: x.info.start,
                current: x.obs.node,
                progress: &progress,
                spectra: self
                    .x
                    .spectra
                    .get(&x.obs.scan)
                    .map_or(&[], |v| v.as_slice()),
                references: &x.info.references,
                chosen: &x.walk.chosen,
                goals: &x.info.goals,
                explore: &explore,
                scorer: self.x.opts.scorer,
            };
            if let Some(lg) = local_goal(exploit, &ctx, rng) {
                return Choice::Exploit {
                    node: lg.node,
                    score: lg.score,
                    counts: exploit != ExploitPolicy::Jump,
                };
            }
        }
        let token = match self.x.opts.drive {
            Drive::Teacher { detour } => {
                teacher_choice(x.tokens, x.expert.unwrap_or(0), &x.info.path, detour, rng)
            }
            Drive::Sample => sample(x.probs, rng),
            Drive::Argmax => travel_argmax(x.probs, x.tokens, self.x.opts.travel_cost),
        };
        Choice::Explore {
            token,
            node: x.tokens.nodes[token],
        }
    }
}

/// Grounding at one row (REVERIE, SOON): the walk remembers the object the head names at `here`
/// (from its `logits` over the node's objects, when the model ran); returns the target's
/// index among the objects at a goal that shows it (the `L_OG` label).
fn ground_row(
    walk: &mut Walk,
    objs: &NodeObjects,
    logits: Option<&[f32]>,
    here: usize,
    info: &EpisodeInfo,
) -> Option<usize> {
    if let Some(l) = logits.filter(|_| !objs.is_empty()) {
        walk.note_object(here, objs.named(argmax(l)));
    }
    if !info.goals.contains(&here) {
        return None;
    }
    info.target_object.as_deref().and_then(|t| objs.index_of(t))
}

/// What [`Looper::choose`] reads of one row.
struct ChoiceInputs<'a> {
    walk: &'a Walk,
    info: &'a EpisodeInfo,
    env: &'a BatchEnv,
    episode: usize,
    obs: &'a Observation,
    tokens: &'a MapTokens,
    /// The row's exploration probabilities over its tokens (empty under the teacher).
    probs: &'a [f32],
    p_explore: f32,
    expert: Option<usize>,
}

/// The teacher's token: the expert's, or with probability `detour` (when the expert does not
/// stop) a random allowed token off the ground-truth `path` (mode-selector demonstrations,
/// docs/DESIGN.md 5).
pub fn teacher_choice(
    tokens: &MapTokens,
    expert: usize,
    path: &[usize],
    detour: f64,
    rng: &mut ChaCha8Rng,
) -> usize {
    let off: Vec<usize> = (1..tokens.nodes.len())
        .filter(|&j| tokens.allowed[j] && tokens.nodes[j].is_some_and(|v| !path.contains(&v)))
        .collect();
    if expert != 0 && !off.is_empty() && rng.gen::<f64>() < detour {
        off[rng.gen_range(0..off.len())]
    } else {
        expert
    }
}

/// Whether the stop token's probability (`p[0]`) reaches `threshold` (`train.stop_threshold`;
/// never without one, or without probabilities).
pub fn stop_reached(p: &[f32], threshold: Option<f32>) -> bool {
    threshold.is_some_and(|t| p.first().is_some_and(|&s| s >= t))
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn tokens() -> MapTokens {
        // stop, visited n0, current n1, observed n2 (on the path) and n5 (off it).
        MapTokens {
            nodes: vec![None, Some(0), Some(1), Some(2), Some(5)],
            visual: vec![],
            location: vec![],
            steps: vec![0; 5],
            allowed: vec![true, false, false, true, true],
            distances: vec![],
            current: 2,
            sources: vec![vec![]; 5],
        }
    }

    #[test]
    fn the_teacher_detours_only_off_the_path_and_never_instead_of_stopping() {
        let t = tokens();
        let path = [0, 1, 2, 3];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        assert_eq!(teacher_choice(&t, 3, &path, 0.0, &mut rng), 3);
        assert_eq!(
            teacher_choice(&t, 3, &path, 1.0, &mut rng),
            4,
            "n5 is the only detour"
        );
        assert_eq!(
            teacher_choice(&t, 0, &path, 1.0, &mut rng),
            0,
            "a stop stays a stop"
        );
        let on_path_only = [0, 1, 2, 5];
        assert_eq!(teacher_choice(&t, 3, &on_path_only, 1.0, &mut rng), 3);
    }

    #[test]
    fn the_stop_threshold_stops_below_the_argmax_and_only_when_set() {
        // Stop holds 0.3 and loses the argmax to token 1.
        let p = [0.3, 0.5, 0.2];
        assert_eq!(argmax(&p), 1);
        assert!(stop_reached(&p, Some(0.25)));
        assert!(stop_reached(&p, Some(0.3)), "the threshold itself stops");
        assert!(!stop_reached(&p, Some(0.31)));
        assert!(!stop_reached(&p, None), "no threshold: the argmax alone");
        assert!(
            !stop_reached(&[], Some(0.1)),
            "the teacher's rows carry no probabilities"
        );
    }

    #[test]
    fn argmax_and_sample_by_hand() {
        assert_eq!(argmax(&[0.1, 0.5, 0.5, 0.2]), 1, "the first of ties");
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert_eq!(sample(&[0.0, 1.0, 0.0], &mut rng), 1);
        let draws: Vec<usize> = (0..400).map(|_| sample(&[0.25, 0.75], &mut rng)).collect();
        let ones = draws.iter().filter(|&&x| x == 1).count();
        assert!((250..350).contains(&ones), "{ones} of 400");
    }
}
