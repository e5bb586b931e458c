//! Episode files evaluated as splits of their own (`data.episode_files`, `eval --episodes`):
//! episodes in the data set's format from anywhere, such as the speaker's instructions for
//! val_seen's own paths (`speaker write --split val_seen`), which tell how well the agent
//! follows what the speaker writes (docs/RESULTS.md "Back-translation").

use crate::config::DataConfig;
use crate::error::{Result, TrainError};
use crate::setup::resolve;
use me_env::source::Loaded;
use me_env::Episode;
use std::path::Path;

/// One file's episodes, under its split name.
#[derive(Debug, Clone)]
pub struct EpisodeFile {
    pub name: String,
    pub episodes: Vec<Episode>,
}

/// The split name of an episode file: its file name without `.gz`, then without `.json`
/// (`out/spk_val_seen.json.gz` is `spk_val_seen`).
pub fn split_name(path: &Path) -> String {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = name.strip_suffix(".gz").unwrap_or(&name);
    name.strip_suffix(".json").unwrap_or(name).to_string()
}

/// The episodes of every `data.episode_files` file, checked against the world (scans and
/// viewpoints, by file, record and field). A name that is already a split of the data set,
/// or another file's, is refused: the split would be ambiguous; so is `data.train_split`'s,
/// since a file may hold any house and training data must keep to the training houses.
pub fn load_episode_files(
    loaded: &Loaded,
    data: &DataConfig,
    dir: Option<&Path>,
) -> Result<Vec<EpisodeFile>> {
    let splits = loaded.splits(data.dataset);
    let mut out: Vec<EpisodeFile> = Vec::new();
    for f in &data.episode_files {
        let path = resolve(dir, f);
        let name = split_name(&path);
        let clash = if name == data.train_split {
            Some("data.train_split's (episode files are evaluated; training data goes in data.augment)".to_string())
        } else if splits.contains(&name) {
            Some(format!("a {} split", data.dataset.name()))
        } else if out.iter().any(|e| e.name == name) {
            Some("another episode file's".to_string())
        } else if name.is_empty() {
            Some("empty".to_string())
        } else {
            None
        };
        if let Some(what) = clash {
            return Err(TrainError::Invalid(format!(
                "data.episode_files: {} would be split \"{name}\", which is {what} name; rename the file",
                path.display()
            )));
        }
        if !path.is_file() {
            return Err(TrainError::Invalid(format!(
                "data.episode_files: {} does not exist",
                path.display()
            )));
        }
        let episodes = loaded.world.episodes_file(&path, data.dataset, &name)?;
        if episodes.is_empty() {
            return Err(TrainError::Invalid(format!(
                "data.episode_files: {} holds no episodes",
                path.display()
            )));
        }
        out.push(EpisodeFile { name, episodes });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_names_drop_json_and_gz() {
        assert_eq!(
            split_name(Path::new("out/spk_val_seen.json.gz")),
            "spk_val_seen"
        );
        assert_eq!(split_name(Path::new("a.json")), "a");
        assert_eq!(split_name(Path::new("b.gz")), "b");
        assert_eq!(split_name(Path::new("c.txt")), "c.txt");
    }
}
