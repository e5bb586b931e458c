//! The committed checkpoints under `checkpoints/published/` (docs/RESULTS.md) still evaluate
//! to the numbers they were published with, on the real data (skipped without
//! METAEXPLORE_DATA). A change that moves them must regenerate RESULTS.md (scripts/results.sh).

mod common;
use common::*;

/// The committed R2R checkpoint (docs/RESULTS.md) still evaluates to the numbers it was
/// published with: these are its first 48 evenly spread val_unseen episodes, measured with
/// `eval --limit 48` at the revision RESULTS.md names. A change that moves them must
/// regenerate RESULTS.md (scripts/results.sh).
#[test]
fn the_published_r2r_checkpoint_reproduces_its_numbers() {
    published_reproduces(
        "configs/r2r_dagger.toml",
        "checkpoints/published/r2r/agent.safetensors",
        48,
        &[
            ("sr", 18.75),
            ("spl", 14.691603725935915),
            ("tl", 16.18079437872657),
            ("ne", 8.489139894350204),
            ("osr", 39.58333333333333),
        ],
    );
}

#[test]
fn the_published_reverie_checkpoint_reproduces_its_numbers() {
    published_reproduces(
        "configs/reverie.toml",
        "checkpoints/published/reverie/agent.safetensors",
        96,
        &[
            ("sr", 12.5),
            ("spl", 10.975420612664676),
            ("rgs", 1.0416666666666665),
            ("tl", 12.792360389225282),
            ("osr", 20.833333333333336),
        ],
    );
}

/// The word-match agents (`data.word_match`, docs/RESULTS.md "Blindness" item 9 and "REVERIE:
/// grounding that reads the words"), measured with `eval --limit` when they were published.
#[test]
fn the_published_r2r_match_checkpoint_reproduces_its_numbers() {
    published_reproduces(
        "configs/r2r_match_dagger.toml",
        "checkpoints/published/r2r_match/agent.safetensors",
        48,
        &[
            ("sr", 29.166666666666668),
            ("spl", 21.546005325293425),
            ("tl", 18.65315143001133),
            ("ne", 7.362363733702822),
            ("osr", 50.0),
        ],
    );
}

/// The word-match agent after 4,500 more DAgger iterations (docs/RESULTS.md "A longer DAgger
/// run"), selected by val_seen SPL.
#[test]
fn the_published_r2r_match_long_checkpoint_reproduces_its_numbers() {
    published_reproduces(
        "checkpoints/published/r2r_match_long/run-config.toml",
        "checkpoints/published/r2r_match_long/agent.safetensors",
        48,
        &[
            ("sr", 25.0),
            ("spl", 18.105098512982764),
            ("tl", 21.10244520813278),
            ("ne", 6.858837393559592),
            ("osr", 58.333333333333336),
        ],
    );
}

/// The long agent trained on with a moving average of its weights (docs/RESULTS.md "Weight
/// averaging: R2R"), the average selected by val_seen SPL at 3,000; its config ends episodes at
/// the most confident stop.
#[test]
fn the_published_r2r_match_ema_checkpoint_reproduces_its_numbers() {
    published_reproduces(
        "checkpoints/published/r2r_match_ema/run-config.toml",
        "checkpoints/published/r2r_match_ema/agent.safetensors",
        48,
        &[
            ("sr", 54.166666666666664),
            ("spl", 30.092168117514273),
            ("ndtw", 35.63068143484727),
            ("tl", 23.80880155582705),
        ],
    );
}

/// The same run to the end of its schedule (docs/RESULTS.md "The stop threshold"), its best
/// average at 8,000, evaluated with the stop threshold chosen on val_seen.
#[test]
fn the_published_r2r_match_ema8k_checkpoint_reproduces_its_numbers() {
    published_reproduces_with(
        "checkpoints/published/r2r_match_ema8k/run-config.toml",
        "checkpoints/published/r2r_match_ema8k/agent.safetensors",
        48,
        &["--stop-threshold", "0.2"],
        &[
            ("sr", 43.75),
            ("spl", 29.651564518809675),
            ("ndtw", 40.50233772739368),
            ("tl", 18.35141013672928),
        ],
    );
}

