//! Property tests of the loaders of weight and feature files (issue 17): mutated safetensors
//! feature files, agent exports (header, embedded config, data), `.bpk` checkpoints and
//! Hugging Face `config.json` files never panic, and every error names the file.

mod fuzz;
use burn::prelude::*;
use fuzz::{edit_header, fuzz, mutate_bytes, mutate_json, mutate_safetensors};
use me_env::features::{write_tensor_file, FeatureFile};
use me_model::agent::AgentConfig;
use me_model::lang::BertConfig;
use serde_json::{json, Value};
use std::collections::HashMap;

fn device() -> Device {
    me_model::DeviceKind::Ndarray.device(false)
}

/// An agent small enough that a case loads in milliseconds.
fn tiny() -> AgentConfig {
    AgentConfig::new(
        BertConfig::new()
            .with_vocab_size(20)
            .with_hidden(16)
            .with_layers(1)
            .with_heads(2)
            .with_intermediate(32)
            .with_max_position(16),
    )
    .with_view_dim(8)
    .with_pano_layers(1)
    .with_cross_layers(1)
    .with_max_steps(8)
    .with_dropout(0.0)
}

fn text<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<T, String> {
    r.map_err(|e| e.to_string())
}

#[test]
fn feature_files() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("f.safetensors");
    let a: Vec<f32> = (0..36 * 3).map(|i| i as f32 * 0.5).collect();
    let b: Vec<f32> = a.iter().map(|x| -x).collect();
    let meta = HashMap::from([("sos".to_string(), "{\"eta\": 3}".to_string())]);
    write_tensor_file(
        &p,
        &[("s_a".into(), [36, 3], &a), ("s_b".into(), [36, 3], &b)],
        Some(meta),
    )
    .unwrap();
    let seed = std::fs::read(&p).unwrap();
    fuzz(
        "features",
        "f.safetensors",
        &[seed],
        mutate_safetensors,
        |p| {
            for rows in [Some(36), None] {
                if let Ok(f) = FeatureFile::open_shaped(p, rows) {
                    for vp in ["a", "b", "c"] {
                        let _ = f.get("s", vp);
                    }
                }
            }
            text(FeatureFile::open(p)).map(drop)
        },
    );
}

#[test]
fn agent_exports() {
    let (c, dev) = (tiny(), device());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("agent.safetensors");
    let agent = c.init(&dev);
    me_model::io::save_safetensors(&agent, &c, &p).unwrap();
    let full = std::fs::read(&p).unwrap();
    me_model::io::save_safetensors_with(&agent, &c, &p, me_model::io::LanguageKept::Top(0))
        .unwrap();
    let without_language = std::fs::read(&p).unwrap();
    let seeds = [full, without_language];
    fuzz(
        "export",
        "agent.safetensors",
        &seeds,
        mutate_safetensors,
        |p| {
            text(me_model::io::has_language(p))?;
            // Into an agent of the right shape, as `eval` loads an export.
            let mut same = c.init(&dev);
            let _ = me_model::io::load_weights(&mut same, p);
            // The architecture its own metadata describes, as `load_safetensors` builds it.
            text(me_model::io::load_safetensors(p, &dev)).map(drop)
        },
    );
}

#[test]
fn bpk_checkpoints() {
    let (c, dev) = (tiny(), device());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("iter.bpk");
    me_model::io::save_checkpoint(&c.init(&dev), &p).unwrap();
    let seed = std::fs::read(&p).unwrap();
    fuzz("bpk", "iter.bpk", &[seed], mutate_bytes, |p| {
        let mut agent = c.init(&dev);
        text(me_model::io::load_checkpoint(&mut agent, p))
    });
}

#[test]
fn hugging_face_configs() {
    let seed = serde_json::to_vec_pretty(&json!({
        "architectures": ["BertModel"], "hidden_act": "gelu", "hidden_size": 384,
        "intermediate_size": 1536, "max_position_embeddings": 512, "num_attention_heads": 12,
        "num_hidden_layers": 6, "type_vocab_size": 2, "vocab_size": 30522,
        "layer_norm_eps": 1e-12, "hidden_dropout_prob": 0.1
    }))
    .unwrap();
    let dev = device();
    fuzz("hf-config", "config.json", &[seed], mutate_json, |p| {
        // What loads must build (burn's parameters are lazy: this allocates nothing big).
        text(BertConfig::from_hf_json(p)).map(|c| drop(c.init(&dev)))
    });
}

/// The fuzzing's finds, pinned: an architecture read from a file is checked before the agent
/// is built (`init` panicked on these, or overflowed a capacity).
#[test]
fn corrupt_architectures_are_refused_by_name() {
    let (c, dev) = (tiny(), device());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("agent.safetensors");
    me_model::io::save_safetensors(&c.init(&dev), &c, &p).unwrap();
    let valid = std::fs::read(&p).unwrap();
    for (field, value, needle) in [
        ("/lang/layers", json!(u64::MAX), "lang.layers"),
        ("/lang/heads", json!(0), "lang.heads"),
        ("/dropout", json!(-1.0), "dropout"),
        (
            "/map_heads",
            json!(3),
            "map_hidden = 16 is not a multiple of map_heads = 3",
        ),
    ] {
        let bad = edit_header(&valid, |h| {
            let text = h["__metadata__"]["config"].as_str().unwrap();
            let mut cfg: Value = serde_json::from_str(text).unwrap();
            *cfg.pointer_mut(field).unwrap() = value;
            h["__metadata__"]["config"] = cfg.to_string().into();
        });
        std::fs::write(&p, bad).unwrap();
        let e = me_model::io::load_safetensors(&p, &dev)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("agent.safetensors") && e.contains(needle),
            "{field}: {e}"
        );
    }
    // The published exports' architectures are within the bounds.
    for d in ["r2r", "reverie"] {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join(format!("checkpoints/published/{d}/agent.safetensors"));
        if p.exists() {
            me_model::io::read_config(&p).unwrap();
        }
    }
    let hf = dir.path().join("config.json");
    let mut v = json!({"hidden_size": 8, "intermediate_size": 16, "max_position_embeddings": 8,
                       "num_attention_heads": 2, "num_hidden_layers": 1, "type_vocab_size": 2,
                       "vocab_size": 10});
    BertConfig::from_hf_json(&{
        std::fs::write(&hf, v.to_string()).unwrap();
        hf.clone()
    })
    .unwrap();
    v["num_hidden_layers"] = json!(u64::MAX);
    std::fs::write(&hf, v.to_string()).unwrap();
    let e = BertConfig::from_hf_json(&hf).unwrap_err().to_string();
    assert!(
        e.contains("config.json") && e.contains("num_hidden_layers"),
        "{e}"
    );
}
