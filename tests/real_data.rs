//! Tests on the real Matterport3D / R2R / REVERIE files. They run when `METAEXPLORE_DATA`
//! names the data folder (CI sets it to ../shared/data) and skip, saying so, otherwise.

mod common;
use common::*;
use std::collections::HashMap;

#[test]
fn data_check_counts_equal_the_measured_facts() {
    let Some(data) = real_data() else { return };
    let r = json(&ok(&["data", "check", "--data-dir", s(&data), "--json"]));
    assert_eq!(r["scans"], 90);
    assert_eq!(r["viewpoints"], 10567);
    assert_eq!(r["bbox_files"], 10567);
    assert_eq!(r["objects"], 21863);
    assert_eq!(r["unknown_object_names"], 0);
    assert!(
        r["problems"].as_array().unwrap().is_empty(),
        "{}",
        r["problems"]
    );
    let mut got = HashMap::new();
    for sp in r["splits"].as_array().unwrap() {
        let key = format!(
            "{} {}",
            sp["dataset"].as_str().unwrap(),
            sp["split"].as_str().unwrap()
        );
        got.insert(
            key,
            (
                sp["instructions"].as_u64().unwrap(),
                sp["paths"].as_u64().unwrap(),
                sp["scans"].as_u64().unwrap(),
            ),
        );
    }
    // ../shared/data/README.md: instructions (paths), scans.
    let facts = [
        ("r2r train", 14039, Some(4675), 61),
        ("r2r val_seen", 1021, Some(340), 56),
        ("r2r val_unseen", 2349, Some(783), 11),
        ("r2r test", 4173, Some(1391), 18),
        ("reverie train", 10290, None, 0),
        ("reverie val_seen", 1384, None, 0),
        ("reverie val_unseen", 3433, None, 0),
        ("reverie test", 6144, None, 0),
    ];
    for (key, instr, paths, scans) in facts {
        let (i, p, sc) = got[key];
        assert_eq!(i, instr, "{key}");
        if let Some(pp) = paths {
            assert_eq!(p, pp, "{key}");
            assert_eq!(sc, scans, "{key}");
        }
    }
}

#[test]
fn shortest_scores_100_on_r2r_and_reverie_val() {
    let Some(data) = real_data() else { return };
    for dataset in ["r2r", "reverie"] {
        for split in ["val_seen", "val_unseen"] {
            let m = json(&ok(&[
                "baseline",
                "--agent",
                "shortest",
                "--data-dir",
                s(&data),
                "--dataset",
                dataset,
                "--split",
                split,
                "--json",
            ]));
            assert_eq!(m["sr"], 100.0, "{dataset} {split}");
            assert_eq!(m["spl"], 100.0, "{dataset} {split}");
            assert_eq!(m["ne"], 0.0, "{dataset} {split}");
            if dataset == "reverie" {
                assert_eq!(m["rgs"], 100.0);
                assert_eq!(m["rgspl"], 100.0);
            }
        }
    }
}

#[test]
fn random_lands_near_the_papers_random_row() {
    let Some(data) = real_data() else { return };
    // Paper, Table 1, R2R val_unseen Random: SR 16, TL 9.77, NE 9.23.
    let m = json(&ok(&[
        "baseline",
        "--agent",
        "random",
        "--data-dir",
        s(&data),
        "--split",
        "val_unseen",
        "--json",
    ]));
    let (sr, tl, ne) = (
        m["sr"].as_f64().unwrap(),
        m["tl"].as_f64().unwrap(),
        m["ne"].as_f64().unwrap(),
    );
    assert!((13.0..19.0).contains(&sr), "SR {sr}");
    assert!((9.0..10.6).contains(&tl), "TL {tl}");
    assert!((8.7..9.8).contains(&ne), "NE {ne}");
}

/// Every metric of `meta-explore score` agrees with an independent networkx implementation of
/// the R2R evaluation (scripts/reference/r2r_eval.py) to 1e-3 on every episode.
#[test]
fn scores_agree_with_the_reference_r2r_evaluation() {
    let Some(data) = real_data() else { return };
    if !python_has("networkx") {
        // CI installs networkx, so this only skips on a bare developer machine.
        eprintln!("skipped: python3 with networkx is not available");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let preds = tmp.path().join("random.json");
    let mine = tmp.path().join("mine.json");
    let theirs = tmp.path().join("theirs.json");
    ok(&[
        "baseline",
        "--agent",
        "random",
        "--data-dir",
        s(&data),
        "--split",
        "val_unseen",
        "--out",
        s(&preds),
        "--walk",
        "uniform",
        "--min-steps",
        "0",
        "--max-steps",
        "9",
    ]);
    ok(&[
        "score",
        "--data-dir",
        s(&data),
        "--split",
        "val_unseen",
        "--predictions",
        s(&preds),
        "--per-episode",
        s(&mine),
    ]);
    let o = std::process::Command::new("python3")
        .args([
            "scripts/reference/r2r_eval.py",
            s(&data),
            "val_unseen",
            s(&preds),
            s(&theirs),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mine = json(&std::fs::read_to_string(&mine).unwrap());
    let theirs = json(&std::fs::read_to_string(&theirs).unwrap());
    let mine = mine.as_array().unwrap();
    assert_eq!(mine.len(), 2349);
    let mut successes = 0;
    for e in mine {
        let r = &theirs[e["instr_id"].as_str().unwrap()];
        for k in [
            "trajectory_length",
            "nav_error",
            "oracle_error",
            "spl",
            "ndtw",
            "sdtw",
            "cls",
        ] {
            let (a, b) = (e[k].as_f64().unwrap(), r[k].as_f64().unwrap());
            assert!((a - b).abs() < 1e-3, "{} {k}: {a} vs {b}", e["instr_id"]);
        }
        assert_eq!(e["success"], r["success"]);
        assert_eq!(e["oracle_success"], r["oracle_success"]);
        successes += e["success"].as_bool().unwrap() as usize;
    }
    assert!(
        successes > 50,
        "the comparison should cover successes too: {successes}"
    );
}

#[test]
fn fetch_script_copies_a_local_copy() {
    let Some(data) = real_data() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("data");
    let o = std::process::Command::new("bash")
        .args([
            "scripts/fetch_data.sh",
            s(&out),
            "--from",
            s(&data),
            "--only",
            "connectivity,r2r,matterport",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r = json(&ok(&["data", "check", "--data-dir", s(&out), "--json"]));
    assert_eq!(r["scans"], 90);
    assert_eq!(r["splits"].as_array().unwrap().len(), 4);
}
