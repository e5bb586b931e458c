//! What an export keeps: the language encoder's top layers only, checked against the file's
//! metadata, and f16 weights.

mod common;

use burn::prelude::*;
use common::{config, device, logits};
use me_model::agent::AgentConfig;
use me_model::io::{load_safetensors, load_weights, save_safetensors};
use std::path::Path;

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
