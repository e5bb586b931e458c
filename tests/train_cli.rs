//! End-to-end tests of `train`, `eval` and `export` on a small synthetic world: no data needed.

mod common;
use common::*;
use std::path::Path;

#[test]
fn train_eval_export_and_reload() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_config(dir.path(), "a2c_iters = 2");
    let run = dir.path().join("run");
    let err = stderr(&run_ok(&["train", "--config", &cfg, "--out", s(&run)]));
    assert!(err.contains("trained 6 iterations"), "{err}");
    let log = log_without_time(&run);
    let phases: Vec<&str> = log.iter().filter_map(|v| v["phase"].as_str()).collect();
    assert_eq!(
        phases,
        ["dagger"; 4]
            .iter()
            .chain(&["a2c"; 2])
            .copied()
            .collect::<Vec<_>>()
    );
    for v in log.iter().filter(|v| v["phase"] == "dagger") {
        for k in ["il", "mode", "progress", "corr", "teacher_il"] {
            assert!(v["loss"][k].as_f64().unwrap().is_finite(), "{k} in {v}");
        }
    }
    let a2c = log.iter().find(|v| v["phase"] == "a2c").unwrap();
    for k in ["rl", "critic", "neg_entropy", "teacher_il"] {
        assert!(a2c["loss"][k].is_number(), "{k} in {a2c}");
    }
    // The rewards and the critic's fit have their own record.
    for k in ["return", "progress", "fidelity", "stop", "miss"] {
        assert!(a2c["a2c"]["rewards"][k].is_number(), "{k} in {a2c}");
    }
    assert!(a2c["a2c"]["critic_ev"].is_number(), "{a2c}");
    for f in [
        "state.json",
        "best.bpk",
        "iter-000006.bpk",
        "agent.json",
        "config.toml",
    ] {
        assert!(run.join(f).exists(), "{f}");
    }
    assert!(
        !run.join("iter-000004.bpk").exists(),
        "older checkpoints are removed"
    );

    // Eval writes every output; the exported weights give the same metrics.
    let ck = run.join("iter-000006.bpk");
    let out1 = dir.path().join("eval1");
    let m1 = json(&ok(&[
        "eval",
        "--config",
        &cfg,
        "--checkpoint",
        s(&ck),
        "--split",
        "val_unseen",
        "--exploit",
        "spectral",
        "--out",
        s(&out1),
        "--json",
    ]));
    let file = |ext: &str| out1.join(format!("val_unseen.spectral.{ext}"));
    for ext in ["predictions.json", "episodes.jsonl", "metrics.json"] {
        assert!(file(ext).exists(), "{ext}");
    }
    assert!(out1.join("eval.md").exists());
    let st = dir.path().join("model.safetensors");
    ok(&["export", "--checkpoint", s(&ck), "--out", s(&st)]);
    let m2 = json(&ok(&[
        "eval",
        "--config",
        &cfg,
        "--checkpoint",
        s(&st),
        "--split",
        "val_unseen",
        "--exploit",
        "spectral",
        "--out",
        s(&dir.path().join("eval2")),
        "--json",
    ]));
    assert_eq!(m1[0]["metrics"], m2[0]["metrics"]);
    // Every step record carries mode, P_explore and progress.
    let first = std::fs::read_to_string(file("episodes.jsonl")).unwrap();
    let ep = json(first.lines().next().unwrap());
    let step = &ep["steps"][0];
    assert!(
        step["p_explore"].is_number() && step["progress"].is_number() && step["p_stop"].is_number(),
        "{step}"
    );
    // The stop rule: reported with the metrics, and an unknown rule is refused by name.
    let eval_with = |flag: &str, value: &str, out: &str| {
        common::run(&[
            "eval",
            "--config",
            &cfg,
            "--checkpoint",
            s(&st),
            "--split",
            "val_unseen",
            "--exploit",
            "none",
            flag,
            value,
            "--out",
            s(&dir.path().join(out)),
            "--json",
        ])
    };
    let best = eval_with("--stop-rule", "best_progress", "eval3");
    assert!(best.status.success(), "{}", stderr(&best));
    let m3 = json(&String::from_utf8_lossy(&best.stdout));
    assert_eq!(m3[0]["stop_rule"], "best_progress");
    let bad = eval_with("--stop-rule", "nowhere", "eval3");
    assert!(!bad.status.success());
    assert!(
        stderr(&bad).contains("--stop-rule nowhere"),
        "{}",
        stderr(&bad)
    );
    // The stop threshold: reported with the metrics; outside (0, 1] it is refused by name,
    // in the config as on the command line.
    let eval_threshold = |t: &str| eval_with("--stop-threshold", t, "eval4");
    let low = eval_threshold("0.01");
    assert!(low.status.success(), "{}", stderr(&low));
    let m4 = json(&String::from_utf8_lossy(&low.stdout));
    assert_eq!(m4[0]["stop_threshold"], 0.01);
    // Every episode ends at its first decision whose stop probability reaches 0.01, and the
    // share the threshold ended is reported.
    let text =
        std::fs::read_to_string(dir.path().join("eval4/val_unseen.none.episodes.jsonl")).unwrap();
    let at_threshold = text
        .lines()
        .filter(|l| {
            let ep = json(l);
            let last = ep["steps"].as_array().unwrap().last().unwrap().clone();
            ep["stopped"] == true
                && last["target"].is_null()
                && last["p_stop"].as_f64() >= Some(0.01)
        })
        .count();
    let share = 100.0 * at_threshold as f64 / text.lines().count() as f64;
    assert_eq!(m4[0]["stopped_at_threshold"].as_f64(), Some(share));
    assert!(share > 0.0, "no stop probability reached 0.01");
    for line in text.lines() {
        let ep = json(line);
        let steps = ep["steps"].as_array().unwrap();
        let (last, rest) = steps.split_last().unwrap();
        assert!(
            rest.iter().all(|st| st["p_stop"].as_f64().unwrap() < 0.01),
            "{ep}"
        );
        assert!(
            last["p_stop"].as_f64().unwrap() >= 0.01 || ep["stopped"] == false,
            "{ep}"
        );
    }
    let zero = eval_threshold("0");
    assert!(!zero.status.success());
    assert!(
        stderr(&zero).contains("--stop-threshold 0"),
        "{}",
        stderr(&zero)
    );
    // In the config: `--stop-threshold none` switches it off; outside (0, 1] it is refused.
    let with_threshold = |t: &str, extra: &[&str]| {
        let path = dir.path().join(format!("threshold-{t}.toml"));
        let text = std::fs::read_to_string(&cfg).unwrap();
        let text = text.replace("[train]", &format!("[train]\nstop_threshold = {t}"));
        std::fs::write(&path, text).unwrap();
        let out = dir.path().join("eval5");
        let mut args = vec!["eval", "--config", s(&path), "--checkpoint", s(&st)];
        args.extend(["--split", "val_unseen", "--json", "--out", s(&out)]);
        args.extend(extra);
        common::run(&args)
    };
    let configured = with_threshold("0.01", &[]);
    assert!(configured.status.success(), "{}", stderr(&configured));
    assert_eq!(
        json(&String::from_utf8_lossy(&configured.stdout))[0]["stop_threshold"],
        0.01
    );
    let off = with_threshold("0.01", &["--stop-threshold", "none"]);
    assert!(off.status.success(), "{}", stderr(&off));
    let m5 = json(&String::from_utf8_lossy(&off.stdout));
    assert!(m5[0]["stop_threshold"].is_null() && m5[0]["stopped_at_threshold"].is_null());
    let o = with_threshold("1.5", &[]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("train.stop_threshold = 1.5"),
        "{}",
        stderr(&o)
    );
    // The pictures: the episode's map (eval folder of the run) and the training curves.
    let id = ep["instr_id"].as_str().unwrap();
    ok(&[
        "eval",
        "--config",
        &cfg,
        "--checkpoint",
        s(&ck),
        "--split",
        "val_unseen",
    ]);
    let svg = dir.path().join("ep.svg");
    ok(&["viz", "--run", s(&run), "--episode", id, "--out", s(&svg)]);
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<circle"));
    ok(&["plot", "--run", s(&run)]);
    assert!(run.join("plots/loss.svg").exists() && run.join("plots/val_unseen_sr.svg").exists());
    // A long run's committed log is gzipped: `plot` reads it as well, to the same curves.
    let loss = std::fs::read(run.join("plots/loss.svg")).unwrap();
    let log = run.join("metrics.jsonl");
    std::fs::write(
        run.join("metrics.jsonl.gz"),
        me_env::io::gzip(&std::fs::read(&log).unwrap()),
    )
    .unwrap();
    std::fs::remove_file(&log).unwrap();
    let plots = dir.path().join("gz-plots");
    ok(&["plot", "--run", s(&run), "--out", s(&plots)]);
    assert_eq!(std::fs::read(plots.join("loss.svg")).unwrap(), loss);
}

