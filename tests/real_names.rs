//! The `objects_named` features on the real REVERIE annotations (skipped without
//! METAEXPLORE_DATA and MiniLM): every box label gets a unit-length MiniLM embedding, views
//! carry the mean of their labels', and a target is nearer its own instruction than others'.

mod common;
use common::*;
use me_env::names::{distinct_names, name_text};
use me_env::objects::Annotations;
use me_train::config::RunConfig;
use me_train::setup::Setup;

fn cosine(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// configs/reverie.toml on the real data with `objects_named` features (and the word match),
/// or `None` (skipped, saying so) without the data or MiniLM.
fn named_reverie(word_match: bool) -> Option<Setup> {
    let data = real_data()?;
    if !data.join("minilm-l6/model.safetensors").exists() {
        eprintln!("skipped: no minilm-l6 in {}", data.display());
        return None;
    }
    let cfg = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/reverie.toml");
    let mut c = RunConfig::load(&cfg).unwrap();
    c.data.dir = Some(data);
    c.data.features = me_train::config::FeatureKind::ObjectsNamed;
    c.data.word_match = word_match;
    Some(Setup::open(c, &|_| {}).unwrap())
}

#[test]
fn reverie_names_are_embedded_and_reach_the_views() {
    let Some(setup) = named_reverie(false) else {
        return;
    };
    let names = setup.names.clone().expect("objects_named embeds the names");
    let ann: &Annotations = &setup.loaded.world.annotations;
    let all = distinct_names(ann);
    assert_eq!(names.len(), all.len());
    assert!(
        all.len() > 1000,
        "REVERIE has 1,325 raw names, got {}",
        all.len()
    );
    for n in &all {
        let v = names.get(n).unwrap();
        let norm: f32 = v.iter().map(|x| x * x).sum::<f32>().sqrt();
        assert!((norm - 1.0).abs() < 1e-3, "{n}: norm {norm}");
    }
    assert_eq!(setup.features.dim(), 80 + 384);
    assert_eq!(setup.agent.object_name_dim, Some(384));
    // A viewpoint with objects: its views' name parts are non-zero exactly where boxes are.
    let scan = ann.scans().min().unwrap().to_string();
    let (vp, objs) = ann.viewpoints(&scan).min_by_key(|(v, _)| *v).unwrap();
    let f = setup.features.view_features(&scan, vp, "").unwrap();
    let seen: std::collections::HashSet<u8> = objs
        .iter()
        .flat_map(|o| o.boxes.iter().map(|b| b.view))
        .collect();
    for v in 0..36u8 {
        let part = &f[v as usize * 464 + 80..(v as usize + 1) * 464];
        let nonzero = part.iter().any(|x| *x != 0.0);
        assert_eq!(nonzero, seen.contains(&v), "view {v} of {scan}/{vp}");
    }
    // Synonyms sit closer than unrelated labels: the text, not the mpcat40 class, carries it.
    let (sofa, couch, sink) = (
        all.iter().find(|n| name_text(n) == "sofa"),
        all.iter().find(|n| name_text(n) == "couch"),
        all.iter().find(|n| name_text(n) == "sink"),
    );
    if let (Some(a), Some(b), Some(c)) = (sofa, couch, sink) {
        let (a, b, c) = (
            names.get(a).unwrap(),
            names.get(b).unwrap(),
            names.get(c).unwrap(),
        );
        assert!(
            cosine(a, b) > cosine(a, c),
            "sofa~couch {} vs sofa~sink {}",
            cosine(a, b),
            cosine(a, c)
        );
    }
}

/// `data.word_match` on REVERIE, whose instructions name their target: at the goal the view
/// that shows the target matches the instruction strongly, far more often than the views at
/// the start do; and the channels sit after the name embedding, 8 per view.
#[test]
fn reverie_targets_match_their_instructions() {
    use me_env::word_match::{MATCH_PARTS, STRONG_MATCH, WORD_MATCH_DIM};
    let Some(setup) = named_reverie(true) else {
        return;
    };
    let width = 80 + 384 + WORD_MATCH_DIM;
    assert_eq!(setup.features.dim(), width);
    let eps = setup
        .loaded
        .episodes(me_env::Dataset::Reverie, "val_seen")
        .unwrap();
    let ann = &setup.loaded.world.annotations;
    let (mut at_goal, mut at_start, mut n) = (0, 0, 0);
    for e in eps.iter().step_by(7).take(300) {
        let target = match &e.target {
            me_env::episode::Target::Object(id) => id.clone(),
            _ => continue,
        };
        let goal = e.path.last().unwrap();
        let Some(obj) = ann.objects(&e.scan, goal).iter().find(|o| o.id == target) else {
            continue;
        };
        let f = setup
            .features
            .view_features(&e.scan, goal, &e.instruction)
            .unwrap();
        let best = |f: &[f32], v: usize| f[v * width + 80 + 384];
        n += 1;
        if obj
            .boxes
            .iter()
            .any(|b| best(&f, b.view as usize) >= STRONG_MATCH)
        {
            at_goal += 1;
        }
        let s = setup
            .features
            .view_features(&e.scan, e.start(), &e.instruction)
            .unwrap();
        if (0..36).any(|v| best(&s, v) >= STRONG_MATCH) {
            at_start += 1;
        }
        // The whole-instruction best bounds every part's.
        for v in 0..36 {
            for p in 1..MATCH_PARTS {
                assert!(f[v * width + 464 + p] <= best(&f, v) + 1e-6);
            }
        }
    }
    assert!(n >= 100, "only {n} episodes with a boxed target");
    let (g, s) = (at_goal as f64 / n as f64, at_start as f64 / n as f64);
    eprintln!("strong match: target view {g:.3}, any view at the start {s:.3} ({n} episodes)");
    assert!(g > 0.6 && g > s + 0.2, "target view {g:.3}, start {s:.3}");
}
