//! The model's step at one decision of the agent loop: the deciding rows' forward-only pass
//! (one agent's, or an ensemble's mean, [`crate::ensemble`]) brought to the host, and each
//! row's share of it.

use crate::batch::map_input;
use crate::ensemble::{map_width, mean_of, member_tokens};
use crate::grounding::{object_tokens, NodeObjects, TokenParts};
use crate::local_views::{current_panorama, live_input};
use crate::map::MapTokens;
use crate::rollout::{Looper, PanoramaRecord};
use crate::tensors::{host, indices};
use burn::tensor::activation::softmax;
use me_model::{Agent, LanguageCache};

/// The model's outputs at one decision, on the host; per row.
pub(crate) struct HostOutputs {
    /// `[R, N]` exploration probabilities.
    pub probs: Vec<f32>,
    pub width: usize,
    pub p_explore: Vec<f32>,
    pub progress: Vec<f32>,
    /// `[R, O]` object logits and `O`, with grounding.
    pub objects: Option<(usize, Vec<f32>)>,
    /// `[R, N]` the distillation teachers' mean exploration probabilities, with teachers.
    pub soft: Option<Vec<f32>>,
}

/// One row's share of [`HostOutputs`]; the teacher's rows (no model step) explore with no
/// probabilities, `P_explore` 1 and progress 0.
pub(crate) struct RowOutputs<'a> {
    /// Over the row's tokens.
    pub probs: &'a [f32],
    pub p_explore: f32,
    pub progress: f32,
    /// Over the `O` object slots, with grounding.
    pub objects: Option<&'a [f32]>,
    /// The teachers' probabilities over the row's tokens, with teachers.
    pub soft: Option<&'a [f32]>,
}

impl<'a> RowOutputs<'a> {
    /// Row `r`, whose map has `n` tokens.
    pub(crate) fn of(h: Option<&'a HostOutputs>, r: usize, n: usize) -> Self {
        match h {
            None => RowOutputs {
                probs: &[],
                p_explore: 1.0,
                progress: 0.0,
                objects: None,
                soft: None,
            },
            Some(h) => RowOutputs {
                probs: &h.probs[r * h.width..r * h.width + n],
                p_explore: h.p_explore[r],
                progress: h.progress[r],
                objects: h.objects.as_ref().map(|(w, l)| &l[r * w..(r + 1) * w]),
                soft: h.soft.as_ref().map(|s| &s[r * h.width..r * h.width + n]),
            },
        }
    }
}

impl Looper<'_> {
    /// The forward-only step of the deciding rows (`None` when the teacher drives); with an
    /// ensemble, the mean of its members' probabilities, `P_explore`, progress and object
    /// logits, each member reading its own columns of the map ([`crate::ensemble`]); with
    /// distillation teachers, their mean probabilities beside it as [`HostOutputs::soft`].
    pub(crate) fn model_outputs(
        &self,
        rows: &[usize],
        tokens: &[MapTokens],
        objects: &[NodeObjects],
        panoramas: &[PanoramaRecord],
    ) -> Option<HostOutputs> {
        let language = self.language.as_ref()?;
        let agent = self.x.agent;
        if self.columns.len() == 1 {
            return Some(self.agent_outputs(agent, language, rows, tokens, objects, panoramas));
        }
        let members = self.x.ensemble.iter().chain(self.x.teachers);
        let members = std::iter::once((agent, language)).chain(
            members
                .zip(&self.ensemble_language)
                .map(|(m, l)| (m.agent, l)),
        );
        let mut outs: Vec<HostOutputs> = members
            .zip(&self.columns)
            .map(|((a, l), &c)| {
                let own = member_tokens(tokens, c);
                self.agent_outputs(a, l, rows, &own, objects, panoramas)
            })
            .collect();
        let teachers = outs.split_off(1 + self.x.ensemble.len());
        let mut out = mean_outputs(&outs);
        out.soft = (!teachers.is_empty()).then(|| mean_of(teachers.iter().map(|o| &o.probs[..])));
        Some(out)
    }

    /// One agent's forward-only step, on tokens of its own map width.
    fn agent_outputs(
        &self,
        agent: &Agent,
        language: &LanguageCache,
        rows: &[usize],
        tokens: &[MapTokens],
        objects: &[NodeObjects],
        panoramas: &[PanoramaRecord],
    ) -> HostOutputs {
        let (opts, device) = (&self.x.opts, self.x.device);
        let dim = map_width(agent);
        let mut input = map_input(tokens, dim, device);
        if agent.local.is_some() {
            let maps: Vec<&MapTokens> = tokens.iter().collect();
            let views: Vec<&[f32]> = maps
                .iter()
                .map(|t| panoramas[current_panorama(t)].views.as_slice())
                .collect();
            input.local = Some(live_input(&maps, &views, dim, device));
        }
        input.objects = opts
            .ground
            .then(|| object_tokens(objects, TokenParts::of(opts.names, opts.words), device));
        let lang = language.select(indices(rows, device));
        let out = agent.step_map(&lang, input);
        HostOutputs {
            width: out.logits.dims()[1],
            probs: host(softmax(out.logits.clone(), 1)),
            p_explore: host(out.p_explore()),
            progress: host(out.progress.clone()),
            objects: out.object_logits.map(|o| (o.dims()[1], host(o))),
            soft: None,
        }
    }
}

/// The elementwise mean of agents' outputs at the same decision (one agent: its own).
fn mean_outputs(outs: &[HostOutputs]) -> HostOutputs {
    let mean = |f: fn(&HostOutputs) -> &[f32]| mean_of(outs.iter().map(f));
    HostOutputs {
        width: outs[0].width,
        probs: mean(|o| &o.probs),
        p_explore: mean(|o| &o.p_explore),
        progress: mean(|o| &o.progress),
        objects: outs[0].objects.as_ref().map(|(w, _)| {
            let logits = outs.iter().filter_map(|o| o.objects.as_ref());
            (*w, mean_of(logits.map(|(_, l)| l.as_slice())))
        }),
        soft: None,
    }
}
