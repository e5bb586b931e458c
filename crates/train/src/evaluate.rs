//! Evaluation on a split (issue 4, item 8): the agent of Algorithm 1 with greedy exploration
//! and the chosen exploitation policy, scored with the standard metrics.

use crate::error::Result;
use crate::exploit::ExploitPolicy;
use crate::grounding::chance_grounding;
use crate::language::WordCache;
use crate::rollout::{rollout, Drive, RolloutInputs, RolloutOptions};
use crate::setup::{EpisodeInfo, Setup};
use crate::trainer::derived_seed;
use burn::prelude::*;
use me_env::batch::BatchEnv;
use me_env::score::{score_split, EpisodeScore, Prediction, Summary};
use me_env::Episode;
use me_model::Agent;
use me_report::record::EpisodeRecord;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

pub struct EvalOutput {
    pub predictions: Vec<Prediction>,
    pub records: Vec<EpisodeRecord>,
    /// Scores, when the split has goals.
    pub scored: Option<(Summary, Vec<EpisodeScore>)>,
    /// RGS (REVERIE) or FSR (SOON) of a random object at the same stops
    /// ([`chance_grounding`]), when the split is scored and has targets.
    pub chance_grounding: Option<f64>,
}

/// One evaluated batch: its predictions and episode records.
type BatchOutput = (Vec<Prediction>, Vec<EpisodeRecord>);

/// Runs `agent` (in validation mode) over `episodes` in batches of `batch`; `tick(n)` after
/// every batch of `n` episodes; `language` caches the instruction encodings (the agent does
/// not change during an evaluation, so [`WordCache::frozen`] is always right here). The
/// `random` policy draws from `seed` (batch `k > 0` from a seed derived from it). The batches
/// run on `train.workers` threads.
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    setup: &Setup,
    agent: &Agent,
    language: &WordCache,
    device: &Device,
    episodes: &[Episode],
    infos: &[EpisodeInfo],
    policy: ExploitPolicy,
    batch: usize,
    seed: u64,
    tick: &(dyn Fn(usize) + Sync),
) -> Result<EvalOutput> {
    let opts = RolloutOptions {
        drive: Drive::Argmax,
        exploit: policy,
        max_steps: setup.config.train.max_steps,
        ground: setup.grounds(),
        names: setup.names.as_deref(),
        words: setup.match_words.as_deref(),
        feature_dropout: 0.0,
        scorer: setup.scorer(),
    };
    // Every instruction of the split, encoded in calls of equal-length instructions.
    let all: Vec<&[u32]> = infos.iter().map(|i| i.tokens.as_slice()).collect();
    let workers = setup.config.train.workers;
    language.prefill_on(agent, &all, device, workers);
    let chunks: Vec<(&[Episode], &[EpisodeInfo])> =
        episodes.chunks(batch).zip(infos.chunks(batch)).collect();
    // Batches go to `train.workers` threads in turn; batch `k` draws from its own seed, so
    // the results do not depend on the worker count.
    let run = |k: usize| -> Result<BatchOutput> {
        let (eps, inf) = chunks[k];
        let mut rng = ChaCha8Rng::seed_from_u64(match k {
            0 => seed,
            k => derived_seed(seed, "eval-batch", k),
        });
        let mut env = BatchEnv::new(
            setup.loaded.world.clone(),
            setup.features.clone(),
            eps.to_vec(),
        )?;
        let x = RolloutInputs {
            agent,
            infos: inf,
            spectra: &setup.spectra,
            language,
            opts,
            device,
        };
        let r = rollout(x, &mut env, &mut rng)?;
        tick(eps.len());
        Ok((env.predictions(), r.records))
    };
    let workers = workers.clamp(1, chunks.len().max(1));
    let next = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<Result<BatchOutput>>>> =
        chunks.iter().map(|_| Mutex::new(None)).collect();
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                if k >= chunks.len() {
                    break;
                }
                let r = run(k);
                *slots[k].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
            });
        }
    });
    let (mut predictions, mut records) = (Vec::new(), Vec::new());
    for slot in slots {
        let r = slot.into_inner().unwrap_or_else(|e| e.into_inner());
        let (p, rec) = r.expect("every batch ran")?;
        predictions.extend(p);
        records.extend(rec);
    }
    let scored = if episodes.iter().all(Episode::has_goal) {
        Some(score_split(
            &setup.loaded.world,
            episodes,
            &predictions,
            Path::new("<agent predictions>"),
        )?)
    } else {
        None
    };
    let chance_grounding = scored.as_ref().and_then(|(_, per)| {
        chance_grounding(&setup.loaded.world.annotations, episodes, &predictions, per)
    });
    Ok(EvalOutput {
        predictions,
        records,
        scored,
        chance_grounding,
    })
}

/// The `n` episodes evaluated during training: evenly spread over the split (all when 0).
pub fn eval_subset(episodes: Vec<Episode>, n: usize) -> Vec<Episode> {
    if n == 0 || n >= episodes.len() {
        return episodes;
    }
    let step = episodes.len() as f64 / n as f64;
    (0..n)
        .map(|k| episodes[(k as f64 * step) as usize].clone())
        .collect()
}
