//! `analyze nav-score`: the supplementary's Fig. 7 — S_nav against nDS on augmented
//! trajectories, for each box source.

use crate::features::SosArgs;
use crate::score::{open, parse_dataset};
use crate::DataArgs;
use anyhow::{bail, Result};
use me_env::io::write_atomic;
use me_env::Dataset;
use me_report::augment::AugmentConfig;
use me_report::bars::Bars;
use me_report::nav_analysis::{run, NavScoreReport};
use me_report::plot::Scatter;
use me_sos::learned::FitConfig;
use me_sos::SosConfig;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Mutex;

/// `analyze nav-score`: see [`AnalyzeCommand::NavScore`].
#[derive(clap::Args)]
pub struct NavScoreArgs {
    #[command(flatten)]
    data: DataArgs,
    #[command(flatten)]
    sos: SosArgs,
    #[arg(long, default_value = "r2r", value_parser = parse_dataset)]
    dataset: Dataset,
    #[arg(long, default_value = "train")]
    split: String,
    /// Box sources to compare (comma-separated): bbox, objpos, objpos+occlusion.
    #[arg(long = "sources", value_delimiter = ',', default_value = "bbox,objpos")]
    sources: Vec<String>,
    /// Token parsers to compare (comma-separated): paper (rooms give no token), rooms
    /// (rooms read as the objects that signal them, `sos.room_objects`).
    #[arg(long, value_delimiter = ',', default_value = "paper")]
    tokens: Vec<String>,
    /// Augmented full trajectories per ground-truth path.
    #[arg(long, default_value_t = AugmentConfig::default().per_path)]
    per_path: usize,
    /// Longest trajectory in nodes.
    #[arg(long, default_value_t = AugmentConfig::default().max_nodes)]
    max_nodes: usize,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Use every instruction of a path, not just the first.
    #[arg(long)]
    all_instructions: bool,
    /// At most this many episodes (the first ones), for quick looks.
    #[arg(long)]
    max_episodes: Option<usize>,
    /// Folder for nav_score.json and the plots.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Print the JSON instead of a table.
    #[arg(long)]
    json: bool,
}

pub fn nav_score(a: NavScoreArgs) -> Result<ExitCode> {
    let NavScoreArgs {
        data,
        sos,
        dataset,
        split,
        sources,
        tokens,
        per_path,
        max_nodes,
        seed,
        all_instructions,
        max_episodes,
        out,
        json,
    } = a;
    let loaded = open(&data, true)?;
    let mut episodes = loaded.episodes(dataset, &split)?;
    episodes.retain(|e| e.has_goal() && (all_instructions || e.instr_id.ends_with("_0")));
    if let Some(n) = max_episodes {
        episodes.truncate(n);
    }
    if episodes.is_empty() {
        bail!("no episodes with goals in {} {split}", dataset.name());
    }
    let aug = AugmentConfig {
        per_path,
        max_nodes: max_nodes.max(1),
        seed,
    };
    let fit = FitConfig {
        seed,
        ..Default::default()
    };
    let mut runs = Vec::new();
    for src in &sources {
        for t in &tokens {
            let room_objects = match t.as_str() {
                "paper" => false,
                "rooms" => true,
                other => bail!("--tokens {other}: use paper or rooms"),
            };
            runs.push((src.clone(), t.clone(), room_objects));
        }
    }
    let mut reports = Vec::new();
    for (src, t, room_objects) in &runs {
        let config = SosConfig {
            room_objects: *room_objects,
            ..sos.config(src)?
        };
        let stats = sos.stats(&loaded, &config)?;
        let src = &format!("{src} {t}");
        let bar = Mutex::new(indicatif::ProgressBar::hidden());
        let (report, points) = run(
            &loaded.world,
            &episodes,
            &config,
            &stats,
            (&aug, &fit),
            |label, total| {
                let pb = indicatif::ProgressBar::new(total as u64);
                pb.set_style(
                    indicatif::ProgressStyle::with_template(&format!(
                        "{src} {label} {{bar:40}} {{pos}}/{{len}} [{{elapsed}} < {{eta}}]"
                    ))
                    .unwrap(),
                );
                let old = std::mem::replace(&mut *bar.lock().unwrap(), pb);
                old.finish_and_clear();
            },
            || bar.lock().unwrap().inc(1),
        )?;
        bar.lock().unwrap().finish_and_clear();
        let xy: Vec<(f64, f64)> = points.iter().map(|p| (p.nds, p.s_nav)).collect();
        let stem = format!("{}_{}", report.boxes, report.tokens).replace('+', "_");
        write_atomic(
            &out.join(format!("nav_score_{stem}.svg")),
            plot(&report, &xy).as_bytes(),
        )?;
        if let Some(m) = &report.variants.learned {
            write_atomic(
                &out.join(format!("learned_{stem}.json")),
                m.to_json().as_bytes(),
            )?;
        }
        reports.push(report);
    }
    write_atomic(
        &out.join("nav_score_variants.svg"),
        variants_chart(&reports).as_bytes(),
    )?;
    let doc = serde_json::json!({
        "dataset": dataset.name(), "split": split, "data": loaded.describe(),
        "augment": aug, "sos": sos.config("bbox")?, "reports": reports,
    });
    write_atomic(
        &out.join("nav_score.json"),
        serde_json::to_string_pretty(&doc)?.as_bytes(),
    )?;
    if json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
        return Ok(ExitCode::SUCCESS);
    }
    let header = [
        "boxes",
        "tokens",
        "episodes",
        "left out",
        "tokens/ep",
        "trajectories",
        "Pearson",
        "Spearman",
        "Pearson 2+",
        "Spearman 2+",
        "GT > random",
        "ties",
        "coverage",
        "traj/s",
    ];
    let rows: Vec<Vec<String>> = reports
        .iter()
        .map(|r| {
            vec![
                r.boxes.clone(),
                r.tokens.clone(),
                r.episodes.to_string(),
                r.episodes_without_tokens.to_string(),
                format!("{:.2}", r.mean_tokens),
                r.trajectories.to_string(),
                format!("{:.3}", r.pearson),
                format!("{:.3}", r.spearman),
                format!("{:.3}", r.pearson_multi_node),
                format!("{:.3}", r.spearman_multi_node),
                format!("{:.1}%", 100.0 * r.gt_beats_random),
                format!("{:.1}%", 100.0 * r.gt_ties_random),
                format!("{:.1}%", 100.0 * r.token_coverage),
                format!("{:.0}", r.trajectories_per_second),
            ]
        })
        .collect();
    println!(
        "S_nav vs nDS on {} {split} ({}), {} augmented per path, up to {} nodes",
        dataset.name(),
        loaded.describe(),
        per_path,
        aug.max_nodes
    );
    print!("{}", crate::table::render(&header, &rows));
    print_variants(&reports);
    print_diagnosis(&reports);
    println!("wrote {}", out.join("nav_score.json").display());
    Ok(ExitCode::SUCCESS)
}

