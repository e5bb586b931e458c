//! Back-translation end to end on a small synthetic data directory: `speaker train` learns
//! the templated instructions, `speaker write` writes an R2R file of new training paths, and
//! `train` with `data.augment` reads it; bad augmented data is refused by name.

mod common;
use common::*;
use std::collections::HashSet;
use std::path::Path;

/// A run config over the data directory `data` (3 training houses, 360 instructions), with a
/// small speaker and a tiny agent.
fn config(dir: &Path, data: &Path, extra_data: &str, extra_train: &str) -> String {
    let tok = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/synth_tokenizer.json");
    let text = format!(
        r#"seed = 3
[data]
world = "dir"
dir = "{}"
val_splits = ["val_seen"]
{extra_data}
[model]
size = "small"
tokenizer = "{}"
cross_layers = 1
pano_layers = 1
[train]
iters = 2
batch_size = 4
max_steps = 6
checkpoint_every = 2
eval_episodes = 8
eval_batch = 4
select_split = "val_seen"
{extra_train}
[speaker]
hidden = 48
heads = 2
encoder_layers = 1
decoder_layers = 2
dropout = 0.1
min_count = 1
epochs = 8
batch_size = 16
lr = 0.003
warmup_iters = 10
out = "{}"
paths = 40
min_nodes = 3
max_nodes = 6
min_distance = 2.0
"#,
        data.display(),
        tok.display(),
        dir.join("speaker").display()
    );
    let p = dir.join("run.toml");
    std::fs::write(&p, text).unwrap();
    s(&p).to_string()
}

fn records(p: &Path) -> Vec<serde_json::Value> {
    json(&std::fs::read_to_string(p).unwrap())
        .as_array()
        .unwrap()
        .clone()
}

#[test]
fn a_speaker_learns_writes_new_training_paths_and_a_run_trains_on_them() {
    let data = synth_dir();
    let dir = tempfile::tempdir().unwrap();
    let cfg = config(dir.path(), data.path(), "", "");
    let out = ok(&["speaker", "train", "--config", &cfg]);
    assert!(out.contains("val BLEU-4"), "{out}");
    let log: Vec<serde_json::Value> =
        std::fs::read_to_string(dir.path().join("speaker/metrics.jsonl"))
            .unwrap()
            .lines()
            .map(json)
            .collect();
    assert_eq!(log.len(), 8);
    let f = |l: &serde_json::Value, k: &str| l[k].as_f64().unwrap();
    // It learns: the training and validation losses fall, and the templated val_seen
    // instructions are written back with a BLEU-4 far above zero (best 40.7 at this revision;
    // a speaker that writes nothing of use scores 0).
    assert!(
        f(&log[7], "train_loss") < 0.7 * f(&log[0], "train_loss"),
        "{log:?}"
    );
    assert!(f(&log[7], "val_loss") < f(&log[0], "val_loss"), "{log:?}");
    let best = log.iter().map(|l| f(l, "val_bleu")).fold(0.0, f64::max);
    eprintln!(
        "val BLEU-4 by epoch: {:?}",
        log.iter().map(|l| f(l, "val_bleu")).collect::<Vec<_>>()
    );
    assert!(best > 30.0, "val BLEU-4 {best}");
    let speaker = dir.path().join("speaker/speaker.safetensors");

    let aug = dir.path().join("aug.json");
    let write = |to: &Path| {
        ok(&[
            "speaker",
            "write",
            "--config",
            &cfg,
            "--speaker",
            s(&speaker),
            "--out",
            s(to),
        ])
    };
    let said = write(&aug);
    assert!(said.contains("paths with instructions"), "{said}");
    let recs = records(&aug);
    assert!(recs.len() >= 30, "{} of 40 paths", recs.len());
    let train_houses: HashSet<&str> = ["synth7h000", "synth7h001", "synth7h002"].into();
    let known: HashSet<(String, String, String)> = ["train", "val_seen", "val_unseen"]
        .iter()
        .flat_map(|split| records(&data.path().join(format!("r2r/R2R_{split}.json"))))
        .map(|r| {
            let p = r["path"].as_array().unwrap();
            let end = |v: &serde_json::Value| v.as_str().unwrap().to_string();
            (
                r["scan"].as_str().unwrap().to_string(),
                end(&p[0]),
                end(p.last().unwrap()),
            )
        })
        .collect();
    let mut texts = HashSet::new();
    for r in &recs {
        assert!(train_houses.contains(r["scan"].as_str().unwrap()), "{r}");
        let p = r["path"].as_array().unwrap();
        assert!((3..=6).contains(&p.len()), "{r}");
        assert!(r["distance"].as_f64().unwrap() >= 2.0, "{r}");
        let ends = (
            r["scan"].as_str().unwrap().to_string(),
            p[0].as_str().unwrap().to_string(),
            p.last().unwrap().as_str().unwrap().to_string(),
        );
        assert!(!known.contains(&ends), "a path of a split: {r}");
        let text = r["instructions"][0].as_str().unwrap();
        assert!(!text.is_empty());
        texts.insert(text.to_string());
    }
    // Not one sentence for every path: it reads the path (5 distinct ones for 40 paths at
    // this revision, each naming rooms and objects of the synthetic templates).
    assert!(
        texts.len() >= 3,
        "the speaker writes for the path: {texts:?}"
    );
    // One seed, one file.
    let again = dir.path().join("again.json");
    write(&again);
    assert_eq!(std::fs::read(&aug).unwrap(), std::fs::read(&again).unwrap());

    // A run reads the augmented file: every edge of it is checked against the graphs, and
    // half of each batch comes from it, so its first loss differs from a run without it.
    let plain = config(dir.path(), data.path(), "", "");
    let first_loss = |cfg: &str, name: &str| {
        let run = dir.path().join(name);
        ok(&["train", "--config", cfg, "--out", s(&run)]);
        let line = std::fs::read_to_string(run.join("metrics.jsonl")).unwrap();
        json(line.lines().next().unwrap())["total"]
            .as_f64()
            .unwrap()
    };
    let without = first_loss(&plain, "plain");
    // The same file gzip-compressed (`.gz`), as committed.
    let gz = dir.path().join("aug.json.gz");
    write(&gz);
    assert!(std::fs::metadata(&gz).unwrap().len() < std::fs::metadata(&aug).unwrap().len());
    let with_aug = config(
        dir.path(),
        data.path(),
        &format!("augment = [\"{}\"]", gz.display()),
        "augment_share = 0.5",
    );
    let with = first_loss(&with_aug, "augmented");
    assert_ne!(with, without, "the augmented episodes took part");
}

