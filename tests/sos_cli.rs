//! `features sos`, `analyze nav-score` end to end, and the SOS against the independent NumPy
//! implementation of docs/DESIGN.md section 3 (scripts/reference/sos_numpy.py).

mod common;

use common::{fails, json, ok, python_has, real_data, s, synth_dir};
use me_env::features::FeatureFile;
use std::path::Path;
use std::process::Command;

/// `features sos` over a data folder; returns the file.
fn features(data: &Path, out: &Path, extra: &[&str]) -> FeatureFile {
    let mut args = vec!["features", "sos", "--data-dir", s(data), "--out", s(out)];
    args.extend_from_slice(extra);
    let msg = ok(&args);
    assert!(msg.contains("wrote"), "{msg}");
    FeatureFile::open_shaped(out, Some(40)).unwrap()
}

/// Compares `n` viewpoints of a SOS file with the NumPy reference, to 1e-4.
fn agrees_with_numpy(data: &Path, file: &FeatureFile, scans: &[&str], n: usize) {
    if !python_has("numpy") {
        eprintln!("skipped: python3 with numpy is not available");
        return;
    }
    let bbox = data.join("reverie/BBox");
    let mut keys: Vec<String> = std::fs::read_dir(&bbox)
        .unwrap()
        .map(|e| {
            e.unwrap()
                .file_name()
                .to_string_lossy()
                .trim_end_matches(".json")
                .to_string()
        })
        .collect();
    keys.retain(|k| scans.is_empty() || scans.iter().any(|s| k.starts_with(s)));
    keys.sort();
    let step = (keys.len() / n).max(1);
    let picked: Vec<String> = keys.iter().step_by(step).take(n).cloned().collect();
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scripts/reference/sos_numpy.py"
    );
    let o = Command::new("python3")
        .args([script, "--data-dir", s(data), "--keys", &picked.join(",")])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let reference = json(&String::from_utf8_lossy(&o.stdout));
    let mut nonzero = 0;
    for key in &picked {
        let (scan, vp) = key.split_once('_').unwrap();
        let mine = file.get(scan, vp).unwrap();
        let theirs: Vec<f64> = reference[key]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()))
            .collect();
        assert_eq!(mine.len(), theirs.len());
        for (i, (a, b)) in mine.iter().zip(&theirs).enumerate() {
            assert!(
                (*a as f64 - b).abs() < 1e-4,
                "{key} entry {i}: rust {a} numpy {b}"
            );
        }
        nonzero += mine.iter().any(|&v| v != 0.0) as usize;
    }
    assert!(nonzero * 2 > picked.len(), "most viewpoints see objects");
}

#[test]
fn synthetic_sos_file_matches_numpy_and_the_single_viewpoint_view() {
    let dir = synth_dir();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sos.safetensors");
    let f = features(dir.path(), &out, &[]);
    let files = std::fs::read_dir(dir.path().join("reverie/BBox"))
        .unwrap()
        .count();
    assert_eq!(f.len(), files, "one matrix per BBox viewpoint");
    assert_eq!(f.shape(), (40, 32));
    assert!(f.metadata["sos_config"].contains("\"eta\":32"));
    let stats = json(&std::fs::read_to_string(tmp.path().join("sos.stats.json")).unwrap());
    assert!(!stats["categories"].as_array().unwrap().is_empty());
    agrees_with_numpy(dir.path(), &f, &[], 25);

    // --scan/--viewpoint --json prints the same matrix as the file holds.
    let bbox = dir.path().join("reverie/BBox");
    let name = std::fs::read_dir(&bbox)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .file_name();
    let name = name.to_string_lossy();
    let (scan, vp) = name.trim_end_matches(".json").split_once('_').unwrap();
    let one = json(&ok(&[
        "features",
        "sos",
        "--data-dir",
        s(dir.path()),
        "--scan",
        scan,
        "--viewpoint",
        vp,
        "--json",
    ]));
    let printed: Vec<f32> = one["sos"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap() as f32)
        })
        .collect();
    assert_eq!(printed, f.get(scan, vp).unwrap());
    assert_eq!(one["rows"][2], "chair");

    // objpos boxes are denser: at least as many viewpoints carry objects.
    let out2 = tmp.path().join("objpos.safetensors");
    let g = features(dir.path(), &out2, &["--boxes", "objpos"]);
    assert!(g.len() >= f.len());
}

