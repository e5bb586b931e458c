//! `bench train`: training throughput (episodes and navigation steps per second), CPU
//! utilisation (CPU time / wall time of the timed iterations) and peak RSS of a run config on
//! ndarray and flex with one worker and with `--workers`, against two baselines measured in
//! the same run: ndarray with one worker, and the PyTorch twin of the iteration
//! (scripts/bench/train_twin.py, skipped without torch); then eval throughput on a split.
//! A first, cold pass encodes the timed instructions with MiniLM (as a run's first epoch
//! does); the timed passes reuse its cache (as later epochs do, and as the twin's
//! precomputed word states are).

use crate::run::{load_config, open_setup, ConfigArgs};
use anyhow::Result;
use me_model::DeviceKind;
use me_train::evaluate::Evaluator;
use me_train::language::WordCache;
use me_train::trainer::{train, Start, Stop, TrainHooks};
use std::process::ExitCode;
use std::time::Instant;

/// Peak resident set size of this process so far, in MB (Linux `VmHWM`).
pub fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

#[derive(clap::Args, Debug)]
pub struct BenchTrainArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Training iterations timed per backend (after one warm-up iteration).
    #[arg(long, default_value_t = 5)]
    pub iters: usize,
    /// Split for the eval throughput.
    #[arg(long, default_value = "val_unseen")]
    pub split: String,
    /// Episodes of the split to evaluate (0 = all).
    #[arg(long, default_value_t = 0)]
    pub eval_episodes: usize,
    /// Data-parallel workers timed besides one (default: the config's `train.workers`, else 2).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Python interpreter with torch for the PyTorch twin.
    #[arg(long, default_value = "python3")]
    pub python: String,
    /// Skip the PyTorch twin.
    #[arg(long)]
    pub no_baseline: bool,
}

struct Throughput {
    episodes_per_s: f64,
    moves_per_s: f64,
    /// Navigation steps per episode.
    moves_per_episode: f64,
    s_per_iter: f64,
    /// CPU time / wall time over the timed iterations.
    cpu: f64,
}

/// User + system CPU seconds of this process so far (Linux `/proc/self/stat`, 100 Hz ticks).
pub fn cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            // Fields after the parenthesised command name; utime and stime are 14 and 15.
            let rest = s.rsplit_once(')')?.1;
            let f: Vec<&str> = rest.split_whitespace().collect();
            Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
        })
        .unwrap_or(f64::NAN)
}

/// Wall and CPU clocks at the end of every iteration; the instruction cache lent to the run.
struct Clocks<'a> {
    times: std::sync::Mutex<Vec<(Instant, f64)>>,
    words: &'a WordCache,
}

impl TrainHooks for Clocks<'_> {
    fn iteration(&self, _log: &me_train::log::IterationLog) {
        if let Ok(mut c) = self.times.lock() {
            c.push((Instant::now(), cpu_seconds()));
        }
    }

    fn word_cache(&self) -> Option<&WordCache> {
        Some(self.words)
    }
}

fn time_training(
    setup: &mut me_train::setup::Setup,
    iters: usize,
    workers: usize,
    words: &WordCache,
) -> Result<Throughput> {
    let dir = tempfile_dir()?;
    let t = &mut setup.config.train;
    t.out = dir.clone();
    t.iters = iters + 1;
    t.a2c_iters = 0;
    t.workers = workers;
    t.checkpoint_every = usize::MAX / 2;
    // Throughput does not depend on the weights: a stage-2 config times from fresh ones, so
    // it needs no stage-1 checkpoint.
    t.init = None;
    setup.config.data.val_splits.clear();
    let clocks = Clocks {
        times: Default::default(),
        words,
    };
    train(setup, &Start::Fresh, Stop::default(), &clocks)?;
    let c = clocks.times.into_inner().unwrap_or_default();
    let (first, last) = (c[0], c[c.len() - 1]);
    let cpu = (last.1 - first.1) / last.0.duration_since(first.0).as_secs_f64();
    let text = std::fs::read_to_string(dir.join("metrics.jsonl"))?;
    let rows: Vec<serde_json::Value> = text
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .filter(|v: &serde_json::Value| v["phase"].is_string())
        .skip(1)
        .collect();
    let secs: f64 = rows.iter().filter_map(|v| v["seconds"].as_f64()).sum();
    let moves: f64 = rows.iter().filter_map(|v| v["moves"].as_f64()).sum();
    let episodes: f64 = rows.iter().filter_map(|v| v["episodes"].as_f64()).sum();
    let _ = std::fs::remove_dir_all(&dir);
    Ok(Throughput {
        episodes_per_s: episodes / secs,
        moves_per_s: moves / secs,
        moves_per_episode: moves / episodes.max(1.0),
        s_per_iter: secs / rows.len().max(1) as f64,
        cpu,
    })
}