fn run_ok(args: &[&str]) -> std::process::Output {
    let o = run(args);
    assert!(o.status.success(), "{args:?} failed: {}", stderr(&o));
    o
}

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

/// `analyze study` tables variant folders (as scripts/recipe_study.sh leaves them) and names
/// the file of a broken one.
#[test]
fn the_study_summary_tables_each_variant() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = tiny_config(dir.path(), "");
    let study = dir.path().join("study");
    let v = study.join("base");
    run_ok(&["train", "--config", &cfg, "--out", s(&v.join("run"))]);
    std::fs::copy(v.join("run/metrics.jsonl"), v.join("metrics.jsonl")).unwrap();
    let best = v.join("run/best.bpk");
    let eval = v.join("eval");
    run_ok(&[
        "eval",
        "--config",
        &cfg,
        "--checkpoint",
        s(&best),
        "--split",
        "val_seen",
        "--exploit",
        "none",
        "--out",
        s(&eval),
    ]);
    let o = run_ok(&["analyze", "study", "--dir", s(&study), "base"]);
    let table = String::from_utf8_lossy(&o.stdout).to_string();
    let row = table
        .lines()
        .find(|l| l.starts_with("| base |"))
        .expect("a row for base");
    let seen = json(&std::fs::read_to_string(eval.join("val_seen.none.metrics.json")).unwrap());
    let sr = seen["metrics"]["sr"].as_f64().unwrap();
    assert!(row.contains(&format!("| {sr:.2} / ")), "{row}");
    assert!(row.starts_with("| base | — | 4 | "), "4 iterations: {row}");
    assert!(study.join("curves.svg").exists() && study.join("study.json").exists());
    assert_eq!(
        std::fs::read_to_string(study.join("study.md")).unwrap(),
        table
    );
    std::fs::write(eval.join("val_seen.none.metrics.json"), "{").unwrap();
    fails(
        &["analyze", "study", "--dir", s(&study), "base"],
        &["val_seen.none.metrics.json"],
    );
}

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

