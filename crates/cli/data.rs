//! `data check` and `data synth`.

use crate::table;
use anyhow::Result;
use clap::Subcommand;
use me_env::check::check_data;
use me_env::synth::{write_dir, SynthConfig, SynthWorld};
use me_env::DataDir;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Subcommand)]
pub enum DataCommand {
    /// Validate everything in a data directory: every graph loads, every path step is an edge,
    /// every R2R distance matches its path within 0.05 m, every REVERIE target is visible
    /// somewhere. Prints counts per data set and split; exits 2 on any problem.
    Check {
        #[arg(long, env = "METAEXPLORE_DATA", value_name = "DIR")]
        data_dir: PathBuf,
        /// Print the report as JSON.
        #[arg(long)]
        json: bool,
    },
    /// Write the synthetic world in the real on-disk formats (connectivity/, r2r/, soon/,
    /// reverie/BBox/, matterport/), readable with --data-dir.
    Synth {
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        #[arg(long, default_value_t = SynthConfig::default().seed)]
        seed: u64,
        /// Houses for train and val_seen.
        #[arg(long, default_value_t = SynthConfig::default().train_houses)]
        train_houses: usize,
        /// Houses for val_unseen.
        #[arg(long, default_value_t = SynthConfig::default().unseen_houses)]
        unseen_houses: usize,
    },
}

pub fn run(cmd: DataCommand) -> Result<ExitCode> {
    match cmd {
        DataCommand::Check { data_dir, json } => {
            let dir = DataDir::open(&data_dir)?;
            let pb = crate::spinner("loading graphs, shortest paths, BBox files and episodes");
            let (_, report) = check_data(&dir)?;
            pb.finish_and_clear();
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                println!(
                    "{}: {} scans, {} viewpoints, {} edges; {} BBox files, {} objects, {} raw names mapped ({} unknown)\n",
                    data_dir.display(),
                    report.scans,
                    report.viewpoints,
                    report.edges,
                    report.bbox_files,
                    report.objects,
                    report.category_names,
                    report.unknown_object_names
                );
                let rows: Vec<Vec<String>> = report
                    .splits
                    .iter()
                    .map(|s| {
                        vec![
                            s.dataset.to_string(),
                            s.split.clone(),
                            s.instructions.to_string(),
                            s.paths.to_string(),
                            s.scans.to_string(),
                            s.without_goal.to_string(),
                            s.path_end_not_visible.to_string(),
                        ]
                    })
                    .collect();
                print!(
                    "{}",
                    table::render(
                        &[
                            "dataset",
                            "split",
                            "instructions",
                            "paths",
                            "scans",
                            "no goal",
                            "end not visible"
                        ],
                        &rows
                    )
                );
            }
            if report.problems.is_empty() {
                eprintln!("data check passed");
                Ok(ExitCode::SUCCESS)
            } else {
                for p in report.problems.iter().take(20) {
                    eprintln!("problem: {p}");
                }
                eprintln!("data check failed: {} problems", report.problems.len());
                Ok(ExitCode::from(2))
            }
        }
        DataCommand::Synth {
            out,
            seed,
            train_houses,
            unseen_houses,
        } => {
            let cfg = SynthConfig {
                seed,
                train_houses,
                unseen_houses,
                ..Default::default()
            };
            let world = SynthWorld::generate(&cfg);
            write_dir(&world, &out)?;
            let counts: Vec<String> = world
                .splits
                .iter()
                .map(|(k, v)| format!("{k} {}", v.len()))
                .collect();
            let soon: Vec<String> = world
                .soon
                .iter()
                .map(|(k, v)| {
                    let n: usize = v.iter().map(|p| p.instructions.len()).sum();
                    format!("{k} {n}")
                })
                .collect();
            println!(
                "wrote {} houses ({} viewpoints) to {}; R2R instructions: {}; SOON instructions: {}",
                world.houses.len(),
                world.world.graphs.values().map(|g| g.len()).sum::<usize>(),
                out.display(),
                counts.join(", "),
                soon.join(", ")
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}
