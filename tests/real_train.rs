//! `train` / `eval` on the real data (skipped without METAEXPLORE_DATA): configs/r2r.toml
//! (MiniLM, objects features, SOS) trains, every exploitation policy yields valid trajectories
//! on R2R val_unseen, and the stop rules end episodes where they say. The published
//! checkpoints' numbers are checked in `real_published.rs`.

mod common;
use common::*;

#[test]
fn r2r_config_trains_and_every_policy_walks_valid_edges() {
    let Some(data) = data_with_minilm() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let cfg = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/r2r.toml");
    let run = dir.path().join("r2r");
    train_two_iterations(&cfg, &data, &run);
    let ck = run.join("iter-000002.bpk");
    assert!(ck.exists());
    // Eval scores through the same checks as `score`: every step must be a graph edge.
    let all = json(&ok(&[
        "eval",
        "--config",
        s(&cfg),
        "--data-dir",
        s(&data),
        "--checkpoint",
        s(&ck),
        "--split",
        "val_unseen",
        "--exploit",
        "all",
        "--limit",
        "24",
        "--json",
        "--out",
        s(&dir.path().join("eval")),
    ]));
    let rows = all.as_array().unwrap();
    assert_eq!(rows.len(), 7);
    for r in rows {
        assert_eq!(r["metrics"]["episodes"], 24, "{r}");
        let p = r["exploit"].as_str().unwrap();
        let f = dir
            .path()
            .join(format!("eval/val_unseen.{p}.episodes.jsonl"));
        let text = std::fs::read_to_string(&f).unwrap();
        assert_eq!(text.lines().count(), 24, "{p}");
        for l in text.lines() {
            assert!(!json(l)["steps"].as_array().unwrap().is_empty(), "{p}: {l}");
        }
    }
}

#[test]
fn reverie_config_trains_object_grounding_and_names_objects() {
    let Some(data) = data_with_minilm() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let base = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/reverie.toml");
    // Fewer validation episodes: this checks the wiring, not the numbers.
    let text = std::fs::read_to_string(base).unwrap();
    let text = text.replace("eval_episodes = 200", "eval_episodes = 8");
    assert!(text.contains("eval_episodes = 8"));
    let cfg = dir.path().join("reverie.toml");
    std::fs::write(&cfg, text).unwrap();
    let run = dir.path().join("run");
    train_two_iterations(&cfg, &data, &run);
    let log = std::fs::read_to_string(run.join("metrics.jsonl")).unwrap();
    for v in log.lines().map(json).filter(|v| v["phase"] == "dagger") {
        // Teacher rollouts stop at the goal, which shows the target: L_OG is always there.
        let og = v["loss"]["teacher_og"].as_f64().unwrap();
        assert!(og.is_finite() && og > 0.0, "{v}");
    }
    let out = dir.path().join("eval");
    let ck = run.join("iter-000002.bpk");
    let eval = [
        "eval",
        "--config",
        s(&cfg),
        "--data-dir",
        s(&data),
        "--checkpoint",
        s(&ck),
        "--split",
        "val_seen",
        "--limit",
        "16",
        "--json",
        "--out",
        s(&out),
    ];
    let m = json(&ok(&eval));
    assert!(m[0]["metrics"]["rgs"].as_f64().is_some(), "{m}");
    let preds = std::fs::read_to_string(out.join("val_seen.spectral.predictions.json")).unwrap();
    let preds = json(&preds);
    let named = preds
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["predObjId"].is_string());
    // Every episode ends with a decision at its final node; most nodes show objects.
    assert!(named.count() >= 8, "{preds}");
    // The frozen MiniLM need not travel with the weights: the export without it is small and
    // evaluates to the same numbers, MiniLM coming from the data directory.
    let small = dir.path().join("small.safetensors");
    ok(&[
        "export",
        "--checkpoint",
        s(&ck),
        "--out",
        s(&small),
        "--without-language",
    ]);
    let mb = std::fs::metadata(&small).unwrap().len() as f64 / 1e6;
    let full = dir.path().join("full.safetensors");
    ok(&["export", "--checkpoint", s(&ck), "--out", s(&full)]);
    let full_mb = std::fs::metadata(&full).unwrap().len() as f64 / 1e6;
    assert!(
        mb < full_mb - 80.0,
        "{mb:.1} MB vs {full_mb:.1} MB with MiniLM"
    );
    let mut again = eval.to_vec();
    again[6] = s(&small);
    let out2 = dir.path().join("eval2");
    again[13] = s(&out2);
    assert_eq!(json(&ok(&again))[0]["metrics"], m[0]["metrics"]);
}

