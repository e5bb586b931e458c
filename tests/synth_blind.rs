//! The blindness check on the synthetic world: the demo agent, trained with `configs/demo.toml`,
//! must lose SR on val_unseen when every view feature is zeroed (`eval --blind`). The test
//! fails if the visual pathway is cut anywhere between the features and the policy.

mod common;
use common::*;

#[test]
fn a_trained_demo_agent_loses_sr_when_blinded() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let run_dir = dir.path().join("demo");
    ok(&[
        "train",
        "--config",
        s(&root.join("configs/demo.toml")),
        "--out",
        s(&run_dir),
    ]);
    let eval_dir = dir.path().join("eval");
    ok(&[
        "eval",
        "--config",
        s(&root.join("configs/demo.toml")),
        "--checkpoint",
        s(&run_dir.join("best.bpk")),
        "--split",
        "val_unseen",
        "--exploit",
        "none",
        "--blind",
        "--out",
        s(&eval_dir),
    ]);
    let drops = json(&std::fs::read_to_string(eval_dir.join("blindness.json")).unwrap());
    let d = &drops[0];
    assert_eq!(d["exploit"], "none");
    let drop = d["sr_drop"].as_f64().unwrap();
    eprintln!(
        "demo val_unseen SR {} -> {} blinded",
        d["sr"], d["blind_sr"]
    );
    assert!(
        drop >= 5.0,
        "zeroed features cost only {drop} SR: the agent does not use what it sees"
    );
}
