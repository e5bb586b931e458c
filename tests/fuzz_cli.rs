//! The binary on mutated user files (issue 17): for every kind of file a command reads,
//! mutants that the loader itself refuses make the command exit 2 with a message that names
//! the file, never a panic. The in-process loader picks the mutants, so a case never starts
//! a real run; `METAEXPLORE_FUZZ_ITERS / 100` cases per kind (default 3).

mod common;
mod fuzz;
use common::*;
use fuzz::{base_seed, iters, mutate_bytes, mutate_json, mutate_safetensors, mutate_toml, Rng};
use me_env::categories::CategoryMap;
use me_env::datasets::{load_r2r, load_reverie, load_soon};
use me_env::objects::{load_bbox_file, load_objpos, Annotations};
use me_env::{Dataset, NavGraph};
use serde_json::{json, Value};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

type Mutator = fn(&[u8], &mut Rng) -> Vec<u8>;

fn cases() -> u64 {
    (iters() / 100).max(1)
}

/// Mutates `file` until `cases()` mutants are ones `rejects` refuses (a panic counts as a
/// refusal), runs the binary with `args` on each and checks that it agrees cleanly. The
/// file is restored afterwards; a failing input is kept under `CARGO_TARGET_TMPDIR`.
fn cli_rejects(file: &Path, mutate: Mutator, rejects: impl Fn(&Path) -> bool, args: &[&str]) {
    let valid = std::fs::read(file).unwrap();
    let name = file.file_name().unwrap().to_str().unwrap();
    let (start, mut done) = (base_seed(), 0);
    for seed in start..start + 200 * cases() {
        let input = mutate(&valid, &mut Rng::new(seed));
        std::fs::write(file, &input).unwrap();
        if !catch_unwind(AssertUnwindSafe(|| rejects(file))).unwrap_or(true) {
            continue;
        }
        let o = run(args);
        let err = stderr(&o);
        let problem = if o.status.code() != Some(2) {
            Some(format!("exit code {:?}", o.status.code()))
        } else if err.contains("panicked") {
            Some("a panic".into())
        } else if !err.contains(name) {
            Some("a message that does not name the file".into())
        } else {
            None
        };
        if let Some(p) = problem {
            let saved = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("cli-{seed}-{name}"));
            std::fs::write(&saved, &input).unwrap();
            panic!(
                "{args:?} on mutant {seed} of {name} ({}; replay with \
                 METAEXPLORE_FUZZ_SEED={seed}): {p}; stderr: {err}",
                saved.display()
            );
        }
        done += 1;
        if done == cases() {
            break;
        }
    }
    std::fs::write(file, &valid).unwrap();
    assert_eq!(done, cases(), "{name}: too few mutants were refused");
}

fn read(p: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

/// REVERIE and SOON val_seen files made from R2R's, with targets that exist.
fn add_reverie_and_soon(dir: &Path) {
    let a = json!({"heading": 0.1, "elevation": -0.2});
    let soon_box = json!({"center": a, "left_top": a, "right_top": a, "left_bottom": a,
                          "right_bottom": a});
    let (mut reverie, mut soon) = (vec![], vec![]);
    for r in read(&dir.join("r2r/R2R_val_seen.json")).as_array().unwrap() {
        let (scan, path) = (r["scan"].as_str().unwrap(), &r["path"]);
        let last = path.as_array().unwrap().last().unwrap().as_str().unwrap();
        let bbox = dir.join(format!("reverie/BBox/{scan}_{last}.json"));
        let obj = bbox.exists().then(|| {
            read(&bbox)[last]
                .as_object()
                .unwrap()
                .keys()
                .next()
                .cloned()
        });
        let (id, heading, instr) = (&r["path_id"], &r["heading"], &r["instructions"]);
        reverie.push(
            json!({"id": id.to_string(), "scan": scan, "path_id": id, "path": path,
                            "objId": obj.flatten(), "instructions": instr, "heading": heading}),
        );
        soon.push(
            json!({"path_id": id, "scan": scan, "path": path, "instructions": instr,
                         "heading": heading, "bboxes": {last: {"target": soon_box}}}),
        );
    }
    for (f, v) in [
        ("reverie/REVERIE_val_seen.json", reverie),
        ("soon/SOON_val_seen.json", soon),
    ] {
        std::fs::create_dir_all(dir.join(f).parent().unwrap()).unwrap();
        std::fs::write(dir.join(f), serde_json::to_vec(&v).unwrap()).unwrap();
    }
}

#[test]
fn data_files_refused_by_data_check() {
    let tmp = synth_dir();
    let dir = tmp.path();
    add_reverie_and_soon(dir);
    let args = ["data", "check", "--data-dir", s(dir)];
    ok(&args);
    let first = |sub: &str, min_len: u64| -> PathBuf {
        let mut files: Vec<_> = std::fs::read_dir(dir.join(sub))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| std::fs::metadata(p).unwrap().len() > min_len)
            .collect();
        files.sort();
        files.remove(0)
    };
    let conn = first("connectivity", 1000);
    let scan = conn
        .file_name()
        .unwrap()
        .to_str()
        .unwrap()
        .replace("_connectivity.json", "");
    cli_rejects(
        &conn,
        mutate_json,
        |p| NavGraph::load(p, &scan).is_err(),
        &args,
    );
    let r2r = dir.join("r2r/R2R_val_seen.json");
    cli_rejects(
        &r2r,
        mutate_json,
        |p| load_r2r(p, "val_seen").is_err(),
        &args,
    );
    let reverie = dir.join("reverie/REVERIE_val_seen.json");
    let ann = Annotations::default();
    cli_rejects(
        &reverie,
        mutate_json,
        |p| load_reverie(p, &ann).is_err(),
        &args,
    );
    let soon = dir.join("soon/SOON_val_seen.json");
    cli_rejects(&soon, mutate_json, |p| load_soon(p).is_err(), &args);
    let cats = CategoryMap::default();
    let bbox = first("reverie/BBox", 100);
    cli_rejects(
        &bbox,
        mutate_json,
        |p| load_bbox_file(p, &cats).is_err(),
        &args,
    );
    let objpos = dir.join("reverie/objpos.json");
    cli_rejects(&objpos, mutate_json, |p| load_objpos(p).is_err(), &args);
    let mapping = dir.join("matterport/category_mapping.tsv");
    cli_rejects(
        &mapping,
        mutate_bytes,
        |p| CategoryMap::load(p).is_err(),
        &args,
    );
}

