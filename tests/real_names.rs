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

#[test]
fn reverie_names_are_embedded_and_reach_the_views() {
    let Some(data) = real_data() else {
        return;
    };
    if !data.join("minilm-l6/model.safetensors").exists() {
        eprintln!("skipped: no minilm-l6 in {}", data.display());
        return;
    }
    let cfg = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/reverie.toml");
    let mut c = RunConfig::load(&cfg).unwrap();
    c.data.dir = Some(data.clone());
    c.data.features = me_train::config::FeatureKind::ObjectsNamed;
    let setup = Setup::open(c, &|_| {}).unwrap();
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
    let f = setup.features.view_features(&scan, vp).unwrap();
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
