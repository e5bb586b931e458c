//! `score` and `baseline`.

use crate::{table, DataArgs};
use anyhow::{anyhow, Context, Result};
use me_env::baselines::{run_baseline, Baseline, RandomWalk, WalkMode};
use me_env::batch::BatchEnv;
use me_env::features::FeatureSource;
use me_env::io::write_atomic;
use me_env::score::{load_predictions, score_split, write_predictions, Summary};
use me_env::source::Loaded;
use me_env::synth::SynthConfig;
use me_env::Dataset;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

pub fn parse_dataset(s: &str) -> Result<Dataset, String> {
    Dataset::parse(s).ok_or_else(|| format!("unknown dataset `{s}`: use r2r, reverie or soon"))
}

#[derive(clap::Args)]
pub struct ScoreArgs {
    #[command(flatten)]
    pub data: DataArgs,
    /// r2r, reverie or soon.
    #[arg(long, default_value = "r2r", value_parser = parse_dataset)]
    pub dataset: Dataset,
    /// train, val_seen or val_unseen (test splits have no goals to score against)
    #[arg(long, default_value = "val_unseen")]
    pub split: String,
    /// Leaderboard-format predictions JSON.
    #[arg(long, value_name = "FILE")]
    pub predictions: PathBuf,
    /// Print the metrics as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also write every episode's metrics to this JSON file.
    #[arg(long, value_name = "FILE")]
    pub per_episode: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct BaselineArgs {
    #[command(flatten)]
    pub data: DataArgs,
    /// shortest (follows the expert) or random (R2R's random agent; see --walk, --min-steps).
    #[arg(long)]
    pub agent: String,
    /// r2r, reverie or soon
    #[arg(long, default_value = "r2r", value_parser = parse_dataset)]
    pub dataset: Dataset,
    /// train, val_seen, val_unseen or test (a split without goals is written, not scored)
    #[arg(long, default_value = "val_unseen")]
    pub split: String,
    /// Where to write the predictions (leaderboard format).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Seed of the random walk.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Fewest moves of the random walk (the stop step is drawn in [min, max])
    #[arg(long, default_value_t = RandomWalk::default().min_steps)]
    pub min_steps: usize,
    /// Most moves of the random walk (R2R's Random agent makes 5)
    #[arg(long, default_value_t = RandomWalk::default().max_steps)]
    pub max_steps: usize,
    /// Random agent moves: forward (R2R's Random: random heading, forward moves) or uniform
    /// (a uniform random neighbour each move).
    #[arg(long, default_value = "forward")]
    pub walk: String,
    /// Print the metrics as JSON instead of a table
    #[arg(long)]
    pub json: bool,
}

pub fn open(data: &DataArgs, objects: bool) -> Result<Loaded> {
    let synth = SynthConfig {
        seed: data.synth_seed,
        ..Default::default()
    };
    let pb = crate::spinner("loading graphs and shortest paths");
    let loaded = Loaded::open(data.data_dir.as_deref(), &synth, objects)?;
    pb.finish_and_clear();
    Ok(loaded)
}

pub fn print_summary(label: &str, s: &Summary, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(s)?);
    } else {
        let cols = s.columns();
        let mut header = vec!["split", "episodes"];
        header.extend(cols.iter().map(|c| c.0));
        let mut row = vec![label.to_string(), s.episodes.to_string()];
        row.extend(cols.iter().map(|c| table::num(c.1)));
        print!("{}", table::render(&header, &[row]));
    }
    Ok(())
}

pub fn score(a: ScoreArgs) -> Result<ExitCode> {
    let loaded = open(&a.data, a.dataset == Dataset::Reverie)?;
    let episodes = loaded.episodes(a.dataset, &a.split)?;
    let preds = load_predictions(&a.predictions)?;
    let (summary, per) = score_split(&loaded.world, &episodes, &preds, &a.predictions)?;
    if let Some(p) = &a.per_episode {
        write_atomic(p, serde_json::to_string_pretty(&per)?.as_bytes())?;
    }
    print_summary(
        &format!("{} {}", a.dataset.name(), a.split),
        &summary,
        a.json,
    )?;
    Ok(ExitCode::SUCCESS)
}

pub fn baseline(a: BaselineArgs) -> Result<ExitCode> {
    let agent = Baseline::parse(&a.agent)
        .ok_or_else(|| anyhow!("unknown agent `{}`: use shortest or random", a.agent))?;
    if a.min_steps > a.max_steps {
        return Err(anyhow!(
            "--min-steps {} is above --max-steps {}",
            a.min_steps,
            a.max_steps
        ));
    }
    let loaded = open(&a.data, a.dataset == Dataset::Reverie)?;
    let episodes = loaded.episodes(a.dataset, &a.split)?;
    let features = FeatureSource::Objects(loaded.world.annotations.clone());
    let mut env = BatchEnv::new(loaded.world.clone(), features, episodes.clone())?;
    let mode = match a.walk.as_str() {
        "forward" => WalkMode::Forward,
        "uniform" => WalkMode::Uniform,
        w => return Err(anyhow!("unknown --walk `{w}`: use forward or uniform")),
    };
    let walk = RandomWalk {
        seed: a.seed,
        min_steps: a.min_steps,
        max_steps: a.max_steps,
        mode,
    };
    let preds = run_baseline(&mut env, agent, walk)?;
    if let Some(out) = &a.out {
        write_predictions(out, &preds).with_context(|| format!("writing {}", out.display()))?;
        eprintln!("wrote {} predictions to {}", preds.len(), out.display());
    }
    if episodes.iter().all(|e| e.has_goal()) {
        let (summary, _) = score_split(
            &loaded.world,
            &episodes,
            &preds,
            a.out.as_deref().unwrap_or(Path::new("<predictions>")),
        )?;
        print_summary(
            &format!(
                "{} {} {} ({})",
                a.agent,
                a.dataset.name(),
                a.split,
                loaded.describe()
            ),
            &summary,
            a.json,
        )?;
    } else {
        eprintln!(
            "{} {} has hidden goals: not scored",
            a.dataset.name(),
            a.split
        );
    }
    Ok(ExitCode::SUCCESS)
}
