//! `speaker train` and `speaker write`: back-translation's speaker (EnvDrop), and the
//! augmented training file it writes for `data.augment`.

use crate::run::{load_config, open_setup, ConfigArgs};
use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use me_train::config::RunConfig;
use me_train::speaker::fit::{fit, EpochLog, FitHooks};
use me_train::speaker::{file, write, SpeakerConfig};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Subcommand)]
pub enum SpeakerCommand {
    /// Train a speaker on the config's training split (`data.train_split`), reading each path
    /// through the config's per-view features (`data.features`), with the `speaker` section's
    /// network and schedule. After every epoch it scores the validation split
    /// (`speaker.val_split`): loss, and corpus BLEU-4 of one greedy instruction per path
    /// against all of that path's instructions. Keeps the best epoch by BLEU as
    /// `OUT/speaker.safetensors` and logs `OUT/metrics.jsonl`.
    ///
    /// Example: `meta-explore speaker train --config configs/r2r_speaker.toml --data-dir DIR`
    Train {
        #[command(flatten)]
        config: ConfigArgs,
        /// Run folder (overrides `speaker.out`).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Override `speaker.epochs`.
        #[arg(long)]
        epochs: Option<usize>,
    },
    /// Sample new paths in the training houses (`speaker.paths` of `speaker.min_nodes` to
    /// `max_nodes` nodes and at least `min_distance` m, none with the ends of a path of any
    /// split), write the speaker's instruction for each and save them as an R2R file that a
    /// run reads with `data.augment = ["FILE"]`. With `--split`, write instead for that
    /// split's own paths, which the agent then follows with `eval --episodes FILE`: how well
    /// it follows the speaker, next to the human instructions of the same paths.
    ///
    /// Example: `meta-explore speaker write --config configs/r2r_speaker.toml --data-dir DIR
    /// --speaker checkpoints/speaker_r2r/speaker.safetensors --out aug.json`
    Write {
        #[command(flatten)]
        config: ConfigArgs,
        /// A speaker from `speaker train`.
        #[arg(long, value_name = "FILE")]
        speaker: PathBuf,
        /// The augmented R2R file to write (atomically).
        #[arg(long, value_name = "FILE")]
        out: PathBuf,
        /// Override `speaker.paths`.
        #[arg(long)]
        paths: Option<usize>,
        /// Override `speaker.temperature` (0: the likeliest words).
        #[arg(long)]
        temperature: Option<f64>,
        /// Write for this split's paths (one record per path, with its id and start heading)
        /// instead of sampling new ones.
        #[arg(long)]
        split: Option<String>,
        /// Instructions per path, sampled at the temperature (R2R has 3).
        #[arg(long, default_value_t = 1)]
        per_path: usize,
    },
}

struct Bars {
    bar: ProgressBar,
}

impl FitHooks for Bars {
    fn batch(&self, epoch: usize, done: usize, total: usize, loss: f64) {
        if done == 1 {
            self.bar.set_length(total as u64);
            self.bar.set_position(0);
        }
        self.bar.inc(1);
        self.bar
            .set_message(format!("epoch {} loss {loss:.3}", epoch + 1));
    }
    fn epoch(&self, l: &EpochLog) {
        self.bar.println(epoch_line(l));
    }
}

fn epoch_line(l: &EpochLog) -> String {
    format!(
        "epoch {:>3}  train loss {:.3}  val loss {:.3}  val BLEU-4 {:5.2}{}  ({:.0} s)",
        l.epoch,
        l.train_loss,
        l.val_loss,
        l.val_bleu,
        if l.best { "  best" } else { "" },
        l.seconds
    )
}

fn bar(len: u64) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} {msg} [{elapsed} < {eta}]")
            .expect("template"),
    );
    pb
}

/// The run config with the command line's overrides of its `speaker` section, checked again.
fn speaker_config(args: &ConfigArgs, edit: impl FnOnce(&mut SpeakerConfig)) -> Result<RunConfig> {
    let mut c = load_config(args)?;
    edit(&mut c.speaker);
    c.speaker
        .validate()
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?;
    Ok(c)
}

pub fn run(cmd: SpeakerCommand) -> Result<ExitCode> {
    match cmd {
        SpeakerCommand::Train {
            config,
            out,
            epochs,
        } => {
            let c = speaker_config(&config, |s| {
                if let Some(o) = out {
                    s.out = o;
                }
                if let Some(e) = epochs {
                    s.epochs = e;
                }
            })?;
            let cfg = c.speaker.clone();
            let setup = open_setup(c)?;
            let hooks = Bars { bar: bar(1) };
            let logs = fit(&setup, &cfg, &hooks)?;
            hooks.bar.finish_and_clear();
            let best = logs
                .iter()
                .rfind(|l| l.best)
                .expect("the first epoch is a best");
            println!("{}", serde_json::to_string(&logs)?);
            println!(
                "best: epoch {} (val BLEU-4 {:.2}), {}",
                best.epoch,
                best.val_bleu,
                cfg.out.join("speaker.safetensors").display()
            );
            Ok(ExitCode::SUCCESS)
        }
        SpeakerCommand::Write {
            config,
            speaker,
            out,
            paths,
            temperature,
            split,
            per_path,
        } => {
            if split.is_some() && paths.is_some() {
                return Err(anyhow::anyhow!(
                    "--paths samples new paths; --split writes for the split's own: use one"
                ));
            }
            let c = speaker_config(&config, |s| {
                if let Some(p) = paths {
                    s.paths = p;
                }
                if let Some(t) = temperature {
                    s.temperature = t;
                }
            })?;
            let cfg = c.speaker.clone();
            // The speaker first: a wrong file fails before the world loads.
            let spk = file::load(&speaker, &c.model.device.device(false))?;
            let setup = open_setup(c)?;
            let pb = bar(cfg.paths as u64);
            pb.set_message("writing instructions");
            let tick = |d: usize, n: usize| {
                pb.set_length(n as u64);
                pb.set_position(d as u64)
            };
            let report = match &split {
                Some(s) => write::write_for_split(&setup, &spk, &cfg, (s, per_path), &out, &tick)?,
                None => write::write_augmented(&setup, &spk, &cfg, per_path, &out, &tick)?,
            };
            pb.finish_and_clear();
            println!("{}", serde_json::to_string(&report)?);
            println!(
                "{} paths with instructions ({} instructions left out: nothing written), {:.1} \
                 words on average, {} distinct instructions -> {}",
                report.paths,
                report.empty,
                report.mean_words,
                report.distinct_instructions,
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
    }
}
