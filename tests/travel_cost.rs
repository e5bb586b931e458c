//! The greedy choice's travel cost (`train.travel_cost`, `eval --travel-cost`) on the synthetic
//! world: cost 0 walks exactly as the plain argmax, a cost that outweighs any odds stops every
//! episode where it starts (the stop token walks no metres), the cost is reported, and a
//! negative one is refused by name, on the command line as in the config.

mod common;
use common::*;

#[test]
fn the_travel_cost_charges_the_greedy_choice_for_its_metres() {
    let dir = tempfile::tempdir().unwrap();
    let (cfg, ck) = trained_tiny(dir.path());
    let at = |name: &str| dir.path().join(name);
    let eval = |out: &str, extra: &[&str]| {
        let mut args = vec!["eval", "--config", &cfg, "--checkpoint", s(&ck)];
        args.extend(["--split", "val_unseen", "--exploit", "none", "--json"]);
        let out = at(out);
        args.extend(["--out", s(&out)]);
        args.extend(extra);
        json(&ok(&args))[0].clone()
    };
    let preds =
        |d: &str| std::fs::read_to_string(at(d).join("val_unseen.none.predictions.json")).unwrap();

    let plain = eval("plain", &[]);
    assert_eq!(plain["travel_cost"], 0.0, "off by default");
    let zero = eval("zero", &["--travel-cost", "0"]);
    assert_eq!(zero["metrics"], plain["metrics"]);
    assert_eq!(preds("zero"), preds("plain"));
    assert!(
        plain["metrics"]["tl"].as_f64().unwrap() > 0.0,
        "the plain agent walks"
    );

    // 1,000 nats per metre outweigh any probability ratio the model gives: every first
    // decision is the stop, which walks nowhere.
    let huge = eval("huge", &["--travel-cost", "1000"]);
    assert_eq!(huge["travel_cost"], 1000.0);
    assert_eq!(huge["metrics"]["tl"], 0.0, "{huge}");
    let md = std::fs::read_to_string(at("huge").join("eval.md")).unwrap();
    assert!(md.contains("Travel cost: 1000"), "{md}");

    // A negative cost is refused by name, as a flag and as a config key.
    let mut args = vec!["eval", "--config", &cfg, "--checkpoint", s(&ck)];
    // (`=`: clap reads a bare `-0.5` as a flag.)
    args.extend(["--split", "val_unseen", "--travel-cost=-0.5"]);
    fails(&args, &["--travel-cost -0.5"]);
    let bad = at("bad.toml");
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(&bad, text.replace("[train]", "[train]\ntravel_cost = -1.0")).unwrap();
    fails(
        &["eval", "--config", s(&bad), "--checkpoint", s(&ck)],
        &["train.travel_cost = -1"],
    );
}