fn tempfile_dir() -> Result<std::path::PathBuf> {
    let d = std::env::temp_dir().join(format!("me-bench-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    Ok(d)
}

pub fn run(a: BenchTrainArgs) -> Result<ExitCode> {
    let c = load_config(&a.config)?;
    let mut setup = open_setup(c)?;
    println!(
        "config {} ({} batch {}, T = {}), {} threads",
        a.config.config.display(),
        setup.config.data.dataset.name(),
        setup.config.train.batch_size,
        setup.config.train.max_steps,
        rayon::current_num_threads()
    );
    println!(
        "ndarray matrix multiply: {}",
        me_model::blas::matmul_backend()
    );
    let many = a
        .workers
        .unwrap_or(if setup.config.train.workers > 1 {
            setup.config.train.workers
        } else {
            2
        })
        .max(1);
    let words = WordCache::frozen_below(setup.config.model.tune_language_layers);
    setup.config.model.device = DeviceKind::Flex;
    let cold = time_training(&mut setup, a.iters, 1, &words)?;
    println!(
        "cold pass (flex x1, MiniLM encodes each instruction first): {:.2} s/iteration, {:.1} navigation steps/s",
        cold.s_per_iter, cold.moves_per_s
    );
    let mut baseline = None;
    let mut timed = Vec::new();
    for kind in [DeviceKind::Ndarray, DeviceKind::Flex] {
        for workers in if many > 1 { vec![1, many] } else { vec![1] } {
            setup.config.model.device = kind;
            let r = time_training(&mut setup, a.iters, workers, &words)?;
            let base = *baseline.get_or_insert(r.moves_per_s);
            println!(
                "train {kind:?} x{workers} worker(s): {:.2} s/iteration, {:.2} rollout episodes/s, {:.1} navigation steps/s = {:.2}x ndarray x1 (baseline), CPU {:.2} cores, peak RSS so far {:.0} MB",
                r.s_per_iter,
                r.episodes_per_s,
                r.moves_per_s,
                r.moves_per_s / base,
                r.cpu,
                peak_rss_mb()
            );
            timed.push((format!("{kind:?} x{workers}"), r));
        }
    }
    if !a.no_baseline {
        twin(&a, &setup, &timed)?;
    }
    let all = setup.episodes(&a.split)?;
    let full = all.len();
    let eps = me_train::evaluate::eval_subset(all, a.eval_episodes);
    let infos = setup.prepare(&eps)?;
    for kind in [DeviceKind::Ndarray, DeviceKind::Flex] {
        let device = kind.device(false);
        device.seed(setup.config.seed);
        let agent = setup.agent.init(&device);
        let t0 = Instant::now();
        let c = &setup.config;
        let evaluator = Evaluator {
            setup: &setup,
            agent: &agent,
            language: &WordCache::frozen(),
            ensemble: &[],
            device: &device,
        };
        evaluator.evaluate(&eps, &infos, c.train.exploit, &|_| {})?;
        let s = t0.elapsed().as_secs_f64();
        let projected = s * full as f64 / eps.len().max(1) as f64;
        println!(
            "eval {kind:?} {} ({} of {full} episodes, {:?}, untrained weights): {s:.1} s, {:.1} episodes/s; all {full}: {projected:.0} s = {:.2}x the 120 s budget; peak RSS so far {:.0} MB",
            a.split,
            eps.len(),
            c.train.exploit,
            eps.len() as f64 / s,
            projected / 120.0,
            peak_rss_mb()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The PyTorch twin of the iteration at the config's shapes, with the steps per episode the
/// timed runs walked and the train split's mean instruction length; each timed run's ratio.
fn twin(
    a: &BenchTrainArgs,
    setup: &me_train::setup::Setup,
    timed: &[(String, Throughput)],
) -> Result<()> {
    let steps = timed
        .first()
        .map_or(8.0, |t| t.1.moves_per_episode)
        .round()
        .max(1.0);
    let eps = setup.episodes(&setup.config.data.train_split)?;
    let sample = setup.prepare(&eps[..eps.len().min(400)])?;
    let words = sample.iter().map(|i| i.tokens.len()).sum::<usize>() / sample.len().max(1);
    let args: Vec<String> = vec![
        "--config".into(),
        a.config.config.display().to_string(),
        "--batch".into(),
        setup.config.train.batch_size.to_string(),
        "--steps".into(),
        (steps as usize).to_string(),
        "--words".into(),
        words.max(1).to_string(),
        "--view-dim".into(),
        setup.agent.view_dim.to_string(),
    ];
    let os: Vec<&std::ffi::OsStr> = args.iter().map(|x| x.as_ref()).collect();
    match crate::bench::python_json(&a.python, "train_twin.py", &os) {
        Ok(v) => {
            let pt = v["steps_per_s"].as_f64().unwrap_or(f64::NAN);
            println!(
                "PyTorch twin (torch {}, {} threads, batch {}, {} steps, {} words): {:.2} s/iteration, {pt:.1} navigation steps/s",
                v["torch"].as_str().unwrap_or("?"),
                v["threads"],
                v["batch"],
                v["steps"],
                v["words"],
                v["s_per_iter"].as_f64().unwrap_or(f64::NAN),
            );
            let t = &setup.config.train;
            if t.student_weight > 0.0 && t.student_from <= a.iters {
                println!(
                    "  (the twin is teacher-forced; these iterations also roll out the sampled \
                     DAgger student, whose steps count as navigation steps too)"
                );
            }
            for (name, r) in timed {
                println!("  {name}: {:.2}x the twin", r.moves_per_s / pt);
            }
        }
        Err(e) => println!("PyTorch twin skipped (pip install torch): {e}"),
    }
    Ok(())
}
