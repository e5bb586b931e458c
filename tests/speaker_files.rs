//! Augmented and episode files around the speaker, on a small synthetic data directory: bad
//! augmented data refused by name, and the two scripts that work on R2R files
//! (`scripts/diagnose/shuffle_instructions.py`, `scripts/filter_augmented.py`).

mod common;
use common::speaker::*;
use common::*;

#[test]
fn bad_augmented_data_is_refused_by_name() {
    let data = synth_dir();
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.json");
    let cfg = speaker_config(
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
    let cfg = speaker_config(
        dir.path(),
        data.path(),
        &format!("augment = [\"{}\"]", unseen.display()),
        "",
    );
    fails(
        &["train", "--config", &cfg, "--out", s(&run)],
        &["R2R_val_unseen.json", "is not a training house", "scan"],
    );

    let cfg = speaker_config(dir.path(), data.path(), "", "augment_share = 1.5");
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
    std::fs::write(dir.path().join("h.toml"), "[speaker]\nheadings = 5\n").unwrap();
    fails(
        &[
            "speaker",
            "train",
            "--config",
            s(&dir.path().join("h.toml")),
        ],
        &["speaker.headings = 5", "[4, 12]"],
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
    let cfg = speaker_config(dir.path(), data.path(), "", "");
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

fn python(args: &[&str]) -> std::process::Output {
    std::process::Command::new("python3")
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

#[test]
fn shuffled_instructions_leave_their_paths_and_the_filter_keeps_what_was_followed() {
    if !python_has("json, gzip") {
        eprintln!("skipped: python3 is not available");
        return;
    }
    let data = synth_dir();
    let dir = tempfile::tempdir().unwrap();
    let val = data.path().join("r2r/R2R_val_seen.json");
    let human = records(&val);

    // Shuffled: the same paths, each with another path's instructions, all of them used once.
    let shuffled = dir.path().join("shuffled.json.gz");
    let o = python(&[
        "scripts/diagnose/shuffle_instructions.py",
        s(&val),
        s(&shuffled),
        "4",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let plain = dir.path().join("shuffled.json");
    let bytes = me_env::io::gunzip(&std::fs::read(&shuffled).unwrap()).unwrap();
    std::fs::write(&plain, bytes).unwrap();
    let out = records(&plain);
    assert_eq!(out.len(), human.len());
    let key = |r: &serde_json::Value| r["instructions"].to_string();
    let count = |k: &str| human.iter().filter(|h| key(h) == k).count();
    for (o, h) in out.iter().zip(&human) {
        assert_eq!(o["path"], h["path"]);
        assert_eq!(o["path_id"], h["path_id"]);
        assert!(key(o) != key(h) || count(&key(h)) > 1, "kept its own: {o}");
    }
    let mut a: Vec<String> = out.iter().map(key).collect();
    let mut b: Vec<String> = human.iter().map(key).collect();
    a.sort();
    b.sort();
    assert_eq!(a, b, "every instruction list used once");

    // The follower's filter: a tiny agent follows every val_seen instruction (as if they were
    // a speaker's, several per path) and the filter keeps per path the best followed one.
    let cfg = speaker_config(dir.path(), data.path(), "", "");
    let run = dir.path().join("run");
    ok(&["train", "--config", &cfg, "--out", s(&run)]);
    let follow = dir.path().join("follow.json");
    std::fs::copy(&val, &follow).unwrap();
    let ev = dir.path().join("ev");
    ok(&[
        "eval",
        "--config",
        &cfg,
        "--checkpoint",
        s(&run.join("iter-000002.bpk")),
        "--episodes",
        s(&follow),
        "--exploit",
        "none",
        "--out",
        s(&ev),
    ]);
    let scores_path = ev.join("follow.none.scores.jsonl");
    let scores: Vec<serde_json::Value> = std::fs::read_to_string(&scores_path)
        .unwrap()
        .lines()
        .map(json)
        .collect();
    let kept_path = dir.path().join("kept.json");
    let o = python(&[
        "scripts/filter_augmented.py",
        s(&follow),
        s(&scores_path),
        s(&kept_path),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let kept = records(&kept_path);
    let succeeded = |id: &str| {
        scores
            .iter()
            .any(|x| x["instr_id"] == id && x["success"] == true)
    };
    let followed_paths = human
        .iter()
        .filter(|h| {
            let n = h["instructions"].as_array().unwrap().len();
            let pid = h["path_id"].to_string();
            let pid = pid.trim_matches('"');
            (0..n).any(|j| succeeded(&format!("{pid}_{j}")))
        })
        .count();
    assert_eq!(
        kept.len(),
        followed_paths,
        "one record per path followed at least once"
    );
    for k in &kept {
        let pid = k["path_id"].to_string();
        let pid = pid.trim_matches('"').to_string();
        let h = human
            .iter()
            .find(|h| h["path_id"].to_string().trim_matches('"') == pid)
            .unwrap();
        let texts = k["instructions"].as_array().unwrap();
        assert_eq!(texts.len(), 1);
        let j = h["instructions"]
            .as_array()
            .unwrap()
            .iter()
            .position(|t| t == &texts[0])
            .expect("one of the path's own instructions");
        assert!(
            succeeded(&format!("{pid}_{j}")),
            "kept an instruction not followed: {k}"
        );
    }
    // Scores that miss instructions are refused, and nothing is written.
    let short = dir.path().join("short.jsonl");
    let first = std::fs::read_to_string(&scores_path).unwrap();
    std::fs::write(&short, first.lines().next().unwrap()).unwrap();
    let refused = dir.path().join("refused.json");
    let o = python(&[
        "scripts/filter_augmented.py",
        s(&follow),
        s(&short),
        s(&refused),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("were not evaluated"), "{}", stderr(&o));
    assert!(!refused.exists());
}

#[test]
fn the_filter_keeps_the_most_faithful_followed_instruction_per_path() {
    if !python_has("json, gzip") {
        eprintln!("skipped: python3 is not available");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let rec = |id: &str| {
        serde_json::json!({"scan": "s", "path_id": id, "path": ["a", "b"], "heading": 0.0,
                           "distance": 1.0, "instructions": [format!("{id} zero"), format!("{id} one")]})
    };
    let aug = dir.path().join("aug.json");
    let all = serde_json::json!([rec("A"), rec("B"), rec("C")]);
    std::fs::write(&aug, all.to_string()).unwrap();
    // A: both followed, the second more faithfully; B: the faithful walk failed, a poor one
    // succeeded; C: neither succeeded.
    let rows = [
        ("A_0", true, 0.6),
        ("A_1", true, 0.8),
        ("B_0", false, 0.9),
        ("B_1", true, 0.3),
        ("C_0", false, 0.7),
        ("C_1", false, 0.2),
    ];
    let scores = dir.path().join("scores.jsonl");
    let lines: String = rows
        .iter()
        .map(|(id, ok, n)| {
            serde_json::json!({"instr_id": id, "success": ok, "ndtw": n}).to_string() + "\n"
        })
        .collect();
    std::fs::write(&scores, &lines).unwrap();
    let kept = |min: &str| {
        let out = dir.path().join(format!("kept{min}.json"));
        let o = python(&[
            "scripts/filter_augmented.py",
            s(&aug),
            s(&scores),
            s(&out),
            "--min-ndtw",
            min,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        records(&out)
            .iter()
            .map(|r| r["instructions"][0].as_str().unwrap().to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(kept("0"), ["A one", "B one"]);
    assert_eq!(kept("0.5"), ["A one"]);
    // Scores of another file are refused, and nothing is written.
    let stray = dir.path().join("stray.jsonl");
    let extra = serde_json::json!({"instr_id": "Z_0", "success": true, "ndtw": 1.0});
    std::fs::write(&stray, format!("{lines}{extra}\n")).unwrap();
    let out = dir.path().join("refused.json");
    let o = python(&["scripts/filter_augmented.py", s(&aug), s(&stray), s(&out)]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("Z_0"), "{}", stderr(&o));
    assert!(!out.exists());
}
