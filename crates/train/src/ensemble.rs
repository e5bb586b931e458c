//! Ensembles of agents at evaluation (`eval --ensemble`): every member runs the same walk, and
//! at each decision the agent loop averages their outputs. The map's structure (nodes, edges,
//! visits) is shared; its embeddings are each member's own, laid side by side: a map node's
//! `[D_0 + D_1 + ...]` embedding holds member 0's `[D_0]`, then member 1's, and every member
//! reads its own columns. The running mean of an observed node's views is per column, so each
//! member's columns are exactly what its own map would hold.

use crate::language::WordCache;
use crate::map::MapTokens;
use crate::tensors::host;
use crate::views::PanoramaBatch;
use me_env::geometry::VIEWS;
use me_model::Agent;

/// One more agent of an ensemble (evaluation only): its weights, forward-only, and its
/// instruction cache.
#[derive(Clone, Copy)]
pub struct Member<'a> {
    pub agent: &'a Agent,
    pub language: &'a WordCache,
}

/// An agent's map width `D`.
pub fn map_width(agent: &Agent) -> usize {
    agent.nodes.stop.val().dims()[0]
}

/// Each member's columns of the shared map embeddings, as (offset, width).
pub(crate) fn columns(widths: &[usize]) -> Vec<(usize, usize)> {
    widths
        .iter()
        .scan(0, |off, &w| {
            let c = (*off, w);
            *off += w;
            Some(c)
        })
        .collect()
}

/// The tokens as the member of columns `(off, w)` reads them: its own slice of every token's
/// visual embedding `[N, D]` of the shared map.
pub(crate) fn member_tokens(tokens: &[MapTokens], (off, w): (usize, usize)) -> Vec<MapTokens> {
    tokens
        .iter()
        .map(|t| {
            let d = t.visual.len() / t.nodes.len().max(1);
            let visual = t
                .visual
                .chunks(d)
                .flat_map(|row| &row[off..off + w])
                .copied()
                .collect();
            MapTokens {
                visual,
                ..t.clone()
            }
        })
        .collect()
}

/// `n` panoramas encoded by every agent, side by side: `[n * 36, D_0 + D_1 + ...]` on the host.
pub(crate) fn encode_panoramas(agents: &[&Agent], pb: &PanoramaBatch, n: usize) -> Vec<f32> {
    let mut encoded: Vec<(usize, Vec<f32>)> = agents
        .iter()
        .map(|a| {
            let d = map_width(a);
            let v = a.encode_panorama(pb.views.clone(), pb.angles.clone(), pb.nav.clone());
            (d, host(v.reshape([n * VIEWS, d])))
        })
        .collect();
    match encoded.len() {
        // One agent (every training rollout): its views as they are.
        1 => encoded.pop().map(|(_, v)| v).unwrap_or_default(),
        _ => side_by_side(&encoded, n * VIEWS),
    }
}

/// Rows of several `[rows, d_k]` matrices joined column-wise into `[rows, sum d_k]`.
fn side_by_side(parts: &[(usize, Vec<f32>)], rows: usize) -> Vec<f32> {
    let total: usize = parts.iter().map(|(d, _)| d).sum();
    let mut out = Vec::with_capacity(rows * total);
    for r in 0..rows {
        for (d, v) in parts {
            out.extend_from_slice(&v[r * d..(r + 1) * d]);
        }
    }
    out
}

/// The elementwise mean of equally long slices (none: empty).
pub(crate) fn mean_of<'a>(parts: impl IntoIterator<Item = &'a [f32]>) -> Vec<f32> {
    let (mut out, mut k) = (Vec::new(), 0.0f32);
    for p in parts {
        if out.is_empty() {
            out = p.to_vec();
        } else {
            out.iter_mut().zip(p).for_each(|(o, v)| *o += v);
        }
        k += 1.0;
    }
    out.iter_mut().for_each(|o| *o /= k);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_side_by_side_and_each_members_slice_by_hand() {
        assert_eq!(columns(&[2, 3]), vec![(0, 2), (2, 3)]);
        // Two rows; member 0 is 2 wide, member 1 is 1 wide.
        let joined = side_by_side(&[(2, vec![1., 2., 3., 4.]), (1, vec![9., 8.])], 2);
        assert_eq!(joined, vec![1., 2., 9., 3., 4., 8.]);
        let t = MapTokens {
            nodes: vec![None, Some(4)],
            visual: joined,
            location: vec![0.0; 14],
            steps: vec![0, 1],
            allowed: vec![true, false],
            distances: vec![0.0; 4],
            current: 1,
            sources: vec![vec![], vec![(0, 36)]],
        };
        let m0 = member_tokens(std::slice::from_ref(&t), (0, 2));
        let m1 = member_tokens(std::slice::from_ref(&t), (2, 1));
        assert_eq!(m0[0].visual, vec![1., 2., 3., 4.]);
        assert_eq!(m1[0].visual, vec![9., 8.]);
        assert_eq!((m1[0].nodes.clone(), m1[0].current), (t.nodes, 1));
        assert_eq!(mean_of([&[1., 4.][..], &[3., 0.]]), vec![2., 2.]);
    }
}
