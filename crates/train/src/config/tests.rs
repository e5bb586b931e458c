//! The config's parsing and validation: defaults, overrides, unknown keys and bad values.

use super::*;
use me_env::Dataset;

fn parse(text: &str) -> Result<RunConfig, ConfigError> {
    RunConfig::from_toml(text, Path::new("configs/x.toml"))
}

#[test]
fn defaults_and_overrides() {
    let c = parse("seed = 3\n[train]\nlr = 5e-5\nexploit = \"homing\"\n[sos]\neta = 16\n").unwrap();
    assert_eq!(c.seed, 3);
    assert_eq!(c.train.lr, 5e-5);
    assert_eq!(c.train.exploit, ExploitPolicy::Homing);
    assert_eq!(c.sos.eta, 16);
    assert_eq!(c.train.batch_size, TrainConfig::default().batch_size);
    assert_eq!(parse("").unwrap(), RunConfig::default());
    let c = parse("[train]\nstudent_from = 7\n[train.student_loss]\nil = 0.0\n").unwrap();
    assert_eq!(c.train.student_from, 7);
    let sl = c.train.student_loss.unwrap();
    assert_eq!((sl.il, sl.mode), (0.0, LossWeights::default().mode));
    let e = parse("[train.student_loss]\nill = 0.0\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("ill"), "{e}");
    let c = parse("[train.loss]\nil_stop = 3.0\n").unwrap();
    assert_eq!((c.train.loss.il_stop, c.train.loss.il), (3.0, 1.0));
    for (text, key) in [
        ("[train.loss]\nil_stop = -1.0\n", "train.loss.il_stop"),
        ("[train.loss]\nmode = nan\n", "train.loss.mode"),
        ("[train.student_loss]\nil = -0.5\n", "train.student_loss.il"),
        ("[train]\nexplore_gate = nan\n", "train.explore_gate"),
        ("[train]\nexplore_gate = 1.5\n", "train.explore_gate"),
        ("[train.loss]\ndistill = -1.0\n", "train.loss.distill"),
        (
            "[train]\ndistill_from = [\"t.safetensors\"]\nstudent_weight = 0.0\n",
            "train.distill_from",
        ),
        (
            "[train]\ndistill_from = [\"t.safetensors\"]\na2c_iters = 10\n",
            "train.distill_from",
        ),
        (
            "[train]\ndistill_from = [\"t.safetensors\"]\niters = 10\nstudent_from = 10\n",
            "train.distill_from",
        ),
    ] {
        let e = parse(text).unwrap_err().to_string();
        assert!(e.contains(key), "{text}: {e}");
    }
}

/// Every `.toml` the repository ships under `configs/` and `checkpoints/{published,
/// experiments}/` (run configs, exports', stage configs) parses and validates: a renamed or
/// misspelt key in one of them would otherwise surface only when a user runs it.
#[test]
fn every_shipped_config_loads() {
    fn tomls(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        for e in entries {
            let p = e.unwrap().path();
            if p.is_dir() {
                tomls(&p, out);
            } else if p.extension().is_some_and(|x| x == "toml") {
                out.push(p);
            }
        }
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut files = Vec::new();
    for dir in [
        "configs",
        "checkpoints/published",
        "checkpoints/experiments",
    ] {
        tomls(&root.join(dir), &mut files);
    }
    for f in &files {
        RunConfig::load(f).unwrap_or_else(|e| panic!("{e}"));
    }
    assert!(files.len() > 50, "only {} configs found", files.len());
}

#[test]
fn unknown_keys_and_wrong_types_name_the_file_and_key() {
    let e = parse("[train]\nlrr = 1e-4\n").unwrap_err().to_string();
    assert!(e.contains("configs/x.toml") && e.contains("lrr"), "{e}");
    let e = parse("[sos]\nboxes = \"lidar\"\n").unwrap_err().to_string();
    assert!(e.contains("lidar") || e.contains("boxes"), "{e}");
    // Issue 16's keys: a score that is not one, and combinations that mean nothing.
    let e = parse("[sos]\nscore = \"vqa\"\n").unwrap_err().to_string();
    assert!(e.contains("vqa") || e.contains("score"), "{e}");
    let e = parse("[sos]\nocclusion = true\n").unwrap_err().to_string();
    assert!(e.contains("sos.occlusion"), "{e}");
    let e = parse("[sos]\nlearned_margin = 0.1\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("sos.learned_model"), "{e}");
    let e = parse("[train]\nexploit = \"learned\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("sos.learned_model"), "{e}");
    let ok =
        "[sos]\nboxes = \"objpos\"\nocclusion = true\nroom_objects = true\nscore = \"ordered\"\n";
    assert!(parse(ok).is_ok());
    let e = parse("[train]\nbatch_size = \"eight\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("batch_size"), "{e}");
    let e = parse("[model]\nsize = \"minilm\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("model.pretrained"), "{e}");
    let e = parse("[data]\nsynth = { seeds = 3 }\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("seeds"), "{e}");
}

#[test]
fn enum_keys_name_the_key_and_the_allowed_values() {
    for (section, key, allowed) in [
        ("data", "world", "dir"),
        ("data", "dataset", "reverie"),
        ("data", "features", "objpos_named"),
        ("model", "size", "minilm"),
    ] {
        let e = parse(&format!("[{section}]\n{key} = \"bogus\"\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(key) && e.contains("bogus") && e.contains(allowed),
            "{key}: {e}"
        );
    }
    let c = parse("[data]\nworld = \"dir\"\ndataset = \"soon\"\nfeatures = \"objpos\"\n").unwrap();
    assert_eq!(c.data.world, WorldKind::Dir);
    assert_eq!(c.data.dataset, Dataset::Soon);
    assert!(c.data.features.dense() && !c.data.features.named());
    let e = parse("[data]\nfeatures = \"objects_named\"\n")
        .unwrap_err()
        .to_string();
    assert!(e.contains("needs model.size"), "{e}");
}

#[test]
fn tuned_language_layers_need_a_frozen_encoder_and_a_usable_rate() {
    for (bad, key) in [
        ("[model]\ntune_language_layers = 1", "model.freeze_language"),
        (
            "[train]\nlanguage_lr_scale = -0.1",
            "train.language_lr_scale",
        ),
        (
            "[train]\nlanguage_lr_scale = nan",
            "train.language_lr_scale",
        ),
    ] {
        let e = parse(bad).unwrap_err().to_string();
        assert!(e.contains(key), "{bad}: {e}");
    }
    let ok = parse("[model]\nfreeze_language = true\ntune_language_layers = 1\n[train]\nlanguage_lr_scale = 0.1")
        .unwrap();
    assert_eq!(
        (ok.model.tune_language_layers, ok.train.language_lr_scale),
        (1, 0.1)
    );
}

#[test]
fn sizes_no_model_can_be_built_with_are_refused_by_key() {
    // Found by tests/fuzz_loaders.rs: each of these validated, then panicked or hung in
    // the agent's `init`.
    for (bad, key) in [
        ("[model]\ndropout = 1.5", "model.dropout"),
        ("[model]\ndropout = -1.0", "model.dropout"),
        ("[model]\nlang_layers = 1000000000", "model.lang_layers"),
        ("[model]\ncross_layers = 1000000000", "model.cross_layers"),
        ("[model]\nlocal_layers = 1000000000", "model.local_layers"),
        ("[model]\nlocal_map_weight = 1.0", "model.local_map_weight"),
        ("[model]\nhidden = 1048576\nheads = 4", "model.hidden"),
        ("[model]\nmax_words = 0", "model.max_words"),
        (
            "[train]\nmax_steps = 18446744073709551615",
            "train.max_steps",
        ),
    ] {
        let e = parse(bad).unwrap_err().to_string();
        assert!(e.contains(key), "{bad}: {e}");
    }
}

#[test]
fn map_width_and_heads_come_together() {
    let ok = parse("[model]\nmap_hidden = 128\nmap_heads = 4\n").unwrap();
    assert_eq!((ok.model.map_hidden, ok.model.map_heads), (128, 4));
    for bad in [
        "map_hidden = 128",
        "map_heads = 4",
        "map_hidden = 130\nmap_heads = 4",
    ] {
        let e = parse(&format!("[model]\n{bad}\n")).unwrap_err().to_string();
        assert!(e.contains("model.map_hidden"), "{bad}: {e}");
    }
}
