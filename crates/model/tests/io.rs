//! Export / import: exact round trip, self-describing files, Python-readable, clear errors on
//! bad files.

use burn::prelude::*;
use me_model::agent::AgentConfig;
use me_model::fixtures::{step_input, word_batch, StepShape};
use me_model::io::{load_safetensors, load_weights, read_config, save_safetensors};
use me_model::ModelError;
use std::path::Path;
use std::process::Command;

fn device() -> Device {
    me_model::DeviceKind::Ndarray.device(false)
}

fn config() -> AgentConfig {
    AgentConfig::small(40).with_dropout(0.0)
}

fn logits(agent: &me_model::Agent, c: &AgentConfig, dev: &Device) -> Vec<f32> {
    let shape = StepShape {
        b: 2,
        n: 5,
        l: 6,
        o: 3,
    };
    let (ids, mask) = word_batch(40, shape.b, shape.l, dev);
    let words = agent.encode_language(ids, mask.clone());
    // Same seed for the random features of both calls.
    burn::tensor::Tensor::<1>::zeros([1], dev);
    let mut input = step_input(c, shape, words, mask, dev);
    input.map.node_visual = input.map.node_visual.zeros_like().add_scalar(0.5);
    input.map.node_location = input.map.node_location.zeros_like().add_scalar(0.1);
    input.map.distances = input.map.distances.zeros_like().add_scalar(2.0);
    input.map.objects = None;
    agent.step(input).logits.into_data().try_to_vec().unwrap()
}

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

/// An agent exported without its language encoder twice, in `dir`: `top.safetensors` with
/// the top layer kept, `none.safetensors` with none.
struct Exports {
    config: AgentConfig,
    trained: me_model::Agent,
    top: std::path::PathBuf,
    none: std::path::PathBuf,
}

fn exports_without_language(dir: &Path, dev: &Device) -> Exports {
    use me_model::io::{save_safetensors_with, LanguageKept};
    let config = config();
    let trained = config.init(dev);
    let top = dir.join("top.safetensors");
    let none = dir.join("none.safetensors");
    save_safetensors_with(&trained, &config, &top, LanguageKept::Top(1)).unwrap();
    save_safetensors_with(&trained, &config, &none, LanguageKept::Top(0)).unwrap();
    Exports {
        config,
        trained,
        top,
        none,
    }
}

#[test]
fn an_export_without_the_language_keeps_only_the_top_layers_it_is_told_to() {
    use me_model::io::{has_language, read_metadata};
    let dev = device();
    let dir = tempfile::tempdir().unwrap();
    let Exports {
        config: c,
        trained,
        top,
        none,
    } = exports_without_language(dir.path(), &dev);
    assert!(!has_language(&top).unwrap() && !has_language(&none).unwrap());
    assert_eq!(
        read_metadata(&top)
            .unwrap()
            .get("language_top_layers")
            .map(String::as_str),
        Some("1")
    );
    assert!(!read_metadata(&none)
        .unwrap()
        .contains_key("language_top_layers"));
    // Another agent stands for the pretrained encoder the loader reads first.
    let weights = |l: &me_model::layer::EncoderLayer| l.ffn_out.weight.val().into_data();
    let mut loaded = c.init(&dev);
    let pretrained_lower = weights(&loaded.lang.layers[0]);
    assert_ne!(pretrained_lower, weights(&trained.lang.layers[0]));
    load_weights(&mut loaded, &top).unwrap();
    assert_eq!(
        weights(&loaded.lang.layers[1]),
        weights(&trained.lang.layers[1])
    );
    assert_eq!(weights(&loaded.lang.layers[0]), pretrained_lower);
    let size = |p: &Path| std::fs::metadata(p).unwrap().len();
    assert!(size(&top) > size(&none));
}

/// `src` with its safetensors metadata `key` set to `value` (removed with `None`), as `dst`:
/// the header is JSON behind its 8-byte length, and tensor offsets count from its end.
fn edit_metadata(src: &Path, dst: &Path, key: &str, value: Option<&str>) {
    let bytes = std::fs::read(src).unwrap();
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
    let mut header: serde_json::Value = serde_json::from_slice(&bytes[8..8 + n]).unwrap();
    let meta = header["__metadata__"].as_object_mut().unwrap();
    match value {
        Some(v) => meta.insert(key.to_string(), v.into()),
        None => meta.remove(key),
    };
    let mut text = serde_json::to_vec(&header).unwrap();
    while !text.len().is_multiple_of(8) {
        text.push(b' ');
    }
    let mut out = (text.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&text);
    out.extend_from_slice(&bytes[8 + n..]);
    std::fs::write(dst, out).unwrap();
}

