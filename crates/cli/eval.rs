//! `eval`: a checkpoint on the val splits with one or all exploitation policies (the paper's
//! Table 3 layout), and the blindness check (`--blind`: the same with zeroed view features).

use crate::blindness;
use crate::eval_run::EvalRun;
use crate::eval_table::eval_table;
use crate::run::{comma_paths, load_config, open_setup, ConfigArgs};
use anyhow::{anyhow, Context, Result};
use me_env::features::FeatureSource;
use me_env::io::write_atomic;
use me_train::config::{valid_explore_gate, valid_stop_threshold, PAPER_EXPLORE_GATE};
use me_train::episode_files::split_name;
use me_train::evaluate::Evaluator;
use me_train::exploit::ExploitPolicy;
use me_train::language::WordCache;
use me_train::members::Members;
use me_train::trainer::load_agent;
use me_train::travel::valid_travel_cost;
use me_train::walk::StopRule;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct EvalArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Weights: a run's `.bpk` (iter-*.bpk, best.bpk) or an exported `.safetensors`.
    #[arg(long, value_name = "FILE")]
    pub checkpoint: PathBuf,
    /// Comma-separated splits [default: val_seen,val_unseen, or none with --episodes].
    #[arg(long)]
    pub split: Option<String>,
    /// Episode files in the data set's format (gzip when `*.gz`), comma-separated, each
    /// evaluated as a split named by its file name without `.json`/`.gz` (added to
    /// `data.episode_files`): e.g. the speaker's instructions for val_seen's paths from
    /// `speaker write --split val_seen`, against the human ones.
    #[arg(long, value_name = "FILES")]
    pub episodes: Option<String>,
    /// Exploitation policies, comma-separated: none, homing, jump, random, spatial, spectral,
    /// learned (needs `sos.learned_model`), oracle; or `all` (the paper's Table 3 layout, with
    /// `learned` after `spectral` when the config names a model). Default: the config's
    /// `train.exploit`.
    #[arg(long)]
    pub exploit: Option<String>,
    /// An ensemble: more weights, comma-separated, whose decisions are averaged with the
    /// checkpoint's. At every step each member reads its own embeddings of the shared map, and
    /// the loop averages their exploration and stop probabilities, `P_explore` and progress
    /// (and object logits); the walk, the mode gate and the stop follow the average. Each
    /// member's architecture comes from the `run-config.toml` beside it (an export folder) or
    /// `config.toml` (a run folder), and it must read the same inputs as --config (data set,
    /// features, word match, language encoder). It costs one forward pass per member.
    #[arg(long, value_name = "FILES")]
    pub ensemble: Option<String>,
    /// Output folder (default: `eval/` beside the checkpoint).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print the metrics JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Evaluate only this many episodes per split, evenly spread (quick checks; 0 = all).
    #[arg(long, default_value_t = 0)]
    pub limit: usize,
    /// The blindness check: evaluate every split and policy a second time with every view
    /// feature replaced by zeros (the network's visual pathway cut; maps, geometry, language,
    /// SOS and object tokens unchanged) and report the SR / SPL each policy loses. An agent
    /// that loses nothing navigates on language and graph geometry alone.
    #[arg(long)]
    pub blind: bool,
    /// Where an episode ends once the agent stops or runs out of steps (overrides
    /// `train.stop_rule`): `here` (Algorithm 1), `best_stop` (walk back to the visited node
    /// where the stop probability was highest, as DUET does) or `best_progress` (to the one
    /// with the highest progress estimate). The walk back counts in TL, SPL and nDTW.
    #[arg(long, value_name = "RULE")]
    pub stop_rule: Option<String>,
    /// Also stop wherever the stop probability reaches this (overrides `train.stop_threshold`;
    /// a probability in (0, 1], or `none` for the argmax stop alone): the stop token competes
    /// with every frontier node and often loses at a goal the agent recognised. Choose it on
    /// val_seen: `scripts/diagnose/stop_threshold.py` sweeps it from one `--stop-rule here`
    /// and one `--stop-rule best_stop` evaluation.
    #[arg(long, value_name = "P")]
    pub stop_threshold: Option<String>,
    /// The mode gate (overrides `train.explore_gate`, the paper's 0.5): a policy other than
    /// `none` takes its local goal where `P_explore` falls below this probability in [0, 1]
    /// (0 never exploits). The share of episodes that exploited is reported as `exploited`.
    /// Choose it on val_seen, one evaluation per gate.
    #[arg(long, value_name = "P")]
    pub explore_gate: Option<f64>,
    /// The greedy agent's travel cost in nats per metre (overrides `train.travel_cost`, 0):
    /// it picks `argmax log p - C * d`, `d` the metres along the map to each choice, so a far
    /// frontier node must be `exp(C * extra metres)` times as likely as a near one. SPL charges
    /// the walk back to far nodes that the global action space allows. Choose it on val_seen,
    /// one evaluation per cost (e.g. 0.05, 0.1, 0.2).
    #[arg(long, value_name = "C")]
    pub travel_cost: Option<f64>,
}

