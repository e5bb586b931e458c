//! `meta-explore`: the command-line front end. Thin: parse, load, call the crates, print.

mod analyze;
mod bench;
mod bench_model;
mod bench_sos;
mod bench_train;
mod blindness;
mod data;
mod eval;
mod eval_run;
mod eval_table;
mod features;
mod nav_score;
mod pictures;
mod run;
mod score;
mod speaker;
mod table;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

const ABOUT: &str = "Meta-Explore (CVPR 2023) vision-and-language navigation in pure Rust.

Without --data-dir (or METAEXPLORE_DATA) every command runs on the built-in synthetic world,
so `meta-explore baseline --agent random --split val_unseen` works on a fresh machine.
Real data: `scripts/fetch_data.sh DIR` fetches the Matterport3D graphs, R2R and REVERIE;
then pass `--data-dir DIR`.";

#[derive(Parser)]
#[command(name = "meta-explore", version, about = ABOUT, long_about = ABOUT)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Where data comes from; shared by every command that reads episodes.
#[derive(clap::Args, Clone, Debug)]
pub struct DataArgs {
    /// Data directory with connectivity/, r2r/, reverie/, matterport/ (see scripts/fetch_data.sh).
    /// Omit it to use the built-in synthetic world.
    #[arg(long, env = "METAEXPLORE_DATA", value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
    /// Seed of the synthetic world (used only without --data-dir).
    #[arg(long, default_value_t = 7)]
    pub synth_seed: u64,
}

#[derive(Subcommand)]
enum Command {
    /// Train the Meta-Explore agent: DAgger (teacher + sampled student rollouts, expert labels,
    /// mode demonstrations with detours), then A2C finetuning. Writes checkpoints, best.bpk
    /// (by the selection split's SPL) and metrics.jsonl to the run folder, and refreshes its
    /// `export/` (weights without a frozen MiniLM, progress, log, config: small enough to
    /// commit) at every checkpoint.
    ///
    /// Zero setup: `meta-explore train --config configs/demo.toml` (synthetic world, < 5 min).
    /// Real data: `meta-explore train --config configs/r2r.toml --data-dir DIR`.
    /// `--resume` continues a run from its last checkpoint with the optimiser state;
    /// `--resume-from KEEP` continues it on another machine from a copy of its `export/`.
    /// `scripts/long_run.sh` runs a long run in legs, keeping each leg's export.
    Train(run::TrainArgs),
    /// Evaluate a checkpoint on splits with an exploitation policy (or `--exploit all`, the
    /// paper's Table 3). Writes metrics JSON, leaderboard predictions, per-episode trajectories
    /// (mode, P_explore, progress, local goals with scores) and eval.md; prints the table.
    Eval(eval::EvalArgs),
    /// Export a run checkpoint as safetensors (PyTorch conventions, config in the metadata).
    Export(run::ExportArgs),
    /// Draw one evaluated episode's topological map (visited / observed nodes, trajectory,
    /// local goals with their S_nav, ground truth) as SVG, like the paper's Fig. 9.
    Viz(pictures::VizArgs),
    /// Draw a run's training curves from metrics.jsonl as SVG: loss, train SR, val SR / SPL, and
    /// for A2C the critic's explained variance and the reward components.
    Plot(pictures::PlotArgs),
    /// Validate a data directory, or write the synthetic world to disk.
    Data {
        #[command(subcommand)]
        command: data::DataCommand,
    },
    /// Score a leaderboard-format predictions file on a split (TL, NE, SR, OSR, SPL, nDTW, SDTW,
    /// CLS; REVERIE adds RGS/RGSPL, SOON adds FSR/FSPL).
    ///
    /// Predictions: [{"instr_id": "4332_0", "trajectory": [[viewpoint, heading, elevation], ...]}].
    /// Every episode of the split must be predicted exactly once; every step must be a graph edge.
    Score(score::ScoreArgs),
    /// Run a learning-free agent (shortest = the expert, random = random walk) and write its
    /// predictions; prints the scores when the split has goals.
    Baseline(score::BaselineArgs),
    /// Benchmarks, each against a named baseline run in the same invocation: `bench env`
    /// (graphs + all-pairs shortest paths vs networkx, scoring throughput), `bench sos` (Scene
    /// Object Spectrum vs NumPy, S_nav throughput), `bench model` (agent training step vs
    /// PyTorch), `bench train` (training and eval throughput and peak RSS of a run config, flex
    /// against ndarray).
    Bench {
        #[command(subcommand)]
        command: bench::BenchCommand,
    },
    /// Precompute features: `features sos` writes the Scene Object Spectrum of every
    /// annotated viewpoint (Sec. 3.3) to a safetensors file.
    Features {
        #[command(subcommand)]
        command: features::FeaturesCommand,
    },
    /// Analyses: `analyze nav-score` is the supplementary's Fig. 7 (S_nav against nDS).
    Analyze {
        #[command(subcommand)]
        command: analyze::AnalyzeCommand,
    },
    /// Back-translation (EnvDrop): `speaker train` learns to write instructions for paths,
    /// `speaker write` writes them for new paths in the training houses as an R2R file for
    /// `data.augment`.
    Speaker {
        #[command(subcommand)]
        command: speaker::SpeakerCommand,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    me_model::blas::configure();
    let result = match cli.command {
        Command::Data { command } => data::run(command),
        Command::Train(a) => run::train_cmd(a),
        Command::Eval(a) => eval::eval_cmd(a),
        Command::Export(a) => run::export_cmd(a),
        Command::Viz(a) => pictures::viz(a),
        Command::Plot(a) => pictures::plot(a),
        Command::Score(a) => score::score(a),
        Command::Baseline(a) => score::baseline(a),
        Command::Bench { command } => bench::run(command),
        Command::Features { command } => features::run(command),
        Command::Analyze { command } => analyze::run_cmd(command),
        Command::Speaker { command } => speaker::run(command),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// A spinner on stderr for steps that take more than a moment (hidden when not a terminal).
pub fn spinner(msg: &str) -> indicatif::ProgressBar {
    let pb = indicatif::ProgressBar::new_spinner();
    pb.set_style(indicatif::ProgressStyle::with_template("{spinner} {msg} [{elapsed}]").unwrap());
    pb.set_message(msg.to_string());
    pb.enable_steady_tick(std::time::Duration::from_millis(120));
    pb
}