#[test]
fn bad_augmented_data_is_refused_by_name() {
    let data = synth_dir();
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.json");
    let cfg = config(
        dir.path(),
        data.path(),
        &format!("augment = [\"{}\"]", missing.display()),
        "",
    );
    let run = dir.path().join("run");
    fails(
        &["train", "--config", &cfg, "--out", s(&run)],
        &["data.augment", "nope.json", "does not exist"],
    );
    assert!(!run.join("metrics.jsonl").exists(), "no partial run left");

    // Paths in the unseen houses would leak them: refused with the file, record and field.
    let unseen = data.path().join("r2r/R2R_val_unseen.json");
    let cfg = config(
        dir.path(),
        data.path(),
        &format!("augment = [\"{}\"]", unseen.display()),
        "",
    );
    fails(
        &["train", "--config", &cfg, "--out", s(&run)],
        &["R2R_val_unseen.json", "is not a training house", "scan"],
    );

    let cfg = config(dir.path(), data.path(), "", "augment_share = 1.5");
    fails(&["train", "--config", &cfg], &["train.augment_share"]);
    std::fs::write(
        dir.path().join("x.toml"),
        "[speaker]\nhidden = 10\nheads = 4\n",
    )
    .unwrap();
    fails(
        &[
            "speaker",
            "train",
            "--config",
            s(&dir.path().join("x.toml")),
        ],
        &["speaker.hidden"],
    );
    std::fs::write(dir.path().join("y.toml"), "[speaker]\nhiden = 10\n").unwrap();
    fails(
        &[
            "speaker",
            "train",
            "--config",
            s(&dir.path().join("y.toml")),
        ],
        &["hiden"],
    );
    // Not a speaker file.
    let cfg = config(dir.path(), data.path(), "", "");
    fails(
        &["speaker", "train", "--config", &cfg, "--epochs", "0"],
        &["speaker.epochs"],
    );
    let fake = dir.path().join("fake.safetensors");
    std::fs::write(&fake, b"not a safetensors file").unwrap();
    fails(
        &[
            "speaker",
            "write",
            "--config",
            &cfg,
            "--speaker",
            s(&fake),
            "--out",
            s(&dir.path().join("o.json")),
        ],
        &["fake.safetensors"],
    );
    assert!(!dir.path().join("o.json").exists());
}
