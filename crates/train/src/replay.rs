//! The batched training pass (Sec. 3.4): the rollouts run forward-only and record every
//! decision; the model then computes all of an iteration's decisions in one call with
//! gradients, padded to the largest map, and the objectives read its outputs. Every node
//! embedding is rebuilt from the panoramas it averages ([`crate::map::MapNode::sources`]), so
//! the panorama encoder learns through every node of every decision, not only through the
//! views seen at that step.

use crate::batch::map_input;
use crate::grounding::{object_tokens, NodeObjects, TokenParts};
use crate::map::{MapTokens, MEAN_VIEW};
use crate::rollout::{PanoramaRecord, Rollout};
use crate::tensors::{floats, indices, ints};
use crate::views::recorded_batch;
use burn::prelude::*;
use me_env::geometry::VIEWS;
use me_model::{Agent, LanguageCache, StepOutput};

/// How the recorded decisions are grouped into model calls.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Grouping {
    /// All decisions of all rollouts in one call, or two split by map size when that saves
    /// a fifth of the padded tokens (training).
    Batched,
    /// One call per decision step, as the loop took them (the reference the batched pass is
    /// tested against).
    PerStep,
}

/// Panorama slots per recorded panorama in the embedding table: its 36 views and their mean.
const SLOTS: usize = VIEWS + 1;

/// The model's outputs at every decision of `rollouts` (per rollout, per decision step).
/// `language`: the shard's episodes, prepared on `agent`'s device (with gradients); every
/// rollout holds the same episodes in the same order. `parts`: what the grounding head's object
/// tokens carry.
pub fn replay(
    agent: &Agent,
    language: &LanguageCache,
    rollouts: &[&Rollout],
    parts: TokenParts,
    grouping: Grouping,
) -> Vec<Vec<StepOutput>> {
    let device = language.words.device();
    let offsets: Vec<usize> = rollouts
        .iter()
        .scan(0, |acc, r| {
            let o = *acc;
            *acc += r.panoramas.len();
            Some(o)
        })
        .collect();
    let panoramas: Vec<&PanoramaRecord> = rollouts.iter().flat_map(|r| &r.panoramas).collect();
    let Some(table) = panorama_table(agent, &panoramas, &device) else {
        // No panorama, no decision.
        return rollouts.iter().map(|_| Vec::new()).collect();
    };
    let steps: Vec<(usize, usize)> = rollouts
        .iter()
        .enumerate()
        .flat_map(|(r, ro)| (0..ro.decisions.len()).map(move |k| (r, k)))
        .collect();
    let groups: Vec<Vec<(usize, usize)>> = match grouping {
        Grouping::Batched => by_size(rollouts, steps),
        Grouping::PerStep => steps.into_iter().map(|s| vec![s]).collect(),
    };
    let mut outs: Vec<Vec<Option<StepOutput>>> = rollouts
        .iter()
        .map(|r| (0..r.decisions.len()).map(|_| None).collect())
        .collect();
    for group in groups {
        let rows: Vec<Row> = group
            .iter()
            .flat_map(|&(r, k)| {
                let d = &rollouts[r].decisions[k];
                let offset = offsets[r];
                (0..d.rows.len()).map(move |j| Row {
                    tokens: &d.tokens[j],
                    episode: d.rows[j],
                    offset,
                })
            })
            .collect();
        let objects = objects(rollouts, &group, parts, &device);
        let out = group_step(agent, language, &table, &rows, objects);
        let mut start = 0;
        for &(r, k) in &group {
            let n = rollouts[r].decisions[k].rows.len();
            outs[r][k] = Some(narrow_rows(&out, start, n));
            start += n;
        }
    }
    outs.into_iter()
        .map(|v| v.into_iter().flatten().collect())
        .collect()
}

/// The decision steps in at most two model calls, split by map size where that pads the
/// fewest tokens: early decisions see small maps, late ones large, and padding every row to
/// the largest map would compute up to twice the tokens.
fn by_size(rollouts: &[&Rollout], mut steps: Vec<(usize, usize)>) -> Vec<Vec<(usize, usize)>> {
    let size = |&(r, k): &(usize, usize)| {
        let d = &rollouts[r].decisions[k];
        let n = d.tokens.iter().map(|t| t.nodes.len()).max().unwrap_or(1);
        (n, d.rows.len())
    };
    steps.sort_by_key(|s| size(s).0);
    let sizes: Vec<(usize, usize)> = steps.iter().map(size).collect();
    let rows: Vec<usize> = sizes.iter().map(|s| s.1).collect();
    let total: usize = rows.iter().sum();
    let max = sizes.last().map_or(0, |s| s.0);
    // Padded tokens with the first `cut` steps in a call of their own.
    let cost = |cut: usize| {
        let low: usize = rows[..cut].iter().sum();
        low * sizes[cut - 1].0 + (total - low) * max
    };
    match (1..steps.len()).min_by_key(|&c| cost(c)) {
        Some(cut) if 10 * cost(cut) < 8 * total * max => {
            let high = steps.split_off(cut);
            vec![steps, high]
        }
        _ => vec![steps],
    }
}

/// One row of a model call: its map, its episode and where its rollout's panoramas start.
struct Row<'a> {
    tokens: &'a MapTokens,
    episode: usize,
    offset: usize,
}

