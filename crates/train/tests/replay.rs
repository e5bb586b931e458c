//! The batched training pass equals the step-by-step one (issue 12, item 2): on a fixed
//! sampled rollout of the synthetic world (dropout off), the DAgger and A2C objectives and
//! every parameter's gradient agree to 1e-4 whether the recorded decisions go through the
//! model in one padded call or one call per decision step; with grounding too (the synthetic
//! SOON task, object tokens with names and the instruction match).

mod common;
use common::{options, setup_of, train_episodes};

use burn::module::{Module, ModuleVisitor, Param};
use burn::optim::GradientsParams;
use burn::tensor::Tensor;
use me_env::batch::BatchEnv;
use me_env::names::{distinct_names, NameEmbeddings};
use me_env::word_match::{vocabulary, MATCH_PARTS};
use me_model::Agent;
use me_train::grounding::TokenParts;
use me_train::language::WordCache;
use me_train::loading::initial_agent;
use me_train::objective::{a2c_objective, dagger_objective, A2cSettings};
use me_train::replay::{replay, Grouping};
use me_train::rollout::{rollout, Drive, Rollout, RolloutInputs};
use me_train::setup::{EpisodeInfo, Setup};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::sync::Arc;

fn setup() -> Setup {
    setup_of("demo.toml", "synth_tokenizer.json")
}

/// Every parameter's gradient, flattened, in visiting order.
struct Collect<'a> {
    grads: &'a GradientsParams,
    out: Vec<(String, Vec<f32>)>,
}

impl ModuleVisitor for Collect<'_> {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let g: Option<Tensor<D>> = self.grads.get(param.id);
        let v = g.map_or_else(Vec::new, |t| {
            t.into_data().convert::<f32>().try_to_vec::<f32>().unwrap()
        });
        self.out.push((param.id.to_string(), v));
    }
}

fn gradients(agent: &Agent, total: Tensor<1>) -> (f32, Vec<(String, Vec<f32>)>) {
    let loss = total.clone().into_scalar::<f32>();
    let grads = GradientsParams::from_grads(total.backward(), agent);
    let mut c = Collect {
        grads: &grads,
        out: Vec::new(),
    };
    agent.visit(&mut c);
    (loss, c.out)
}

fn objective(
    setup: &Setup,
    agent: &Agent,
    infos: &[EpisodeInfo],
    roll: &Rollout,
    language: &WordCache,
    grouping: Grouping,
    a2c: bool,
) -> Tensor<1> {
    let device = agent.nodes.stop.val().device();
    let tokens: Vec<&[u32]> = infos.iter().map(|i| i.tokens.as_slice()).collect();
    let (words, mask) = language.encode(agent, &tokens, &device);
    let lang = agent.prepare_language(words, mask);
    let parts = TokenParts::of(setup.names.as_deref(), setup.match_words.as_deref());
    let outs = replay(agent, &lang, &[roll], parts, grouping);
    let b = infos.len();
    let d0 = vec![5.0; b];
    let w = &setup.config.train.loss;
    if a2c {
        let rules: Vec<_> = (0..b)
            .map(|_| me_env::episode::SuccessRule::Radius)
            .collect();
        // A made-up nDTW per prefix: the objective only reads it.
        let ndtw: Vec<Vec<f64>> = roll
            .paths
            .iter()
            .map(|p| (0..p.len()).map(|k| 1.0 / (1.0 + k as f64)).collect())
            .collect();
        let s = A2cSettings {
            gamma: 0.9,
            entropy: 0.01,
            actor: 1.0,
            reward: me_train::rl::RewardKind::Fidelity,
            rules: &rules,
            ndtw: &ndtw,
            weights: w,
        };
        a2c_objective(roll, &outs[0], &s, &d0, b, &device)
            .unwrap()
            .0
            .total
    } else {
        dagger_objective(roll, &outs[0], w, &d0, b, &device)
            .unwrap()
            .total
    }
}

#[test]
fn batched_objective_and_gradients_equal_step_by_step() {
    batched_equals_step_by_step(setup());
}

