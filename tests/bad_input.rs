//! Bad input yields a clear error naming the file, record and field; exit code 2; no panic;
//! no partial output.

mod common;
use common::*;
use serde_json::Value;
use std::path::Path;

fn read(p: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

fn write(p: &Path, v: &Value) {
    std::fs::write(p, serde_json::to_vec(v).unwrap()).unwrap();
}

fn first_conn(dir: &Path) -> std::path::PathBuf {
    let mut files: Vec<_> = std::fs::read_dir(dir.join("connectivity"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with("_connectivity.json"))
        .collect();
    files.sort();
    files.remove(0)
}

#[test]
fn truncated_connectivity() {
    let dir = synth_dir();
    let f = first_conn(dir.path());
    let bytes = std::fs::read(&f).unwrap();
    std::fs::write(&f, &bytes[..bytes.len() / 2]).unwrap();
    let name = f.file_name().unwrap().to_str().unwrap();
    fails(
        &["data", "check", "--data-dir", s(dir.path())],
        &[name, "invalid JSON"],
    );
}

#[test]
fn nan_position_names_record_and_field() {
    let dir = synth_dir();
    let f = first_conn(dir.path());
    let text = std::fs::read_to_string(&f).unwrap();
    let mut v: Value = serde_json::from_str(&text).unwrap();
    let id = v[2]["image_id"].as_str().unwrap().to_string();
    v[2]["pose"][3] = Value::String("NAN_HERE".into());
    let text = serde_json::to_string(&v)
        .unwrap()
        .replace("\"NAN_HERE\"", "NaN");
    std::fs::write(&f, text).unwrap();
    fails(
        &["data", "check", "--data-dir", s(dir.path())],
        &["record #2", &id, "pose[3]"],
    );
}

#[test]
fn malformed_connectivity_record() {
    let dir = synth_dir();
    let f = first_conn(dir.path());
    let mut v = read(&f);
    v[1]["unobstructed"].as_array_mut().unwrap().pop();
    write(&f, &v);
    fails(
        &["data", "check", "--data-dir", s(dir.path())],
        &["record #1", "unobstructed"],
    );
}

#[test]
fn malformed_and_truncated_episode_files() {
    let dir = synth_dir();
    let f = dir.path().join("r2r/R2R_val_seen.json");
    let mut v = read(&f);
    v[2].as_object_mut().unwrap().remove("scan");
    write(&f, &v);
    fails(
        &["data", "check", "--data-dir", s(dir.path())],
        &["R2R_val_seen.json", "record #2", "scan"],
    );
    let bytes = serde_json::to_vec(&v).unwrap();
    std::fs::write(&f, &bytes[..bytes.len() - 10]).unwrap();
    let out = dir.path().join("preds.json");
    fails(
        &[
            "baseline",
            "--agent",
            "shortest",
            "--data-dir",
            s(dir.path()),
            "--split",
            "val_seen",
            "--out",
            s(&out),
        ],
        &["R2R_val_seen.json", "invalid JSON"],
    );
    assert!(!out.exists(), "no partial output");
}

#[test]
fn unknown_scan_and_viewpoint_in_episodes() {
    let dir = synth_dir();
    let f = dir.path().join("r2r/R2R_val_unseen.json");
    let mut v = read(&f);
    let pid = v[0]["path_id"].to_string();
    v[0]["scan"] = "nosuchscan".into();
    write(&f, &v);
    fails(
        &["data", "check", "--data-dir", s(dir.path())],
        &["R2R_val_unseen.json", &format!("{pid}_0"), "nosuchscan"],
    );
    let mut v = read(&f);
    v[0]["scan"] = v[1]["scan"].clone();
    v[0]["path"][1] = "0000beef".into();
    write(&f, &v);
    fails(
        &[
            "score",
            "--data-dir",
            s(dir.path()),
            "--predictions",
            "x.json",
        ],
        &["0000beef", &format!("{pid}_0")],
    );
}

#[test]
fn malformed_bbox_file() {
    let dir = synth_dir();
    let bbox = dir.path().join("reverie/BBox");
    let mut files: Vec<_> = std::fs::read_dir(&bbox)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    let f = files
        .iter()
        .find(|p| std::fs::metadata(p).unwrap().len() > 100)
        .unwrap();
    let mut v = read(f);
    let vp = v.as_object().unwrap().keys().next().unwrap().clone();
    let obj = v[&vp].as_object().unwrap().keys().next().unwrap().clone();
    v[&vp][&obj]["bbox2d"][0][2] = (-5.0).into();
    write(f, &v);
    let name = f.file_name().unwrap().to_str().unwrap();
    fails(
        &["data", "check", "--data-dir", s(dir.path())],
        &[name, &format!("object {obj}"), "bbox2d"],
    );
    std::fs::write(f, b"{\"abc\": ").unwrap();
    fails(&["data", "check", "--data-dir", s(dir.path())], &[name]);
}

/// Shortest-path predictions of val_unseen, as JSON, for the prediction tests.
fn predictions(dir: &Path) -> (std::path::PathBuf, Value) {
    let p = dir.join("preds.json");
    ok(&[
        "baseline",
        "--agent",
        "shortest",
        "--data-dir",
        s(dir),
        "--split",
        "val_unseen",
        "--out",
        s(&p),
    ]);
    let v = read(&p);
    (p, v)
}

#[test]
fn predictions_missing_duplicated_or_unknown_instr_id() {
    let dir = synth_dir();
    let (p, v) = predictions(dir.path());
    let score = |extra: &str| {
        fails(
            &["score", "--data-dir", s(dir.path()), "--predictions", s(&p)],
            &["preds.json", extra],
        )
    };
    let mut missing = v.clone();
    let gone = missing.as_array_mut().unwrap().remove(3)["instr_id"]
        .as_str()
        .unwrap()
        .to_string();
    write(&p, &missing);
    score(&gone);
    let mut dup = v.clone();
    let extra = dup[5].clone();
    dup.as_array_mut().unwrap().push(extra);
    write(&p, &dup);
    score("duplicated instr_id");
    let mut unknown = v.clone();
    unknown[0]["instr_id"] = "99999_9".into();
    write(&p, &unknown);
    score("99999_9");
    std::fs::write(&p, &serde_json::to_vec(&v).unwrap()[..40]).unwrap();
    score("invalid JSON");
    let mut bad_type = v.clone();
    bad_type[4]["trajectory"] = "north".into();
    write(&p, &bad_type);
    score("record #4");
}

#[test]
fn predictions_with_bad_steps() {
    let dir = synth_dir();
    let (p, v) = predictions(dir.path());
    let id = v[1]["instr_id"].as_str().unwrap().to_string();
    let mut unknown_vp = v.clone();
    unknown_vp[1]["trajectory"][1][0] = "feedface".into();
    write(&p, &unknown_vp);
    fails(
        &["score", "--data-dir", s(dir.path()), "--predictions", s(&p)],
        &[&id, "step 1", "feedface"],
    );
    // A jump from the start to the goal skips edges (paths have at least 3 edges).
    let mut jump = v.clone();
    let traj = jump[1]["trajectory"].as_array().unwrap().clone();
    jump[1]["trajectory"] = Value::Array(vec![traj[0].clone(), traj.last().unwrap().clone()]);
    write(&p, &jump);
    fails(
        &["score", "--data-dir", s(dir.path()), "--predictions", s(&p)],
        &[&id, "step 1", "is not an edge"],
    );
    // Starting elsewhere than the episode's start.
    let mut wrong_start = v.clone();
    wrong_start[1]["trajectory"]
        .as_array_mut()
        .unwrap()
        .remove(0);
    write(&p, &wrong_start);
    fails(
        &["score", "--data-dir", s(dir.path()), "--predictions", s(&p)],
        &[&id, "step 0"],
    );
}

#[test]
fn missing_data_dir_and_bad_arguments() {
    fails(
        &["data", "check", "--data-dir", "/nonexistent/meta-explore"],
        &["/nonexistent/meta-explore", "connectivity"],
    );
    fails(
        &["score", "--dataset", "vln", "--predictions", "p.json"],
        &["vln"],
    );
    fails(&["baseline", "--agent", "clever"], &["clever"]);
    fails(
        &["baseline", "--agent", "random", "--dataset", "reverie"],
        &["synthetic world", "reverie"],
    );
    fails(
        &["score", "--predictions", "/nonexistent/p.json"],
        &["/nonexistent/p.json"],
    );
}

#[test]
fn bad_configs_and_checkpoints_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[train]\nlrr = 1\n").unwrap();
    fails(&["train", "--config", s(&bad)], &["bad.toml", "lrr"]);
    std::fs::write(&bad, "[train]\nbatch_size = \"eight\"\n").unwrap();
    fails(&["train", "--config", s(&bad)], &["bad.toml", "batch_size"]);
    std::fs::write(&bad, "[data]\nworld = \"dir\"\n").unwrap();
    fails(
        &[
            "train",
            "--config",
            s(&bad),
            "--data-dir",
            "/nonexistent/data",
        ],
        &["/nonexistent/data", "does not exist"],
    );
    fails(&["train", "--config", s(&bad)], &["--data-dir"]);
    // A split that does not exist: named, and no run folder is left behind.
    let cfg0 = tiny_config(dir.path(), "");
    let text = std::fs::read_to_string(&cfg0)
        .unwrap()
        .replace("[data]\n", "[data]\ntrain_split = \"nosuch\"\n");
    std::fs::write(&bad, text).unwrap();
    let never = dir.path().join("never-run");
    fails(
        &["train", "--config", s(&bad), "--out", s(&never)],
        &["nosuch"],
    );
    assert!(!never.exists(), "a failed start leaves no run folder");
    // A checkpoint of another architecture: one paragraph naming the fields, nothing written.
    // With a data folder named (unused by the synthetic world), which the run must not keep.
    let cfg = tiny_config(dir.path(), "");
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace("[data]\n", "[data]\ndir = \"/machine/specific\"\n");
    std::fs::write(&cfg, text).unwrap();
    let run_dir = dir.path().join("r");
    run_ok(&[
        "train",
        "--config",
        &cfg,
        "--out",
        s(&run_dir),
        "--iters",
        "2",
    ]);
    let other = dir.path().join("other.toml");
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace("cross_layers = 1", "cross_layers = 2");
    std::fs::write(&other, text).unwrap();
    let out = dir.path().join("never");
    let err = fails(
        &[
            "eval",
            "--config",
            s(&other),
            "--checkpoint",
            s(&run_dir.join("iter-000002.bpk")),
            "--out",
            s(&out),
        ],
        &[
            "agent.json",
            "cross_layers is 1 in the weights, 2 in the config",
            "config.toml",
        ],
    );
    assert!(err.len() < 1500, "a paragraph, not a tensor list: {err}");
    assert!(!out.join("eval.md").exists());
    // A saved run config names no machine's data folder.
    let saved = std::fs::read_to_string(run_dir.join("config.toml")).unwrap();
    assert!(!saved.lines().any(|l| l.starts_with("dir =")), "{saved}");
    // A wrong enum value names the key and the allowed values.
    std::fs::write(&bad, "[data]\nfeatures = \"pixels\"\n").unwrap();
    fails(
        &["train", "--config", s(&bad)],
        &["bad.toml", "features", "pixels", "objpos_named"],
    );
    fails(
        &[
            "eval",
            "--config",
            &cfg,
            "--checkpoint",
            s(&dir.path().join("none.bpk")),
        ],
        &["none.bpk"],
    );
}
