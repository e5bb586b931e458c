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
