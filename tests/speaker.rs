//! Back-translation end to end on a small synthetic data directory: `speaker train` learns
//! the templated instructions, `speaker write` writes an R2R file of new training paths, and
//! `train` with `data.augment` reads it; bad augmented data is refused by name.

mod common;
use common::speaker::*;
use common::*;
use std::collections::HashSet;
use std::path::Path;

#[test]
fn a_speaker_learns_writes_new_training_paths_and_a_run_trains_on_them() {
    let data = synth_dir();
    let dir = tempfile::tempdir().unwrap();
    let cfg = speaker_config(dir.path(), data.path(), "", "");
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
    // speaker.keep_epochs: every epoch's weights, the kept one byte for byte the best epoch's.
    let best_epoch = log.iter().rposition(|l| l["best"] == true).unwrap() + 1;
    for e in 1..=8 {
        let file = dir.path().join(format!("speaker/epoch-{e}.safetensors"));
        let same = std::fs::read(&file).unwrap() == std::fs::read(&speaker).unwrap();
        assert_eq!(same, e == best_epoch, "epoch {e}, best {best_epoch}");
    }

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
    // Two sampled instructions per new path, for a follower to choose between
    // (scripts/filter_augmented.py).
    let two = dir.path().join("two.json");
    ok(&[
        "speaker",
        "write",
        "--config",
        &cfg,
        "--speaker",
        s(&speaker),
        "--out",
        s(&two),
        "--per-path",
        "2",
        "--temperature",
        "0.8",
    ]);
    let recs2 = records(&two);
    assert!(recs2.len() >= 30, "{} of 40 paths", recs2.len());
    assert!(
        recs2
            .iter()
            .all(|r| r["instructions"].as_array().unwrap().len() == 2),
        "two per path"
    );

    // A run reads the augmented file: every edge of it is checked against the graphs, and
    // half of each batch comes from it, so its first loss differs from a run without it.
    let plain = speaker_config(dir.path(), data.path(), "", "");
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
    let with_aug = speaker_config(
        dir.path(),
        data.path(),
        &format!("augment = [\"{}\"]", gz.display()),
        "augment_share = 0.5",
    );
    let with = first_loss(&with_aug, "augmented");
    assert_ne!(with, without, "the augmented episodes took part");

    // The speaker's instructions for val_seen's own paths, two per path, and the agent
    // following them: `eval --episodes` scores the file as a split named after it.
    let own = dir.path().join("spk_val_seen.json.gz");
    let write_own = |extra: &[&str], to: &Path| {
        let mut args = vec![
            "speaker",
            "write",
            "--config",
            &cfg,
            "--speaker",
            s(&speaker),
            "--out",
            s(to),
            "--split",
            "val_seen",
        ];
        args.extend(extra);
        args.iter().map(|a| a.to_string()).collect::<Vec<_>>()
    };
    let args = write_own(&["--per-path", "2", "--temperature", "0.8"], &own);
    let said = ok(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(said.contains("paths with instructions"), "{said}");
    let plain_own = dir.path().join("own.json");
    std::fs::write(
        &plain_own,
        me_env::io::gunzip(&std::fs::read(&own).unwrap()).unwrap(),
    )
    .unwrap();
    let human = records(&data.path().join("r2r/R2R_val_seen.json"));
    let written = records(&plain_own);
    assert_eq!(written.len(), human.len(), "one record per val_seen path");
    for (w, h) in written.iter().zip(&human) {
        assert_eq!(
            w["path_id"].as_str().unwrap(),
            h["path_id"].to_string().trim_matches('"')
        );
        assert_eq!(w["path"], h["path"]);
        assert_eq!(w["scan"], h["scan"]);
        assert_eq!(w["heading"].as_f64(), h["heading"].as_f64());
        let texts = w["instructions"].as_array().unwrap();
        assert_eq!(texts.len(), 2, "{w}");
        assert!(texts.iter().all(|t| !t.as_str().unwrap().is_empty()));
    }
    let ck = dir.path().join("plain/iter-000002.bpk");
    let ev = dir.path().join("ev");
    let table = ok(&[
        "eval",
        "--config",
        &plain,
        "--checkpoint",
        s(&ck),
        "--split",
        "val_seen",
        "--episodes",
        s(&own),
        "--exploit",
        "none",
        "--out",
        s(&ev),
    ]);
    assert!(
        table.contains("spk_val_seen SR") && table.contains("val_seen SR"),
        "{table}"
    );
    let m = json(&std::fs::read_to_string(ev.join("spk_val_seen.none.metrics.json")).unwrap());
    assert_eq!(m["episodes"].as_u64(), Some(2 * human.len() as u64), "{m}");
    // Each episode's metrics, for filtering or pairing by instruction.
    let scores = std::fs::read_to_string(ev.join("spk_val_seen.none.scores.jsonl")).unwrap();
    assert_eq!(scores.lines().count(), 2 * human.len());
    assert!(
        json(scores.lines().next().unwrap())["ndtw"].is_number(),
        "{scores}"
    );
    // Refusals: greedy writing twice per path, --paths with --split, no instruction per path, an
    // episode file named like a split, and one that does not exist.
    let args = write_own(
        &["--per-path", "2", "--temperature", "0"],
        &dir.path().join("g.json"),
    );
    fails(
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
        &["per path", "greedy"],
    );
    let args = write_own(&["--paths", "5"], &dir.path().join("g.json"));
    fails(
        &args.iter().map(String::as_str).collect::<Vec<_>>(),
        &["--paths", "--split"],
    );
    fails(
        &[
            "speaker",
            "write",
            "--config",
            &cfg,
            "--speaker",
            s(&speaker),
            "--out",
            s(&dir.path().join("g.json")),
            "--per-path",
            "0",
        ],
        &["0 instructions per path"],
    );
    assert!(!dir.path().join("g.json").exists(), "no partial output");
    let clash = dir.path().join("val_seen.json");
    std::fs::copy(&plain_own, &clash).unwrap();
    fails(
        &[
            "eval",
            "--config",
            &plain,
            "--checkpoint",
            s(&ck),
            "--episodes",
            s(&clash),
        ],
        &["val_seen.json", "split \"val_seen\"", "rename"],
    );
    fails(
        &[
            "eval",
            "--config",
            &plain,
            "--checkpoint",
            s(&ck),
            "--episodes",
            s(&dir.path().join("none.json")),
        ],
        &["data.episode_files", "none.json", "does not exist"],
    );
}
