//! `eval --ensemble` on the synthetic world: an agent in an ensemble with itself walks exactly
//! as alone; an ensemble of two agents of different architectures decides on the mean of their
//! outputs (checked at every episode's first decision, where the walks have not yet parted);
//! the members are reported; a member without a run config beside it, one that reads other
//! inputs, or one with the fine-scale branch is refused by name.

mod common;
use common::*;
use serde_json::Value;
use std::path::Path;

/// `eval --exploit none` on val_unseen into `dir/out`, with `extra` flags: the metrics entry
/// and the episode records.
fn eval(dir: &Path, cfg: &str, ck: &Path, out: &str, extra: &[&str]) -> (Value, Vec<Value>) {
    let out = dir.join(out);
    let mut args = vec!["eval", "--config", cfg, "--checkpoint", s(ck)];
    args.extend(["--split", "val_unseen", "--exploit", "none", "--json"]);
    args.extend(["--out", s(&out)]);
    args.extend(extra);
    let entry = json(&ok(&args))[0].clone();
    (
        entry,
        episode_records(&out.join("val_unseen.none.episodes.jsonl")),
    )
}

/// A first-decision output (`p_explore`, `progress` or `p_stop`) of every episode.
fn first(records: &[Value], key: &str) -> Vec<f64> {
    records
        .iter()
        .map(|r| r["steps"][0][key].as_f64().unwrap())
        .collect()
}

#[test]
fn an_ensemble_decides_on_its_members_mean() {
    let dir = tempfile::tempdir().unwrap();
    let (cfg, a) = trained_tiny(dir.path());
    // A second agent: another seed and two cross-modal layers.
    let cfg_b = tiny_config(dir.path(), "");
    let text = std::fs::read_to_string(&cfg_b).unwrap();
    let text = text
        .replace("seed = 5", "seed = 6")
        .replace("cross_layers = 1", "cross_layers = 2");
    let cfg_b = dir.path().join("b.toml");
    std::fs::write(&cfg_b, text).unwrap();
    let run_b = dir.path().join("run-b");
    ok(&["train", "--config", s(&cfg_b), "--out", s(&run_b)]);
    let b = run_b.join("best.bpk");

    let (alone, rec_a) = eval(dir.path(), &cfg, &a, "a", &[]);
    assert_eq!(alone["ensemble"], serde_json::json!([]));
    let (twice, rec_twice) = eval(dir.path(), &cfg, &a, "twice", &["--ensemble", s(&a)]);
    assert_eq!(twice["metrics"], alone["metrics"]);
    assert_eq!(rec_twice, rec_a, "an agent with itself walks as alone");
    assert_eq!(twice["ensemble"], serde_json::json!([s(&a)]));

    let (_, rec_b) = eval(dir.path(), s(&cfg_b), &b, "b", &[]);
    let (both, rec_ab) = eval(dir.path(), &cfg, &a, "ab", &["--ensemble", s(&b)]);
    assert!(both["metrics"]["sr"].is_number(), "{both}");
    for key in ["p_explore", "progress", "p_stop"] {
        let (x, y, m) = (first(&rec_a, key), first(&rec_b, key), first(&rec_ab, key));
        assert_ne!(x, y, "the two agents differ in {key}");
        for k in 0..m.len() {
            let want = (x[k] + y[k]) / 2.0;
            assert!(
                (m[k] - want).abs() < 1e-6,
                "{key} of episode {k}: {} against the mean {want}",
                m[k]
            );
        }
    }
    let md = std::fs::read_to_string(dir.path().join("ab/eval.md")).unwrap();
    assert!(md.contains("Ensemble:"), "{md}");

    // A member without its run config, one that reads other inputs, one that is not there.
    let lone = dir.path().join("lone");
    std::fs::create_dir_all(&lone).unwrap();
    std::fs::copy(&b, lone.join("best.bpk")).unwrap();
    let base = [
        "eval",
        "--config",
        &cfg,
        "--checkpoint",
        s(&a),
        "--split",
        "val_unseen",
    ];
    let refused = |member: &Path, needles: &[&str]| {
        let mut args = base.to_vec();
        args.extend(["--ensemble", s(member)]);
        fails(&args, needles);
    };
    refused(
        &lone.join("best.bpk"),
        &["lone/best.bpk", "run-config.toml"],
    );
    // The member's run config with `from` replaced by `to` is refused, naming `needle`.
    let conf = std::fs::read_to_string(run_b.join("config.toml")).unwrap();
    let edited = |from: &str, to: &str, needle: &str| {
        assert!(conf.contains(from), "{conf}");
        std::fs::write(lone.join("config.toml"), conf.replace(from, to)).unwrap();
        refused(&lone.join("best.bpk"), &["lone/config.toml", needle]);
    };
    edited("max_steps = 6", "max_steps = 7", "train.max_steps");
    // The small language encoder follows the evaluated run's activation: another is refused.
    edited(
        "activation = \"gelu\"",
        "activation = \"relu\"",
        "model.activation",
    );
    edited("local_layers = 0", "local_layers = 1", "fine-scale branch");
    refused(
        &dir.path().join("missing.bpk"),
        &["missing.bpk", "no such checkpoint"],
    );
}
