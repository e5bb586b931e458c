//! A2C on the synthetic world (issue 15): the critic learns to predict the returns. Its
//! explained variance, logged per iteration in `metrics.jsonl`, starts near 0 (an untrained
//! head) and must rise clearly above 0.

mod common;
use common::*;
use std::path::Path;

#[test]
fn the_critic_comes_to_explain_the_returns() {
    let dir = tempfile::tempdir().unwrap();
    let tok = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/synth_tokenizer.json");
    let cfg = dir.path().join("a2c.toml");
    // From scratch: 40 iterations of the critic alone (with the teacher's lambda L_IL), then
    // the actor joins.
    let text = format!(
        r#"seed = 5
[data]
world = "synth"
val_splits = ["val_seen"]
{TINY_WORLD}[model]
size = "small"
tokenizer = "{}"
hidden = 32
heads = 2
lang_layers = 1
cross_layers = 1
pano_layers = 1
activation = "relu"
dropout = 0.0
[train]
iters = 0
a2c_iters = 160
a2c_critic_warmup = 40
batch_size = 8
workers = 1
lr = 3e-3
warmup_iters = 5
max_steps = 8
grad_clip = 40.0
checkpoint_every = 160
eval_batch = 8
select_split = "val_seen"
"#,
        tok.display()
    );
    std::fs::write(&cfg, text).unwrap();
    let run = dir.path().join("run");
    ok(&["train", "--config", s(&cfg), "--out", s(&run)]);
    let log = std::fs::read_to_string(run.join("metrics.jsonl")).unwrap();
    let lines: Vec<serde_json::Value> = log
        .lines()
        .map(json)
        .filter(|v| v.get("a2c").is_some())
        .collect();
    assert_eq!(lines.len(), 160);
    assert_eq!(lines[0]["phase"], "a2c_critic_warmup");
    assert_eq!(lines[159]["phase"], "a2c");
    let ev: Vec<f64> = lines
        .iter()
        .map(|v| v["a2c"]["critic_ev"].as_f64().unwrap())
        .collect();
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
    let (first, last) = (mean(&ev[..20]), mean(&ev[120..]));
    assert!(
        first < 0.05,
        "an untrained critic explains nothing yet: {first}"
    );
    assert!(
        last > 0.15,
        "the critic must come to explain the returns: {last} (ev {ev:?})"
    );
    // The reward components are logged.
    for k in ["progress", "fidelity", "stop", "miss", "return"] {
        assert!(lines[159]["a2c"]["rewards"][k].is_number(), "{k}");
    }
}
