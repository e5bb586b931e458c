//! A long run moves between machines with nothing but its committed `export/` folder
//! (`--resume-from`, `scripts/long_run.sh`): iterations, log, wall time and best weights carry on (issue 14, item 2).

mod common;
use common::*;
use std::path::Path;

/// Trains the tiny config (with `extra` train keys) in `dir/first` for 2 of its 4 iterations (one checkpoint and
/// validation); returns the config and the run folder.
fn first_leg(dir: &Path, extra: &str) -> (String, std::path::PathBuf) {
    let cfg = tiny_config(dir, extra);
    let first = dir.join("first");
    run_ok(&[
        "train",
        "--config",
        &cfg,
        "--out",
        s(&first),
        "--stop-after",
        "2",
    ]);
    (cfg, first)
}

/// The "other machine": only a copy of `run`'s export in `dir/keep`; `run` is gone.
fn move_export(run: &Path, dir: &Path) -> std::path::PathBuf {
    let keep = dir.join("keep");
    std::fs::create_dir_all(&keep).unwrap();
    for e in std::fs::read_dir(run.join("export")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), keep.join(e.file_name())).unwrap();
    }
    std::fs::remove_dir_all(run).unwrap();
    keep
}

/// `train --config cfg --out out --resume-from keep`.
fn resume_from_args<'a>(cfg: &'a str, out: &'a Path, keep: &'a Path) -> Vec<&'a str> {
    let (out, keep) = (s(out), s(keep));
    vec![
        "train",
        "--config",
        cfg,
        "--out",
        out,
        "--resume-from",
        keep,
    ]
}

/// `train --resume-from keep` into `out`, with `extra` flags.
fn train_from_export(cfg: &str, out: &Path, keep: &Path, extra: &[&str]) {
    let mut args = resume_from_args(cfg, out, keep);
    args.extend(extra);
    run_ok(&args);
}

/// The iterations `run`'s log trained, in order.
fn trained_iters(run: &Path) -> Vec<u64> {
    log_without_time(run)
        .iter()
        .filter(|v| v.get("phase").is_some())
        .map(|v| v["iter"].as_u64().unwrap())
        .collect()
}

/// `train --resume-from keep` into `out` fails, naming each of `needles`.
fn resume_from_fails(cfg: &str, out: &Path, keep: &Path, needles: &[&str]) {
    fails(&resume_from_args(cfg, out, keep), needles);
}

/// A run continues on another machine from nothing but a copy of its `export/` folder: the
/// iteration count, the log and the wall time carry on.
#[test]
fn a_run_continues_from_its_export_on_another_machine() {
    let dir = tempfile::tempdir().unwrap();
    let (cfg, first) = first_leg(dir.path(), "");
    let export = first.join("export");
    for f in [
        "agent.safetensors",
        "progress.json",
        "metrics.jsonl",
        "run-config.toml",
    ] {
        assert!(export.join(f).exists(), "{f}");
    }
    let progress = json(&std::fs::read_to_string(export.join("progress.json")).unwrap());
    assert_eq!(progress["iter"], 2);
    let seconds = progress["seconds"].as_f64().unwrap();
    assert!(seconds > 0.0);
    let keep = move_export(&first, dir.path());
    let second = dir.path().join("second");
    train_from_export(&cfg, &second, &keep, &[]);
    assert_eq!(trained_iters(&second), [1, 2, 3, 4], "the log carries on");
    let state = json(&std::fs::read_to_string(second.join("state.json")).unwrap());
    assert_eq!(state["iter"], 4);
    assert!(state["seconds"].as_f64().unwrap() > seconds, "{state}");
    // An export folder without its weights is named.
    std::fs::remove_file(keep.join("agent.safetensors")).unwrap();
    resume_from_fails(
        &cfg,
        &dir.path().join("third"),
        &keep,
        &["agent.safetensors"],
    );
}

/// A long run's log may be committed gzipped (`metrics.jsonl.gz`): the run continues from
/// such an export as from a plain one, and a corrupt one is named.
#[test]
fn a_run_continues_from_an_export_with_its_log_gzipped() {
    let dir = tempfile::tempdir().unwrap();
    let (cfg, first) = first_leg(dir.path(), "");
    let keep = move_export(&first, dir.path());
    let log = keep.join("metrics.jsonl");
    let gz = keep.join("metrics.jsonl.gz");
    std::fs::write(&gz, me_env::io::gzip(&std::fs::read(&log).unwrap())).unwrap();
    std::fs::remove_file(&log).unwrap();
    let second = dir.path().join("second");
    train_from_export(&cfg, &second, &keep, &[]);
    assert_eq!(trained_iters(&second), [1, 2, 3, 4], "the log carries on");
    std::fs::write(&gz, b"not gzip").unwrap();
    resume_from_fails(
        &cfg,
        &dir.path().join("third"),
        &keep,
        &["metrics.jsonl.gz"],
    );
}

