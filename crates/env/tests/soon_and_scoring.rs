//! SOON loading (both on-disk forms of `bboxes`) and episode scoring on a hand-built graph,
//! with every expected number computed by hand.

use me_env::datasets::load_soon;
use me_env::episode::{Dataset, Episode, SuccessRule, Target};
use me_env::fixtures::line_graph;
use me_env::score::{score_episode, score_split, Prediction};
use me_env::World;
use serde_json::json;
use std::sync::Arc;

/// The line n0 - n1 - n2 - n3 - n4 (2 m edges, north) with the 3 m spur n1 - n5 (east).
fn world() -> World {
    let mut w = World::default();
    w.graphs.insert("line".into(), Arc::new(line_graph()));
    w
}

fn angle(h: f64, e: f64) -> serde_json::Value {
    json!({"heading": h, "elevation": e})
}

/// A box around heading `c` spanning [c - 0.15, c + 0.15] and elevation [-0.2, 0.2].
fn soon_box(c: f64) -> serde_json::Value {
    json!({
        "center": angle(c, 0.0),
        "left_top": angle(c - 0.15, 0.2),
        "right_top": angle(c + 0.15, 0.2),
        "left_bottom": angle(c - 0.15, -0.2),
        "right_bottom": angle(c + 0.15, -0.2),
    })
}

fn pred(id: &str, vps: &[&str], obj: Option<(f64, f64)>) -> Prediction {
    Prediction {
        instr_id: id.into(),
        trajectory: vps.iter().map(|v| (v.to_string(), 0.0, 0.0)).collect(),
        pred_obj_id: None,
        obj_heading: obj.map(|o| o.0),
        obj_elevation: obj.map(|o| o.1),
    }
}

fn write(dir: &tempfile::TempDir, name: &str, v: serde_json::Value) -> std::path::PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    p
}

#[test]
fn soon_keyed_and_list_forms_load_the_same_goals() {
    let dir = tempfile::tempdir().unwrap();
    let path = vec!["n0", "n1", "n2", "n3", "n4"];
    let keyed = write(
        &dir,
        "keyed.json",
        json!([{
            "path_id": 7, "scan": "line", "path": path, "heading": 0.0,
            "instructions": [{"full": "find the lamp"}, "the lamp by the wall"],
            "bboxes": {"n4": {"target": soon_box(0.5)}, "n3": {"target": soon_box(1.0)}},
        }]),
    );
    let list = write(
        &dir,
        "list.json",
        json!([{
            "path_id": "7", "scan": "line", "path": path,
            "instructions": ["find the lamp"],
            "bboxes": [{"image_id": "n3", "target": soon_box(1.0)},
                       {"image_id": "n4", "target": soon_box(0.5)}],
        }]),
    );
    let a = load_soon(&keyed).unwrap();
    let b = load_soon(&list).unwrap();
    assert_eq!(a.len(), 2);
    assert_eq!(b.len(), 1);
    assert_eq!(a[0].instr_id, "7_0");
    assert_eq!(a[1].instr_id, "7_1");
    assert_eq!(a[0].instruction, "find the lamp");
    assert_eq!(a[1].instruction, "the lamp by the wall");
    assert_eq!(a[0].dataset, Dataset::Soon);
    assert_eq!(a[0].goals, vec!["n3".to_string(), "n4".to_string()]);
    assert_eq!(a[0].goals, b[0].goals);
    assert_eq!(a[0].rule, SuccessRule::Soon);
    assert!(matches!(&a[0].target, Target::SoonBoxes(m) if m.len() == 2));

    // A list entry without image_id names the file, record and field.
    let bad = write(
        &dir,
        "bad.json",
        json!([{"path_id": 9, "scan": "line", "path": path, "instructions": ["x"],
                "bboxes": [{"target": soon_box(0.0)}]}]),
    );
    let msg = load_soon(&bad).unwrap_err().to_string();
    assert!(
        msg.contains("bad.json") && msg.contains('9') && msg.contains("bboxes"),
        "{msg}"
    );
}

