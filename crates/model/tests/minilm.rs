//! The pretrained MiniLM encoder matches an independent NumPy forward pass
//! (scripts/reference/minilm_numpy.py, fixture in tests/fixtures) to 1e-4. Needs the weights
//! in $METAEXPLORE_DATA/minilm-l6 (not committed); skips without them.

use me_model::lang::{BertConfig, BertEncoder};
use me_model::tokenizer::InstructionTokenizer;
use std::path::PathBuf;

fn model_dir() -> Option<PathBuf> {
    let d = PathBuf::from(std::env::var_os("METAEXPLORE_DATA")?).join("minilm-l6");
    d.join("model.safetensors").exists().then_some(d)
}

#[test]
fn minilm_sentence_embedding_matches_the_reference() {
    let Some(dir) = model_dir() else {
        eprintln!("skipped: METAEXPLORE_DATA/minilm-l6 is not available");
        return;
    };
    let fixture: serde_json::Value =
        serde_json::from_str(include_str!("fixtures/minilm_reference.json")).unwrap();
    let text = fixture["text"].as_str().unwrap();
    let tok = InstructionTokenizer::from_file(&dir.join("tokenizer.json"), 80).unwrap();
    let ids = tok.encode(text).unwrap();
    let want_ids: Vec<u32> = fixture["ids"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as u32)
        .collect();
    assert_eq!(ids, want_ids, "tokenization");

    let dev = me_model::DeviceKind::Ndarray.device(false);
    let cfg = BertConfig::from_hf_json(&dir.join("config.json"))
        .unwrap()
        .with_dropout(0.0);
    assert_eq!((cfg.layers, cfg.hidden, cfg.heads), (6, 384, 12));
    let mut enc = cfg.init(&dev);
    enc.load_hf_safetensors(&dir.join("model.safetensors"))
        .unwrap();
    let batch = tok.encode_batch(&[text, "stop"]).unwrap();
    let (ids, mask) = batch.tensors(&dev);
    let x = enc.forward(ids, mask.clone());
    let pooled: Vec<f32> = BertEncoder::mean_pool(x, mask)
        .into_data()
        .try_to_vec()
        .unwrap();
    let want: Vec<f64> = fixture["mean_pooled"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let worst = pooled[..384]
        .iter()
        .zip(&want)
        .map(|(a, b)| (*a as f64 - b).abs())
        .fold(0.0, f64::max);
    eprintln!("MiniLM mean-pooled embedding: max |rust - numpy| = {worst:.2e}");
    assert!(worst < 1e-4, "max abs difference {worst}");
}

#[test]
fn loading_minilm_into_the_wrong_shape_lists_the_mismatches() {
    let Some(dir) = model_dir() else {
        eprintln!("skipped: METAEXPLORE_DATA/minilm-l6 is not available");
        return;
    };
    let dev = me_model::DeviceKind::Ndarray.device(false);
    let mut enc = BertConfig::new().with_layers(7).with_hidden(384).init(&dev);
    let msg = enc
        .load_hf_safetensors(&dir.join("model.safetensors"))
        .unwrap_err()
        .to_string();
    assert!(msg.contains("missing tensor layers.6."), "{msg}");
    let mut enc = BertConfig::new().with_vocab_size(1000).init(&dev);
    let msg = enc
        .load_hf_safetensors(&dir.join("model.safetensors"))
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("word.weight") && msg.to_lowercase().contains("shape"),
        "{msg}"
    );
}
