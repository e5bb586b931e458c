//! `analyze`: studies of the paper's signal and of training runs: `nav-score` (the
//! supplementary's Fig. 7, in `nav_score.rs`) and `study` (the recipe study's summary).

use crate::nav_score::{nav_score, NavScoreArgs};
use anyhow::Result;
use clap::Subcommand;
use me_env::io::write_atomic;
use me_report::lines::Lines;
use me_report::study::{read_variant, table};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Subcommand)]
pub enum AnalyzeCommand {
    /// Fig. 7 of the supplementary: build augmented trajectories from the ground-truth paths
    /// (detours back to the goal and wanderings off it, then every prefix, 1 to --max-nodes
    /// nodes), score each with S_nav (Eq. 1, from the instruction's object tokens and the SOS
    /// along the trajectory) and with nDS against the ground truth, and report Pearson and
    /// Spearman correlations, how often the ground truth outscores a same-length random walk,
    /// and the token coverage of the ground-truth paths — for each box source and token
    /// parser. Beside the paper's S_nav it compares, on the held-out fifth of the scans,
    /// `ordered` (tokens matched to nodes in instruction order), `learned` (a small network
    /// fitted to nDS on the other scans) and a lengths-only control, also within equal
    /// lengths and within episodes; and it diagnoses the tokens (unmatched words, categories
    /// found on the path, worst episodes). Writes nav_score.json, one scatter plot per run and
    /// a chart of all variants (SVG), and each fitted model (learned_<boxes>_<tokens>.json,
    /// for `sos.learned_model`) to --out.
    NavScore(NavScoreArgs),
    /// The recipe study's summary (scripts/recipe_study.sh): for each variant folder under
    /// --dir (its metrics.jsonl, state.json, edits.txt and eval/ metrics), the iterations and
    /// episodes its wall-time budget bought and its best checkpoint's val_seen and train SR /
    /// SPL. Writes
    /// study.md (the table), study.json and curves.svg (selection val_seen SR against episodes
    /// trained, one line per variant) to --dir, and prints the table.
    Study {
        /// The study folder, with one folder per variant.
        #[arg(long, value_name = "DIR")]
        dir: PathBuf,
        /// Variants, in table order.
        #[arg(required = true)]
        variants: Vec<String>,
    },
}

pub fn run_cmd(cmd: AnalyzeCommand) -> Result<ExitCode> {
    match cmd {
        AnalyzeCommand::NavScore(a) => nav_score(a),
        AnalyzeCommand::Study { dir, variants } => study(&dir, &variants),
    }
}

/// `analyze study`: see [`AnalyzeCommand::Study`].
fn study(dir: &std::path::Path, variants: &[String]) -> Result<ExitCode> {
    let rows = variants
        .iter()
        .map(|v| read_variant(&dir.join(v), v).map_err(anyhow::Error::msg))
        .collect::<Result<Vec<_>>>()?;
    let md = table(&rows);
    let series: Vec<(String, Vec<(f64, f64)>)> = rows
        .iter()
        .map(|r| (r.name.clone(), r.curve.clone()))
        .collect();
    let svg = Lines {
        title: "Recipe study: val_seen SR of the selection episodes during training",
        x_label: "episodes trained",
        y_label: "val_seen SR (%)",
        series: &series,
    }
    .svg();
    write_atomic(&dir.join("curves.svg"), svg.as_bytes())?;
    write_atomic(
        &dir.join("study.json"),
        serde_json::to_string_pretty(&rows)?.as_bytes(),
    )?;
    write_atomic(&dir.join("study.md"), md.as_bytes())?;
    print!("{md}");
    Ok(ExitCode::SUCCESS)
}
