//! `train` and `export` (`eval` is in `eval.rs`): the product's main job.

use anyhow::{anyhow, Context, Result};
use burn::module::Module;
use burn::prelude::Device;
use indicatif::{ProgressBar, ProgressStyle};
use me_model::io::{ExportOptions, LanguageKept, Precision};
use me_model::{Agent, AgentConfig};
use me_train::checkpoint::exported_language;
use me_train::config::{RunConfig, WorldKind};
use me_train::log::IterationLog;
use me_train::setup::Setup;
use me_train::trainer::{train, Start, Stop, TrainHooks};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The config file and the few overrides people change.
#[derive(clap::Args, Clone, Debug)]
pub struct ConfigArgs {
    /// Run config (TOML), e.g. configs/demo.toml. Unknown keys are rejected.
    #[arg(long, value_name = "FILE")]
    pub config: PathBuf,
    /// Data directory for configs with `data.world = "dir"` (else METAEXPLORE_DATA, else the
    /// config's `data.dir`).
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
    /// Override `seed`.
    #[arg(long)]
    pub seed: Option<u64>,
}

#[derive(clap::Args, Debug)]
pub struct TrainArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Run folder (overrides `train.out`): checkpoints, best.bpk, metrics.jsonl.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Override `train.iters` (DAgger iterations).
    #[arg(long)]
    pub iters: Option<usize>,
    /// Override `train.a2c_iters`.
    #[arg(long)]
    pub a2c_iters: Option<usize>,
    /// Continue the run in the run folder from its last checkpoint (optimiser state too). The
    /// config must let the same language layers learn as the run's first
    /// (`model.freeze_language`, `model.tune_language_layers`); otherwise it is refused.
    #[arg(long, conflicts_with = "resume_from")]
    pub resume: bool,
    /// Start an empty run folder from an export folder of the run: the `export/` every
    /// checkpoint refreshes (weights without a frozen MiniLM, the average, the best weights as
    /// `best.safetensors`, `progress.json`, `metrics.jsonl` or a gzipped `metrics.jsonl.gz`,
    /// `run-config.toml`), e.g. committed from another machine. The iteration count, the log, the wall time and
    /// `best.bpk` carry on; the optimiser starts afresh.
    #[arg(long, value_name = "DIR")]
    pub resume_from: Option<PathBuf>,
    /// Checkpoint and exit after this many iterations (time-boxed sessions; `--resume` later
    /// continues the same schedule).
    #[arg(long, value_name = "N")]
    pub stop_after: Option<usize>,
    /// Checkpoint (with a validation) and exit once this session has trained this many
    /// minutes (wall time after loading, validations included; checked after every
    /// iteration): equal wall-time budgets for recipe studies (scripts/recipe_study.sh),
    /// time-boxed sessions. `--resume` later continues.
    #[arg(long, value_name = "M")]
    pub stop_after_minutes: Option<f64>,
}

#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// A run's `.bpk` checkpoint (its folder's agent.json gives the architecture), or an
    /// export (`.safetensors`) to write again, e.g. in another `--precision`: it keeps the
    /// language tensors it has.
    #[arg(long, value_name = "FILE")]
    pub checkpoint: PathBuf,
    /// Output `.safetensors` (PyTorch conventions, config JSON in the metadata).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Leave the language encoder's tensors (`lang.*`) out: for runs that kept a pretrained
    /// encoder frozen (MiniLM), whose published weights `eval` loads from the config's
    /// `model.pretrained` folder. A MiniLM agent shrinks from ~95 MB to a few MB.
    #[arg(long)]
    pub without_language: bool,
    /// The float type of the weights: `f32`, or `f16` for half the size (each weight rounded
    /// to 11 significant bits; loading widens it back to f32).
    #[arg(long, value_name = "f32|f16", default_value = "f32")]
    pub precision: Precision,
}

/// The data directory of a `data.world = "dir"` config: the flag, else METAEXPLORE_DATA, else
/// the config's `data.dir`.
pub fn resolve_data_dir(c: &mut RunConfig, flag: Option<PathBuf>) {
    if c.data.world == WorldKind::Dir {
        let env = std::env::var_os("METAEXPLORE_DATA").map(PathBuf::from);
        c.data.dir = flag.or(env).or(c.data.dir.take());
    }
}

/// Loads the config and applies the overrides.
pub fn load_config(a: &ConfigArgs) -> Result<RunConfig> {
    let mut c = RunConfig::load(&a.config)?;
    if let Some(s) = a.seed {
        c.seed = s;
    }
    match c.data.world {
        WorldKind::Dir => resolve_data_dir(&mut c, a.data_dir.clone()),
        WorldKind::Synth if a.data_dir.is_some() => {
            return Err(anyhow!(
                "{}: data.world = \"synth\" (the built-in synthetic world); --data-dir applies to \
                 configs with data.world = \"dir\"",
                a.config.display()
            ))
        }
        WorldKind::Synth => {}
    }
    Ok(c)
}

/// A comma-separated list of files (`None`, or blanks between commas: none).
pub fn comma_paths(list: Option<&str>) -> Vec<PathBuf> {
    list.iter()
        .flat_map(|l| l.split(','))
        .map(str::trim)
        .filter(|f| !f.is_empty())
        .map(PathBuf::from)
        .collect()
}

pub fn open_setup(c: RunConfig) -> Result<Setup> {
    let sp = crate::spinner("loading");
    let s = Setup::open(c, &|m| sp.set_message(m.to_string()))?;
    sp.finish_and_clear();
    Ok(s)
}