/// Unit vectors of width 8 for `keys`, from a seeded generator.
fn embeddings(keys: impl IntoIterator<Item = String>, seed: u64) -> Arc<NameEmbeddings> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let by: HashMap<String, Vec<f32>> = keys
        .into_iter()
        .map(|k| {
            let v: Vec<f32> = (0..8).map(|_| rng.gen_range(-1.0..1.0)).collect();
            let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
            (k, v.into_iter().map(|x| x / n).collect())
        })
        .collect();
    Arc::new(NameEmbeddings::new(8, by).unwrap())
}

/// The same with grounding (the synthetic SOON task): the object tokens carry name embeddings
/// and the instruction match, so `L_OG` and the grounding head's every part are replayed too.
#[test]
fn batched_grounding_equals_step_by_step() {
    let mut setup = setup_of("soon_demo.toml", "synth_soon_tokenizer.json");
    let eps = setup.episodes("train").unwrap();
    let names = embeddings(distinct_names(&setup.loaded.world.annotations), 1);
    let words = embeddings(vocabulary(eps.iter().map(|e| e.instruction.as_str())), 2);
    setup.agent = setup
        .agent
        .clone()
        .with_object_name_dim(Some(8))
        .with_object_match_dim(Some(MATCH_PARTS));
    setup.names = Some(names);
    setup.match_words = Some(words);
    batched_equals_step_by_step(setup);
}

/// The same with DUET's fine-scale branch (`model.local_layers`): the branch reads the current
/// panorama's views from the rollout's copy while it walks and from the re-encoded table in the
/// batched pass; both give the rollout's stop probabilities, and the branch learns.
#[test]
fn batched_local_branch_equals_step_by_step_and_the_rollout() {
    let mut setup = setup();
    setup.agent = setup.agent.clone().with_local_layers(Some(1));
    batched_equals_step_by_step(setup);
}