/// `--stop-rule best_stop` (DUET's end of episode) on the long agent: every episode that
/// walked on after its stop ends at the viewpoint of its highest stop probability among its
/// decisions, and the 48 episodes give the numbers docs/RESULTS.md reports ("Where episodes
/// end"); with `here` they score SR 25.0 (above).
#[test]
fn best_stop_ends_at_the_most_confident_stop_on_real_data() {
    let Some(data) = data_with_minilm() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let checkpoint = "checkpoints/published/r2r_match_long/agent.safetensors";
    let m = published_eval(
        &data,
        "checkpoints/published/r2r_match_long/run-config.toml",
        checkpoint,
        48,
        &["--stop-rule", "best_stop"],
        dir.path(),
    );
    assert_eq!(m[0]["stop_rule"], "best_stop");
    assert_metrics(
        checkpoint,
        &m[0]["metrics"],
        &[
            ("sr", 39.58333333333333),
            ("spl", 22.029874513311732),
            ("tl", 23.40502484334434),
            ("ne", 6.0469281098342025),
            ("osr", 58.333333333333336),
        ],
    );
    let text =
        std::fs::read_to_string(dir.path().join("val_unseen.spectral.episodes.jsonl")).unwrap();
    let mut walked_back = 0;
    for line in text.lines() {
        let r: serde_json::Value = serde_json::from_str(line).unwrap();
        let Some(end) = r["ended_at"].as_str() else {
            continue;
        };
        // The latest stop probability at each viewpoint, in the order first decided at.
        let mut latest: Vec<(String, f64)> = Vec::new();
        for st in r["steps"].as_array().unwrap() {
            let (v, p) = (
                st["viewpoint"].as_str().unwrap(),
                st["p_stop"].as_f64().unwrap(),
            );
            match latest.iter_mut().find(|x| x.0 == v) {
                Some(x) => x.1 = p,
                None => latest.push((v.to_string(), p)),
            }
        }
        let best = latest
            .iter()
            .fold(&latest[0], |b, x| if x.1 > b.1 { x } else { b });
        assert_eq!(
            end, best.0,
            "{}: ended at {end}, not at its best stop",
            r["instr_id"]
        );
        walked_back += 1;
    }
    assert!(walked_back > 0, "no episode walked back");
}

