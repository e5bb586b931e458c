//! Property tests of the loaders of user files (issue 17): mutations of small valid
//! connectivity, episode, predictions, BBox, objpos, category-mapping and TOML config files
//! never panic, and every error names the file. `METAEXPLORE_FUZZ_ITERS` bounds the cases.

mod fuzz;
use fuzz::{fuzz, mutate_bytes, mutate_json, mutate_toml};
use me_env::categories::CategoryMap;
use me_env::datasets::{load_r2r, load_reverie, load_soon};
use me_env::episode::{Dataset, Episode, SoonBox, SuccessRule, Target};
use me_env::graph::NavGraph;
use me_env::objects::{load_bbox_file, load_objpos, Annotations};
use me_env::score::{load_predictions, score_split};
use me_env::World;
use me_model::agent::AgentConfig;
use me_model::lang::BertConfig;
use me_train::config::RunConfig;
use serde_json::{json, Value};
use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

fn bytes(v: Value) -> Vec<u8> {
    serde_json::to_vec_pretty(&v).unwrap()
}

/// Errors as text, for the file-name check.
fn text<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<T, String> {
    r.map_err(|e| e.to_string())
}

/// Four viewpoints in a row (the last excluded), each linked to its neighbours.
fn connectivity() -> Vec<u8> {
    let recs: Vec<Value> = (0..4)
        .map(|i: i64| {
            let mut pose = [0.0f64; 16];
            (pose[0], pose[5], pose[10], pose[15]) = (1.0, 1.0, 1.0, 1.0);
            (pose[3], pose[7], pose[11]) = (2.0 * i as f64, (i % 2) as f64, 1.5);
            let linked: Vec<bool> = (0..4).map(|j: i64| (i - j).abs() == 1).collect();
            json!({"image_id": format!("vp{i}"), "pose": pose, "included": i != 3,
                   "unobstructed": linked, "height": 1.5})
        })
        .collect();
    bytes(Value::Array(recs))
}

#[test]
fn connectivity_files() {
    fuzz(
        "connectivity",
        "scan1_connectivity.json",
        &[connectivity()],
        mutate_json,
        |p| {
            let g = text(NavGraph::load(p, "scan1"))?;
            // A loaded graph answers queries on every node.
            for n in 0..g.len() {
                let _ = (g.candidates(n, 0.3), g.dist(0, n));
            }
            Ok(())
        },
    );
}

fn r2r() -> Vec<u8> {
    bytes(json!([
        {"scan": "scan1", "path_id": 12, "path": ["vp0", "vp1", "vp2"], "heading": 0.5,
         "instructions": ["walk ahead", "go on"], "distance": 4.0},
        {"scan": "scan1", "path_id": "13", "path": ["vp2"], "heading": -3.1,
         "instructions": ["stop"]}
    ]))
}

#[test]
fn r2r_episode_files() {
    fuzz("r2r", "R2R_val_seen.json", &[r2r()], mutate_json, |p| {
        text(load_r2r(p, "val_seen"))?;
        text(load_r2r(p, "test")).map(drop)
    });
}

#[test]
fn reverie_episode_files() {
    let seed = bytes(json!([
        {"id": "50_3", "scan": "scan1", "path_id": 50, "path": ["vp0", "vp1"], "objId": 7,
         "instructions": ["find the cup"], "heading": 1.0},
        {"id": 51, "scan": "scan1", "path": ["vp1"], "objId": null,
         "instructions": ["a", "b"], "heading": 0.0}
    ]));
    let mut ann = Annotations::default();
    ann.insert("scan1", "vp1", vec![]);
    fuzz(
        "reverie",
        "REVERIE_val_seen.json",
        &[seed],
        mutate_json,
        |p| text(load_reverie(p, &ann)).map(drop),
    );
}

fn soon_box() -> Value {
    let a = json!({"heading": 0.1, "elevation": -0.2});
    json!({"center": a, "left_top": a, "right_top": a, "left_bottom": a, "right_bottom": a})
}

#[test]
fn soon_episode_files() {
    let seed = bytes(json!([
        {"path_id": "s1", "scan": "scan1", "path": ["vp0", "vp1"], "heading": 0.2,
         "instructions": ["plain", {"full": "the full text"}],
         "bboxes": {"vp1": {"target": soon_box()}}},
        {"path_id": 9, "scan": "scan1", "path": ["vp2"],
         "instructions": ["x"], "bboxes": [{"image_id": "vp2", "target": soon_box()}]}
    ]));
    fuzz("soon", "SOON_val_seen.json", &[seed], mutate_json, |p| {
        text(load_soon(p)).map(drop)
    });
}

