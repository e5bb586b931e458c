//! `viz` (one episode's map, like Fig. 9) and `plot` (training curves).

use anyhow::{anyhow, Context, Result};
use me_env::io::write_atomic;
use me_env::score::load_predictions;
use me_env::source::Loaded;
use me_report::plot::{bounds, running_mean, Scatter};
use me_report::record::EpisodeRecord;
use me_report::viz::episode_svg;
use me_train::config::RunConfig;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct VizArgs {
    /// Run folder (with config.toml and eval/ from `meta-explore eval`).
    #[arg(long, value_name = "DIR")]
    pub run: PathBuf,
    /// instr_id of the episode, e.g. 4332_0.
    #[arg(long)]
    pub episode: String,
    /// Exploitation policy of the eval to draw (default: the first eval holding the episode).
    #[arg(long)]
    pub exploit: Option<String>,
    /// Data directory, for runs on real data (else METAEXPLORE_DATA, else the run's config).
    #[arg(long, value_name = "DIR")]
    pub data_dir: Option<PathBuf>,
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
}

#[derive(clap::Args, Debug)]
pub struct PlotArgs {
    /// Run folder with metrics.jsonl.
    #[arg(long, value_name = "DIR")]
    pub run: PathBuf,
    /// Output folder (default: RUN/plots).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// The episodes file holding `id`: (split, policy, record, predictions file).
fn find_episode(
    eval: &Path,
    id: &str,
    exploit: Option<&str>,
) -> Result<(String, EpisodeRecord, PathBuf)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(eval)
        .with_context(|| format!("{}: run `meta-explore eval` first", eval.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.to_string_lossy().ends_with(".episodes.jsonl"))
        .collect();
    files.sort();
    for f in files {
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        let stem = name.trim_end_matches(".episodes.jsonl");
        let (split, policy) = stem.split_once('.').unwrap_or((stem, ""));
        if exploit.is_some_and(|e| e != policy) {
            continue;
        }
        let text = std::fs::read_to_string(&f)?;
        for (i, line) in text.lines().enumerate() {
            let r: EpisodeRecord = serde_json::from_str(line)
                .with_context(|| format!("{} line {}", f.display(), i + 1))?;
            if r.instr_id == id {
                let preds = eval.join(format!("{stem}.predictions.json"));
                return Ok((split.to_string(), r, preds));
            }
        }
    }
    Err(anyhow!("episode {id} is in no eval of {}", eval.display()))
}

pub fn viz(a: VizArgs) -> Result<ExitCode> {
    let cfg_path = a.run.join("config.toml");
    let mut c = RunConfig::load(&cfg_path)?;
    crate::run::resolve_data_dir(&mut c, a.data_dir.clone());
    let (split, record, preds) =
        find_episode(&a.run.join("eval"), &a.episode, a.exploit.as_deref())?;
    let dir = if c.data.world == me_train::config::WorldKind::Dir {
        c.data.dir.as_deref()
    } else {
        None
    };
    let loaded = Loaded::open(dir, &c.data.synth, false)?;
    let dataset = c.data.dataset;
    let ep = loaded
        .episodes(dataset, &split)?
        .into_iter()
        .find(|e| e.instr_id == a.episode)
        .ok_or_else(|| anyhow!("episode {} is not in {split}", a.episode))?;
    let traj: Vec<String> = load_predictions(&preds)?
        .into_iter()
        .find(|p| p.instr_id == a.episode)
        .map(|p| p.viewpoints().map(String::from).collect())
        .unwrap_or_default();
    let g = loaded.world.graph(&ep.scan)?;
    let title = format!("{} ({split}): {}", a.episode, ep.instruction);
    let svg = episode_svg(g, &record, &traj, &ep.path, &title);
    write_atomic(&a.out, svg.as_bytes())?;
    eprintln!("wrote {}", a.out.display());
    Ok(ExitCode::SUCCESS)
}

/// (file stem, axis label, points, noisy: draw the points and a running mean).
type Chart = (String, String, Vec<(f64, f64)>, bool);

pub fn plot(a: PlotArgs) -> Result<ExitCode> {
    // A long run's committed log may be gzipped (`metrics.jsonl.gz`).
    let log = a.run.join("metrics.jsonl");
    let text = String::from_utf8(me_env::error::read_file_or_gz(&log)?)
        .with_context(|| format!("{}: not UTF-8", log.display()))?;
    let rows: Vec<Value> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            serde_json::from_str(l).with_context(|| format!("{} line {}", log.display(), i + 1))
        })
        .collect::<Result<_>>()?;
    let out = a.out.unwrap_or_else(|| a.run.join("plots"));
    std::fs::create_dir_all(&out)?;
    let mut charts: Vec<Chart> = Vec::new();
    let series = |f: &dyn Fn(&Value) -> Option<f64>| -> Vec<(f64, f64)> {
        rows.iter()
            .filter_map(|v| Some((v["iter"].as_f64()?, f(v)?)))
            .collect()
    };
    charts.push((
        "loss".into(),
        "total loss".into(),
        series(&|v| v["total"].as_f64()),
        true,
    ));
    charts.push((
        "train_sr".into(),
        "train SR (%)".into(),
        series(&|v| v["train_sr"].as_f64()),
        true,
    ));
    // A2C: the critic's explained variance and the reward components per episode.
    charts.push((
        "critic_ev".into(),
        "critic explained variance".into(),
        series(&|v| v["a2c"]["critic_ev"].as_f64()),
        true,
    ));
    for part in ["return", "total", "progress", "fidelity", "stop", "miss"] {
        charts.push((
            format!("reward_{part}"),
            format!("A2C reward: {part} per episode"),
            series(&|v| v["a2c"]["rewards"][part].as_f64()),
            true,
        ));
    }
    let mut splits: Vec<String> = rows
        .iter()
        .filter_map(|v| v["split"].as_str().map(String::from))
        .collect();
    splits.sort();
    splits.dedup();
    for s in &splits {
        for m in ["sr", "spl"] {
            let pts = series(&|v| {
                (v["split"] == s.as_str())
                    .then(|| v["metrics"][m].as_f64())
                    .flatten()
            });
            charts.push((
                // `val_seen:raw` (the raw weights beside an average) as a portable file name.
                format!("{}_{m}", s.replace(':', "_")),
                format!("{s} {} (%)", m.to_uppercase()),
                pts,
                false,
            ));
        }
    }
    let mut written = 0;
    for (name, label, pts, noisy) in charts {
        if pts.is_empty() {
            continue;
        }
        let ((x0, x1), (y0, y1)) = bounds(&pts);
        let line = if noisy {
            running_mean(&pts, 20)
        } else {
            pts.clone()
        };
        let svg = Scatter {
            title: &format!("{} — {label}", a.run.display()),
            x_label: "iteration",
            y_label: &label,
            x_range: (x0, x1.max(x0 + 1.0)),
            y_range: (y0.min(0.0), y1.max(y0 + 1e-6)),
            points: if noisy { &pts } else { &[] },
            line: &line,
            max_points: 2000,
        }
        .svg();
        write_atomic(&out.join(format!("{name}.svg")), svg.as_bytes())?;
        written += 1;
    }
    eprintln!("wrote {written} charts to {}", out.display());
    Ok(ExitCode::SUCCESS)
}