fn batched_equals_step_by_step(setup: Setup) {
    let device = me_model::DeviceKind::Ndarray.device(true);
    let agent = initial_agent(&setup, &device).unwrap();
    let (eps, infos) = train_episodes(&setup, 6);
    let language = WordCache::off();
    let inner = device.clone().without_autodiff();
    let forward = agent.valid();
    let mut env = BatchEnv::new(setup.loaded.world.clone(), setup.features.clone(), eps).unwrap();
    let x = RolloutInputs {
        agent: &forward,
        ensemble: &[],
        teachers: &[],
        infos: &infos,
        spectra: &setup.spectra,
        language: &language,
        // A sampled rollout of an untrained agent seldom reaches a goal, where `L_OG` has
        // its labels; with grounding the teacher drives.
        opts: options(
            &setup,
            if setup.grounds() {
                Drive::Teacher { detour: 0.2 }
            } else {
                Drive::Sample
            },
        ),
        device: &inner,
    };
    let roll = rollout(x, &mut env, &mut ChaCha8Rng::seed_from_u64(4)).unwrap();
    let steps = roll.decisions.len();
    if setup.grounds() {
        let labels: usize = roll
            .decisions
            .iter()
            .map(|d| d.object_target.iter().flatten().count())
            .sum();
        assert!(
            labels > 0,
            "the teacher reaches goals, where L_OG has labels"
        );
    }
    let sizes: Vec<usize> = roll
        .decisions
        .iter()
        .flat_map(|d| d.tokens.iter().map(|t| t.nodes.len()))
        .collect();
    assert!(steps >= 3, "a rollout of several decision steps ({steps})");
    assert!(
        sizes.iter().min() < sizes.iter().max(),
        "maps of different sizes pad: {sizes:?}"
    );
    if !setup.grounds() {
        same_stop_as_the_rollout(&setup, &agent, &infos, &roll, &language);
    }
    for a2c in [false, true] {
        let run = |g| {
            gradients(
                &agent,
                objective(&setup, &agent, &infos, &roll, &language, g, a2c),
            )
        };
        let (lb, gb) = run(Grouping::Batched);
        let (ls, gs) = run(Grouping::PerStep);
        assert!(
            (lb - ls).abs() <= 1e-4 * ls.abs().max(1.0),
            "a2c {a2c}: loss {lb} vs {ls}"
        );
        let mut learnt = 0;
        for ((id, b), (_, s)) in gb.iter().zip(&gs) {
            assert_eq!(b.len(), s.len(), "{id}: gradient in one pass only");
            for (x, y) in b.iter().zip(s) {
                assert!(
                    (x - y).abs() <= 1e-4 * y.abs().max(1.0),
                    "a2c {a2c}, {id}: {x} vs {y}"
                );
            }
            learnt += usize::from(b.iter().any(|&x| x != 0.0));
        }
        // The panorama encoder learns through the rebuilt node embeddings.
        let pano = agent.pano.view.weight.id.to_string();
        let g = &gb.iter().find(|(id, _)| *id == pano).unwrap().1;
        assert!(
            g.iter().any(|&x| x != 0.0),
            "the panorama encoder gets a gradient"
        );
        // With grounding, DAgger's L_OG trains the object head, its instruction match included
        // (A2C weighs L_OG 0).
        let head = &agent.grounding;
        for (name, p) in [
            ("category", Some(head.category.weight.id)),
            ("word_match", head.word_match.as_ref().map(|l| l.weight.id)),
            (
                "match_logit",
                head.match_logit.as_ref().map(|l| l.weight.id),
            ),
        ] {
            let Some(id) = p.filter(|_| setup.grounds() && !a2c) else {
                continue;
            };
            let g = &gb.iter().find(|(i, _)| *i == id.to_string()).unwrap().1;
            assert!(
                g.iter().any(|&x| x != 0.0),
                "grounding.{name} gets a gradient"
            );
        }
        assert!(
            learnt > gb.len() / 2,
            "{learnt} of {} parameters learn",
            gb.len()
        );
        if let Some(local) = &agent.local {
            for (name, id) in [
                ("score", local.score.l2.weight.id),
                ("fuse", local.fuse.weight.id),
                ("elsewhere", local.elsewhere.weight.id),
                ("layers", local.layers[0].cross.query.weight.id),
            ] {
                let g = &gb.iter().find(|(i, _)| *i == id.to_string()).unwrap().1;
                assert!(g.iter().any(|&x| x != 0.0), "local.{name} gets a gradient");
            }
        }
    }
}

/// The batched pass gives every decision the stop probability the rollout recorded there
/// (episode `i`'s `k`-th decision is its record's `k`-th step).
fn same_stop_as_the_rollout(
    setup: &Setup,
    agent: &Agent,
    infos: &[EpisodeInfo],
    roll: &Rollout,
    language: &WordCache,
) {
    let device = agent.nodes.stop.val().device();
    let tokens: Vec<&[u32]> = infos.iter().map(|i| i.tokens.as_slice()).collect();
    let (words, mask) = language.encode(agent, &tokens, &device);
    let lang = agent.prepare_language(words, mask);
    let parts = TokenParts::of(setup.names.as_deref(), setup.match_words.as_deref());
    let outs = replay(agent, &lang, &[roll], parts, Grouping::Batched);
    let mut seen = vec![0usize; infos.len()];
    let mut checked = 0;
    for (d, out) in roll.decisions.iter().zip(&outs[0]) {
        let p = burn::tensor::activation::softmax(out.logits.clone(), 1);
        let p: Vec<f32> = p.into_data().convert::<f32>().try_to_vec::<f32>().unwrap();
        let width = out.logits.dims()[1];
        for (r, &i) in d.rows.iter().enumerate() {
            let want = roll.records[i].steps[seen[i]].p_stop;
            seen[i] += 1;
            assert!(
                (p[r * width] - want).abs() <= 1e-4,
                "episode {i}: replayed p_stop {} vs the rollout's {want}",
                p[r * width]
            );
            checked += 1;
        }
    }
    assert!(checked > 6, "{checked} decisions compared");
}
