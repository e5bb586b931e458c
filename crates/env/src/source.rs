//! Where episodes and graphs come from: a data directory on disk, or the built-in synthetic
//! world when no directory is given (the zero-setup default).

use crate::datasets::DataDir;
use crate::episode::{Dataset, Episode};
use crate::error::{EnvError, Result};
use crate::synth::{SynthConfig, SynthWorld};
use crate::world::World;
use std::path::Path;
use std::sync::Arc;

pub enum Source {
    Dir(DataDir),
    Synth(Box<SynthWorld>),
}

/// A world with the source its episodes are read from.
pub struct Loaded {
    pub world: Arc<World>,
    pub source: Source,
}

impl Loaded {
    /// Opens `data_dir` (loading object annotations when `objects`), or generates the synthetic
    /// world of `synth` when `data_dir` is `None`.
    pub fn open(data_dir: Option<&Path>, synth: &SynthConfig, objects: bool) -> Result<Self> {
        match data_dir {
            Some(p) => {
                let dir = DataDir::open(p)?;
                let world = World::load(&dir, objects)?;
                Ok(Loaded {
                    world: Arc::new(world),
                    source: Source::Dir(dir),
                })
            }
            None => {
                let s = SynthWorld::generate(synth);
                Ok(Loaded {
                    world: Arc::new(s.world.clone()),
                    source: Source::Synth(Box::new(s)),
                })
            }
        }
    }

    pub fn describe(&self) -> String {
        match &self.source {
            Source::Dir(d) => d.root.display().to_string(),
            Source::Synth(s) => format!("synthetic world (seed {})", s.config.seed),
        }
    }

    /// The training scans: `matterport/scenes_train.txt` of a data directory (all scans of
    /// `connectivity/` when it is absent), or the synthetic world's training houses.
    pub fn train_scans(&self) -> Result<Vec<String>> {
        match &self.source {
            Source::Dir(d) => {
                let p = d.scene_split("train");
                if p.exists() {
                    crate::datasets::read_lines(&p)
                } else {
                    d.scans()
                }
            }
            Source::Synth(s) => Ok(s.train_scans.clone()),
        }
    }

    /// The names of the splits of `dataset` this source holds.
    pub fn splits(&self, dataset: Dataset) -> Vec<String> {
        match &self.source {
            Source::Dir(d) => d.available(dataset),
            Source::Synth(s) => match dataset {
                Dataset::R2r => s.splits.keys().cloned().collect(),
                Dataset::Soon => s.soon.keys().cloned().collect(),
                Dataset::Reverie => Vec::new(),
            },
        }
    }

    /// The episodes of a split.
    pub fn episodes(&self, dataset: Dataset, split: &str) -> Result<Vec<Episode>> {
        match &self.source {
            Source::Dir(d) => {
                let path = d.episodes(dataset, split);
                if !path.exists() {
                    return Err(EnvError::Invalid(format!(
                        "no {} {split} split here: {} does not exist",
                        dataset.name(),
                        path.display()
                    )));
                }
                self.world.episodes(d, dataset, split)
            }
            Source::Synth(s) => {
                let eps = match dataset {
                    Dataset::R2r => s.episodes(split).map(<[Episode]>::to_vec),
                    Dataset::Soon => s.soon_episodes(split),
                    Dataset::Reverie => {
                        return Err(EnvError::Invalid(format!(
                            "the synthetic world has R2R-style and SOON episodes, not {}; pass \
                             --data-dir",
                            dataset.name()
                        )))
                    }
                };
                eps.ok_or_else(|| {
                    EnvError::Invalid(format!(
                        "the synthetic world has splits {}, not {split}",
                        s.splits.keys().cloned().collect::<Vec<_>>().join(", ")
                    ))
                })
            }
        }
    }
}
