//! Evaluation on a split (issue 4, item 8): the agent of Algorithm 1 with greedy exploration
//! and the chosen exploitation policy, scored with the standard metrics.

use crate::ensemble::Member;
use crate::error::Result;
use crate::exploit::ExploitPolicy;
use crate::grounding::chance_grounding;
use crate::language::WordCache;
use crate::rollout::{rollout, Drive, RolloutInputs, RolloutOptions};
use crate::setup::{EpisodeInfo, Setup};
use crate::threads::in_turn;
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

/// An agent (in validation mode) ready to evaluate, with its instruction cache (the agent
/// does not change during an evaluation, so [`WordCache::frozen`] is always right here) and
/// its device. Batches of `train.eval_batch` run on `train.workers` threads; the `random`
/// policy draws from the config's `seed` (batch `k > 0` from a seed derived from it).
pub struct Evaluator<'a> {
    pub setup: &'a Setup,
    pub agent: &'a Agent,
    pub language: &'a WordCache,
    /// More agents averaged with `agent` at every decision ([`crate::ensemble`]; empty for
    /// one agent).
    pub ensemble: &'a [Member<'a>],
    pub device: &'a Device,
}

impl Evaluator<'_> {
    /// Runs the agent over `episodes` with `policy` and scores it; `tick(n)` after every
    /// batch of `n` episodes.
    pub fn evaluate(
        &self,
        episodes: &[Episode],
        infos: &[EpisodeInfo],
        policy: ExploitPolicy,
        tick: &(dyn Fn(usize) + Sync),
    ) -> Result<EvalOutput> {
        let c = &self.setup.config;
        // Every instruction of the split, encoded in calls of equal-length instructions.
        let all: Vec<&[u32]> = infos.iter().map(|i| i.tokens.as_slice()).collect();
        self.language
            .prefill_on(self.agent, &all, self.device, c.train.workers);
        for m in self.ensemble {
            m.language
                .prefill_on(m.agent, &all, self.device, c.train.workers);
        }
        let chunks: Vec<(&[Episode], &[EpisodeInfo])> = episodes
            .chunks(c.train.eval_batch)
            .zip(infos.chunks(c.train.eval_batch))
            .collect();
        let outputs: Vec<Result<BatchOutput>> = in_turn(chunks.len(), c.train.workers, |k| {
            let (eps, inf) = chunks[k];
            let out = self.batch(k, eps, inf, policy)?;
            tick(eps.len());
            Ok(out)
        });
        let (mut predictions, mut records) = (Vec::new(), Vec::new());
        for r in outputs {
            let (p, rec) = r?;
            predictions.extend(p);
            records.extend(rec);
        }
        self.scored(episodes, predictions, records)
    }

    /// Batch `k` of an evaluation, on its own seed (so the results do not depend on the
    /// worker count).
    fn batch(
        &self,
        k: usize,
        eps: &[Episode],
        infos: &[EpisodeInfo],
        policy: ExploitPolicy,
    ) -> Result<BatchOutput> {
        let s = self.setup;
        let seed = s.config.seed;
        let mut rng = ChaCha8Rng::seed_from_u64(match k {
            0 => seed,
            k => derived_seed(seed, "eval-batch", k),
        });
        let mut env = BatchEnv::new(s.loaded.world.clone(), s.features.clone(), eps.to_vec())?;
        let x = RolloutInputs {
            agent: self.agent,
            ensemble: self.ensemble,
            teachers: &[],
            infos,
            spectra: &s.spectra,
            language: self.language,
            opts: RolloutOptions {
                drive: Drive::Argmax,
                exploit: policy,
                max_steps: s.config.train.max_steps,
                ground: s.grounds(),
                names: s.names.as_deref(),
                words: s.match_words.as_deref(),
                feature_dropout: 0.0,
                scorer: s.scorer(),
                stop_rule: s.config.train.stop_rule,
                stop_threshold: s.config.train.stop_threshold.map(|t| t as f32),
                explore_gate: s.config.train.explore_gate as f32,
                travel_cost: s.config.train.travel_cost as f32,
            },
            device: self.device,
        };
        let r = rollout(x, &mut env, &mut rng)?;
        Ok((env.predictions(), r.records))
    }

    /// The predictions scored with the standard metrics (when the split has goals), and the
    /// grounding of a random object at the same stops.
    fn scored(
        &self,
        episodes: &[Episode],
        predictions: Vec<Prediction>,
        records: Vec<EpisodeRecord>,
    ) -> Result<EvalOutput> {
        let world = &self.setup.loaded.world;
        let scored = if episodes.iter().all(Episode::has_goal) {
            Some(score_split(
                world,
                episodes,
                &predictions,
                Path::new("<agent predictions>"),
            )?)
        } else {
            None
        };
        let chance_grounding = scored
            .as_ref()
            .and_then(|(_, per)| chance_grounding(&world.annotations, episodes, &predictions, per));
        Ok(EvalOutput {
            predictions,
            records,
            scored,
            chance_grounding,
        })
    }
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