#[test]
fn real_sos_matches_numpy() {
    let Some(data) = real_data() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("sos.safetensors");
    // Two scans keep the test quick; the full set is `bench sos`.
    let f = features(&data, &out, &["--scans", "17DRP5sb8fy,zsNo4HB9uLZ"]);
    assert_eq!(f.len(), 97, "the BBox files of 17DRP5sb8fy and zsNo4HB9uLZ");
    agrees_with_numpy(&data, &f, &["17DRP5sb8fy", "zsNo4HB9uLZ"], 40);
}

#[test]
fn bad_sos_arguments_fail_cleanly() {
    let dir = synth_dir();
    let d = s(dir.path());
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("x.safetensors");
    fails(
        &[
            "features",
            "sos",
            "--data-dir",
            d,
            "--out",
            s(&out),
            "--eta",
            "0",
        ],
        &["eta"],
    );
    fails(
        &[
            "features",
            "sos",
            "--data-dir",
            d,
            "--out",
            s(&out),
            "--boxes",
            "lidar",
        ],
        &["lidar"],
    );
    fails(
        &[
            "features",
            "sos",
            "--data-dir",
            d,
            "--scan",
            "nope",
            "--viewpoint",
            "x",
        ],
        &["nope"],
    );
    fails(
        &[
            "features",
            "sos",
            "--data-dir",
            d,
            "--out",
            s(&out),
            "--scans",
            "nope",
        ],
        &["nope"],
    );
    let stats = tmp.path().join("bad.json");
    std::fs::write(&stats, "{\"source\": 1}").unwrap();
    fails(
        &[
            "features",
            "sos",
            "--data-dir",
            d,
            "--out",
            s(&out),
            "--stats",
            s(&stats),
        ],
        &["bad.json"],
    );
    assert!(!out.exists(), "no partial output");
}

#[test]
fn nav_score_analysis_on_the_synthetic_world() {
    let tmp = tempfile::tempdir().unwrap();
    let o = s(tmp.path());
    let doc = json(&ok(&[
        "analyze",
        "nav-score",
        "--split",
        "train",
        "--max-episodes",
        "120",
        "--out",
        o,
        "--json",
    ]));
    let reports = doc["reports"].as_array().unwrap();
    assert_eq!(reports.len(), 2);
    for r in reports {
        let n = r["trajectories"].as_u64().unwrap();
        assert!(n > 500, "{r}");
        // Synthetic instructions name objects along the path, so S_nav must rise with nDS.
        let rho = r["spearman"].as_f64().unwrap();
        assert!(rho > 0.0, "{}: Spearman {rho}", r["boxes"]);
        let cov = r["token_coverage"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&cov));
        let svg = std::fs::read_to_string(tmp.path().join(format!(
            "nav_score_{}_paper.svg",
            r["boxes"].as_str().unwrap()
        )))
        .unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("<circle"));
    }
    assert!(tmp.path().join("nav_score.json").exists());
}