/// `--stop-threshold` on the EMA agent: an episode ends at its first decision whose stop
/// probability reaches the threshold, so its decisions are a prefix of the same episode's
/// without the threshold and none before its last reaches it; the 48 episodes give the
/// numbers docs/RESULTS.md reports ("The stop threshold").
#[test]
fn the_stop_threshold_ends_episodes_at_their_first_confident_stop_on_real_data() {
    let Some(data) = data_with_minilm() else {
        return;
    };
    let (config, checkpoint) = (
        "checkpoints/published/r2r_match_ema/run-config.toml",
        "checkpoints/published/r2r_match_ema/agent.safetensors",
    );
    let (plain, cut) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let rule = ["--stop-rule", "best_stop"];
    published_eval(&data, config, checkpoint, 48, &rule, plain.path());
    let extra = ["--stop-rule", "best_stop", "--stop-threshold", "0.2"];
    let m = published_eval(&data, config, checkpoint, 48, &extra, cut.path());
    assert_eq!(m[0]["stop_threshold"], 0.2);
    assert_metrics(checkpoint, &m[0]["metrics"], STOP_THRESHOLD_METRICS);
    let steps = |dir: &std::path::Path| -> Vec<Vec<(String, f64)>> {
        let text = std::fs::read_to_string(dir.join("val_unseen.spectral.episodes.jsonl")).unwrap();
        text.lines()
            .map(|line| {
                let r: serde_json::Value = serde_json::from_str(line).unwrap();
                r["steps"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|st| {
                        let v = st["viewpoint"].as_str().unwrap().to_string();
                        (v, st["p_stop"].as_f64().unwrap())
                    })
                    .collect()
            })
            .collect()
    };
    let (before, after) = (steps(plain.path()), steps(cut.path()));
    assert_eq!(before.len(), after.len());
    let mut shortened = 0;
    for (b, a) in before.iter().zip(&after) {
        assert!(
            a.len() <= b.len() && a[..] == b[..a.len()],
            "not a prefix: {a:?} of {b:?}"
        );
        let (last, rest) = a.split_last().unwrap();
        assert!(
            rest.iter().all(|s| s.1 < 0.2),
            "passed a confident stop: {a:?}"
        );
        if a.len() < b.len() {
            assert!(last.1 >= 0.2, "cut short at an unconfident stop: {a:?}");
            shortened += 1;
        }
    }
    assert!(shortened > 0, "the threshold changed no episode");

    // The sweep script computes the same metrics from a `here` and a `best_stop` evaluation.
    if !python_has("networkx") {
        eprintln!("skipped the stop_threshold.py check: python3 with networkx is not available");
        return;
    }
    let here = tempfile::tempdir().unwrap();
    published_eval(
        &data,
        config,
        checkpoint,
        48,
        &["--stop-rule", "here"],
        here.path(),
    );
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = std::process::Command::new("python3")
        .arg(root.join("scripts/diagnose/stop_threshold.py"))
        .args([s(&data), s(here.path()), s(plain.path())])
        .args(["val_unseen", "spectral", "0.2", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = json(&String::from_utf8_lossy(&o.stdout));
    for &(k, want) in STOP_THRESHOLD_METRICS {
        let got = rows[0][k].as_f64().unwrap();
        assert!(
            (got - want).abs() < 1e-6,
            "stop_threshold.py {k}: {got} vs eval's {want}"
        );
    }
}

/// Measured with the command of the test above (docs/RESULTS.md, "The stop threshold").
const STOP_THRESHOLD_METRICS: &[(&str, f64)] = &[
    ("sr", 56.25),
    ("spl", 40.443869898320564),
    ("tl", 17.48009674157182),
];

/// A safetensors file's tensor names and raw bytes.
fn safetensors_tensors(path: &std::path::Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let bytes = std::fs::read(path).unwrap();
    let file = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    file.tensors()
        .into_iter()
        .map(|(name, view)| (name, view.data().to_vec()))
        .collect()
}

#[test]
fn minilms_top_layer_learns_and_is_exported_without_the_frozen_rest() {
    let Some(data) = data_with_minilm() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let base = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/r2r.toml");
    let text = std::fs::read_to_string(&base)
        .unwrap()
        .replace(
            "freeze_language = true",
            "freeze_language = true\ntune_language_layers = 1",
        )
        .replace(
            "warmup_iters = 100",
            "warmup_iters = 0\nlanguage_lr_scale = 0.5",
        );
    assert!(text.contains("tune_language_layers") && text.contains("language_lr_scale"));
    let cfg = dir.path().join("tune1.toml");
    std::fs::write(&cfg, text).unwrap();
    let run = dir.path().join("run");
    train_two_iterations(&cfg, &data, &run);
    let export = run.join("export/agent.safetensors");
    let tensors = safetensors_tensors(&export);
    let lang: Vec<&String> = tensors.keys().filter(|k| k.starts_with("lang.")).collect();
    assert!(!lang.is_empty(), "the trained top layer is exported");
    assert!(
        lang.iter().all(|k| k.starts_with("lang.layers.5.")),
        "only the top layer of MiniLM's six: {lang:?}"
    );
    let minilm = safetensors_tensors(&data.join("minilm-l6/model.safetensors"));
    let pretrained = |name: &str| {
        minilm
            .get(name)
            .or_else(|| minilm.get(&format!("bert.{name}")))
            .unwrap_or_else(|| panic!("{name} in MiniLM"))
    };
    assert_ne!(
        &tensors["lang.layers.5.ffn_out.weight"],
        pretrained("encoder.layer.5.output.dense.weight"),
        "the top layer learnt"
    );
    // The export evaluates as the run's own checkpoint: eval puts the trained top layer over
    // the pretrained MiniLM it loads.
    let eval = |ck: &std::path::Path, out: &str| {
        published_eval(&data, s(&cfg), s(ck), 16, &[], &dir.path().join(out))
    };
    let from_export = eval(&export, "a");
    let from_checkpoint = eval(&run.join("iter-000002.bpk"), "b");
    // A run from that export that would not keep the trained layer is refused.
    let lossy = dir.path().join("lossy.toml");
    let text = std::fs::read_to_string(&base)
        .unwrap()
        .replace("[train]\n", &format!("[train]\ninit = {:?}\n", s(&export)));
    std::fs::write(&lossy, text).unwrap();
    let o = common::run(&[
        "train",
        "--config",
        s(&lossy),
        "--data-dir",
        s(&data),
        "--out",
        s(&dir.path().join("lossy")),
        "--iters",
        "1",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("model.tune_language_layers = 1"),
        "{}",
        stderr(&o)
    );
    assert_eq!(from_export[0]["metrics"], from_checkpoint[0]["metrics"]);
}
