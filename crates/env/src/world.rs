//! A loaded world: the navigation graphs of a set of scans, with the object annotations and
//! the category map, from a data directory or from the synthetic generator.

use crate::categories::CategoryMap;
use crate::datasets::{load_r2r, load_reverie, load_soon, DataDir};
use crate::episode::{Dataset, Episode};
use crate::error::{EnvError, Result};
use crate::graph::NavGraph;
use crate::objects::Annotations;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;
use std::sync::Arc;

#[derive(Debug, Clone, Default)]
pub struct World {
    pub graphs: BTreeMap<String, Arc<NavGraph>>,
    pub annotations: Arc<Annotations>,
    pub categories: CategoryMap,
}

/// Loads the connectivity graphs of `scans` and their all-pairs shortest paths, in parallel
/// across scans.
pub fn load_graphs(dir: &DataDir, scans: &[String]) -> Result<BTreeMap<String, Arc<NavGraph>>> {
    scans
        .par_iter()
        .map(|s| {
            let p = dir.connectivity(s);
            if !p.exists() {
                return Err(EnvError::Invalid(format!(
                    "scan {s} has no connectivity file {}",
                    p.display()
                )));
            }
            Ok((s.clone(), Arc::new(NavGraph::load(&p, s)?)))
        })
        .collect()
}

impl World {
    /// Graphs of every scan of the data directory; with `objects`, also the BBox annotations,
    /// `objpos.json` and `category_mapping.tsv` when they are present.
    pub fn load(dir: &DataDir, objects: bool) -> Result<Self> {
        let scans = dir.scans()?;
        let graphs = load_graphs(dir, &scans)?;
        let mut world = World {
            graphs,
            ..Default::default()
        };
        if objects {
            if dir.category_mapping().exists() {
                world.categories = CategoryMap::load(&dir.category_mapping())?;
            }
            if dir.bbox_dir().is_dir() {
                let objpos = dir.objpos();
                let objpos = objpos.exists().then_some(objpos.as_path());
                world.annotations = Arc::new(Annotations::load(
                    &dir.bbox_dir(),
                    objpos,
                    &world.categories,
                    None,
                )?);
            }
        }
        Ok(world)
    }

    pub fn graph(&self, scan: &str) -> Result<&NavGraph> {
        self.graphs
            .get(scan)
            .map(|g| g.as_ref())
            .ok_or_else(|| EnvError::Invalid(format!("unknown scan {scan}: no connectivity graph")))
    }

    /// Loads a split of a data set and checks that its scans and viewpoints exist here.
    pub fn episodes(&self, dir: &DataDir, dataset: Dataset, split: &str) -> Result<Vec<Episode>> {
        self.episodes_file(&dir.episodes(dataset, split), dataset, split)
    }

    /// [`World::episodes`] from a file of the data set's format anywhere (e.g. augmented
    /// training data, `data.augment`).
    pub fn episodes_file(
        &self,
        path: &Path,
        dataset: Dataset,
        split: &str,
    ) -> Result<Vec<Episode>> {
        let eps = match dataset {
            Dataset::R2r => load_r2r(path, split)?,
            Dataset::Reverie => load_reverie(path, &self.annotations)?,
            Dataset::Soon => load_soon(path)?,
        };
        for e in &eps {
            let err = |msg: String, field: &str| {
                EnvError::data(path, msg).record(&e.instr_id).field(field)
            };
            let g = self
                .graphs
                .get(&e.scan)
                .ok_or_else(|| err(format!("unknown scan {}", e.scan), "scan"))?;
            for vp in e.path.iter().chain(&e.goals) {
                if g.node(vp).is_none() {
                    return Err(err(
                        format!("viewpoint {vp} is not in scan {}", e.scan),
                        "path",
                    ));
                }
            }
        }
        Ok(eps)
    }
}
