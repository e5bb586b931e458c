//! The speaker tests' run config and R2R file reader (tests/speaker.rs, tests/speaker_files.rs).

use super::s;
use std::path::Path;

/// A run config over the data directory `data` (3 training houses, 360 instructions), with a
/// small speaker and a tiny agent.
pub fn speaker_config(dir: &Path, data: &Path, extra_data: &str, extra_train: &str) -> String {
    let tok = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/synth_tokenizer.json");
    let text = format!(
        r#"seed = 3
[data]
world = "dir"
dir = "{}"
val_splits = ["val_seen"]
{extra_data}
[model]
size = "small"
tokenizer = "{}"
cross_layers = 1
pano_layers = 1
[train]
iters = 2
batch_size = 4
max_steps = 6
checkpoint_every = 2
eval_episodes = 8
eval_batch = 4
select_split = "val_seen"
{extra_train}
[speaker]
hidden = 48
heads = 2
encoder_layers = 1
decoder_layers = 2
dropout = 0.1
min_count = 1
epochs = 8
batch_size = 16
lr = 0.003
warmup_iters = 10
out = "{}"
paths = 40
min_nodes = 3
max_nodes = 6
min_distance = 2.0
keep_epochs = true
"#,
        data.display(),
        tok.display(),
        dir.join("speaker").display()
    );
    let p = dir.join("run.toml");
    std::fs::write(&p, text).unwrap();
    s(&p).to_string()
}

pub fn records(p: &Path) -> Vec<serde_json::Value> {
    super::json(&std::fs::read_to_string(p).unwrap())
        .as_array()
        .unwrap()
        .clone()
}
