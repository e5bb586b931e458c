//! One decision of Algorithm 1 for every deciding episode of a batch: a forward-only model
//! step, then per episode the mode gate, the local-goal search or the exploration choice
//! (teacher, sample or argmax) as a [`Choice`], which the episode's [`Walk`] applies. The
//! decision's inputs and labels are recorded for the batched training pass.

use crate::batch::map_input;
use crate::error::Result;
use crate::expert::teacher_token;
use crate::exploit::{local_goal, ExploitPolicy, GoalContext};
use crate::grounding::{node_objects, object_tokens, NodeObjects, TokenParts};
use crate::local_views::{current_panorama, live_input};
use crate::map::MapTokens;
use crate::rollout::{DecisionStep, Drive, Looper, PanoramaRecord};
use crate::setup::EpisodeInfo;
use crate::tensors::{host, indices};
use crate::travel::travel_argmax;
use crate::walk::{Choice, NodeScore, Walk};
use burn::tensor::activation::softmax;
use me_env::batch::{BatchEnv, Observation};
use me_report::record::StepRecord;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The model's outputs at one decision, on the host; per row.
struct HostOutputs {
    /// `[R, N]` exploration probabilities.
    probs: Vec<f32>,
    width: usize,
    p_explore: Vec<f32>,
    progress: Vec<f32>,
    /// `[R, O]` object logits and `O`, with grounding.
    objects: Option<(usize, Vec<f32>)>,
}

/// One row's share of [`HostOutputs`]; the teacher's rows (no model step) explore with no
/// probabilities, `P_explore` 1 and progress 0.
struct RowOutputs<'a> {
    /// Over the row's tokens.
    probs: &'a [f32],
    p_explore: f32,
    progress: f32,
    /// Over the `O` object slots, with grounding.
    objects: Option<&'a [f32]>,
}

impl<'a> RowOutputs<'a> {
    /// Row `r`, whose map has `n` tokens.
    fn of(h: Option<&'a HostOutputs>, r: usize, n: usize) -> Self {
        match h {
            None => RowOutputs {
                probs: &[],
                p_explore: 1.0,
                progress: 0.0,
                objects: None,
            },
            Some(h) => RowOutputs {
                probs: &h.probs[r * h.width..r * h.width + n],
                p_explore: h.p_explore[r],
                progress: h.progress[r],
                objects: h.objects.as_ref().map(|(w, l)| &l[r * w..(r + 1) * w]),
            },
        }
    }
}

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
        step.tokens = tokens;
        step.objects = objects;
        Ok(step)
    }

    /// The forward-only step of the deciding rows (`None` when the teacher drives).
    fn model_outputs(
        &self,
        rows: &[usize],
        tokens: &[MapTokens],
        objects: &[NodeObjects],
        panoramas: &[PanoramaRecord],
    ) -> Option<HostOutputs> {
        let language = self.language.as_ref()?;
        let (opts, device) = (&self.x.opts, self.x.device);
        let mut input = map_input(tokens, self.dim, device);
        if self.x.agent.local.is_some() {
            let maps: Vec<&MapTokens> = tokens.iter().collect();
            let views: Vec<&[f32]> = maps
                .iter()
                .map(|t| panoramas[current_panorama(t)].views.as_slice())
                .collect();
            input.local = Some(live_input(&maps, &views, self.dim, device));
        }
        input.objects = opts
            .ground
            .then(|| object_tokens(objects, TokenParts::of(opts.names, opts.words), device));
        let lang = language.select(indices(rows, device));
        let out = self.x.agent.step_map(&lang, input);
        Some(HostOutputs {
            width: out.logits.dims()[1],
            probs: host(softmax(out.logits.clone(), 1)),
            p_explore: host(out.p_explore()),
            progress: host(out.progress.clone()),
            objects: out.object_logits.map(|o| (o.dims()[1], host(o))),
        })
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
