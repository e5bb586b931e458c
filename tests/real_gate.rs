//! The mode gate and the SPL split on the real data (skipped without METAEXPLORE_DATA and
//! MiniLM): the published `r2r_match_envdrop_long` on 48 val_unseen episodes with `spectral`
//! (docs/RESULTS.md, "The mode gate").

mod common;
use common::*;
use serde_json::Value;

const CONFIG: &str = "checkpoints/published/r2r_match_envdrop_long/run-config.toml";
const CHECKPOINT: &str = "checkpoints/published/r2r_match_envdrop_long/agent.safetensors";

/// Measured with this test's command, `--explore-gate 0.05 --stop-threshold 0.2` on its 48
/// episodes (`published_eval`: `eval --split val_unseen --limit 48 --exploit spectral`).
const GATE_METRICS: &[(&str, f64)] = &[
    ("sr", 52.083333333333336),
    ("spl", 40.80708598150192),
    ("tl", 15.055150984107833),
];

fn exploit_p_of(out: &std::path::Path) -> Vec<f64> {
    exploit_p(&episode_records(
        &out.join("val_unseen.spectral.episodes.jsonl"),
    ))
}

#[test]
fn the_mode_gate_on_real_data_and_where_the_spl_goes() {
    let Some(data) = data_with_minilm() else {
        return;
    };
    let eval = |gate: &str| -> (Value, tempfile::TempDir) {
        let out = tempfile::tempdir().unwrap();
        let extra = ["--explore-gate", gate, "--stop-threshold", "0.2"];
        let m = published_eval(&data, CONFIG, CHECKPOINT, 48, &extra, out.path());
        (m[0].clone(), out)
    };
    let (paper, paper_dir) = eval("0.5");
    let (low, low_dir) = eval("0.05");
    let (closed, closed_dir) = eval("0");
    assert_eq!(closed["exploited"], 0.0);
    assert!(exploit_p_of(closed_dir.path()).is_empty());
    let (e_paper, e_low) = (
        paper["exploited"].as_f64().unwrap(),
        low["exploited"].as_f64().unwrap(),
    );
    assert!(
        e_low < e_paper,
        "a lower gate exploits in fewer episodes: {e_low} vs {e_paper}"
    );
    assert!(exploit_p_of(paper_dir.path()).iter().all(|&p| p < 0.5));
    let low_p = exploit_p_of(low_dir.path());
    assert!(
        !low_p.is_empty() && low_p.iter().all(|&p| p < 0.05),
        "{low_p:?}"
    );
    assert_metrics("gate 0.05", &low["metrics"], GATE_METRICS);

    // spl_loss.py scores the same SR and SPL, and its phases add up to what the paths cost.
    if !python_has("networkx") {
        eprintln!("skipped the spl_loss.py check: python3 with networkx is not available");
        return;
    }
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let o = std::process::Command::new("python3")
        .arg(root.join("scripts/diagnose/spl_loss.py"))
        .args([
            s(&data),
            s(low_dir.path()),
            "val_unseen",
            "spectral",
            "--json",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let split = json(&String::from_utf8_lossy(&o.stdout));
    let (sr, spl) = (
        split["sr"].as_f64().unwrap(),
        split["spl"].as_f64().unwrap(),
    );
    assert!((sr - low["metrics"]["sr"].as_f64().unwrap()).abs() < 1e-6);
    assert!((spl - low["metrics"]["spl"].as_f64().unwrap()).abs() < 1e-6);
    let lost: f64 = split["spl_lost"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_f64().unwrap())
        .sum();
    assert!((lost - (sr - spl)).abs() < 1e-6, "{split}");
    // The goal node is within the success radius, so its first visit comes at or after the
    // first arrival: the two stops' SPLs bracket it.
    let at = |k: &str| split[k].as_f64().unwrap();
    assert!(
        spl <= at("first_goal_visit_spl") + 1e-9
            && at("first_goal_visit_spl") <= at("first_arrival_spl") + 1e-9,
        "{split}"
    );
    let count = |k: &str| -> u64 {
        let o = split[k].as_object().unwrap();
        o.values().map(|v| v.as_u64().unwrap()).sum()
    };
    let successes = split["successes"].as_u64().unwrap();
    assert_eq!(count("moves_after_arrival"), successes, "{split}");
    assert_eq!(
        count("failures") + successes,
        split["episodes"].as_u64().unwrap(),
        "{split}"
    );
}
