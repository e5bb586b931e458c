//! What the crate's integration tests share: a small synthetic world, its first training
//! episodes and the options of a training-like rollout.

use me_env::Episode;
use me_train::config::RunConfig;
use me_train::exploit::ExploitPolicy;
use me_train::rollout::{Drive, RolloutOptions};
use me_train::setup::{EpisodeInfo, Setup};
use me_train::walk::StopRule;
use std::path::Path;

/// `configs/<config>` with `configs/<tokenizer>`, dropout off, on two training houses and one
/// unseen, four paths per house.
pub fn setup_of(config: &str, tokenizer: &str) -> Setup {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut c = RunConfig::load(&root.join("configs").join(config)).unwrap();
    c.model.tokenizer = root.join("configs").join(tokenizer);
    c.model.dropout = 0.0;
    c.data.synth.train_houses = 2;
    c.data.synth.unseen_houses = 1;
    c.data.synth.train_paths_per_house = 4;
    Setup::open(c, &|_| {}).unwrap()
}

/// The first `n` training episodes, prepared.
pub fn train_episodes(setup: &Setup, n: usize) -> (Vec<Episode>, Vec<EpisodeInfo>) {
    let eps: Vec<_> = setup
        .episodes("train")
        .unwrap()
        .into_iter()
        .take(n)
        .collect();
    let infos = setup.prepare(&eps).unwrap();
    (eps, infos)
}

/// The options of a rollout of `setup` driven by `drive`, as a training rollout decides: no
/// exploitation, no feature dropout, each episode ending where it stops.
pub fn options(setup: &Setup, drive: Drive) -> RolloutOptions<'_> {
    RolloutOptions {
        drive,
        exploit: ExploitPolicy::None,
        max_steps: setup.config.train.max_steps,
        ground: setup.grounds(),
        names: setup.names.as_deref(),
        words: setup.match_words.as_deref(),
        feature_dropout: 0.0,
        scorer: setup.scorer(),
        stop_rule: StopRule::Here,
        stop_threshold: None,
        explore_gate: 0.5,
        travel_cost: 0.0,
    }
}
