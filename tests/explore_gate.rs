//! The mode gate of Algorithm 1 (`train.explore_gate`, `eval --explore-gate`) on the synthetic
//! world: gate 0 never exploits and walks exactly as `none`, every local goal is taken below
//! the gate, the share of episodes that exploited is reported, and a gate outside [0, 1] is
//! refused by name, on the command line as in the config.

mod common;
use common::*;
use serde_json::Value;
use std::path::Path;

/// `eval` of `ck` on val_unseen with `policy` and extra flags; its metrics entry and the
/// episode records it wrote.
fn eval(cfg: &str, ck: &Path, out: &Path, policy: &str, extra: &[&str]) -> (Value, Vec<Value>) {
    let mut args = vec!["eval", "--config", cfg, "--checkpoint", s(ck)];
    args.extend(["--split", "val_unseen", "--exploit", policy, "--json"]);
    args.extend(["--out", s(out)]);
    args.extend(extra);
    let entry = json(&ok(&args))[0].clone();
    let records = episode_records(&out.join(format!("val_unseen.{policy}.episodes.jsonl")));
    (entry, records)
}

fn exploited(records: &[Value]) -> f64 {
    let n = records
        .iter()
        .filter(|r| {
            r["steps"]
                .as_array()
                .unwrap()
                .iter()
                .any(|st| st["mode"] == "exploit")
        })
        .count();
    100.0 * n as f64 / records.len() as f64
}

#[test]
fn the_explore_gate_decides_where_the_policy_exploits() {
    let dir = tempfile::tempdir().unwrap();
    let (cfg, ck) = trained_tiny(dir.path());
    let at = |name: &str| dir.path().join(name);

    let (none, none_eps) = eval(&cfg, &ck, &at("none"), "none", &[]);
    assert_eq!(none["explore_gate"], 0.5, "the paper's gate by default");
    assert_eq!(none["exploited"], 0.0, "`none` never exploits");

    // Gate 0: the mode gate never opens, so `spectral` walks exactly as `none`.
    let (closed, closed_eps) = eval(&cfg, &ck, &at("g0"), "spectral", &["--explore-gate", "0"]);
    assert_eq!(closed["explore_gate"], 0.0);
    assert_eq!(closed["exploited"], 0.0);
    assert!(exploit_p(&closed_eps).is_empty());
    assert_eq!(closed["metrics"], none["metrics"]);
    let preds = |d: &str, p: &str| {
        std::fs::read_to_string(at(d).join(format!("val_unseen.{p}.predictions.json"))).unwrap()
    };
    assert_eq!(preds("g0", "spectral"), preds("none", "none"));
    assert_eq!(closed_eps.len(), none_eps.len());

    // Every local goal is taken below the gate, and the reported share is the records'.
    let mut shares = vec![];
    for g in ["0.5", "1"] {
        let (m, eps) = eval(
            &cfg,
            &ck,
            &at(&format!("g{g}")),
            "spectral",
            &["--explore-gate", g],
        );
        let gate: f64 = g.parse().unwrap();
        assert_eq!(m["explore_gate"].as_f64(), Some(gate));
        let ps = exploit_p(&eps);
        assert!(ps.iter().all(|&p| p < gate), "gate {g}: {ps:?}");
        assert_eq!(m["exploited"].as_f64(), Some(exploited(&eps)));
        shares.push(exploited(&eps));
    }
    eprintln!("exploited at gates 0.5 and 1: {shares:?}");
    assert!(
        shares[1] > 0.0,
        "with gate 1 some episode exploits (P_explore is below 1 almost everywhere)"
    );
    let md = std::fs::read_to_string(at("g1").join("eval.md")).unwrap();
    assert!(md.contains("Explore gate: 1"), "{md}");

    // Outside [0, 1] it is refused by name, as a flag and as a config key.
    let mut args = vec!["eval", "--config", &cfg, "--checkpoint", s(&ck)];
    args.extend(["--split", "val_unseen", "--explore-gate", "1.5"]);
    fails(&args, &["--explore-gate 1.5"]);
    let bad = at("bad.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(
        &bad,
        text.replace("[train]", "[train]\nexplore_gate = -0.1"),
    )
    .unwrap();
    fails(
        &["eval", "--config", s(&bad), "--checkpoint", s(&ck)],
        &["train.explore_gate = -0.1"],
    );
}
