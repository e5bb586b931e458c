//! The committed word-level tokenizer of the synthetic demo covers every instruction the
//! default synthetic world (and its unseen houses) produces: no [UNK].

use me_env::synth::{SynthConfig, SynthWorld};
use me_model::tokenizer::InstructionTokenizer;

#[test]
fn synthetic_instructions_have_no_unknown_words() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/synth_tokenizer.json");
    let tok = InstructionTokenizer::from_file(std::path::Path::new(path), 80).unwrap();
    let unk = 1; // [UNK] follows [PAD] in scripts/make_synth_vocab.py
    for seed in [7, 11] {
        let world = SynthWorld::generate(&SynthConfig {
            seed,
            ..Default::default()
        });
        for (split, eps) in &world.splits {
            for e in eps {
                let ids = tok.encode(&e.instruction).unwrap();
                assert!(
                    !ids.contains(&unk),
                    "seed {seed} {split} {}: {:?}",
                    e.instr_id,
                    e.instruction
                );
                assert_eq!(ids[0], 2, "[CLS] first");
            }
        }
    }
}

/// The same for the synthetic SOON task and its tokenizer (configs/soon_demo.toml).
#[test]
fn synthetic_soon_instructions_have_no_unknown_words() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/synth_soon_tokenizer.json"
    );
    let tok = InstructionTokenizer::from_file(std::path::Path::new(path), 80).unwrap();
    for seed in [7, 11] {
        let world = SynthWorld::generate(&SynthConfig {
            seed,
            ..Default::default()
        });
        for split in world.soon.keys() {
            for e in world.soon_episodes(split).unwrap() {
                let ids = tok.encode(&e.instruction).unwrap();
                assert!(
                    !ids.contains(&1),
                    "seed {seed} {split}: {:?}",
                    e.instruction
                );
            }
        }
    }
}
