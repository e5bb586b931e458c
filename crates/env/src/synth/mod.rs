//! The built-in synthetic world: a seeded generator of Matterport-like houses (rooms joined by
//! doors, viewpoints on a jittered grid, furniture with 3D boxes projected into the 36 views)
//! and R2R-style episodes whose instructions name the rooms and objects along a shortest path.
//! Train and val_seen share houses; val_unseen uses houses never seen in training.
//!
//! It produces the same types as the real loaders, and [`write_dir`] writes it in the real
//! on-disk formats, so everything downstream has one code path.

mod catalog;
mod house;
mod instructions;
mod soon;
mod write;

pub use catalog::{raw_names, spoken, ROOMS};
pub use house::{generate_house, project_box, House, CAMERA_HEIGHT};
pub use soon::{target_box, SoonPath, SoonText};
pub use write::write_dir;

use crate::categories::CategoryMap;
use crate::episode::{Dataset, Episode, SuccessRule, Target};
use crate::graph::NavGraph;
use crate::metrics::trajectory_length;
use crate::objects::Annotations;
use crate::world::World;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashSet};
use std::sync::Arc;

/// Size of the synthetic world. Every field has a default; unknown keys are rejected.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SynthConfig {
    /// Seed of everything generated.
    pub seed: u64,
    /// Houses of train and val_seen.
    pub train_houses: usize,
    /// Houses of val_unseen (disjoint from the training houses).
    pub unseen_houses: usize,
    pub train_paths_per_house: usize,
    pub val_seen_paths_per_house: usize,
    pub val_unseen_paths_per_house: usize,
    /// Instructions per path (R2R has 3).
    pub instructions_per_path: usize,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            seed: 7,
            train_houses: 16,
            unseen_houses: 6,
            train_paths_per_house: 40,
            val_seen_paths_per_house: 5,
            val_unseen_paths_per_house: 20,
            instructions_per_path: 3,
        }
    }
}

/// A generated world with its houses and R2R-style splits.
#[derive(Debug, Clone)]
pub struct SynthWorld {
    pub config: SynthConfig,
    pub houses: Vec<House>,
    pub world: World,
    /// split name -> episodes (R2R rules).
    pub splits: BTreeMap<String, Vec<Episode>>,
    /// split name -> SOON paths (the same houses per split, as many paths per house).
    pub soon: BTreeMap<String, Vec<SoonPath>>,
    /// scan names of the training houses, then the unseen ones.
    pub train_scans: Vec<String>,
    pub unseen_scans: Vec<String>,
}

/// Paths of 3 to 7 edges and at least 5 m, from distinct (start, goal) pairs.
fn sample_paths(
    g: &NavGraph,
    rng: &mut ChaCha8Rng,
    count: usize,
    used: &mut HashSet<(usize, usize)>,
) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut tries = 0;
    while out.len() < count && tries < count * 200 {
        tries += 1;
        let (s, t) = (rng.gen_range(0..g.len()), rng.gen_range(0..g.len()));
        if s == t || used.contains(&(s, t)) {
            continue;
        }
        let Some(p) = g.paths.path(s, t) else {
            continue;
        };
        if (4..=8).contains(&p.len()) && g.dist(s, t) >= 5.0 {
            used.insert((s, t));
            out.push(p);
        }
    }
    out
}