const TABLE3: [ExploitPolicy; 7] = [
    ExploitPolicy::Oracle,
    ExploitPolicy::Random,
    ExploitPolicy::Homing,
    ExploitPolicy::Spatial,
    ExploitPolicy::Spectral,
    ExploitPolicy::None,
    ExploitPolicy::Jump,
];

pub fn policy_name(p: ExploitPolicy) -> String {
    serde_json::to_value(p)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

pub fn eval_cmd(a: EvalArgs) -> Result<ExitCode> {
    let mut c = load_config(&a.config)?;
    if let Some(r) = &a.stop_rule {
        c.train.stop_rule = serde_json::from_value(json!(r.trim()))
            .map_err(|_| anyhow!("--stop-rule {r}: use here, best_stop or best_progress"))?;
    }
    if let Some(t) = a.stop_threshold.as_deref().map(str::trim) {
        c.train.stop_threshold = match t {
            "none" => None,
            _ => Some(
                t.parse()
                    .ok()
                    .filter(|&p| valid_stop_threshold(p))
                    .ok_or_else(|| {
                        anyhow!("--stop-threshold {t}: use a probability in (0, 1], or none")
                    })?,
            ),
        };
    }
    if let Some(g) = a.explore_gate {
        if !valid_explore_gate(g) {
            return Err(anyhow!(
                "--explore-gate {g}: use a probability in [0, 1] (0.5: the paper's gate)"
            ));
        }
        c.train.explore_gate = g;
    }
    if let Some(tc) = a.travel_cost {
        if !valid_travel_cost(tc) {
            return Err(anyhow!(
                "--travel-cost {tc}: use a non-negative number of nats per metre (0: the plain argmax)"
            ));
        }
        c.train.travel_cost = tc;
    }
    let policies = parse_policies(a.exploit.as_deref(), &c)?;
    if policies.contains(&ExploitPolicy::Learned) && c.sos.learned_model.is_none() {
        return Err(anyhow!(
            "--exploit learned needs sos.learned_model in {} (a model written by `analyze nav-score`)",
            a.config.config.display()
        ));
    }
    if !a.checkpoint.is_file() {
        return Err(anyhow!("{}: no such checkpoint", a.checkpoint.display()));
    }
    let files = comma_paths(a.episodes.as_deref());
    let splits = eval_splits(a.split.as_deref(), &files)?;
    let splits: Vec<&str> = splits.iter().map(String::as_str).collect();
    for f in files {
        if !c.data.episode_files.contains(&f) {
            c.data.episode_files.push(f);
        }
    }
    let mut setup = open_setup(c)?;
    let device = setup.config.model.device.device(false);
    let agent = load_agent(&setup, &device, &a.checkpoint)
        .with_context(|| format!("loading {}", a.checkpoint.display()))?;
    let members = Members::load(
        &setup,
        &device,
        &comma_paths(a.ensemble.as_deref()),
        "--ensemble",
    )?;
    let ensemble = members.members();
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| a.checkpoint.parent().unwrap_or(Path::new(".")).join("eval"));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut all = Vec::new();
    // The agent is fixed: each instruction is encoded once for every split and policy.
    let language = WordCache::frozen();
    // Each split's episodes are loaded and prepared once, for both passes.
    let prepared = splits
        .iter()
        .map(|split| {
            let eps = me_train::evaluate::eval_subset(setup.episodes(split)?, a.limit);
            let infos = setup.prepare(&eps)?;
            Ok((*split, eps, infos))
        })
        .collect::<Result<Vec<_>>>()?;
    let passes: &[bool] = if a.blind { &[false, true] } else { &[false] };
    for &blind in passes {
        if blind {
            setup.features = FeatureSource::Zeros(setup.features.dim());
        }
        for (split, eps, infos) in &prepared {
            for &p in &policies {
                let run = EvalRun {
                    split,
                    policy: p,
                    blind,
                    out: &out,
                    checkpoint: &a.checkpoint,
                    ensemble: &members.files,
                };
                let evaluator = Evaluator {
                    setup: &setup,
                    agent: &agent,
                    language: &language,
                    ensemble: &ensemble,
                    device: &device,
                };
                all.push(run.evaluate(&evaluator, eps, infos)?);
            }
        }
    }
    let mut md = eval_table(&all, setup.dataset);
    if setup.config.train.stop_rule != StopRule::Here {
        md.push_str(&format!(
            "\nStop rule: {} (episodes end at the node it picks).\n",
            json!(setup.config.train.stop_rule)
                .as_str()
                .unwrap_or_default()
        ));
    }
    if let Some(t) = setup.config.train.stop_threshold {
        md.push_str(&format!(
            "\nStop threshold: {t} (the agent also stops where its stop probability reaches it).\n"
        ));
    }
    if setup.config.train.explore_gate != PAPER_EXPLORE_GATE {
        md.push_str(&format!(
            "\nExplore gate: {} (the policies exploit where P_explore falls below it; the paper's is {PAPER_EXPLORE_GATE}).\n",
            setup.config.train.explore_gate
        ));
    }
    if setup.config.train.travel_cost > 0.0 {
        md.push_str(&format!(
            "\nTravel cost: {} nats per metre (the greedy choice maximises log p - cost * metres).\n",
            setup.config.train.travel_cost
        ));
    }
    if !members.files.is_empty() {
        let names: Vec<String> = members
            .files
            .iter()
            .map(|f| f.display().to_string())
            .collect();
        md.push_str(&format!(
            "\nEnsemble: {} with {} (their decisions averaged).\n",
            a.checkpoint.display(),
            names.join(", ")
        ));
    }
    if a.blind {
        let drops = blindness::drops(&all);
        md.push_str("\nBlindness check (real features minus zeroed ones):\n");
        md.push_str(&blindness::table(&drops));
        write_atomic(
            &out.join("blindness.json"),
            serde_json::to_string_pretty(&drops)?.as_bytes(),
        )?;
    }
    write_atomic(&out.join("eval.md"), md.as_bytes())?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&all)?);
    } else {
        print!("{md}");
        eprintln!(
            "wrote predictions, episodes and metrics to {}",
            out.display()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// The splits to evaluate, each once: `--split` (default val_seen and val_unseen, or none
/// when there are episode files), then each episode file by its split name.
fn eval_splits(split: Option<&str>, files: &[PathBuf]) -> Result<Vec<String>> {
    let default = if files.is_empty() {
        "val_seen,val_unseen"
    } else {
        ""
    };
    let splits: Vec<String> = split
        .unwrap_or(default)
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(String::from)
        .chain(files.iter().map(|f| split_name(f)))
        .fold(Vec::new(), |mut v, s| {
            if !v.contains(&s) {
                v.push(s);
            }
            v
        });
    if splits.is_empty() {
        return Err(anyhow!(
            "nothing to evaluate: name splits (--split) or episode files (--episodes)"
        ));
    }
    Ok(splits)
}

/// `--exploit`: the config's policy, a comma-separated list, or `all` (Table 3, with `learned`
/// after `spectral` when the config names a model).
fn parse_policies(
    arg: Option<&str>,
    c: &me_train::config::RunConfig,
) -> Result<Vec<ExploitPolicy>> {
    Ok(match arg {
        None => vec![c.train.exploit],
        Some("all") => TABLE3
            .iter()
            .copied()
            .flat_map(|p| match p {
                ExploitPolicy::Spectral if c.sos.learned_model.is_some() => {
                    vec![p, ExploitPolicy::Learned]
                }
                _ => vec![p],
            })
            .collect(),
        Some(list) => list
            .split(',')
            .map(|p| {
                serde_json::from_value(json!(p.trim())).map_err(|_| {
                    anyhow!(
                        "--exploit {p}: use none, homing, jump, random, spatial, spectral, \
                         learned, oracle or all"
                    )
                })
            })
            .collect::<Result<_>>()?,
    })
}
