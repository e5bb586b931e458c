//! Output shapes and masks of every module (Sec. 3.2): a masked node gets zero probability,
//! padding words get zero attention.

use burn::prelude::*;
use burn::tensor::activation::softmax;
use burn::tensor::{Distribution, TensorData};
use me_model::agent::AgentConfig;
use me_model::attention::{key_mask_bias, AttentionConfig};
use me_model::fixtures::{step_input, word_batch, StepShape};
use me_model::pano::PanoEncoderConfig;

fn device() -> Device {
    me_model::DeviceKind::Ndarray.device(false)
}

fn small() -> AgentConfig {
    AgentConfig::small(50).with_dropout(0.0)
}

fn to_vec<const K: usize>(t: Tensor<K>) -> Vec<f32> {
    t.into_data().try_to_vec::<f32>().unwrap()
}

#[test]
fn attention_gives_padding_zero_probability() {
    let dev = device();
    let att = AttentionConfig::new(16, 4).with_dropout(0.0).init(&dev);
    let x = Tensor::<3>::random([2, 3, 16], Distribution::Normal(0.0, 1.0), &dev);
    let ctx = Tensor::<3>::random([2, 5, 16], Distribution::Normal(0.0, 1.0), &dev);
    let mask = Tensor::<2, Bool>::from_data(
        TensorData::new(
            vec![
                true, true, false, false, false, true, true, true, true, false,
            ],
            [2, 5],
        ),
        &dev,
    );
    let (out, probs) = att.forward(x, ctx, Some(key_mask_bias(mask)));
    assert_eq!(out.dims(), [2, 3, 16]);
    assert_eq!(probs.dims(), [2, 4, 3, 5]);
    let p = to_vec(probs);
    for h in 0..4 {
        for q in 0..3 {
            let row = |b: usize| &p[((b * 4 + h) * 3 + q) * 5..((b * 4 + h) * 3 + q) * 5 + 5];
            assert_eq!(&row(0)[2..], &[0.0, 0.0, 0.0], "padded keys of row 0");
            assert_eq!(row(1)[4], 0.0);
            assert!((row(0).iter().sum::<f32>() - 1.0).abs() < 1e-5);
        }
    }
}

#[test]
fn language_and_panorama_shapes() {
    let dev = device();
    let c = small();
    let agent = c.init(&dev);
    let (ids, mask) = word_batch(50, 3, 9, &dev);
    let words = agent.encode_language(ids, mask);
    assert_eq!(words.dims(), [3, 9, 128]);
    let pano = PanoEncoderConfig::new(80, 128).with_heads(4).init(&dev);
    let views = Tensor::<3>::random([3, 36, 80], Distribution::Normal(0.0, 1.0), &dev);
    let angles = Tensor::<3>::random([3, 36, 4], Distribution::Normal(0.0, 1.0), &dev);
    let nav = Tensor::<2, Int>::zeros([3, 36], &dev);
    let v = pano.forward(views, angles, nav);
    assert_eq!(v.dims(), [3, 36, 128]);
    assert_eq!(
        me_model::pano::PanoEncoder::node_embedding(v).dims(),
        [3, 128]
    );
}

#[test]
fn step_shapes_and_masked_nodes_get_zero_probability() {
    let dev = device();
    let c = small();
    let agent = c.init(&dev);
    let shape = StepShape {
        b: 4,
        n: 7,
        l: 10,
        o: 5,
    };
    let (ids, wmask) = word_batch(50, shape.b, shape.l, &dev);
    let words = agent.encode_language(ids, wmask.clone());
    let input = step_input(&c, shape, words, wmask.clone(), &dev);
    let allowed: Vec<bool> = input.map.allowed.clone().into_data().try_to_vec().unwrap();
    let wm: Vec<bool> = wmask.into_data().try_to_vec().unwrap();
    let out = agent.step(input);
    assert_eq!(out.logits.dims(), [4, 7]);
    assert_eq!(out.s_mode.dims(), [4]);
    assert_eq!(out.progress.dims(), [4]);
    assert_eq!(out.value.dims(), [4]);
    assert_eq!(out.states.dims(), [4, 7, 128]);
    assert_eq!(out.cross_attn.len(), 2);
    assert_eq!(out.cross_attn[0].dims(), [4, 4, 7, 10]);
    assert_eq!(out.object_logits.as_ref().unwrap().dims(), [4, 5]);
    let probs = to_vec(softmax(out.logits.clone(), 1));
    for (i, (&p, &a)) in probs.iter().zip(&allowed).enumerate() {
        if !a {
            assert_eq!(p, 0.0, "token {i} is masked but has probability {p}");
        }
    }
    let pe = to_vec(out.p_explore());
    let sm = to_vec(out.s_mode.clone());
    for (a, b) in pe.iter().zip(&sm) {
        assert!((a + b - 1.0).abs() < 1e-6 && (0.0..=1.0).contains(b));
    }
    // Padding words get zero cross-attention from every node, in every layer and head.
    for layer in &out.cross_attn {
        let p = to_vec(layer.clone());
        for (idx, &v) in p.iter().enumerate() {
            let (b, word) = (idx / (4 * 7 * 10), idx % 10);
            if !wm[b * 10 + word] {
                assert_eq!(v, 0.0);
            }
        }
    }
}