/// The run's best weights travel with its export: on the other machine `best.bpk` is the
/// best the run chose before the move (the weight average, with averaging on), even when no
/// later validation beats it; a new best after the move replaces it in the export. An export
/// without its best (written by an older version) leaves the best to the next validation.
#[test]
fn the_best_weights_travel_with_the_export() {
    let dir = tempfile::tempdir().unwrap();
    let (cfg, first) = first_leg(dir.path(), "ema_decay = 0.5");
    let export = first.join("export");
    let progress = json(&std::fs::read_to_string(export.join("progress.json")).unwrap());
    assert_eq!(progress["best_iter"], 2, "{progress}");
    let best = tensor_bytes(&export.join("best.safetensors"));
    assert!(
        best == tensor_bytes(&export.join("ema.safetensors")),
        "the average is judged"
    );
    assert!(best != tensor_bytes(&export.join("agent.safetensors")));
    let best_bpk = |run: &Path, name: &str| {
        let out = dir.path().join(name);
        let ck = s(&run.join("best.bpk")).to_string();
        run_ok(&["export", "--checkpoint", &ck, "--out", s(&out)]);
        tensor_bytes(&out)
    };
    assert!(
        best == best_bpk(&first, "mine.safetensors"),
        "export/best.safetensors is best.bpk"
    );
    let keep = move_export(&first, dir.path());
    // One more iteration, which ends short of a checkpoint: no validation, no new best.
    let second = dir.path().join("second");
    train_from_export(&cfg, &second, &keep, &["--stop-after", "3"]);
    let state = json(&std::fs::read_to_string(second.join("state.json")).unwrap());
    assert_eq!(
        (&state["iter"], &state["best_iter"]),
        (&3.into(), &2.into())
    );
    assert!(
        best == best_bpk(&second, "again.safetensors"),
        "best.bpk after the move"
    );
    let second_best = second.join("export/best.safetensors");
    assert!(
        best == tensor_bytes(&second_best),
        "the new export keeps the best"
    );
    assert!(best != tensor_bytes(&second.join("export/agent.safetensors")));
    // To the end (a validation at 4): whatever it chose, the export holds best.bpk.
    run_ok(&["train", "--config", &cfg, "--out", s(&second), "--resume"]);
    assert!(tensor_bytes(&second_best) == best_bpk(&second, "end.safetensors"));

    // An older export, without best.safetensors: the best is unknown until a validation.
    std::fs::remove_file(keep.join("best.safetensors")).unwrap();
    let third = dir.path().join("third");
    train_from_export(&cfg, &third, &keep, &["--stop-after", "3"]);
    let state = json(&std::fs::read_to_string(third.join("state.json")).unwrap());
    assert!(
        state["best_iter"].is_null() && !third.join("best.bpk").exists(),
        "{state}"
    );
    run_ok(&["train", "--config", &cfg, "--out", s(&third), "--resume"]);
    let state = json(&std::fs::read_to_string(third.join("state.json")).unwrap());
    assert_eq!(state["best_iter"], 4, "{state}");
    assert!(third.join("best.bpk").exists() && third.join("export/best.safetensors").exists());
}

