//! `bench model`: forward + backward + AdamW of the full agent for one navigation step, on
//! ndarray and flex, against the PyTorch twin (scripts/bench/model_torch.py) in the same run.

use crate::bench::python_json;
use anyhow::Result;
use burn::optim::{AdamWConfig, GradientsParams};
use burn::prelude::*;
use burn::tensor::Distribution;
use me_model::agent::AgentConfig;
use me_model::fixtures::{step_input, word_batch, StepShape};
use std::process::ExitCode;
use std::time::Instant;

/// Multiply-add FLOPs (x2) of the matmuls of one training step (forward x 3): BERT over
/// `B*L` tokens, the panorama encoder over `B*36` views, the cross-modal layers over `B*N`
/// nodes and `B*L` words. Embeddings, norms and heads are left out (a few percent).
pub fn train_step_flops(c: &AgentConfig, s: StepShape) -> f64 {
    let d = c.hidden() as f64;
    let f = c.lang.intermediate as f64;
    let (b, l, n) = (s.b as f64, s.l as f64, s.n as f64);
    let encoder = |tokens: f64, len: f64, ff: f64| {
        tokens * (4.0 * d * d + 2.0 * d * ff) + 2.0 * tokens * len * d
    };
    let lang = c.lang.layers as f64 * encoder(b * l, l, f);
    let pano = c.pano_layers as f64 * encoder(b * 36.0, 36.0, 4.0 * d);
    let cross = c.cross_layers as f64
        * (b * n * 2.0 * d * d
            + b * l * 2.0 * d * d
            + 2.0 * b * n * l * d
            + encoder(b * n, n, 4.0 * d));
    3.0 * 2.0 * (lang + pano + cross)
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time_device(name: &str, device: Device, c: &AgentConfig, s: StepShape, repeat: usize) -> f64 {
    let mut agent = c.init(&device);
    let mut optim = AdamWConfig::new().init();
    let (mut times, mut fwd, mut bwd, mut opt): (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) =
        Default::default();
    for i in 0..repeat + 2 {
        let t = Instant::now();
        let (ids, mask) = word_batch(c.lang.vocab_size, s.b, s.l, &device);
        let words = agent.encode_language(ids, mask.clone());
        let normal = Distribution::Normal(0.0, 1.0);
        let views = Tensor::<3>::random([s.b, 36, c.view_dim], normal, &device);
        let angles = Tensor::<3>::random([s.b, 36, 4], normal, &device);
        let nav = Tensor::<2, Int>::zeros([s.b, 36], &device);
        let pano = agent.encode_panorama(views, angles, nav).mean();
        let out = agent.step(step_input(c, s, words, mask, &device));
        let loss = burn::tensor::activation::softmax(out.logits, 1).sum()
            + out.s_mode.sum()
            + out.progress.sum()
            + out.value.sum()
            + out
                .object_logits
                .map_or(pano.clone(), |o| o.clamp_min(-10.0).sum())
            + pano;
        // Reading the loss waits for the forward pass on lazy backends.
        let _ = loss.clone().into_scalar::<f32>();
        let t1 = Instant::now();
        let grads = GradientsParams::from_grads(loss.backward(), &agent);
        let t2 = Instant::now();
        agent = optim.step(1e-4, agent, grads);
        let _ = agent.nodes.stop.val().sum().into_scalar::<f32>();
        if i >= 2 {
            let end = Instant::now();
            times.push((end - t).as_secs_f64());
            fwd.push((t1 - t).as_secs_f64());
            bwd.push((t2 - t1).as_secs_f64());
            opt.push((end - t2).as_secs_f64());
        }
    }
    let med = median(times);
    println!(
        "burn {name:8}: {:.1} ms per step (median of {repeat}): forward {:.1}, backward {:.1}, AdamW {:.1} ms",
        1e3 * med,
        1e3 * median(fwd),
        1e3 * median(bwd),
        1e3 * median(opt)
    );
    med
}

pub fn run(repeat: usize, python: &str, no_baseline: bool) -> Result<ExitCode> {
    let c = AgentConfig::minilm().with_dropout(0.0);
    let s = StepShape {
        b: 8,
        n: 20,
        l: 80,
        o: 5,
    };
    let params = c
        .init(&me_model::DeviceKind::Ndarray.device(false))
        .num_params();
    let flops = train_step_flops(&c, s);
    println!(
        "agent: MiniLM-size language encoder ({} layers, hidden {}), {} panorama and {} cross-modal layers; {params} parameters",
        c.lang.layers,
        c.hidden(),
        c.pano_layers,
        c.cross_layers
    );
    println!(
        "step: batch {}, {} words, {} map nodes, {} objects; {:.1} GFLOP per training step (matmuls)",
        s.b, s.l, s.n, s.o, flops / 1e9
    );
    let nd = time_device(
        "ndarray",
        me_model::DeviceKind::Ndarray.device(true),
        &c,
        s,
        repeat,
    );
    let fx = time_device(
        "flex",
        me_model::DeviceKind::Flex.device(true),
        &c,
        s,
        repeat,
    );
    for (n, t) in [("ndarray", nd), ("flex", fx)] {
        println!("burn {n:8}: {:.1} GFLOP/s", flops / t / 1e9);
    }
    if !no_baseline {
        let args: Vec<String> = vec![
            "--batch".into(),
            s.b.to_string(),
            "--words".into(),
            s.l.to_string(),
            "--nodes".into(),
            s.n.to_string(),
            "--hidden".into(),
            c.hidden().to_string(),
            "--heads".into(),
            c.lang.heads.to_string(),
            "--lang-layers".into(),
            c.lang.layers.to_string(),
            "--pano-layers".into(),
            c.pano_layers.to_string(),
            "--cross-layers".into(),
            c.cross_layers.to_string(),
            "--vocab".into(),
            c.lang.vocab_size.to_string(),
            "--view-dim".into(),
            c.view_dim.to_string(),
            "--repeat".into(),
            repeat.to_string(),
        ];
        let os: Vec<&std::ffi::OsStr> = args.iter().map(|a| a.as_ref()).collect();
        match python_json(python, "model_torch.py", &os) {
            Ok(v) => {
                let pt = v["seconds"].as_f64().unwrap_or(f64::NAN);
                println!(
                    "torch (2 threads): {:.1} ms per step, {:.1} GFLOP/s ({} parameters)",
                    1e3 * pt,
                    flops / pt / 1e9,
                    v["params"]
                );
                println!(
                    "ratio to PyTorch: ndarray {:.2}x, flex {:.2}x slower",
                    nd / pt,
                    fx / pt
                );
            }
            Err(e) => println!("PyTorch twin skipped (pip install torch): {e}"),
        }
    }
    Ok(ExitCode::SUCCESS)
}