#[test]
fn soon_found_success_needs_the_object_inside_the_box_at_the_stop() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(
        &dir,
        "soon.json",
        json!([{
            "path_id": 1, "scan": "line", "path": ["n0", "n1", "n2", "n3", "n4"],
            "instructions": ["find the lamp"],
            // The box at n4 straddles heading 0 (from -0.1 to 0.2 rad).
            "bboxes": {"n4": {"target": soon_box(0.05)}},
        }]),
    );
    let w = world();
    let ep = &load_soon(&file).unwrap()[0];
    let wrapped = 2.0 * std::f64::consts::PI - 0.05; // -0.05 rad: inside across the wrap
    let full = ["n0", "n1", "n2", "n3", "n4"];
    let s = score_episode(&w, ep, &pred("1_0", &full, Some((wrapped, 0.1)))).unwrap();
    assert!(s.success && s.fsr == Some(true));
    assert!((s.fspl.unwrap() - 1.0).abs() < 1e-12);
    // Right place, object outside the box (elevation too high, heading too far).
    for obj in [(0.05, 0.3), (0.5, 0.0)] {
        let s = score_episode(&w, ep, &pred("1_0", &full, Some(obj))).unwrap();
        assert!(s.success && s.fsr == Some(false) && s.fspl == Some(0.0));
    }
    // Within 3 m of the goal but at n3, which has no box: navigation success, no find.
    let s = score_episode(&w, ep, &pred("1_0", &full[..4], Some((0.05, 0.0)))).unwrap();
    assert!(s.success && s.fsr == Some(false));
    // No object predicted at all.
    let s = score_episode(&w, ep, &pred("1_0", &full, None)).unwrap();
    assert_eq!(s.fsr, Some(false));
}

fn r2r_episode() -> Episode {
    Episode {
        instr_id: "5_0".into(),
        dataset: Dataset::R2r,
        scan: "line".into(),
        path_id: "5".into(),
        path: ["n0", "n1", "n2", "n3", "n4"].map(String::from).to_vec(),
        heading: 0.0,
        instruction: "walk north".into(),
        goals: vec!["n4".into()],
        target: Target::None,
        rule: SuccessRule::Radius,
        distance: None,
    }
}

#[test]
fn r2r_scores_by_hand() {
    let w = world();
    let ep = r2r_episode();
    // Stops 2 m short: success; TL 6, shortest 8 -> SPL = 8 / max(8, 6) = 1.
    let s = score_episode(&w, &ep, &pred("5_0", &["n0", "n1", "n2", "n3"], None)).unwrap();
    assert!((s.trajectory_length - 6.0).abs() < 1e-12);
    assert!((s.nav_error - 2.0).abs() < 1e-12);
    assert!(s.success && s.oracle_success);
    assert!((s.spl - 1.0).abs() < 1e-12);
    assert_eq!(s.steps, 3);
    // Into the spur and back, then to the goal: TL = 2 + 3 + 3 + 6 = 14 -> SPL = 8 / 14.
    let detour = ["n0", "n1", "n5", "n1", "n2", "n3", "n4"];
    let s = score_episode(&w, &ep, &pred("5_0", &detour, None)).unwrap();
    assert!((s.trajectory_length - 14.0).abs() < 1e-12);
    assert!((s.spl - 8.0 / 14.0).abs() < 1e-12);
    // nDTW: only n5 is off the reference, at 3 m from n1 -> DTW = 3,
    // nDTW = exp(-3 / (5 * 3)).
    assert!(
        (s.ndtw - (-3.0f64 / 15.0).exp()).abs() < 1e-12,
        "{}",
        s.ndtw
    );
    assert!((s.sdtw - s.ndtw).abs() < 1e-12);
    // Into the spur and stop: NE = 3 + 6 = 9; oracle = 6 (from n1): both fail.
    let s = score_episode(&w, &ep, &pred("5_0", &["n0", "n1", "n5"], None)).unwrap();
    assert!((s.nav_error - 9.0).abs() < 1e-12 && (s.oracle_error - 6.0).abs() < 1e-12);
    assert!(!s.success && !s.oracle_success && s.spl == 0.0 && s.sdtw == 0.0);
    // Turning in place (repeated viewpoint) is not a step.
    let s = score_episode(&w, &ep, &pred("5_0", &["n0", "n0", "n1"], None)).unwrap();
    assert_eq!(s.steps, 1);
}

#[test]
fn a_jump_that_is_not_an_edge_names_the_instruction_and_step() {
    let w = world();
    let ep = r2r_episode();
    let msg = score_episode(&w, &ep, &pred("5_0", &["n0", "n1", "n3"], None))
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("5_0") && msg.contains("step 2") && msg.contains("n1 -> n3"),
        "{msg}"
    );
    let msg = score_episode(&w, &ep, &pred("5_0", &["n1", "n2"], None))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("step 0"), "{msg}");
    let msg = score_episode(&w, &ep, &pred("5_0", &["n0", "zz"], None))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("zz") && msg.contains("step 1"), "{msg}");
}