/// The fixture line world (`n0 - n1 - n2 - n3 - n4`, spur `n1 - n5`) with one episode of
/// each data set's rules, for scoring loaded predictions.
fn scoring_world() -> (World, Vec<Episode>) {
    let g = me_env::fixtures::line_graph();
    let world = World {
        graphs: [("line".to_string(), Arc::new(g))].into(),
        ..Default::default()
    };
    let ep = |id: &str, dataset, target, rule| Episode {
        instr_id: id.into(),
        dataset,
        scan: "line".into(),
        path_id: id.into(),
        path: ["n0", "n1", "n2", "n3"].map(String::from).to_vec(),
        heading: 0.0,
        instruction: "walk".into(),
        goals: vec!["n3".into()],
        target,
        rule,
        distance: Some(6.0),
    };
    let b = SoonBox {
        center: [0.0, 0.0],
        left_top: [-0.3, 0.3],
        right_top: [0.3, 0.3],
        left_bottom: [-0.3, -0.3],
        right_bottom: [0.3, -0.3],
    };
    let boxes = HashMap::from([("n3".to_string(), b)]);
    let eps = vec![
        ep("1_0", Dataset::R2r, Target::None, SuccessRule::Radius),
        ep(
            "2_0",
            Dataset::Reverie,
            Target::Object("7".into()),
            SuccessRule::AtGoal,
        ),
        ep(
            "3_0",
            Dataset::Soon,
            Target::SoonBoxes(boxes),
            SuccessRule::Radius,
        ),
    ];
    (world, eps)
}

#[test]
fn prediction_files_load_and_score() {
    let step = |v: &str| json!([v, 0.5, 0.0]);
    let seed = bytes(json!([
        {"instr_id": "1_0", "trajectory": [step("n0"), step("n1"), step("n2"), step("n3")]},
        {"instr_id": "2_0", "trajectory": [step("n0"), step("n1"), step("n1"), step("n5")],
         "predObjId": 7},
        {"instr_id": "3_0", "trajectory": [step("n0"), step("n1"), step("n2")],
         "obj_heading": 0.1, "obj_elevation": 0.0}
    ]));
    let (world, eps) = scoring_world();
    fuzz("predictions", "preds.json", &[seed], mutate_json, |p| {
        let preds = text(load_predictions(p))?;
        text(score_split(&world, &eps, &preds, p)).map(drop)
    });
}

#[test]
fn bbox_files() {
    let seed = bytes(json!({"vp1": {
        "12": {"name": "bath#cabinet", "visible_pos": [3, 4],
               "bbox2d": [[10.0, 10.0, 50.0, 60.0], [0.0, 0.0, 640.0, 480.0]]},
        "13": {"name": "sofa", "visible_pos": [35], "bbox2d": [[1.0, 2.0, 3.0, 4.0]]}
    }}));
    let cats = CategoryMap::from_pairs([("bath cabinet", 7)]);
    fuzz("bbox", "scan1_vp1.json", &[seed], mutate_json, |p| {
        let (scan, vp, objects) = text(load_bbox_file(p, &cats))?;
        let mut ann = Annotations::default();
        ann.insert(&scan, &vp, objects);
        let _ = me_env::features::object_view_features(ann.objects(&scan, &vp));
        Ok(())
    });
}

#[test]
fn objpos_files() {
    let seed = bytes(
        json!({"scan1": {"12": [1.0, 2.0, 0.5], "13": [-3.0, 0.0, 1.0]},
                            "scan2": {}}),
    );
    fuzz("objpos", "objpos.json", &[seed], mutate_json, |p| {
        text(load_objpos(p)).map(drop)
    });
}

#[test]
fn category_mapping_files() {
    let seed = b"index\traw_category\tcategory\tmpcat40index\tmpcat40\n\
        1\tbath cabinet\tcabinet\t7\tcabinet\n2\tsofa\tsofa\t10\tsofa\n\
        3\tunknown thing\t\t41\tunlabeled\n"
        .to_vec();
    fuzz(
        "categories",
        "category_mapping.tsv",
        &[seed],
        mutate_bytes,
        |p| text(CategoryMap::load(p)).map(drop),
    );
}

#[test]
fn toml_run_configs() {
    // The shipped configs and the published runs' (which the bounds must keep accepting).
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dirs = [
        "configs",
        "checkpoints/published/r2r",
        "checkpoints/published/reverie",
    ];
    let mut seeds: Vec<Vec<u8>> = dirs
        .iter()
        .filter_map(|d| std::fs::read_dir(root.join(d)).ok())
        .flatten()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    seeds.push(b"seed = 5\n[data]\nworld = \"synth\"\nval_splits = [\"val_seen\"]\n[data.synth]\ntrain_houses = 3\n[model]\nsize = \"small\"\nmap_hidden = 32\nmap_heads = 2\n[train]\niters = 4\nbatch_size = 2\nexploit = \"homing\"\n[train.student_loss]\nil = 0.0\n[sos]\neta = 16\ncategories = [1, 2]\n".to_vec());
    fuzz("toml", "run.toml", &seeds, mutate_toml, |p| {
        let c = text(RunConfig::load(p))?;
        // A config that validates must give an agent `init` can build (as `Setup::open`
        // makes it for the small encoder; a violation fails the case as a panic would).
        let m = &c.model;
        let lang = BertConfig::new()
            .with_vocab_size(100)
            .with_hidden(m.hidden)
            .with_heads(m.heads)
            .with_layers(m.lang_layers)
            .with_intermediate(4 * m.hidden)
            .with_max_position(m.max_words.max(128))
            .with_dropout(m.dropout);
        let agent = AgentConfig::new(lang)
            .with_pano_layers(m.pano_layers)
            .with_cross_layers(m.cross_layers)
            .with_max_steps((c.train.max_steps + 2).max(32))
            .with_dropout(m.dropout)
            .with_map_hidden((m.map_hidden > 0).then_some(m.map_hidden))
            .with_map_heads((m.map_heads > 0).then_some(m.map_heads));
        if let Err(e) = agent.validate() {
            panic!("the config validates but its agent does not: {e}");
        }
        Ok(())
    });
}
