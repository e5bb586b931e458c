//! Validation during training: the val splits (a subset of `train.eval_episodes` each) under
//! the configured policy, and `best.bpk` by the selection split's SPL.

use crate::checkpoint::{RunDir, RunState};
use crate::error::Result;
use crate::evaluate::Evaluator;
use crate::language::WordCache;
use crate::log::ValidationLog;
use crate::setup::{EpisodeInfo, Setup};
use crate::trainer::TrainHooks;
use burn::module::Module;
use me_env::Episode;
use me_model::Agent;

/// Evaluates the val splits (subset of `train.eval_episodes`) with the configured policy.
pub fn validate(
    setup: &Setup,
    agent: &Agent,
    language: &WordCache,
    splits: &[(String, Vec<Episode>, Vec<EpisodeInfo>)],
    it: usize,
    hooks: &dyn TrainHooks,
) -> Result<Vec<ValidationLog>> {
    let c = &setup.config;
    let device = c.model.device.device(false);
    let valid = agent.valid();
    // An encoder that learns (no cache across iterations) is fixed for one validation.
    let fresh;
    let language = if language.caches() {
        language
    } else {
        fresh = WordCache::frozen();
        &fresh
    };
    let evaluator = Evaluator {
        setup,
        agent: &valid,
        language,
        ensemble: &[],
        device: &device,
    };
    let mut out = Vec::new();
    for (split, eps, infos) in splits {
        let done = std::sync::atomic::AtomicUsize::new(0);
        let tick = |n: usize| {
            let d = done.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n;
            hooks.eval_progress(split, d, eps.len());
        };
        let r = evaluator.evaluate(eps, infos, c.train.exploit, &tick)?;
        if let Some((metrics, _)) = r.scored {
            out.push(ValidationLog {
                iter: it,
                split: split.clone(),
                metrics,
            });
        }
    }
    Ok(out)
}

/// Saves `best.bpk` when the selection split's SPL in `evals` beats the run's best.
pub fn keep_best(
    run: &RunDir,
    agent: &Agent,
    state: &mut RunState,
    evals: &[ValidationLog],
    select: &str,
    done: usize,
) -> Result<()> {
    let spl = evals
        .iter()
        .find(|v| v.split == select)
        .map(|v| v.metrics.spl);
    if let Some(spl) = spl.filter(|&s| state.best_spl.is_none_or(|b| s > b)) {
        state.best_spl = Some(spl);
        state.best_iter = Some(done);
        run.save_best(agent)?;
    }
    Ok(())
}