/// (split, its houses, paths per house).
fn plan_of(config: &SynthConfig) -> [(&'static str, std::ops::Range<usize>, usize); 3] {
    let n = config.train_houses + config.unseen_houses;
    [
        (
            "train",
            0..config.train_houses,
            config.train_paths_per_house,
        ),
        (
            "val_seen",
            0..config.train_houses,
            config.val_seen_paths_per_house,
        ),
        (
            "val_unseen",
            config.train_houses..n,
            config.val_unseen_paths_per_house,
        ),
    ]
}

impl SynthWorld {
    pub fn generate(config: &SynthConfig) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let n = config.train_houses + config.unseen_houses;
        let houses: Vec<House> = (0..n)
            .map(|i| generate_house(&mut rng, &format!("synth{}h{i:03}", config.seed)))
            .collect();
        let categories = CategoryMap::from_pairs(raw_names());
        let mut annotations = Annotations::default();
        let mut graphs = BTreeMap::new();
        for h in &houses {
            for (vp, objects) in house::annotate(h) {
                annotations.insert(&h.scan, &vp, objects);
            }
            annotations.objpos.insert(
                h.scan.clone(),
                h.objects.iter().map(|o| (o.id.clone(), o.center)).collect(),
            );
            let g = NavGraph::new(&h.scan, h.viewpoints.clone(), &h.edges);
            graphs.insert(h.scan.clone(), Arc::new(g));
        }
        let world = World {
            graphs,
            annotations: Arc::new(annotations),
            categories,
        };
        let mut splits: BTreeMap<String, Vec<Episode>> = BTreeMap::new();
        let mut path_id = 0usize;
        let plan = plan_of(config);
        let mut used: Vec<HashSet<(usize, usize)>> = vec![HashSet::new(); n];
        for (split, range, per_house) in plan {
            let eps = splits.entry(split.to_string()).or_default();
            for hi in range {
                let h = &houses[hi];
                let g = &world.graphs[&h.scan];
                for p in sample_paths(g, &mut rng, per_house, &mut used[hi]) {
                    let heading = rng.gen_range(0.0..std::f64::consts::TAU);
                    let ids: Vec<String> = p.iter().map(|&v| g.id(v).to_string()).collect();
                    let distance = trajectory_length(g, &p);
                    for j in 0..config.instructions_per_path {
                        eps.push(Episode {
                            instr_id: format!("{path_id}_{j}"),
                            dataset: Dataset::R2r,
                            scan: h.scan.clone(),
                            path_id: path_id.to_string(),
                            path: ids.clone(),
                            heading,
                            instruction: instructions::describe(h, &p, heading, &mut rng),
                            goals: vec![ids.last().unwrap().clone()],
                            target: Target::None,
                            rule: SuccessRule::Radius,
                            distance: Some(distance),
                        });
                    }
                    path_id += 1;
                }
            }
        }
        // SOON from a stream of its own, so that adding it left the R2R episodes unchanged.
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x534f_4f4e);
        let mut soon: BTreeMap<String, Vec<SoonPath>> = BTreeMap::new();
        let mut next_id = 0usize;
        for (split, range, per_house) in plan_of(config) {
            let paths = soon.entry(split.to_string()).or_default();
            for h in &houses[range] {
                paths.extend(soon::sample_soon_paths(
                    h,
                    &world.graphs[&h.scan],
                    &world.annotations,
                    &mut rng,
                    per_house,
                    config.instructions_per_path,
                    &mut next_id,
                ));
            }
        }
        let scans: Vec<String> = houses.iter().map(|h| h.scan.clone()).collect();
        SynthWorld {
            config: config.clone(),
            world,
            splits,
            soon,
            train_scans: scans[..config.train_houses].to_vec(),
            unseen_scans: scans[config.train_houses..].to_vec(),
            houses,
        }
    }

    pub fn episodes(&self, split: &str) -> Option<&[Episode]> {
        self.splits.get(split).map(|v| v.as_slice())
    }

    /// The SOON episodes of a split.
    pub fn soon_episodes(&self, split: &str) -> Option<Vec<Episode>> {
        self.soon
            .get(split)
            .map(|ps| ps.iter().flat_map(SoonPath::episodes).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> SynthConfig {
        SynthConfig {
            train_houses: 3,
            unseen_houses: 2,
            train_paths_per_house: 5,
            ..Default::default()
        }
    }

    #[test]
    fn generation_is_seeded_and_consistent() {
        let a = SynthWorld::generate(&small());
        let b = SynthWorld::generate(&small());
        assert_eq!(a.splits, b.splits);
        let c = SynthWorld::generate(&SynthConfig { seed: 8, ..small() });
        assert_ne!(
            a.splits["train"][0].instruction.len() + a.splits["train"].len(),
            0
        );
        assert_ne!(a.splits, c.splits);
        for (split, eps) in &a.splits {
            assert!(!eps.is_empty(), "{split}");
            for e in eps {
                let g = a.world.graph(&e.scan).unwrap();
                let nodes: Vec<usize> = e.path.iter().map(|v| g.node(v).unwrap()).collect();
                assert!(nodes.windows(2).all(|w| g.is_edge(w[0], w[1])));
                let unseen = a.unseen_scans.contains(&e.scan);
                assert_eq!(unseen, split == "val_unseen", "{split} {}", e.scan);
                assert!(e.instruction.ends_with('.'));
            }
        }
        // Every house is connected and has objects with boxes.
        for h in &a.houses {
            let g = a.world.graph(&h.scan).unwrap();
            assert!((0..g.len()).all(|v| g.dist(0, v).is_finite()));
            let boxed = g
                .viewpoints
                .iter()
                .filter(|v| !a.world.annotations.objects(&h.scan, &v.id).is_empty())
                .count();
            assert_eq!(boxed, g.len());
        }
    }
}