/// The object tokens of a group's rows, when the rollouts ground.
fn objects(
    rollouts: &[&Rollout],
    group: &[(usize, usize)],
    parts: TokenParts,
    device: &Device,
) -> Option<me_model::agent::ObjectTokens> {
    let grounds = group.iter().all(|&(r, k)| {
        let d = &rollouts[r].decisions[k];
        d.objects.len() == d.rows.len()
    });
    let all: Vec<&NodeObjects> = group
        .iter()
        .flat_map(|&(r, k)| &rollouts[r].decisions[k].objects)
        .collect();
    (grounds && !all.is_empty()).then(|| object_tokens(&all, parts, device))
}

/// Every recorded panorama encoded with gradients, as a table `[P * 37, D]`: each
/// panorama's 36 view embeddings, then their mean (a visited node's embedding).
fn panorama_table(agent: &Agent, p: &[&PanoramaRecord], device: &Device) -> Option<Tensor<2>> {
    let f = p.first()?.features.len() / VIEWS;
    let pb = recorded_batch(p, f, device);
    let views = agent.encode_panorama(pb.views, pb.angles, pb.nav);
    let [n, _, d] = views.dims();
    let mean = views.clone().mean_dim(1);
    Some(Tensor::cat(vec![views, mean], 1).reshape([n * SLOTS, d]))
}

/// One model call over `rows`, each node's embedding the mean of its sources in `table`.
fn group_step(
    agent: &Agent,
    language: &LanguageCache,
    table: &Tensor<2>,
    rows: &[Row],
    objects: Option<me_model::agent::ObjectTokens>,
) -> StepOutput {
    let device = table.device();
    let dim = table.dims()[1];
    let maps: Vec<&MapTokens> = rows.iter().map(|r| r.tokens).collect();
    let mut input = map_input(&maps, dim, &device);
    let n = input.node_visual.dims()[1];
    input.node_visual = node_visual(table, rows, n);
    input.objects = objects;
    if agent.local.is_some() {
        let offsets: Vec<usize> = rows.iter().map(|r| r.offset).collect();
        input.local = Some(crate::local_views::table_input(table, &maps, &offsets, n));
    }
    let episodes: Vec<usize> = rows.iter().map(|r| r.episode).collect();
    agent.step_map(&language.select(indices(&episodes, &device)), input)
}

/// `[R, N, D]` node embeddings: each token the mean of its (panorama, view) sources, read
/// from `table` `[P * 37, D]` (the stop token and padding: zeros).
fn node_visual(table: &Tensor<2>, rows: &[Row], n: usize) -> Tensor<3> {
    let device = table.device();
    let dim = table.dims()[1];
    let k = rows
        .iter()
        .flat_map(|r| r.tokens.sources.iter().map(Vec::len))
        .max()
        .unwrap_or(1)
        .max(1);
    let r = rows.len();
    let mut idx = vec![0i64; r * n * k];
    let mut w = vec![0f32; r * n * k];
    for (i, row) in rows.iter().enumerate() {
        for (t, src) in row.tokens.sources.iter().enumerate() {
            let each = 1.0 / src.len().max(1) as f32;
            for (s, &(pano, view)) in src.iter().enumerate() {
                debug_assert!(view <= MEAN_VIEW);
                idx[(i * n + t) * k + s] = ((row.offset + pano) * SLOTS + view) as i64;
                w[(i * n + t) * k + s] = each;
            }
        }
    }
    let picked = table.clone().select(0, ints(idx, &device));
    (picked * floats(w, &device).reshape([r * n * k, 1]))
        .reshape([r, n, k, dim])
        .sum_dim(2)
        .reshape([r, n, dim])
}

/// Rows `start..start + n` of a batched output.
fn narrow_rows(o: &StepOutput, start: usize, n: usize) -> StepOutput {
    StepOutput {
        logits: o.logits.clone().narrow(0, start, n),
        s_mode: o.s_mode.clone().narrow(0, start, n),
        progress: o.progress.clone().narrow(0, start, n),
        value: o.value.clone().narrow(0, start, n),
        object_logits: o
            .object_logits
            .as_ref()
            .map(|t| t.clone().narrow(0, start, n)),
        cross_attn: o
            .cross_attn
            .iter()
            .map(|t| t.clone().narrow(0, start, n))
            .collect(),
        states: o.states.clone().narrow(0, start, n),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rollout::DecisionStep;

    fn rollout(sizes: &[usize]) -> Rollout {
        let step = |n: usize| DecisionStep {
            rows: vec![0; 8],
            tokens: vec![
                MapTokens {
                    nodes: vec![None; n],
                    visual: vec![],
                    location: vec![],
                    steps: vec![],
                    allowed: vec![],
                    distances: vec![],
                    current: 0,
                    sources: vec![],
                };
                8
            ],
            ..Default::default()
        };
        Rollout {
            records: vec![],
            decisions: sizes.iter().map(|&n| step(n)).collect(),
            panoramas: vec![],
            final_distance: vec![],
            paths: vec![],
        }
    }

    #[test]
    fn small_and_large_maps_go_to_separate_calls_only_when_that_saves_padding() {
        let r = rollout(&[20, 3, 4, 22, 3]);
        let steps: Vec<(usize, usize)> = (0..5).map(|k| (0, k)).collect();
        let groups = by_size(&[&r], steps.clone());
        assert_eq!(
            groups,
            vec![vec![(0, 1), (0, 4), (0, 2)], vec![(0, 0), (0, 3)]]
        );
        let even = rollout(&[10, 11, 12, 12, 10]);
        assert_eq!(
            by_size(&[&even], steps).len(),
            1,
            "a split would save under a fifth"
        );
    }
}