/// The `learned` policy (issue 16, variant d) from a model `analyze nav-score` fits, and the
/// order-aware `spectral`; clear errors without a model or with a broken one.
#[test]
fn learned_and_ordered_exploitation_run_from_a_fitted_model() {
    let dir = tempfile::tempdir().unwrap();
    let fit = dir.path().join("fit");
    ok(&[
        "analyze",
        "nav-score",
        "--split",
        "train",
        "--sources",
        "bbox",
        "--max-episodes",
        "150",
        "--out",
        s(&fit),
    ]);
    let model = fit.join("learned_bbox_paper.json");
    assert!(model.exists());
    let cfg = tiny_config(dir.path(), "");
    let run = dir.path().join("run");
    run_ok(&["train", "--config", &cfg, "--out", s(&run)]);
    let ck = run.join("best.bpk");
    let with_sos = |name: &str, sos: &str| {
        let p = dir.path().join(name);
        let text = std::fs::read_to_string(&cfg).unwrap() + "\n[sos]\n" + sos;
        std::fs::write(&p, text).unwrap();
        s(&p).to_string()
    };
    let good = with_sos(
        "learned.toml",
        &format!("score = \"ordered\"\nlearned_model = \"{}\"\n", s(&model)),
    );
    let eval = |cfg: &str, policies: &str| {
        vec![
            "eval".to_string(),
            "--config".into(),
            cfg.into(),
            "--checkpoint".into(),
            s(&ck).into(),
            "--split".into(),
            "val_unseen".into(),
            "--exploit".into(),
            policies.into(),
            "--out".into(),
            s(&dir.path().join("eval")).into(),
            "--json".into(),
        ]
    };
    let args = eval(&good, "spectral,learned");
    let out = json(&ok(&args.iter().map(String::as_str).collect::<Vec<_>>()));
    let rows = out.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for (r, p) in rows.iter().zip(["spectral", "learned"]) {
        assert_eq!(r["exploit"], p, "{r}");
        let sr = r["metrics"]["sr"].as_f64().unwrap();
        assert!((0.0..=100.0).contains(&sr), "{r}");
    }
    // `learned` without a model, and with a model file that is not one.
    let args = eval(&cfg, "learned");
    fails(
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
        &["sos.learned_model"],
    );
    // A model fitted on the paper's tokens is refused where rooms give tokens too.
    let other = with_sos(
        "other.toml",
        &format!("room_objects = true\nlearned_model = \"{}\"\n", s(&model)),
    );
    let args = eval(&other, "learned");
    fails(
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
        &["fitted on bbox boxes, paper tokens", "rooms tokens"],
    );
    let junk = dir.path().join("junk.json");
    std::fs::write(&junk, "{\"features\": 3}").unwrap();
    let bad = with_sos("bad.toml", &format!("learned_model = \"{}\"\n", s(&junk)));
    let args = eval(&bad, "learned");
    fails(
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
        &["sos.learned_model", "junk.json"],
    );
}
