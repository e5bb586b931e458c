//! Seeding. Its own test binary: burn's RNG may be global, so a test running beside it in the
//! same process could draw numbers between the seed and the initialisation.

use me_model::agent::AgentConfig;
use me_model::io::save_safetensors;

/// One seed makes the initial weights repeatable (the training loop seeds the device).
#[test]
fn seeding_the_device_makes_initialisation_repeatable() {
    let c = AgentConfig::small(40).with_dropout(0.0);
    let tmp = tempfile::tempdir().unwrap();
    for kind in [me_model::DeviceKind::Ndarray, me_model::DeviceKind::Flex] {
        let dev = kind.device(false);
        let weights = |seed: u64, name: &str| {
            dev.seed(seed);
            let p = tmp.path().join(name);
            save_safetensors(&c.init(&dev), &c, &p).unwrap();
            let bytes = std::fs::read(&p).unwrap();
            let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
            st.tensor("lang.layers.0.attn.query.weight")
                .unwrap()
                .data()
                .to_vec()
        };
        let (a, b, other) = (weights(3, "a"), weights(3, "b"), weights(4, "c"));
        assert_eq!(a, b, "{kind:?}: same seed, same weights");
        assert_ne!(a, other, "{kind:?}: another seed, other weights");
    }
}