/// `r2r_match_ema8k` trained on for 2,000 iterations with feature dropout 0.3 (docs/RESULTS.md,
/// "Two fine-tunes of r2r_match_ema8k"), its average at 2,000, with the stop threshold 0.2
/// chosen on val_seen.
#[test]
fn the_published_r2r_match_envdrop_checkpoint_reproduces_its_numbers() {
    published_reproduces_with(
        "checkpoints/published/r2r_match_envdrop/run-config.toml",
        "checkpoints/published/r2r_match_envdrop/agent.safetensors",
        48,
        &["--stop-threshold", "0.2"],
        &[
            ("sr", 50.0),
            ("spl", 36.53701200031352),
            ("ndtw", 46.56260845310792),
            ("tl", 16.807422133515697),
        ],
    );
}

/// `r2r_match_envdrop` trained 4,000 iterations more with feature dropout 0.3 (docs/RESULTS.md,
/// "A longer run with feature dropout"), its average at 3,000, with the stop threshold 0.2
/// chosen on val_seen.
#[test]
fn the_published_r2r_match_envdrop_long_checkpoint_reproduces_its_numbers() {
    published_reproduces_with(
        "checkpoints/published/r2r_match_envdrop_long/run-config.toml",
        "checkpoints/published/r2r_match_envdrop_long/agent.safetensors",
        48,
        &["--stop-threshold", "0.2"],
        &[
            ("sr", 50.0),
            ("spl", 37.554967841874316),
            ("ndtw", 48.46282097512858),
            ("tl", 16.61777365864641),
        ],
    );
}

/// `r2r_match_envdrop_long` trained 3,000 iterations more (docs/RESULTS.md, "The mode gate"),
/// its average at 1,500, with the gate (0.1) and the stop threshold (0.2) chosen on val_seen.
#[test]
fn the_published_r2r_match_envdrop_long2_checkpoint_reproduces_its_numbers() {
    published_reproduces_with(
        "checkpoints/published/r2r_match_envdrop_long2/run-config.toml",
        "checkpoints/published/r2r_match_envdrop_long2/agent.safetensors",
        48,
        &["--stop-threshold", "0.2", "--explore-gate", "0.1"],
        &[
            ("sr", 54.166666666666664),
            ("spl", 42.816000765562755),
            ("ndtw", 52.363619391230095),
            ("tl", 13.134892208627472),
        ],
    );
}

/// `configs/r2r_match_deep.toml` from scratch, 16,000 iterations in one schedule (docs/RESULTS.md,
/// "DUET's depths from scratch"): its best average (14,000, by the run's val_seen selection),
/// an f16 export, with the gate and threshold of the published chain.
#[test]
fn the_published_r2r_match_deep_checkpoint_reproduces_its_numbers() {
    published_reproduces_with(
        "checkpoints/published/r2r_match_deep/run-config.toml",
        "checkpoints/published/r2r_match_deep/agent.safetensors",
        48,
        &["--stop-threshold", "0.2", "--explore-gate", "0.1"],
        &[
            ("sr", 52.083333333333336),
            ("spl", 46.058315168889),
            ("ndtw", 52.87905433274691),
            ("tl", 13.385879283426389),
        ],
    );
}

/// The ensemble of the two published R2R agents (docs/RESULTS.md "Ensembles"): the deep agent
/// with the chain's, their decisions averaged, at the members' gate and threshold.
#[test]
fn the_ensemble_of_the_published_r2r_agents_reproduces_its_numbers() {
    deep_ensemble_reproduces(
        "checkpoints/published/r2r_match_envdrop_long2/agent.safetensors",
        &[
            ("sr", 54.166666666666664),
            ("spl", 44.631726099007466),
            ("ndtw", 53.00768465301998),
            ("tl", 11.619365902757972),
        ],
    );
}

/// `configs/r2r_match_deep_s1.toml`, the deep recipe with seed 1 (docs/RESULTS.md "A second
/// seed"): its selection, the average at 16,000, at the deep agent's gate and threshold.
#[test]
fn the_published_r2r_match_deep_s1_checkpoint_reproduces_its_numbers() {
    published_reproduces_with(
        "checkpoints/published/r2r_match_deep_s1/run-config.toml",
        "checkpoints/published/r2r_match_deep_s1/agent.safetensors",
        48,
        &["--stop-threshold", "0.2", "--explore-gate", "0.1"],
        &[
            ("sr", 52.083333333333336),
            ("spl", 40.7621494880726),
            ("ndtw", 47.68015493025889),
            ("tl", 16.27888222934181),
        ],
    );
}

