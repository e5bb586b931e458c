//! Export / import: exact round trip, self-describing files, Python-readable, clear errors on
//! bad files. What an export keeps (language layers, precision) is in `export_options.rs`.

mod common;

use common::{config, device, logits};
use me_model::agent::AgentConfig;
use me_model::io::{load_safetensors, load_weights, read_config, save_safetensors};
use me_model::ModelError;
use std::path::Path;
use std::process::Command;

#[test]
fn round_trip_is_exact_and_the_file_describes_itself() {
    round_trip(config());
}

#[test]
fn a_map_narrower_than_the_language_round_trips_with_its_word_projection() {
    let c = config().with_map_hidden(Some(32)).with_map_heads(Some(2));
    let agent = c.init(&device());
    let proj = agent
        .word_proj
        .as_ref()
        .expect("a narrower map has a word projection");
    assert_eq!(proj.weight.val().dims(), [128, 32]);
    round_trip(c);
}

#[test]
fn relu_layers_and_name_grounding_round_trip() {
    use me_model::layer::Activation;
    let c = config()
        .with_activation(Some(Activation::Relu))
        .with_object_name_dim(Some(12));
    let agent = c.init(&device());
    assert!(agent.grounding.name.is_some() && agent.grounding.name_key.is_some());
    assert_eq!(agent.cross[0].activation, Activation::Relu);
    assert_eq!(agent.pano.layers[0].activation, Activation::Relu);
    round_trip(c);
}

#[test]
fn architectures_written_before_the_activation_and_name_fields_still_read() {
    // The published checkpoints' metadata has neither field: both mean "as before".
    let mut v = serde_json::to_value(config()).unwrap();
    let o = v.as_object_mut().unwrap();
    o.remove("activation");
    o.remove("object_name_dim");
    o["lang"].as_object_mut().unwrap().remove("activation");
    let back: AgentConfig = serde_json::from_value(v).unwrap();
    assert_eq!(back, config());
    let agent = back.init(&device());
    assert_eq!(agent.cross[0].activation, me_model::layer::Activation::Gelu);
    assert!(agent.grounding.name.is_none());
}

fn round_trip(c: AgentConfig) {
    let dev = device();
    let agent = c.init(&dev);
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("agent.safetensors");
    save_safetensors(&agent, &c, &path).unwrap();
    assert_eq!(read_config(&path).unwrap(), c);
    let (back, c2) = load_safetensors(&path, &dev).unwrap();
    assert_eq!(c2, c);
    assert_eq!(logits(&agent, &c, &dev), logits(&back, &c, &dev));
    // Saving the loaded agent gives the same tensors, bit for bit, and the same metadata.
    let again = tmp.path().join("again.safetensors");
    save_safetensors(&back, &c, &again).unwrap();
    let (a, b) = (
        std::fs::read(&path).unwrap(),
        std::fs::read(&again).unwrap(),
    );
    let (ta, tb) = (
        safetensors::SafeTensors::deserialize(&a).unwrap(),
        safetensors::SafeTensors::deserialize(&b).unwrap(),
    );
    let mut names = ta.names();
    names.sort();
    let mut names_b = tb.names();
    names_b.sort();
    assert_eq!(names, names_b);
    for n in names {
        let (x, y) = (ta.tensor(n).unwrap(), tb.tensor(n).unwrap());
        assert!(
            x.shape() == y.shape() && x.data() == y.data(),
            "tensor {n} differs"
        );
    }
    assert_eq!(
        me_model::io::read_metadata(&path).unwrap(),
        me_model::io::read_metadata(&again).unwrap()
    );
    let leftovers: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().collect();
    assert_eq!(leftovers.len(), 2, "no temporary files left behind");
}

