//! The synthetic SOON task end to end (configs/soon_demo.toml): `data synth` writes it in
//! DUET's SOON format and `data check` reads it; an agent trained on it names objects whose
//! direction falls inside the target's box (FSR) far more often than a random object at the
//! same stops would, and its predictions carry `obj_heading` / `obj_elevation`.

mod common;
use common::*;

#[test]
fn the_synthetic_soon_files_load_and_check() {
    let dir = synth_dir();
    let soon = dir.path().join("soon/SOON_val_unseen.json");
    let records = json(&std::fs::read_to_string(&soon).unwrap());
    let r = &records[0];
    for k in [
        "path_id",
        "scan",
        "path",
        "heading",
        "instructions",
        "bboxes",
    ] {
        assert!(!r[k].is_null(), "{k} missing in {}", soon.display());
    }
    for k in ["full", "attr", "relation", "region", "nb_region"] {
        assert!(r["instructions"][0][k].is_string(), "instructions.{k}");
    }
    let b = &r["bboxes"][0];
    assert!(b["image_id"].is_string() && b["target"]["left_top"]["heading"].is_f64());
    let report = json(&ok(&[
        "data",
        "check",
        "--data-dir",
        s(dir.path()),
        "--json",
    ]));
    assert!(
        report["problems"].as_array().unwrap().is_empty(),
        "{report}"
    );
    let soon: Vec<&serde_json::Value> = report["splits"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s["dataset"] == "soon")
        .collect();
    assert_eq!(soon.len(), 3, "{report}");
    for s in soon {
        assert!(
            s["instructions"].as_u64().unwrap() > 0 && s["without_goal"] == 0,
            "{s}"
        );
    }
}

#[test]
fn a_trained_soon_agent_finds_objects_above_chance() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = root.join("configs/soon_demo.toml");
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("soon");
    ok(&["train", "--config", s(&cfg), "--out", s(&run_dir)]);
    let eval_dir = dir.path().join("eval");
    let out = ok(&[
        "eval",
        "--config",
        s(&cfg),
        "--checkpoint",
        s(&run_dir.join("best.bpk")),
        "--split",
        "val_seen,val_unseen",
        "--exploit",
        "spectral",
        "--out",
        s(&eval_dir),
        "--json",
    ]);
    let all = json(&out);
    for e in all.as_array().unwrap() {
        let m = &e["metrics"];
        let (sr, fsr) = (m["sr"].as_f64().unwrap(), m["fsr"].as_f64().unwrap());
        let chance = e["chance_grounding"].as_f64().unwrap();
        eprintln!(
            "{}: SR {sr:.2}, FSR {fsr:.2}, FSR of a random object {chance:.2}",
            e["split"]
        );
        assert!(fsr <= sr + 1e-9, "FSR {fsr} above SR {sr}");
        assert!(
            fsr >= 2.0 * chance && fsr >= chance + 5.0,
            "{}: FSR {fsr} against {chance} for a random object",
            e["split"]
        );
    }
    let preds = json(
        &std::fs::read_to_string(eval_dir.join("val_unseen.spectral.predictions.json")).unwrap(),
    );
    let named = preds
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| p["obj_heading"].is_f64() && p["obj_elevation"].is_f64())
        .count();
    assert!(
        named * 10 >= preds.as_array().unwrap().len() * 9,
        "{named} predictions name an object"
    );
}