/// Issue 16's variants on the synthetic world, whose instructions name the objects along the
/// path in order: there the variants must find the signal beyond length that the real data
/// lacks, and beat the lengths-only control by a margin.
#[test]
fn nav_score_variants_find_the_synthetic_signal_beyond_length() {
    let tmp = tempfile::tempdir().unwrap();
    let doc = json(&ok(&[
        "analyze",
        "nav-score",
        "--split",
        "train",
        "--sources",
        "bbox,objpos+occlusion",
        "--tokens",
        "paper,rooms",
        "--out",
        s(tmp.path()),
        "--json",
    ]));
    let reports = doc["reports"].as_array().unwrap();
    assert_eq!(reports.len(), 4);
    for r in reports {
        let label = format!("{} {}", r["boxes"], r["tokens"]);
        let rows = r["variants"]["rows"].as_array().unwrap();
        let names: Vec<&str> = rows.iter().map(|v| v["score"].as_str().unwrap()).collect();
        assert_eq!(
            names,
            ["paper", "ordered", "learned", "lengths only (control)"],
            "{label}"
        );
        let within = |i: usize| rows[i]["pearson_within_length"].as_f64().unwrap();
        assert!(
            within(2) > within(3) + 0.2,
            "{label}: learned {} vs lengths {}",
            within(2),
            within(3)
        );
        assert!(
            within(1) > within(0),
            "{label}: ordered {} vs paper {}",
            within(1),
            within(0)
        );
        assert!(
            r["variants"]["held_out_episodes"].as_u64().unwrap() > 20,
            "{label}"
        );
        let d = &r["diagnosis"];
        assert!(
            d["tokens_found_on_path"].as_f64().unwrap() > 0.9,
            "{label}: {d}"
        );
        let stem = format!(
            "{}_{}",
            r["boxes"].as_str().unwrap(),
            r["tokens"].as_str().unwrap()
        )
        .replace('+', "_");
        let model: serde_json::Value = json(
            &std::fs::read_to_string(tmp.path().join(format!("learned_{stem}.json"))).unwrap(),
        );
        assert_eq!(model["features"].as_array().unwrap().len(), 12, "{label}");
    }
    let chart = std::fs::read_to_string(tmp.path().join("nav_score_variants.svg")).unwrap();
    assert!(
        chart.contains("objpos+occlusion / rooms / learned"),
        "{chart}"
    );
    // Rooms give tokens only with the rooms parser.
    let tokens = |i: usize| reports[i]["mean_tokens"].as_f64().unwrap();
    assert!(
        tokens(1) > tokens(0),
        "rooms {} vs paper {}",
        tokens(1),
        tokens(0)
    );
    fails(
        &[
            "analyze",
            "nav-score",
            "--tokens",
            "vqa",
            "--out",
            s(tmp.path()),
        ],
        &["--tokens vqa"],
    );
}

/// The variants on the real files (a few episodes): occluded `objpos` boxes and room tokens load
/// and score; the fitted model is written; the REVERIE boxes find fewer of the instructions'
/// objects on their path than the denser `objpos` objects (docs/RESULTS.md, "S_nav on real
/// data").
#[test]
fn nav_score_variants_on_real_data() {
    let Some(data) = real_data() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let doc = json(&ok(&[
        "analyze",
        "nav-score",
        "--data-dir",
        s(&data),
        "--split",
        "val_seen",
        "--max-episodes",
        "80",
        "--sources",
        "bbox,objpos+occlusion",
        "--tokens",
        "rooms",
        "--out",
        s(tmp.path()),
        "--json",
    ]));
    let r = doc["reports"].as_array().unwrap();
    assert_eq!(
        (r[0]["boxes"].as_str(), r[1]["boxes"].as_str()),
        (Some("bbox"), Some("objpos+occlusion"))
    );
    let found = |i: usize| r[i]["diagnosis"]["tokens_found_on_path"].as_f64().unwrap();
    assert!(
        found(0) < found(1),
        "bbox {} vs objpos+occlusion {}",
        found(0),
        found(1)
    );
    for (i, stem) in ["bbox_rooms", "objpos_occlusion_rooms"].iter().enumerate() {
        assert_eq!(r[i]["variants"]["rows"].as_array().unwrap().len(), 4);
        assert!(
            tmp.path().join(format!("learned_{stem}.json")).exists(),
            "{stem}"
        );
    }
}