#[test]
fn the_export_loads_in_python_with_pytorch_conventions() {
    let ok = Command::new("python3")
        .args(["-c", "import safetensors, numpy"])
        .output();
    if !ok.is_ok_and(|o| o.status.success()) {
        eprintln!("skipped: python3 with safetensors and numpy is not available");
        return;
    }
    let dev = device();
    let c = config();
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("agent.safetensors");
    save_safetensors(&c.init(&dev), &c, &path).unwrap();
    let script = r#"
import json, sys
from safetensors import safe_open
with safe_open(sys.argv[1], "np") as f:
    meta = f.metadata()
    cfg = json.loads(meta["config"])
    q = f.get_tensor("lang.layers.0.attn.query.weight")
    ffn = f.get_tensor("lang.layers.0.ffn_in.weight")
    ln = f.get_tensor("lang.norm.weight")
    print(json.dumps({"format": meta["format"], "hidden": cfg["lang"]["hidden"],
                      "q": list(q.shape), "ffn": list(ffn.shape), "ln": list(ln.shape),
                      "n": len(list(f.keys()))}))
"#;
    let o = Command::new("python3")
        .args(["-c", script, path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["format"], "meta-explore-agent/1");
    assert_eq!(v["hidden"], 128);
    assert_eq!(v["q"], serde_json::json!([128, 128]));
    assert_eq!(
        v["ffn"],
        serde_json::json!([512, 128]),
        "Linear weights are [out, in]"
    );
    assert_eq!(v["ln"], serde_json::json!([128]));
    assert!(v["n"].as_u64().unwrap() > 50);
}

fn write_raw(path: &Path, tensors: Vec<(&str, safetensors::Dtype, Vec<usize>, Vec<u8>)>) {
    let views: Vec<(String, safetensors::tensor::TensorView)> = tensors
        .iter()
        .map(|(n, dt, s, b)| {
            (
                n.to_string(),
                safetensors::tensor::TensorView::new(*dt, s.clone(), b).unwrap(),
            )
        })
        .collect();
    std::fs::write(path, safetensors::serialize(views, &None).unwrap()).unwrap();
}

fn err_text(r: me_model::Result<()>) -> String {
    match r {
        Err(e) => e.to_string(),
        Ok(()) => panic!("expected an error"),
    }
}

#[test]
fn bad_weight_files_are_named_not_panicked() {
    let dev = device();
    let c = config();
    let tmp = tempfile::tempdir().unwrap();
    let good = tmp.path().join("good.safetensors");
    save_safetensors(&c.init(&dev), &c, &good).unwrap();

    // Another architecture: shape mismatches, named.
    let other = AgentConfig::small(40).with_cross_layers(2);
    let mut wider = other.clone();
    wider.lang.hidden = 64;
    wider.lang.intermediate = 256;
    let wide = tmp.path().join("wide.safetensors");
    save_safetensors(&wider.init(&dev), &wider, &wide).unwrap();
    let mut agent = c.init(&dev);
    let msg = err_text(load_weights(&mut agent, &wide));
    assert!(
        msg.contains("wide.safetensors") && msg.contains("lang.layers.0.attn.query.weight"),
        "{msg}"
    );
    assert!(msg.to_lowercase().contains("shape"), "{msg}");

    // Truncated bytes.
    let bytes = std::fs::read(&good).unwrap();
    let cut = tmp.path().join("cut.safetensors");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let msg = err_text(load_weights(&mut agent, &cut));
    assert!(msg.contains("cut.safetensors"), "{msg}");

    // A missing tensor and a non-float dtype.
    let partial = tmp.path().join("partial.safetensors");
    let f32s = |n: usize| vec![0u8; 4 * n];
    write_raw(
        &partial,
        vec![(
            "lang.norm.weight",
            safetensors::Dtype::F32,
            vec![128],
            f32s(128),
        )],
    );
    let msg = err_text(load_weights(&mut agent, &partial));
    assert!(
        msg.contains("missing tensor lang.layers.0.attn.query.weight"),
        "{msg}"
    );
    let ints = tmp.path().join("ints.safetensors");
    write_raw(
        &ints,
        vec![(
            "lang.norm.weight",
            safetensors::Dtype::I64,
            vec![128],
            vec![0u8; 8 * 128],
        )],
    );
    let msg = err_text(load_weights(&mut agent, &ints));
    assert!(msg.contains("lang.norm"), "{msg}");

    // A file without our metadata.
    assert!(
        matches!(load_safetensors(&partial, &dev), Err(ModelError::Invalid(m)) if m.contains("config"))
    );
    let missing = tmp.path().join("nope.safetensors");
    assert!(load_weights(&mut agent, &missing).is_err());
}

#[test]
fn native_checkpoints_round_trip() {
    let dev = device();
    let c = config();
    let agent = c.init(&dev);
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("state.bpk");
    me_model::io::save_checkpoint(&agent, &path).unwrap();
    let mut other = c.init(&dev);
    assert_ne!(logits(&agent, &c, &dev), logits(&other, &c, &dev));
    me_model::io::load_checkpoint(&mut other, &path).unwrap();
    assert_eq!(logits(&agent, &c, &dev), logits(&other, &c, &dev));
    let mut wrong = AgentConfig::small(40).with_cross_layers(3).init(&dev);
    assert!(me_model::io::load_checkpoint(&mut wrong, &path).is_err());
}