/// `configs/r2r_match_distill.toml`, the three-agent ensemble distilled into the deep agent
/// (docs/RESULTS.md "Distilling the ensemble into one agent"): its selection, the average at
/// 3,000, at the members' gate and threshold.
#[test]
fn the_published_r2r_match_distill_checkpoint_reproduces_its_numbers() {
    published_reproduces_with(
        "checkpoints/published/r2r_match_distill/run-config.toml",
        "checkpoints/published/r2r_match_distill/agent.safetensors",
        48,
        &["--stop-threshold", "0.2", "--explore-gate", "0.1"],
        &[
            ("sr", 52.083333333333336),
            ("spl", 42.98210038144053),
            ("ndtw", 51.68840853144958),
            ("tl", 12.252369743927046),
        ],
    );
}

/// The deep agent, its second seed (`checkpoints/published/r2r_match_deep_s1`, the run's
/// selection) and the chain's agent as one ensemble (docs/RESULTS.md "A second seed"), at the
/// members' gate and threshold.
#[test]
fn the_ensemble_with_the_deep_agents_second_seed_reproduces_its_numbers() {
    deep_ensemble_reproduces(
        "checkpoints/published/r2r_match_deep_s1/agent.safetensors,\
         checkpoints/published/r2r_match_envdrop_long2/agent.safetensors",
        &[
            ("sr", 52.083333333333336),
            ("spl", 40.52463051699),
            ("ndtw", 50.29294848371948),
            ("tl", 12.598478882380888),
        ],
    );
}

#[test]
fn the_published_reverie_match_checkpoint_reproduces_its_numbers() {
    published_reproduces(
        "configs/reverie_match.toml",
        "checkpoints/published/reverie_match/agent.safetensors",
        96,
        &[
            ("sr", 25.0),
            ("spl", 21.799642948109728),
            ("rgs", 16.666666666666664),
            ("rgspl", 15.08637941107224),
            ("tl", 14.850256086247308),
        ],
    );
}

/// The word-match REVERIE agent after DAgger (docs/RESULTS.md "REVERIE: DAgger from the
/// word-match agent"), selected by val_seen SPL at 4,450; its config ends episodes at the most
/// confident stop.
#[test]
fn the_published_reverie_match_dagger_checkpoint_reproduces_its_numbers() {
    published_reproduces(
        "checkpoints/published/reverie_match_dagger/run-config.toml",
        "checkpoints/published/reverie_match_dagger/agent.safetensors",
        96,
        &[
            ("sr", 39.58333333333333),
            ("spl", 25.368921581520777),
            ("rgs", 29.166666666666668),
            ("rgspl", 18.761243107563654),
            ("tl", 22.858871475889547),
        ],
    );
}

/// The same agent trained on with a moving average of its weights (docs/RESULTS.md,
/// "Weight averaging"): `configs/reverie_match_ema.toml`'s average at 3,500, selected by
/// val_seen SPL.
#[test]
fn the_published_reverie_match_ema_checkpoint_reproduces_its_numbers() {
    published_reproduces(
        "checkpoints/published/reverie_match_ema/run-config.toml",
        "checkpoints/published/reverie_match_ema/agent.safetensors",
        96,
        &[
            ("sr", 39.58333333333333),
            ("spl", 26.432887717439485),
            ("rgs", 29.166666666666668),
            ("rgspl", 20.518754245099505),
            ("tl", 22.16438168210892),
        ],
    );
}

/// `eval --exploit spectral` of a committed checkpoint on `limit` val_unseen episodes gives
/// the metrics measured when it was published (docs/RESULTS.md).
fn published_reproduces(config: &str, checkpoint: &str, limit: usize, want: &[(&str, f64)]) {
    published_reproduces_with(config, checkpoint, limit, &[], want);
}

/// The published deep agent with `members` (`--ensemble`), at the members' gate (0.1) and
/// threshold (0.2), on 48 val_unseen episodes.
fn deep_ensemble_reproduces(members: &str, want: &[(&str, f64)]) {
    published_reproduces_with(
        "checkpoints/published/r2r_match_deep/run-config.toml",
        "checkpoints/published/r2r_match_deep/agent.safetensors",
        48,
        &[
            "--stop-threshold",
            "0.2",
            "--explore-gate",
            "0.1",
            "--ensemble",
            members,
        ],
        want,
    );
}

/// [`published_reproduces`] with `extra` eval flags.
fn published_reproduces_with(
    config: &str,
    checkpoint: &str,
    limit: usize,
    extra: &[&str],
    want: &[(&str, f64)],
) {
    let Some(data) = data_with_minilm() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let m = published_eval(&data, config, checkpoint, limit, extra, dir.path());
    assert_metrics(checkpoint, &m[0]["metrics"], want);
}
