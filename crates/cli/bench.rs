//! `bench env`: load + all-pairs shortest paths of every scan, against networkx in the same run.

use anyhow::{anyhow, Context, Result};
use clap::Subcommand;
use me_env::baselines::{run_baseline, Baseline, RandomWalk};
use me_env::batch::BatchEnv;
use me_env::features::FeatureSource;
use me_env::score::score_split;
use me_env::world::load_graphs;
use me_env::{DataDir, Dataset, World};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::sync::Arc;
use std::time::Instant;

#[derive(Subcommand)]
pub enum BenchCommand {
    /// Time loading all connectivity graphs + all-pairs shortest paths (best of --repeat runs)
    /// against scripts/bench/apsp_networkx.py on the same files, and scoring throughput on
    /// R2R val_unseen.
    Env {
        #[arg(long, env = "METAEXPLORE_DATA", value_name = "DIR")]
        data_dir: PathBuf,
        #[arg(long, default_value_t = 5)]
        repeat: usize,
        /// Python interpreter for the networkx baseline.
        #[arg(long, default_value = "python3")]
        python: String,
        /// Skip the networkx baseline.
        #[arg(long)]
        no_baseline: bool,
    },
    /// Time the Scene Object Spectrum of every REVERIE BBox viewpoint at the default config
    /// (all threads), and per viewpoint on one thread against scripts/bench/sos_numpy.py
    /// (NumPy fft2 on the same masks) over the first --limit viewpoints; then S_nav throughput
    /// of the Fig. 7 analysis on R2R val_unseen.
    Sos {
        #[arg(long, env = "METAEXPLORE_DATA", value_name = "DIR")]
        data_dir: PathBuf,
        /// Viewpoints for the one-thread comparison with NumPy.
        #[arg(long, default_value_t = 1000)]
        limit: usize,
        #[arg(long, default_value_t = 3)]
        repeat: usize,
        /// Python interpreter for the NumPy baseline.
        #[arg(long, default_value = "python3")]
        python: String,
        /// Skip the NumPy baseline.
        #[arg(long)]
        no_baseline: bool,
    },
    /// Time forward + backward + AdamW of the full agent for one navigation step (MiniLM-size
    /// config, batch 8, 80 words, 20 map nodes) on ndarray and flex, against the PyTorch twin
    /// scripts/bench/model_torch.py (2 threads) with the same shapes; prints GFLOP/s.
    Model {
        #[arg(long, default_value_t = 5)]
        repeat: usize,
        /// Python interpreter with torch for the PyTorch twin.
        #[arg(long, default_value = "python3")]
        python: String,
        /// Skip the PyTorch twin.
        #[arg(long)]
        no_baseline: bool,
    },
    /// Training throughput (episodes / navigation steps per second) and peak RSS of a run
    /// config on ndarray (baseline) and flex, then eval throughput on a split, e.g.
    /// `bench train --config configs/r2r.toml --data-dir DIR`.
    Train(crate::bench_train::BenchTrainArgs),
}

fn script(name: &str) -> PathBuf {
    let local = Path::new("scripts/bench").join(name);
    if local.exists() {
        local
    } else {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scripts/bench")
            .join(name)
    }
}

pub fn run(cmd: BenchCommand) -> Result<ExitCode> {
    match cmd {
        BenchCommand::Env {
            data_dir,
            repeat,
            python,
            no_baseline,
        } => bench_env(&data_dir, repeat, &python, no_baseline),
        BenchCommand::Sos {
            data_dir,
            limit,
            repeat,
            python,
            no_baseline,
        } => crate::bench_sos::run(&data_dir, limit, repeat, &python, no_baseline),
        BenchCommand::Model {
            repeat,
            python,
            no_baseline,
        } => crate::bench_model::run(repeat, &python, no_baseline),
        BenchCommand::Train(a) => crate::bench_train::run(a),
    }
}

/// Runs a baseline script and reads the `seconds` of its JSON output.
pub fn python_seconds(python: &str, name: &str, args: &[&std::ffi::OsStr]) -> Result<f64> {
    let v = python_json(python, name, args)?;
    v["seconds"]
        .as_f64()
        .ok_or_else(|| anyhow!("{name} printed no seconds"))
}

/// Runs a baseline script and parses its JSON output.
pub fn python_json(
    python: &str,
    name: &str,
    args: &[&std::ffi::OsStr],
) -> Result<serde_json::Value> {
    let out = Command::new(python)
        .arg(script(name))
        .args(args)
        .output()
        .with_context(|| format!("running {python} {}", script(name).display()))?;
    if !out.status.success() {
        return Err(anyhow!(
            "the baseline {name} failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    serde_json::from_slice(&out.stdout).with_context(|| format!("{name} output"))
}

fn bench_env(data_dir: &Path, repeat: usize, python: &str, no_baseline: bool) -> Result<ExitCode> {
    let dir = DataDir::open(data_dir)?;
    let scans = dir.scans()?;
    let mut best = f64::INFINITY;
    let mut graphs = Default::default();
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        graphs = load_graphs(&dir, &scans)?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    let nodes: usize = graphs.values().map(|g| g.len()).sum();
    println!(
        "rust   load + APSP: {:.3} s for {} scans, {nodes} viewpoints ({} threads, best of {repeat})",
        best,
        scans.len(),
        rayon::current_num_threads()
    );
    if !no_baseline {
        let py = python_seconds(python, "apsp_networkx.py", &[data_dir.as_os_str()])
            .context("pip install networkx")?;
        println!("networkx load + APSP: {py:.3} s (all_pairs_dijkstra_path + _path_length, as R2R's load_nav_graphs)");
        println!("ratio: rust is {:.1}x faster than networkx", py / best);
    }
    if dir.episodes(Dataset::R2r, "val_unseen").exists() {
        let world = Arc::new(World {
            graphs,
            ..Default::default()
        });
        let eps = world.episodes(&dir, Dataset::R2r, "val_unseen")?;
        let mut env = BatchEnv::new(
            world.clone(),
            FeatureSource::Objects(world.annotations.clone()),
            eps.clone(),
        )?;
        let preds = run_baseline(&mut env, Baseline::Random, RandomWalk::default())?;
        let reps = 20;
        let t = Instant::now();
        for _ in 0..reps {
            score_split(&world, &eps, &preds, Path::new("<bench>"))?;
        }
        let secs = t.elapsed().as_secs_f64() / reps as f64;
        println!(
            "scoring R2R val_unseen: {} instructions in {:.4} s = {:.0} instructions/s",
            eps.len(),
            secs,
            eps.len() as f64 / secs
        );
    }
    Ok(ExitCode::SUCCESS)
}
