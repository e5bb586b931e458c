//! Distillation (`train.distill_from`) on the synthetic world: teachers watch a sampled rollout
//! and never steer it, so the walk is the agent's own whoever watches; at every decision each
//! row records the teachers' mean exploration probabilities, each teacher reading its own
//! columns of the map. With the agent as its own teacher the targets are the agent's own
//! probabilities there (the softmax of the batched pass's logits, dropout off); with two
//! teachers, the mean of what each records alone; and DAgger's `L_KD` is the cross-entropy
//! against them, by hand.

mod common;
use common::{options, setup_of, train_episodes};

use burn::prelude::*;
use burn::tensor::activation::softmax;
use me_env::batch::BatchEnv;
use me_model::{Agent, StepOutput};
use me_train::ensemble::Member;
use me_train::grounding::TokenParts;
use me_train::language::WordCache;
use me_train::loading::initial_agent;
use me_train::objective::dagger_objective;
use me_train::replay::{replay, Grouping};
use me_train::rollout::{rollout, Drive, Rollout, RolloutInputs};
use me_train::setup::{EpisodeInfo, Setup};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A sampled rollout of `agent` over `eps` with `teachers` watching, from a fixed seed.
fn sampled(
    setup: &Setup,
    agent: &Agent,
    teachers: &[Member],
    infos: &[EpisodeInfo],
    eps: &[me_env::Episode],
    device: &Device,
) -> Rollout {
    let language = WordCache::frozen();
    let mut env = BatchEnv::new(
        setup.loaded.world.clone(),
        setup.features.clone(),
        eps.to_vec(),
    )
    .unwrap();
    let x = RolloutInputs {
        agent,
        ensemble: &[],
        teachers,
        infos,
        spectra: &setup.spectra,
        language: &language,
        opts: options(setup, Drive::Sample),
        device,
    };
    rollout(x, &mut env, &mut ChaCha8Rng::seed_from_u64(4)).unwrap()
}

/// The batched pass of `agent` (with gradients) over the rollout's decisions.
fn outputs(setup: &Setup, agent: &Agent, infos: &[EpisodeInfo], roll: &Rollout) -> Vec<StepOutput> {
    let device = agent.nodes.stop.val().device();
    let tokens: Vec<&[u32]> = infos.iter().map(|i| i.tokens.as_slice()).collect();
    let (words, mask) = WordCache::off().encode(agent, &tokens, &device);
    let lang = agent.prepare_language(words, mask);
    let parts = TokenParts::of(setup.names.as_deref(), setup.match_words.as_deref());
    replay(agent, &lang, &[roll], parts, Grouping::Batched).remove(0)
}

fn host2(t: Tensor<2>) -> (Vec<f32>, usize) {
    let w = t.dims()[1];
    (
        t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap(),
        w,
    )
}