/// Every run's variants side by side: Pearson, within length and within episode.
fn variants_chart(reports: &[NavScoreReport]) -> String {
    let rows: Vec<(String, Vec<f64>)> = reports
        .iter()
        .flat_map(|r| {
            r.variants.rows.iter().map(|v| {
                (
                    format!("{} / {} / {}", r.boxes, r.tokens, v.score),
                    vec![v.pearson, v.pearson_within_length, v.pearson_within_episode],
                )
            })
        })
        .collect();
    Bars {
        title: "Navigation scores against nDS on the held-out scans",
        series: &["Pearson", "within length", "within episode"],
        rows: &rows,
    }
    .svg()
}

/// The variants of every run on its held-out scans, one row each.
fn print_variants(reports: &[NavScoreReport]) {
    let header = [
        "boxes",
        "tokens",
        "score",
        "Pearson",
        "Spearman",
        "Pearson 2+",
        "within length",
        "within episode",
        "GT > random",
        "ties",
    ];
    let rows: Vec<Vec<String>> = reports
        .iter()
        .flat_map(|r| {
            r.variants.rows.iter().map(|v| {
                vec![
                    r.boxes.clone(),
                    r.tokens.clone(),
                    v.score.clone(),
                    format!("{:.3}", v.pearson),
                    format!("{:.3}", v.spearman),
                    format!("{:.3}", v.pearson_multi_node),
                    format!("{:.3}", v.pearson_within_length),
                    format!("{:.3}", v.pearson_within_episode),
                    format!("{:.1}%", 100.0 * v.gt_beats_random),
                    format!("{:.1}%", 100.0 * v.gt_ties_random),
                ]
            })
        })
        .collect();
    println!(
        "\nVariants on the held-out fifth of the scans (learned is fitted on the other scans):"
    );
    // The token parser decides which episodes have two tokens, so the counts differ by parser.
    let mut seen = Vec::new();
    for r in reports {
        let v = &r.variants;
        let key = (
            v.held_out_episodes,
            v.held_out_trajectories,
            v.fitted_trajectories,
        );
        if !seen.contains(&(r.tokens.clone(), key)) {
            println!(
                "  {} tokens: {} episodes, {} trajectories held out; {} fitted on",
                r.tokens, key.0, key.1, key.2
            );
            seen.push((r.tokens.clone(), key));
        }
    }
    print!("{}", crate::table::render(&header, &rows));
}

/// Where the instruction's tokens are found, per run, and the words no phrase consumes.
fn print_diagnosis(reports: &[NavScoreReport]) {
    println!();
    for r in reports {
        let d = &r.diagnosis;
        let top: Vec<String> = d
            .categories
            .iter()
            .take(8)
            .map(|c| {
                format!(
                    "{} {} ({:.0}% on path)",
                    c.category,
                    c.tokens,
                    100.0 * c.found_on_path
                )
            })
            .collect();
        println!(
            "{} / {} tokens: {:.1}% of tokens show on their path, all of an episode's in {:.1}%; most named: {}",
            r.boxes,
            r.tokens,
            100.0 * d.tokens_found_on_path,
            100.0 * d.episodes_all_found,
            top.join(", ")
        );
    }
    if let Some(r) = reports.first() {
        let words: Vec<String> = r
            .diagnosis
            .unmatched_words
            .iter()
            .take(25)
            .map(|(w, n)| format!("{w} {n}"))
            .collect();
        println!(
            "words no {} phrase consumes: {}",
            r.tokens,
            words.join(", ")
        );
    }
}

fn plot(r: &NavScoreReport, points: &[(f64, f64)]) -> String {
    let line: Vec<(f64, f64)> = r
        .by_nds
        .iter()
        .filter(|b| b.2 > 0)
        .map(|b| ((b.0 + b.1) / 2.0, b.3))
        .collect();
    let (lo, hi) = points
        .iter()
        .fold((0.0f64, 0.0f64), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let title = format!(
        "S_nav vs nDS, {} boxes: Pearson {:.3}, Spearman {:.3} ({} trajectories)",
        r.boxes, r.pearson, r.spearman, r.trajectories
    );
    Scatter {
        title: &title,
        x_label: "nDS (suppl. Eq. 3)",
        y_label: "navigation score S_nav (Eq. 1)",
        x_range: (0.0, 1.0),
        y_range: (lo.min(-0.1), hi.max(0.1)),
        points,
        line: &line,
        max_points: 6000,
    }
    .svg()
}
