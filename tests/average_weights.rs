//! `scripts/diagnose/average_weights.py` on committed exports: the average of an agent with
//! itself is that agent, of two fine-tunes the tensor-wise mean; another architecture is
//! refused by name and leaves nothing behind.

mod common;
use common::*;
use safetensors::SafeTensors;
use std::path::Path;

fn average(out: &Path, inputs: &[&str]) -> std::process::Output {
    let mut args = vec![
        "scripts/diagnose/average_weights.py".to_string(),
        s(out).to_string(),
    ];
    args.extend(inputs.iter().map(|p| p.to_string()));
    std::process::Command::new("python3")
        .args(&args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

fn floats(bytes: &[u8], name: &str) -> Vec<f32> {
    let st = SafeTensors::deserialize(bytes).unwrap();
    let t = st.tensor(name).unwrap();
    t.data()
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

#[test]
fn averages_are_tensor_wise_means_of_one_architecture() {
    if !python_has("numpy, safetensors") {
        eprintln!("skipped: python3 with numpy and safetensors is not available");
        return;
    }
    let a = "checkpoints/published/r2r_match_envdrop_long2/agent.safetensors";
    let b = "checkpoints/experiments/r2r_match_envdrop_long3/ema.safetensors";
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();

    let same = dir.path().join("same.safetensors");
    let o = average(&same, &[a, a]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (ab, sb) = (
        std::fs::read(root.join(a)).unwrap(),
        std::fs::read(&same).unwrap(),
    );
    // A tensor DAgger trains (the critic learns only in A2C).
    let name = "cross.0.cross.query.weight";
    assert_eq!(
        floats(&ab, name),
        floats(&sb, name),
        "an agent averaged with itself"
    );
    let n = SafeTensors::deserialize(&ab).unwrap().len();
    assert_eq!(
        SafeTensors::deserialize(&sb).unwrap().len(),
        n,
        "every tensor kept"
    );

    let mean = dir.path().join("mean.safetensors");
    let o = average(&mean, &[a, b]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bb = std::fs::read(root.join(b)).unwrap();
    let mb = std::fs::read(&mean).unwrap();
    let (x, y, m) = (floats(&ab, name), floats(&bb, name), floats(&mb, name));
    assert!(
        x.iter().zip(&y).any(|(p, q)| p != q),
        "two different agents"
    );
    for ((p, q), r) in x.iter().zip(&y).zip(&m) {
        assert!(
            (0.5 * (p + q) - r).abs() <= 1e-6 * (1.0 + r.abs()),
            "{p} {q} {r}"
        );
    }
    // The output keeps the architecture, so `eval` loads it as the first input.
    let meta = |bytes: &[u8]| {
        let (_, m) = SafeTensors::read_metadata(bytes).unwrap();
        m.metadata().clone().unwrap()["config"].clone()
    };
    assert_eq!(meta(&mb), meta(&ab));

    // The first published agent has another architecture.
    let other = "checkpoints/published/r2r/agent.safetensors";
    let refused = dir.path().join("refused.safetensors");
    let o = average(&refused, &[a, other]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("published/r2r/agent.safetensors"),
        "{}",
        stderr(&o)
    );
    assert!(!refused.exists());
}
