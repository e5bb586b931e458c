//! Polyak averaging of the weights (`train.ema_decay`) end to end on the tiny synthetic world.

mod common;
use common::*;

/// Validation judges the average and logs the raw weights beside it as `<split>:raw`; the
/// checkpoint and the export carry the average, so `--resume` continues it exactly and
/// `--resume-from` an export carries on its count of updates.
#[test]
fn the_weight_average_is_validated_saved_and_resumed() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_config(dir.path(), "ema_decay = 0.9");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    ok(&["train", "--config", &cfg, "--out", s(&a)]);
    let splits: Vec<String> = log_without_time(&a)
        .iter()
        .filter_map(|v| v["split"].as_str().map(str::to_string))
        .collect();
    let each = ["val_seen", "val_unseen", "val_seen:raw", "val_unseen:raw"];
    assert_eq!(
        splits,
        [each, each].concat(),
        "two validations of both weights"
    );
    let state = json(&std::fs::read_to_string(a.join("state.json")).unwrap());
    assert_eq!(state["ema"], "iter-000004.ema.bpk");
    assert_eq!(state["ema_updates"], 4);
    assert!(a.join("iter-000004.ema.bpk").exists());
    assert!(
        !a.join("iter-000002.ema.bpk").exists(),
        "the older average is removed"
    );
    let export = a.join("export");
    let avg = tensor_bytes(&export.join("ema.safetensors"));
    assert!(
        avg != tensor_bytes(&export.join("agent.safetensors")),
        "the average moved apart"
    );

    // Stopped after 3 and resumed: the same average as the uninterrupted run.
    ok(&[
        "train",
        "--config",
        &cfg,
        "--out",
        s(&b),
        "--stop-after",
        "3",
    ]);
    ok(&["train", "--config", &cfg, "--out", s(&b), "--resume"]);
    assert_eq!(log_without_time(&a), log_without_time(&b));
    assert!(
        avg == tensor_bytes(&b.join("export/ema.safetensors")),
        "resumed average differs"
    );

    // From an export (another machine, a fresh optimiser): the average's updates carry on.
    let (c, d) = (dir.path().join("c"), dir.path().join("d"));
    ok(&[
        "train",
        "--config",
        &cfg,
        "--out",
        s(&c),
        "--stop-after",
        "2",
    ]);
    let from = c.join("export");
    ok(&[
        "train",
        "--config",
        &cfg,
        "--out",
        s(&d),
        "--resume-from",
        s(&from),
    ]);
    let state = json(&std::fs::read_to_string(d.join("state.json")).unwrap());
    assert_eq!(state["ema_updates"], 4);

    // Resumed without averaging, the run no longer points at an average, nor keeps one.
    let plain_dir = dir.path().join("plain");
    std::fs::create_dir_all(&plain_dir).unwrap();
    let plain = tiny_config(&plain_dir, "");
    ok(&["train", "--config", &plain, "--out", s(&c), "--resume"]);
    let state = json(&std::fs::read_to_string(c.join("state.json")).unwrap());
    assert!(state.get("ema").is_none(), "{state}");
    let left: Vec<_> = std::fs::read_dir(&c)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().ends_with(".ema.bpk"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

/// A decay outside [0, 1) is refused before anything is written.
#[test]
fn a_decay_outside_the_unit_interval_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_config(dir.path(), "ema_decay = 1.0");
    let out = dir.path().join("run");
    fails(
        &["train", "--config", &cfg, "--out", s(&out)],
        &["train.ema_decay = 1", "[0, 1)"],
    );
    assert!(!out.exists());
}
