//! Stopping and resuming a run on one machine (`--resume`, `--stop-after`,
//! `--stop-after-minutes`, a killed process): the resumed run repeats the uninterrupted one.

mod common;
use common::*;
use std::path::Path;

/// `--resume` keeps the language layers that learn as the run started: another
/// `model.tune_language_layers` (or `freeze_language`) is refused by key, and the run is left
/// as it was.
#[test]
fn resume_refuses_other_language_layers_learning() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_config(dir.path(), "");
    let run_dir = dir.path().join("r");
    run_ok(&[
        "train",
        "--config",
        &cfg,
        "--out",
        s(&run_dir),
        "--stop-after",
        "2",
    ]);
    let tuned = std::fs::read_to_string(&cfg).unwrap().replace(
        "cross_layers = 1\n",
        "cross_layers = 1\nfreeze_language = true\ntune_language_layers = 1\n",
    );
    let other = dir.path().join("tuned.toml");
    std::fs::write(&other, tuned).unwrap();
    let before = std::fs::read(run_dir.join("metrics.jsonl")).unwrap();
    fails(
        &[
            "train",
            "--config",
            s(&other),
            "--out",
            s(&run_dir),
            "--resume",
        ],
        &[
            "config.toml",
            "model.tune_language_layers = 0",
            "this config has true and 1",
        ],
    );
    assert_eq!(
        before,
        std::fs::read(run_dir.join("metrics.jsonl")).unwrap()
    );
    // The run's own config still resumes.
    run_ok(&["train", "--config", &cfg, "--out", s(&run_dir), "--resume"]);
}

/// Trains `cfg` into `a` in one go and into `b` stopped after 3 iterations and resumed; the
/// two logs must agree.
fn assert_resume_equals_uninterrupted(cfg: &str, a: &Path, b: &Path) {
    run_ok(&["train", "--config", cfg, "--out", s(a)]);
    run_ok(&["train", "--config", cfg, "--out", s(b), "--stop-after", "3"]);
    let state = json(&std::fs::read_to_string(b.join("state.json")).unwrap());
    assert_eq!(state["iter"], 3);
    run_ok(&["train", "--config", cfg, "--out", s(b), "--resume"]);
    assert_eq!(log_without_time(a), log_without_time(b));
}

#[test]
fn resume_equals_uninterrupted() {
    let dir = tempfile::tempdir().unwrap();
    // Dropout stays on (the default 0.1): its masks are reseeded per iteration.
    let cfg = tiny_config(dir.path(), "");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    assert_resume_equals_uninterrupted(&cfg, &a, &b);
    // Same weights: the exports' tensor data (after the JSON header, whose metadata order
    // burn does not fix) are byte-identical.
    let export = |run: &Path| {
        let out = run.join("w.safetensors");
        ok(&[
            "export",
            "--checkpoint",
            s(&run.join("iter-000004.bpk")),
            "--out",
            s(&out),
        ]);
        tensor_bytes(&out)
    };
    assert!(export(&a) == export(&b), "resumed weights differ");
    // Without --resume an existing run is left alone.
    let before = std::fs::read(b.join("metrics.jsonl")).unwrap();
    fails(&["train", "--config", &cfg, "--out", s(&b)], &["--resume"]);
    assert_eq!(before, std::fs::read(b.join("metrics.jsonl")).unwrap());
}