#[test]
fn teachers_watch_without_steering_and_record_their_mean_probabilities() {
    let setup = setup_of("demo.toml", "synth_tokenizer.json");
    let device = me_model::DeviceKind::Ndarray.device(true);
    let agent = initial_agent(&setup, &device).unwrap();
    let inner = device.clone().without_autodiff();
    let forward = agent.valid();
    // Another agent of the same architecture, from another initialisation.
    inner.seed(99);
    let other = setup.agent.init(&inner);
    let (eps, infos) = train_episodes(&setup, 6);
    let caches = [WordCache::frozen(), WordCache::frozen()];
    let own = Member {
        agent: &forward,
        language: &caches[0],
    };
    let second = Member {
        agent: &other,
        language: &caches[1],
    };

    let alone = sampled(&setup, &forward, &[], &infos, &eps, &inner);
    let by_self = sampled(&setup, &forward, &[own], &infos, &eps, &inner);
    let by_other = sampled(&setup, &forward, &[second], &infos, &eps, &inner);
    let by_both = sampled(&setup, &forward, &[own, second], &infos, &eps, &inner);
    assert!(alone.decisions.len() >= 3, "a rollout of several decisions");
    assert!(alone.decisions.iter().all(|d| d.soft.is_empty()));
    for watched in [&by_self, &by_other, &by_both] {
        assert_eq!(watched.paths, alone.paths, "teachers do not steer the walk");
        assert_eq!(watched.decisions.len(), alone.decisions.len());
        for (w, a) in watched.decisions.iter().zip(&alone.decisions) {
            assert_eq!((&w.taken, &w.rows), (&a.taken, &a.rows));
            assert_eq!(w.soft.len(), w.rows.len(), "every row has targets");
            // The batched pass reads the agent's own columns, as without teachers.
            let visual = |d: &me_train::rollout::DecisionStep| {
                d.tokens
                    .iter()
                    .map(|t| t.visual.clone())
                    .collect::<Vec<_>>()
            };
            assert_eq!(visual(w), visual(a));
        }
    }

    // The agent watching itself records its own probabilities.
    let outs = outputs(&setup, &agent, &infos, &by_self);
    let mut differs = false;
    for ((d, o), other_d) in by_self.decisions.iter().zip(&outs).zip(&by_other.decisions) {
        let (p, width) = host2(softmax(o.logits.clone(), 1));
        for (r, t) in d.tokens.iter().enumerate() {
            let n = t.nodes.len();
            assert_eq!(d.soft[r].len(), n);
            for (j, (&q, &pj)) in d.soft[r]
                .iter()
                .zip(&p[r * width..r * width + n])
                .enumerate()
            {
                assert!(
                    (q - pj).abs() < 1e-4,
                    "row {r}, token {j}: {q} against {pj}"
                );
            }
            differs |= d.soft[r] != other_d.soft[r];
        }
    }
    assert!(differs, "another teacher gives other targets");

    // Another teacher records its own probabilities: those of its batched pass over the
    // same decisions, which re-encodes the panoramas with its own weights (so a teacher
    // reading another agent's columns of the map would fail here).
    let outs_other = outputs(&setup, &other, &infos, &by_other);
    for (d, o) in by_other.decisions.iter().zip(&outs_other) {
        let (p, width) = host2(softmax(o.logits.clone(), 1));
        for (r, q) in d.soft.iter().enumerate() {
            for (j, (&q, &pj)) in q.iter().zip(&p[r * width..]).enumerate() {
                assert!(
                    (q - pj).abs() < 1e-4,
                    "other, row {r}, token {j}: {q} against {pj}"
                );
            }
        }
    }

    // Two teachers: the mean of what each records alone.
    for ((both, a), b) in by_both
        .decisions
        .iter()
        .zip(&by_self.decisions)
        .zip(&by_other.decisions)
    {
        for r in 0..both.rows.len() {
            for j in 0..both.soft[r].len() {
                let want = (a.soft[r][j] + b.soft[r][j]) / 2.0;
                assert!((both.soft[r][j] - want).abs() < 1e-6);
            }
        }
    }

    // DAgger's L_KD: sum over decisions and rows of -sum_j q_j log p_j, over the batch.
    let outs = outputs(&setup, &agent, &infos, &by_other);
    let b = infos.len();
    let mut want = 0.0f64;
    for (d, o) in by_other.decisions.iter().zip(&outs) {
        let (p, width) = host2(softmax(o.logits.clone(), 1));
        for (r, q) in d.soft.iter().enumerate() {
            let row = &p[r * width..];
            want -= q
                .iter()
                .zip(row)
                // A masked token's p is 0 here, and its target 0.
                .filter(|(&q, _)| q > 0.0)
                .map(|(&q, &p)| q as f64 * (p as f64).ln())
                .sum::<f64>();
        }
    }
    want /= b as f64;
    let d0 = vec![5.0; b];
    let w = &setup.config.train.loss;
    let with = dagger_objective(&by_other, &outs, w, &d0, b, &device).unwrap();
    let got = with.parts["distill"];
    assert!(
        (got - want).abs() < 1e-3 * want.max(1.0),
        "{got} against {want}"
    );
    let outs_alone = outputs(&setup, &agent, &infos, &alone);
    let without = dagger_objective(&alone, &outs_alone, w, &d0, b, &device).unwrap();
    assert!(!without.parts.contains_key("distill"));
    // The same walk, so every other term is the same: the totals differ by L_KD at its
    // weight (1 by default).
    let total = |o: &me_train::objective::Objective| o.total.clone().into_scalar::<f32>() as f64;
    assert!((total(&with) - total(&without) - got).abs() < 1e-2 * got.max(1.0));
}