/// `train.export_precision = "f16"`: every export file stores f16 tensors, half the f32
/// export of the same checkpoint, `export --precision` converts either way, and the run
/// continues on another machine from the f16 export.
#[test]
fn an_f16_export_is_half_the_size_and_the_run_continues_from_it() {
    let dir = tempfile::tempdir().unwrap();
    let (cfg, first) = first_leg(dir.path(), "ema_decay = 0.5\nexport_precision = \"f16\"");
    let export = first.join("export");
    let dtypes = |p: &Path| -> Vec<String> {
        let bytes = std::fs::read(p).unwrap();
        let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        let mut d: Vec<String> = st
            .tensors()
            .iter()
            .map(|(_, t)| format!("{:?}", t.dtype()))
            .collect();
        d.dedup();
        d
    };
    for f in ["agent.safetensors", "ema.safetensors", "best.safetensors"] {
        assert_eq!(dtypes(&export.join(f)), ["F16"], "{f}");
    }
    // The same checkpoint exported in f32 is twice the size; converted to f16, the run's file.
    let (wide, narrow) = (
        dir.path().join("f32.safetensors"),
        dir.path().join("f16.safetensors"),
    );
    let ck = s(&first.join("iter-000002.bpk")).to_string();
    run_ok(&["export", "--checkpoint", &ck, "--out", s(&wide)]);
    assert_eq!(dtypes(&wide), ["F32"]);
    let (a, b) = (
        tensor_bytes(&wide).len(),
        tensor_bytes(&export.join("agent.safetensors")).len(),
    );
    assert_eq!(a, 2 * b);
    let wide_arg = s(&wide).to_string();
    run_ok(&[
        "export",
        "--checkpoint",
        &wide_arg,
        "--precision",
        "f16",
        "--out",
        s(&narrow),
    ]);
    assert!(tensor_bytes(&narrow) == tensor_bytes(&export.join("agent.safetensors")));
    // Widened back, the f16 export holds the same values in f32.
    let back = dir.path().join("back.safetensors");
    let narrow_arg = s(&narrow).to_string();
    run_ok(&["export", "--checkpoint", &narrow_arg, "--out", s(&back)]);
    assert_eq!(dtypes(&back), ["F32"]);
    fails(
        &[
            "export",
            "--checkpoint",
            &narrow_arg,
            "--precision",
            "f8",
            "--out",
            s(&back),
        ],
        &["f8", "f16"],
    );
    let keep = move_export(&first, dir.path());
    let second = dir.path().join("second");
    train_from_export(&cfg, &second, &keep, &[]);
    let state = json(&std::fs::read_to_string(second.join("state.json")).unwrap());
    assert_eq!(state["iter"], 4);
    assert_eq!(dtypes(&second.join("export/agent.safetensors")), ["F16"]);
}

/// A leg resumed under a changed config (here `export_precision`) writes that config to the
/// run folder and its export, not the first leg's.
#[test]
fn a_resumed_leg_exports_the_config_it_ran_under() {
    let dir = tempfile::tempdir().unwrap();
    let (_, first) = first_leg(dir.path(), "");
    let leg_config = |p: &Path| std::fs::read_to_string(p.join("export/run-config.toml")).unwrap();
    assert!(leg_config(&first).contains("export_precision = \"f32\""));
    let second = dir.path().join("second");
    std::fs::create_dir_all(&second).unwrap();
    let cfg = tiny_config(&second, "export_precision = \"f16\"");
    run_ok(&["train", "--config", &cfg, "--out", s(&first), "--resume"]);
    assert!(leg_config(&first).contains("export_precision = \"f16\""));
    let saved = std::fs::read_to_string(first.join("config.toml")).unwrap();
    assert_eq!(saved, leg_config(&first));
}

/// `scripts/long_run.sh` trains in legs and keeps each leg's export; run again, it finds the
/// schedule done, on the same machine as on a new one that has only the kept export.
#[test]
fn long_run_script_trains_in_legs_and_keeps_the_export() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_config(dir.path(), "");
    let (run, keep) = (dir.path().join("run"), dir.path().join("keep"));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/long_run.sh");
    let go = || {
        let o = std::process::Command::new("sh")
            .arg(&script)
            .args([&cfg, s(&run), s(&keep), "2"])
            .env("BIN", env!("CARGO_BIN_EXE_meta-explore"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        stdout(&o)
    };
    let out = go();
    assert!(
        out.contains("leg from iteration 0 to 2") && out.contains("leg from iteration 2 to 4"),
        "{out}"
    );
    let progress = json(&std::fs::read_to_string(keep.join("progress.json")).unwrap());
    assert_eq!(progress["iter"], 4);
    assert!(keep.join("agent.safetensors").exists());
    assert!(keep.join("metrics.jsonl").exists() && !keep.join("metrics.jsonl.gz").exists());
    assert!(go().contains("done at iteration 4"));
    // On a new machine (no run folder) the kept export's complete schedule trains nothing.
    std::fs::remove_dir_all(&run).unwrap();
    let again = go();
    assert!(
        again.contains("done at iteration 4: the schedule"),
        "{again}"
    );
    assert_eq!(
        json(&std::fs::read_to_string(keep.join("progress.json")).unwrap())["iter"],
        4
    );
    // A log past GZIP_LOG bytes is kept gzipped (a new machine continues from it:
    // `a_run_continues_from_an_export_with_its_log_gzipped`).
    let (run, keep) = (dir.path().join("run2"), dir.path().join("keep2"));
    let o = std::process::Command::new("sh")
        .arg(&script)
        .args([&cfg, s(&run), s(&keep), "2"])
        .env("BIN", env!("CARGO_BIN_EXE_meta-explore"))
        .env("GZIP_LOG", "1")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stdout(&o).contains("done at iteration 4"), "{}", stdout(&o));
    assert!(keep.join("metrics.jsonl.gz").exists() && !keep.join("metrics.jsonl").exists());
}