/// `--stop-after-minutes`: a budget smaller than one iteration stops after the first, with a
/// validation (its `best.bpk`) and a checkpoint that `--resume` continues to the same log as
/// an uninterrupted run, but for that validation; a budget that is not a positive number is
/// refused before anything is written.
#[test]
fn a_wall_time_budget_stops_the_run_and_resume_continues_it() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_config(dir.path(), "");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    run_ok(&["train", "--config", &cfg, "--out", s(&a)]);
    let args = ["train", "--config", &cfg, "--out", s(&b)];
    run_ok(&[&args[..], &["--stop-after-minutes", "0.00001"]].concat());
    let state = json(&std::fs::read_to_string(b.join("state.json")).unwrap());
    assert_eq!(state["iter"], 1);
    assert!(b.join("export/progress.json").exists() && b.join("best.bpk").exists());
    run_ok(&[&args[..], &["--resume"]].concat());
    let (stop_rows, rest): (Vec<_>, Vec<_>) = log_without_time(&b)
        .into_iter()
        .partition(|v| v["split"].is_string() && v["iter"] == 1);
    assert_eq!(stop_rows.len(), 2, "the stop validates both val splits");
    assert_eq!(log_without_time(&a), rest);
    let c = dir.path().join("c");
    for bad in ["0", "-1", "NaN"] {
        let flag = format!("--stop-after-minutes={bad}");
        fails(
            &["train", "--config", &cfg, "--out", s(&c), &flag],
            &["--stop-after-minutes must be a positive number"],
        );
    }
    assert!(!c.exists());
}

/// Data-parallel workers: with nothing random in the rollout (teacher forcing without
/// detours, no dropout) two workers' summed objective and gradients equal one worker's; with
/// sampling and dropout on, a two-worker run repeats exactly and resumes like an
/// uninterrupted one.
#[test]
fn two_workers_sum_to_one_and_repeat_exactly() {
    let dir = tempfile::tempdir().unwrap();
    let first = |w: usize| {
        let d = dir.path().join(format!("fixed{w}"));
        std::fs::create_dir_all(&d).unwrap();
        let extra = format!("student_weight = 0.0\nml_weight = 1.0\ndetour = 0.0\nworkers = {w}");
        let p = tiny_config(&d, &extra);
        let text = std::fs::read_to_string(&p)
            .unwrap()
            .replace("iters = 4\n", "iters = 1\n")
            .replace("pano_layers = 1\n", "pano_layers = 1\ndropout = 0.0\n");
        std::fs::write(&p, text).unwrap();
        let out = d.join("run");
        run_ok(&["train", "--config", &p, "--out", s(&out)]);
        log_without_time(&out)[0].clone()
    };
    let (one, two) = (first(1), first(2));
    for k in ["total", "grad_norm"] {
        let (a, b) = (one[k].as_f64().unwrap(), two[k].as_f64().unwrap());
        assert!((a - b).abs() < 1e-4 * a.abs().max(1.0), "{k}: {a} vs {b}");
    }
    assert_eq!(one["moves"], two["moves"]);
    let cfg = tiny_config(dir.path(), "workers = 2");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    assert_resume_equals_uninterrupted(&cfg, &a, &b);
}

#[test]
fn killed_run_leaves_the_previous_checkpoint_loadable() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_config(dir.path(), "");
    let cfg_text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace("iters = 4", "iters = 400")
        .replace(
            "checkpoint_every = 2",
            "checkpoint_every = 1\neval_episodes = 1",
        );
    std::fs::write(&cfg, cfg_text).unwrap();
    let run_dir = dir.path().join("k");
    let mut child = bin()
        .args(["train", "--config", &cfg, "--out", s(&run_dir)])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once a few checkpoints exist, wherever it is (often inside a save).
    let t0 = std::time::Instant::now();
    while t0.elapsed().as_secs() < 120 {
        let n = std::fs::read_to_string(run_dir.join("state.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v["iter"].as_u64())
            .unwrap_or(0);
        if n >= 3 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let state = json(&std::fs::read_to_string(run_dir.join("state.json")).unwrap());
    let ck = run_dir.join(state["checkpoint"].as_str().unwrap());
    ok(&[
        "eval",
        "--config",
        &cfg,
        "--checkpoint",
        s(&ck),
        "--split",
        "val_unseen",
        "--out",
        s(&dir.path().join("e")),
    ]);
    ok(&[
        "export",
        "--checkpoint",
        s(&ck),
        "--out",
        s(&dir.path().join("k.safetensors")),
    ]);
}
