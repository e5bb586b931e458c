//! Helpers shared by the end-to-end tests: run the binary, find the real data, write a small
//! synthetic data directory.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `[data.synth]` table of the tests' tiny synthetic world: 3 training and 2 unseen
/// houses, a few paths each, one instruction per path.
pub const TINY_WORLD: &str = "[data.synth]
train_houses = 3
unseen_houses = 2
train_paths_per_house = 4
val_seen_paths_per_house = 2
val_unseen_paths_per_house = 2
instructions_per_path = 1
";

pub mod speaker;

pub fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_meta-explore"));
    c.env_remove("METAEXPLORE_DATA");
    c
}

pub fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).to_string()
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// Asserts success and returns stdout.
pub fn ok(args: &[&str]) -> String {
    stdout(&run_ok(args))
}

/// Runs the binary, asserts it succeeded and returns its whole output.
pub fn run_ok(args: &[&str]) -> Output {
    let o = run(args);
    assert!(o.status.success(), "{args:?} failed: {}", stderr(&o));
    o
}

/// Asserts a clean failure: exit code 2, no panic, and every `needles` in stderr.
pub fn fails(args: &[&str], needles: &[&str]) -> String {
    let o = run(args);
    let err = stderr(&o);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{args:?} should exit 2; stderr: {err}"
    );
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr lacks `{n}`: {err}");
    }
    err
}

/// The real data folder from `METAEXPLORE_DATA`, or `None` (the caller skips, saying so).
pub fn real_data() -> Option<PathBuf> {
    match std::env::var_os("METAEXPLORE_DATA").map(PathBuf::from) {
        Some(p) if p.join("connectivity").is_dir() => Some(p),
        _ => {
            eprintln!("skipped: METAEXPLORE_DATA is not set to a data folder");
            None
        }
    }
}

/// Writes a small synthetic data directory with the binary.
pub fn synth_dir() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().to_str().unwrap();
    ok(&[
        "data",
        "synth",
        "--out",
        p,
        "--train-houses",
        "3",
        "--unseen-houses",
        "2",
    ]);
    dir
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `python3 -c "import mods"` succeeds.
pub fn python_has(mods: &str) -> bool {
    Command::new("python3")
        .args(["-c", &format!("import {mods}")])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

pub fn json(text: &str) -> serde_json::Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("not JSON ({e}): {text}"))
}

/// A tiny run config: 4 iterations of batch 2, checkpoints every 2, 8 val episodes.
pub fn tiny_config(dir: &Path, extra: &str) -> String {
    let tok = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/synth_tokenizer.json");
    let text = format!(
        r#"seed = 5
[data]
world = "synth"
val_splits = ["val_seen", "val_unseen"]
{TINY_WORLD}[model]
size = "small"
tokenizer = "{}"
cross_layers = 1
pano_layers = 1
[train]
iters = 4
batch_size = 2
max_steps = 6
checkpoint_every = 2
eval_batch = 4
select_split = "val_unseen"
{extra}
"#,
        tok.display()
    );
    let p = dir.join("tiny.toml");
    std::fs::write(&p, text).unwrap();
    s(&p).to_string()
}

/// Trains [`tiny_config`] in `dir` to its end; returns the config and the run's `best.bpk`.
pub fn trained_tiny(dir: &Path) -> (String, std::path::PathBuf) {
    let cfg = tiny_config(dir, "");
    let run = dir.join("run");
    ok(&["train", "--config", &cfg, "--out", s(&run)]);
    (cfg, run.join("best.bpk"))
}

/// metrics.jsonl without the wall-clock fields.
pub fn log_without_time(run: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(run.join("metrics.jsonl"))
        .unwrap()
        .lines()
        .map(|l| {
            let mut v = json(l);
            if let Some(o) = v.as_object_mut() {
                o.remove("seconds");
            }
            v
        })
        .collect()
}

/// The tensor data of a safetensors file (after its JSON header, whose key order burn does
/// not fix).
pub fn tensor_bytes(p: &Path) -> Vec<u8> {
    let bytes = std::fs::read(p).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    bytes[8 + n..].to_vec()
}

/// The data directory when it holds the MiniLM encoder the real-data configs load (else:
/// `None`, and the caller skips, saying so).
pub fn data_with_minilm() -> Option<std::path::PathBuf> {
    let data = real_data()?;
    if !data.join("minilm-l6/model.safetensors").exists() {
        eprintln!("skipped: no minilm-l6 in {}", data.display());
        return None;
    }
    Some(data)
}

/// `eval --exploit spectral` with `extra` arguments, into `out`.
pub fn published_eval(
    data: &std::path::Path,
    config: &str,
    checkpoint: &str,
    limit: usize,
    extra: &[&str],
    out: &std::path::Path,
) -> serde_json::Value {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let (config, checkpoint) = (root.join(config), root.join(checkpoint));
    let limit = limit.to_string();
    let mut args = vec![
        "eval",
        "--config",
        s(&config),
        "--data-dir",
        s(data),
        "--checkpoint",
        s(&checkpoint),
        "--split",
        "val_unseen",
        "--limit",
        &limit,
        "--exploit",
        "spectral",
        "--json",
        "--out",
        s(out),
    ];
    args.extend_from_slice(extra);
    json(&ok(&args))
}

/// Asserts that each metric of `got` equals its `want` value (to 1e-6): a reproduction of
/// published numbers.
pub fn assert_metrics(checkpoint: &str, got: &serde_json::Value, want: &[(&str, f64)]) {
    for &(k, w) in want {
        let v = got[k].as_f64().unwrap();
        assert!(
            (v - w).abs() < 1e-6,
            "{checkpoint} {k}: {v} vs published {w}"
        );
    }
}

/// The episode records of an `eval` output (`<split>.<policy>.episodes.jsonl`).
pub fn episode_records(path: &Path) -> Vec<serde_json::Value> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines().map(json).collect()
}

/// The `P_explore` of every exploitation decision in `records`.
pub fn exploit_p(records: &[serde_json::Value]) -> Vec<f64> {
    records
        .iter()
        .flat_map(|r| r["steps"].as_array().unwrap().clone())
        .filter(|st| st["mode"] == "exploit")
        .map(|st| st["p_explore"].as_f64().unwrap())
        .collect()
}

/// `train` for two iterations of `cfg` into `run`.
pub fn train_two_iterations(cfg: &std::path::Path, data: &std::path::Path, run: &std::path::Path) {
    ok(&[
        "train",
        "--config",
        s(cfg),
        "--data-dir",
        s(data),
        "--out",
        s(run),
        "--iters",
        "2",
        "--stop-after",
        "2",
    ]);
}