#[test]
fn split_summary_is_the_mean_in_percent() {
    let w = world();
    let mut eps = vec![r2r_episode(), r2r_episode()];
    eps[1].instr_id = "5_1".into();
    let preds = vec![
        pred("5_0", &["n0", "n1", "n2", "n3", "n4"], None),
        pred("5_1", &["n0", "n1", "n5"], None),
    ];
    let (summary, per) = score_split(&w, &eps, &preds, std::path::Path::new("p.json")).unwrap();
    assert_eq!(per.len(), 2);
    assert_eq!(summary.episodes, 2);
    assert!((summary.sr - 50.0).abs() < 1e-9);
    assert!((summary.spl - 50.0).abs() < 1e-9);
    assert!((summary.tl - (8.0 + 5.0) / 2.0).abs() < 1e-9);
    assert!((summary.ne - (0.0 + 9.0) / 2.0).abs() < 1e-9);
}

/// SOON's goal is the stop viewpoint when it carries a box, else the reference path's end
/// (official `eval.py`): a stop 2 m from a boxed viewpoint fails when it is 6 m from the end,
/// and SPL's shortest length runs to the boxed viewpoint the agent stopped at.
#[test]
fn soon_success_follows_the_official_goal_rule() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(
        &dir,
        "soon.json",
        json!([{
            "path_id": "2-1", "scan": "line", "path": ["n0", "n1", "n2", "n3", "n4"],
            "instructions": [{"full": "find the lamp", "attr": "a lamp", "relation": "",
                              "region": "", "nb_region": ""}],
            "bboxes": [{"image_id": "n2", "target": soon_box(0.5), "pseudo_label": null},
                       {"image_id": "n4", "target": soon_box(0.5)}],
        }]),
    );
    let w = world();
    let ep = &load_soon(&file).unwrap()[0];
    assert_eq!(ep.instr_id, "2-1_0");
    // At n1: no box there, so the goal is n4, 6 m away (the nearest box, n2, is 2 m away).
    let s = score_episode(&w, ep, &pred("2-1_0", &["n0", "n1"], None)).unwrap();
    assert!((s.nav_error - 6.0).abs() < 1e-12 && !s.success);
    assert!((s.oracle_error - 6.0).abs() < 1e-12 && !s.oracle_success);
    // At n2 by the spur: TL = 2 + 3 + 3 + 2 = 10, shortest to n2 = 4 -> SPL = FSPL = 0.4.
    let via = ["n0", "n1", "n5", "n1", "n2"];
    let s = score_episode(&w, ep, &pred("2-1_0", &via, Some((0.5, 0.0)))).unwrap();
    assert!(s.success && s.nav_error == 0.0 && s.fsr == Some(true));
    assert!((s.spl - 0.4).abs() < 1e-12 && (s.fspl.unwrap() - 0.4).abs() < 1e-12);
    // Through the boxed n2 into the spur: the goal is the path's end n4; the oracle (DUET's)
    // measures from the visited node nearest n4, n2, to it: 4 m, no oracle success.
    let past = ["n0", "n1", "n2", "n1", "n5"];
    let s = score_episode(&w, ep, &pred("2-1_0", &past, None)).unwrap();
    assert!((s.nav_error - 9.0).abs() < 1e-12 && !s.success);
    assert!((s.oracle_error - 4.0).abs() < 1e-12 && !s.oracle_success);
    // On the box's edge is outside, as with the official Polygon.contains.
    let s = score_episode(&w, ep, &pred("2-1_0", &via, Some((0.65, 0.0)))).unwrap();
    assert_eq!(s.fsr, Some(false));
}

/// DUET's JSON Lines form loads like the array, and a bad line is named.
#[test]
fn soon_json_lines_load_and_name_the_bad_line() {
    let dir = tempfile::tempdir().unwrap();
    let rec = |id: &str| {
        json!({"path_id": id, "scan": "line", "path": ["n0", "n1"],
               "instructions": [{"full": "find the lamp"}],
               "bboxes": [{"image_id": "n1", "target": soon_box(0.5)}]})
        .to_string()
    };
    let p = dir.path().join("SOON_train.jsonl");
    std::fs::write(&p, format!("{}\n\n{}\n", rec("1-1"), rec("2-1"))).unwrap();
    let eps = load_soon(&p).unwrap();
    assert_eq!(eps.len(), 2);
    assert_eq!(eps[1].instr_id, "2-1_0");
    std::fs::write(
        &p,
        format!("{}\n{{\"path_id\": \"3-1\", \"scan\": 4}}\n", rec("1-1")),
    )
    .unwrap();
    let msg = load_soon(&p).unwrap_err().to_string();
    assert!(
        msg.contains("line 2") && msg.contains("3-1") && msg.contains("scan"),
        "{msg}"
    );
}