#[test]
fn predictions_refused_by_score() {
    let tmp = synth_dir();
    let dir = tmp.path();
    let p = dir.join("preds.json");
    let split = ["--data-dir", s(dir), "--split", "val_unseen"];
    ok(&[
        &["baseline", "--agent", "shortest", "--out", s(&p)][..],
        &split,
    ]
    .concat());
    let loaded = me_env::source::Loaded::open(Some(dir), &Default::default(), false).unwrap();
    let eps = loaded.episodes(Dataset::R2r, "val_unseen").unwrap();
    let refused = |f: &Path| {
        me_env::score::load_predictions(f)
            .and_then(|preds| me_env::score::score_split(&loaded.world, &eps, &preds, f))
            .is_err()
    };
    let args = [&["score", "--predictions", s(&p)][..], &split].concat();
    cli_rejects(&p, mutate_json, refused, &args);
}

/// The tiny run config of tests/common (`tiny_config`), with `extra` appended to `[data]`.
fn tiny_config(path: &Path, extra: &str) {
    let tok = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/synth_tokenizer.json");
    let text = format!(
        "seed = 5\n[data]\nworld = \"synth\"\n{extra}\n{TINY_WORLD}[model]\n\
         size = \"small\"\ntokenizer = {:?}\ncross_layers = 1\npano_layers = 1\n[train]\n\
         iters = 4\nbatch_size = 2\nmax_steps = 6\ncheckpoint_every = 2\neval_batch = 4\n\
         select_split = \"val_seen\"\n",
        tok.display().to_string()
    );
    std::fs::write(path, text).unwrap();
}

#[test]
fn run_files_refused_by_train_eval_and_export() {
    use me_train::checkpoint::RunDir;
    use me_train::config::RunConfig;
    let dev = me_model::DeviceKind::Ndarray.device(false);
    let tmp = tempfile::tempdir().unwrap();
    let t = |name: &str| tmp.path().join(name);
    let (cfg, run_dir, never) = (t("tiny.toml"), t("run"), t("never"));
    tiny_config(&cfg, "");
    let c = s(&cfg);
    ok(&["train", "--config", c, "--out", s(&run_dir), "--iters", "1"]);
    let bpk = run_dir.join("iter-000001.bpk");
    let export = t("w.safetensors");
    ok(&["export", "--checkpoint", s(&bpk), "--out", s(&export)]);
    let run = RunDir {
        root: run_dir.clone(),
    };
    let arch = run.agent_config().unwrap();
    let refused = |f: &Path| me_train::loading::load_any(&mut arch.init(&dev), &arch, f).is_err();

    cli_rejects(
        &cfg,
        mutate_toml,
        |p| RunConfig::load(p).is_err(),
        &["train", "--config", c, "--out", s(&never)],
    );
    assert!(!never.exists(), "a refused config leaves no run folder");
    let eval = |ck: &Path| {
        [
            "eval",
            "--config",
            c,
            "--split",
            "val_seen",
            "--out",
            s(&never),
            "--checkpoint",
            s(ck),
        ]
        .map(String::from)
    };
    let export_refused = |f: &Path| !me_model::io::has_language(f).unwrap_or(false) || refused(f);
    cli_rejects(
        &export,
        mutate_safetensors,
        export_refused,
        &eval(&export).each_ref().map(String::as_str),
    );
    let copy = t("c.bpk");
    std::fs::copy(&bpk, &copy).unwrap();
    cli_rejects(
        &copy,
        mutate_bytes,
        refused,
        &eval(&copy).each_ref().map(String::as_str),
    );
    assert!(
        !never.exists(),
        "a refused checkpoint leaves no eval output"
    );

    // agent.json gives `export` the architecture of the run's checkpoints.
    let agent_refused = |_: &Path| {
        run.agent_config()
            .and_then(|a| Ok(me_model::io::load_checkpoint(&mut a.init(&dev), &bpk)?))
            .is_err()
    };
    let out = t("x.safetensors");
    let args = ["export", "--checkpoint", s(&bpk), "--out", s(&out)];
    cli_rejects(
        &run_dir.join("agent.json"),
        mutate_json,
        agent_refused,
        &args,
    );

    // A `features = "file"` config's feature file.
    let features = t("f.safetensors");
    let rows: Vec<f32> = (0..36 * 4).map(|i| i as f32).collect();
    me_env::features::write_feature_file(&features, &[("s_a".into(), rows)]).unwrap();
    let fcfg = t("file.toml");
    tiny_config(
        &fcfg,
        &format!("features = \"file\"\nfeature_file = {:?}", s(&features)),
    );
    let args = ["train", "--config", s(&fcfg), "--out", s(&never)];
    let refused = |p: &Path| me_env::features::FeatureFile::open(p).is_err();
    cli_rejects(&features, mutate_safetensors, refused, &args);
    assert!(!never.exists());
}
