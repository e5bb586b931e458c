//! End-to-end tests on the synthetic world: no data needed.

mod common;
use common::*;

#[test]
fn help_teaches_every_command() {
    let top = ok(&["--help"]);
    for cmd in ["data", "score", "baseline", "bench"] {
        assert!(top.contains(cmd), "{top}");
    }
    assert!(ok(&["score", "--help"]).contains("--predictions"));
    assert!(ok(&["data", "check", "--help"]).contains("0.05 m"));
}

#[test]
fn synthetic_world_on_disk_checks_and_scores_like_in_memory() {
    let dir = synth_dir();
    let d = s(dir.path());
    let report = json(&ok(&["data", "check", "--data-dir", d, "--json"]));
    assert_eq!(report["scans"], 5);
    assert!(report["problems"].as_array().unwrap().is_empty());
    let splits = report["splits"].as_array().unwrap();
    // R2R and the synthetic SOON task, three splits each.
    for dataset in ["r2r", "soon"] {
        let n = splits.iter().filter(|s| s["dataset"] == dataset).count();
        assert_eq!(n, 3, "{dataset}: {report}");
        // The unseen split lives in the 2 held-out houses only.
        let unseen = splits
            .iter()
            .find(|s| s["dataset"] == dataset && s["split"] == "val_unseen")
            .unwrap();
        assert_eq!(unseen["scans"], 2, "{dataset}");
    }
    assert_eq!(splits.len(), 6);

    // Same generator config in memory and on disk -> the same predictions.
    let on_disk = dir.path().join("disk.json");
    let synth_seen = json(&ok(&[
        "baseline",
        "--agent",
        "shortest",
        "--data-dir",
        d,
        "--split",
        "val_unseen",
        "--json",
        "--out",
        s(&on_disk),
    ]));
    assert_eq!(synth_seen["sr"], 100.0);
    assert_eq!(synth_seen["spl"], 100.0);
    let scored = json(&ok(&[
        "score",
        "--data-dir",
        d,
        "--split",
        "val_unseen",
        "--predictions",
        s(&on_disk),
        "--json",
    ]));
    assert_eq!(scored, synth_seen);
}

#[test]
fn zero_setup_baselines_run_in_memory() {
    let shortest = json(&ok(&[
        "baseline", "--agent", "shortest", "--split", "val_seen", "--json",
    ]));
    assert_eq!(shortest["sr"], 100.0);
    assert_eq!(shortest["ndtw"], 100.0);
    let random = json(&ok(&[
        "baseline",
        "--agent",
        "random",
        "--split",
        "val_unseen",
        "--json",
    ]));
    let sr = random["sr"].as_f64().unwrap();
    assert!(
        sr < 60.0,
        "a random walk should not solve the synthetic world: {sr}"
    );
    // Seeded: the same seed gives the same numbers, another seed other numbers.
    let again = json(&ok(&[
        "baseline",
        "--agent",
        "random",
        "--split",
        "val_unseen",
        "--json",
    ]));
    assert_eq!(random, again);
    let other = json(&ok(&[
        "baseline",
        "--agent",
        "random",
        "--split",
        "val_unseen",
        "--json",
        "--seed",
        "3",
    ]));
    assert_ne!(random, other);
}
