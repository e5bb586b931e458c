//! End-to-end tests of `train`, `eval` and `export` on a small synthetic world: no data needed.
//! Stopping and resuming a run is in `resume.rs`, moving it to another machine in `run_moves.rs`.

mod common;
use common::*;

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
