//! Augmented training data (`data.augment`): R2R-format files of extra training episodes,
//! such as the speaker's (`meta-explore speaker write`) or EnvDrop's published ones. They
//! must lie in the training houses: an augmented path in a validation house would leak it.

use crate::config::DataConfig;
use crate::error::{Result, TrainError};
use crate::setup::resolve;
use me_env::source::Loaded;
use me_env::{Dataset, EnvError, Episode};
use std::collections::HashSet;
use std::path::Path;

/// The episodes of every `data.augment` file, in order, with their ids made unique per file
/// (`"{file index}:{instr_id}"`).
pub fn load_augmented(
    loaded: &Loaded,
    data: &DataConfig,
    dir: Option<&Path>,
) -> Result<Vec<Episode>> {
    if data.augment.is_empty() {
        return Ok(Vec::new());
    }
    if data.dataset != Dataset::R2r {
        return Err(TrainError::Invalid(format!(
            "data.augment holds R2R episodes; it needs data.dataset = \"r2r\", not \"{}\"",
            data.dataset.name()
        )));
    }
    let train: HashSet<String> = loaded.train_scans()?.into_iter().collect();
    let mut out = Vec::new();
    for (k, f) in data.augment.iter().enumerate() {
        let path = resolve(dir, f);
        if !path.exists() {
            return Err(TrainError::Invalid(format!(
                "data.augment: {} does not exist (write one with `meta-explore speaker write`)",
                path.display()
            )));
        }
        let eps = loaded.world.episodes_file(&path, Dataset::R2r, "train")?;
        for mut e in eps {
            if !train.contains(&e.scan) {
                return Err(EnvError::data(
                    &path,
                    format!("scan {} is not a training house", e.scan),
                )
                .record(&e.instr_id)
                .field("scan")
                .into());
            }
            e.instr_id = format!("{k}:{}", e.instr_id);
            out.push(e);
        }
    }
    Ok(out)
}

/// How many of a batch of `b` come from the augmented episodes: `share` of it, rounded,
/// keeping at least one real episode when there is room (none without augmented data).
pub fn augmented_count(b: usize, share: f64, augmented: usize) -> usize {
    if augmented == 0 {
        return 0;
    }
    let k = (b as f64 * share).round() as usize;
    if share < 1.0 && b > 1 {
        k.min(b - 1)
    } else {
        k.min(b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_batch_keeps_real_episodes_unless_all_are_augmented() {
        assert_eq!(augmented_count(8, 0.5, 100), 4);
        assert_eq!(augmented_count(8, 0.3, 100), 2); // 2.4 rounds to 2
        assert_eq!(augmented_count(8, 0.95, 100), 7); // 7.6 rounds to 8, one real kept
        assert_eq!(augmented_count(8, 1.0, 100), 8);
        assert_eq!(augmented_count(1, 0.5, 100), 1); // 0.5 rounds up; no room for both
        assert_eq!(augmented_count(8, 0.5, 0), 0);
        assert_eq!(augmented_count(8, 0.0, 100), 0);
    }
}