#[test]
fn object_names_move_the_grounding_logits_only_for_real_objects() {
    let dev = device();
    let c = small().with_object_name_dim(Some(6));
    let agent = c.init(&dev);
    let shape = StepShape {
        b: 2,
        n: 5,
        l: 6,
        o: 4,
    };
    let (ids, wmask) = word_batch(50, shape.b, shape.l, &dev);
    let words = agent.encode_language(ids, wmask.clone());
    let run = |scale: f32| {
        let mut input = step_input(&c, shape, words.clone(), wmask.clone(), &dev);
        let objects = input.map.objects.as_mut().unwrap();
        let names: Vec<f32> = (0..2 * 4 * 6).map(|k| scale * (k % 5) as f32).collect();
        objects.names = Some(Tensor::from_data(TensorData::new(names, [2, 4, 6]), &dev));
        let mask: Vec<bool> = objects.mask.clone().into_data().try_to_vec().unwrap();
        (to_vec(agent.step(input).object_logits.unwrap()), mask)
    };
    let ((a, mask), (b, _)) = (run(0.0), run(1.0));
    for ((x, y), m) in a.iter().zip(&b).zip(&mask) {
        if *m {
            assert!(
                (x - y).abs() > 1e-6,
                "a real object's logit ignores its name"
            );
        } else {
            assert_eq!(x, y, "a padded object stays masked");
        }
    }
}

#[test]
fn bidirectional_layers_add_word_to_node_attention() {
    let dev = device();
    let one = small().init(&dev).num_params();
    let two = small().with_bidirectional(true).init(&dev).num_params();
    assert!(two > one);
}

#[test]
fn ndarray_and_flex_agree() {
    use me_model::DeviceKind;
    let c = small();
    let (a, b) = (
        DeviceKind::Ndarray.device(false),
        DeviceKind::Flex.device(false),
    );
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("a.safetensors");
    me_model::io::save_safetensors(&c.init(&a), &c, &path).unwrap();
    let (ma, _) = me_model::io::load_safetensors(&path, &a).unwrap();
    let (mb, _) = me_model::io::load_safetensors(&path, &b).unwrap();
    let run = |m: &me_model::Agent, dev: &Device| -> Vec<f32> {
        let (ids, mask) = word_batch(50, 2, 7, dev);
        to_vec(me_model::lang::BertEncoder::mean_pool(
            m.encode_language(ids, mask.clone()),
            mask,
        ))
    };
    let (x, y) = (run(&ma, &a), run(&mb, &b));
    let worst = x
        .iter()
        .zip(&y)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-4, "ndarray vs flex: {worst}");
    assert_eq!(DeviceKind::parse("flex"), Some(DeviceKind::Flex));
    assert_eq!(DeviceKind::parse("cuda"), None);
}

/// The language cache of a batch, with rows picked per step, gives the step that encodes the
/// picked rows' words afresh (plain and bidirectional layers).
#[test]
fn language_cache_rows_equal_fresh_words() {
    let dev = device();
    for c in [small(), small().with_bidirectional(true)] {
        let agent = c.init(&dev);
        let (ids, wmask) = word_batch(50, 3, 9, &dev);
        let words = agent.encode_language(ids, wmask.clone());
        let rows = [2i64, 0, 0, 1];
        let pick = || Tensor::<1, Int>::from_data(TensorData::new(rows.to_vec(), [4]), &dev);
        let shape = StepShape {
            b: 4,
            n: 6,
            l: 9,
            o: 0,
        };
        let fresh = step_input(
            &c,
            shape,
            words.clone().select(0, pick()),
            wmask.clone().select(0, pick()),
            &dev,
        );
        let map = fresh.map.clone();
        let lang = agent.prepare_language(words, wmask).select(pick());
        let a = to_vec(agent.step(fresh).logits);
        let b = to_vec(agent.step_map(&lang, map).logits);
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-5, "{x} vs {y}");
        }
    }
}
