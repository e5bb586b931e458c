//! Arrivals: every node an episode stands on for the first time enters its map with its
//! panorama, encoded once (forward-only) by the agent, or by every member of an ensemble side
//! by side ([`crate::ensemble`]).

use crate::ensemble::encode_panoramas;
use crate::rollout::{agents, Looper, PanoramaRecord};
use crate::views::{nav_types, panorama_batch};
use crate::walk::Walk;
use me_env::batch::{BatchEnv, Observation};
use me_env::geometry::VIEWS;

impl Looper<'_> {
    /// Every node stood on for the first time enters its walk's map with its panorama: the
    /// panorama is recorded, and encoded (forward-only) when the model runs.
    pub(crate) fn enter_panoramas(
        &self,
        env: &BatchEnv,
        active: &[usize],
        obs: &[Observation],
        walks: &mut [Walk],
        panoramas: &mut Vec<PanoramaRecord>,
    ) {
        let fresh: Vec<usize> = (0..active.len())
            .filter(|&k| {
                walks[active[k]]
                    .map
                    .node(obs[k].node)
                    .is_none_or(|n| !n.visited)
            })
            .collect();
        if fresh.is_empty() {
            return;
        }
        let dim = self.map_dim();
        let encoded = self.language.as_ref().map(|_| {
            let refs: Vec<&Observation> = fresh.iter().map(|&k| &obs[k]).collect();
            let pb = panorama_batch(&refs, env.feature_dim(), self.x.device);
            encode_panoramas(&agents(&self.x).collect::<Vec<_>>(), &pb, fresh.len())
        });
        let zeros = vec![0.0f32; VIEWS * dim];
        let keep_views = encoded.is_some() && self.x.agent.local.is_some();
        for (r, &k) in fresh.iter().enumerate() {
            let o = &obs[k];
            let pano = encoded
                .as_ref()
                .map_or(&zeros[..], |v| &v[r * VIEWS * dim..(r + 1) * VIEWS * dim]);
            let mean: Vec<f32> = (0..dim)
                .map(|j| (0..VIEWS).map(|x| pano[x * dim + j]).sum::<f32>() / VIEWS as f32)
                .collect();
            let cands: Vec<(usize, usize, &[f32])> = o
                .candidates
                .iter()
                .map(|c| {
                    (
                        c.node,
                        c.view_index,
                        &pano[c.view_index * dim..(c.view_index + 1) * dim],
                    )
                })
                .collect();
            let id = panoramas.len();
            panoramas.push(PanoramaRecord {
                features: o.features.clone(),
                heading: o.heading,
                nav: nav_types(o),
                views: if keep_views {
                    pano.to_vec()
                } else {
                    Vec::new()
                },
            });
            let i = active[k];
            walks[i].map.visit(env.graph(i), o.node, id, &mean, &cands);
        }
    }
}