struct Bars {
    main: ProgressBar,
}

impl TrainHooks for Bars {
    fn phase(&self, msg: &str) {
        self.main.set_message(msg.to_string());
    }
    fn iteration(&self, log: &IterationLog) {
        self.main.inc(1);
        self.main.set_message(format!(
            "{} loss {:.3} train SR {:.0}",
            log.shard.phase.label(),
            log.total,
            log.shard.train_sr
        ));
    }
    fn eval_progress(&self, split: &str, done: usize, total: usize) {
        self.main
            .set_message(format!("evaluating {split} {done}/{total}"));
    }
}

pub fn train_cmd(a: TrainArgs) -> Result<ExitCode> {
    let mut c = load_config(&a.config)?;
    if let Some(o) = a.out {
        c.train.out = o;
    }
    if let Some(i) = a.iters {
        c.train.iters = i;
    }
    if let Some(i) = a.a2c_iters {
        c.train.a2c_iters = i;
    }
    c.validate()
        .map_err(|e| anyhow!("{}: {e}", a.config.config.display()))?;
    if let Some(m) = a
        .stop_after_minutes
        .filter(|m| !(m.is_finite() && *m > 0.0))
    {
        return Err(anyhow!(
            "--stop-after-minutes must be a positive number of minutes, not {m}"
        ));
    }
    let total = (c.train.iters + c.train.a2c_iters) as u64;
    let setup = open_setup(c)?;
    let main = ProgressBar::new(total);
    main.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} it [{elapsed} < {eta}] {msg}").unwrap(),
    );
    let start = match (a.resume, a.resume_from) {
        (true, _) => Start::Resume,
        (false, Some(dir)) => Start::FromExport(dir),
        (false, None) => Start::Fresh,
    };
    let stop = Stop {
        iters: a.stop_after,
        seconds: a.stop_after_minutes.map(|m| m * 60.0),
    };
    let report = train(&setup, &start, stop, &Bars { main: main.clone() })?;
    main.finish_and_clear();
    let out = &setup.config.train.out;
    eprintln!(
        "trained {} iterations in {:.0} s -> {}",
        report.iters,
        report.seconds,
        out.display()
    );
    if let (Some(spl), Some(it)) = (report.best_spl, report.best_iter) {
        eprintln!(
            "best {} SPL {spl:.2} at iteration {it} (best.bpk)",
            setup.config.train.select_split
        );
    }
    for v in &report.last_eval {
        crate::score::print_summary(&v.split, &v.metrics, false)?;
    }
    Ok(ExitCode::SUCCESS)
}

pub fn export_cmd(a: ExportArgs) -> Result<ExitCode> {
    let device = me_model::DeviceKind::Ndarray.device(false);
    let is_export = a.checkpoint.extension().is_some_and(|e| e == "safetensors");
    let (agent, config, language) = if is_export {
        export_source(&a, &device)?
    } else {
        checkpoint_source(&a, &device)?
    };
    let options = ExportOptions {
        language,
        precision: a.precision,
    };
    let tmp = a.out.with_extension("partial.safetensors");
    me_model::io::save_safetensors_with(&agent, &config, &tmp, options)?;
    std::fs::rename(&tmp, &a.out).with_context(|| format!("writing {}", a.out.display()))?;
    let written = me_model::io::parameter_count(&agent) - agent.lang.num_params()
        + language.parameters(&agent);
    eprintln!(
        "exported {written} parameters ({}) to {}",
        a.precision.name(),
        a.out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// An export read back: the language tensors it holds are the ones it keeps (a frozen
/// encoder it left out is never loaded, so it cannot be written either).
fn export_source(a: &ExportArgs, device: &Device) -> Result<(Agent, AgentConfig, LanguageKept)> {
    let config = me_model::io::read_config(&a.checkpoint)?;
    let mut agent = config.init(device);
    me_model::io::load_weights(&mut agent, &a.checkpoint)?;
    let language = me_model::io::language_kept(&a.checkpoint)?;
    if a.without_language && language == LanguageKept::All {
        return Err(anyhow!(
            "--without-language: {} holds its whole language encoder; export it from the run's .bpk checkpoint, whose config says whether the encoder was kept frozen",
            a.checkpoint.display()
        ));
    }
    Ok((agent, config, language))
}

/// A run's `.bpk` checkpoint with its folder's architecture; `--without-language` leaves a
/// frozen pretrained encoder out.
fn checkpoint_source(
    a: &ExportArgs,
    device: &Device,
) -> Result<(Agent, AgentConfig, LanguageKept)> {
    let dir = a.checkpoint.parent().unwrap_or(Path::new("."));
    let run = me_train::checkpoint::RunDir {
        root: dir.to_path_buf(),
    };
    let config = run.agent_config()?;
    let mut language = LanguageKept::All;
    if a.without_language {
        // Only a frozen encoder equals the published weights eval will load in its place;
        // its top layers that learnt, if any, are kept.
        let cfg = run.path("config.toml");
        language = RunConfig::load(&cfg)
            .map(|c| exported_language(&c))
            .unwrap_or(LanguageKept::All);
        if language == LanguageKept::All {
            return Err(anyhow!(
                "--without-language: {} does not keep a pretrained language encoder frozen (model.size = \"minilm\", model.freeze_language = true); its trained encoder would be lost",
                cfg.display()
            ));
        }
    }
    let mut agent = config.init(device);
    me_model::io::load_checkpoint(&mut agent, &a.checkpoint)?;
    Ok((agent, config, language))
}