#[test]
fn an_export_whose_language_layers_disagree_with_its_metadata_is_refused() {
    let dev = device();
    let dir = tempfile::tempdir().unwrap();
    let Exports {
        config: c,
        top,
        none,
        ..
    } = exports_without_language(dir.path(), &dev);
    let last = c.lang.layers - 1;
    let cases = [
        // Claims two trained layers but holds one: the lower would be the pretrained one.
        (
            &top,
            Some("2"),
            format!("missing tensor lang.layers.{}.", last - 1),
        ),
        // Holds a trained layer its metadata does not name.
        (&top, None, format!("unexpected tensor lang.layers.{last}.")),
        // Claims a trained layer it does not hold.
        (
            &none,
            Some("1"),
            format!("missing tensor lang.layers.{last}."),
        ),
    ];
    for (i, (src, value, want)) in cases.iter().enumerate() {
        let edited = dir.path().join(format!("edited{i}.safetensors"));
        edit_metadata(src, &edited, "language_top_layers", *value);
        let mut agent = c.init(&dev);
        let err = load_weights(&mut agent, &edited).unwrap_err().to_string();
        assert!(
            err.contains(want.as_str()) && err.contains("language_top_layers"),
            "case {i}: {err}"
        );
    }
    // The files as written load.
    for p in [&top, &none] {
        load_weights(&mut c.init(&dev), p).unwrap();
    }
}

#[test]
fn an_f16_export_is_half_the_size_and_loads_as_the_weights_rounded_to_f16() {
    use me_model::io::{
        read_metadata, save_safetensors_with, ExportOptions, LanguageKept, Precision,
    };
    let dev = device();
    let c = config();
    let agent = c.init(&dev);
    let dir = tempfile::tempdir().unwrap();
    let (full, half, again) = (
        dir.path().join("f32.safetensors"),
        dir.path().join("f16.safetensors"),
        dir.path().join("again.safetensors"),
    );
    let f16 = ExportOptions {
        language: LanguageKept::All,
        precision: Precision::F16,
    };
    save_safetensors(&agent, &c, &full).unwrap();
    save_safetensors_with(&agent, &c, &half, f16).unwrap();
    let size = |p: &Path| std::fs::metadata(p).unwrap().len() as f64;
    let ratio = size(&half) / size(&full);
    assert!((0.45..0.55).contains(&ratio), "f16 / f32 size {ratio:.3}");
    assert_eq!(
        read_metadata(&half)
            .unwrap()
            .get("precision")
            .map(String::as_str),
        Some("f16")
    );
    assert!(!read_metadata(&full).unwrap().contains_key("precision"));
    let bytes = std::fs::read(&half).unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    for (name, t) in st.tensors() {
        assert_eq!(t.dtype(), safetensors::Dtype::F16, "{name}");
    }
    // Loaded, every weight is the f32 weight rounded to the nearest f16, widened back.
    let (back, _) = load_safetensors(&half, &dev).unwrap();
    let ffn = |a: &me_model::Agent| -> Vec<f32> {
        a.cross[0]
            .ffn_out
            .weight
            .val()
            .into_data()
            .try_to_vec()
            .unwrap()
    };
    let rounded: Vec<f32> = ffn(&agent)
        .iter()
        .map(|&w| burn::tensor::f16::from_f32(w).to_f32())
        .collect();
    assert_eq!(ffn(&back), rounded);
    assert_ne!(ffn(&back), ffn(&agent), "f16 rounds some weight");
    // ... so its decisions are the f32 agent's within rounding.
    let (a, b) = (logits(&agent, &c, &dev), logits(&back, &c, &dev));
    let worst = a
        .iter()
        .zip(&b)
        .filter(|(x, _)| x.is_finite())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-2, "logits differ by {worst}");
    // A loaded f16 export written again in f16 holds the same tensors, bit for bit (the
    // header's metadata order may differ).
    save_safetensors_with(&back, &c, &again, f16).unwrap();
    let bytes_again = std::fs::read(&again).unwrap();
    let st_again = safetensors::SafeTensors::deserialize(&bytes_again).unwrap();
    assert_eq!(st_again.len(), st.len());
    for (name, t) in st.tensors() {
        let u = st_again.tensor(&name).unwrap();
        assert!(
            u.shape() == t.shape() && u.data() == t.data(),
            "{name} differs"
        );
    }
}
