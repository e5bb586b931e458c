//! One split and policy of `eval`: the evaluation with a progress bar, its files
//! (predictions, episode records, per-episode scores, metrics) and its metrics entry.

use crate::eval::policy_name;
use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};
use me_env::io::write_atomic;
use me_report::record::{exploited_share, stopped_at_threshold};
use me_train::evaluate::Evaluator;
use me_train::exploit::ExploitPolicy;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

/// One split and policy of `eval`, with real or zeroed features.
pub struct EvalRun<'a> {
    pub split: &'a str,
    pub policy: ExploitPolicy,
    pub blind: bool,
    pub out: &'a Path,
    pub checkpoint: &'a Path,
    /// The ensemble's other weights (none for one agent).
    pub ensemble: &'a [PathBuf],
}

impl EvalRun<'_> {
    /// The row name: the policy, `+ blind` with zeroed features.
    fn name(&self) -> String {
        let p = policy_name(self.policy);
        if self.blind {
            format!("{p} (blind)")
        } else {
            p
        }
    }

    /// Evaluates, writes `{split}.{policy}[.blind].{predictions.json, episodes.jsonl,
    /// metrics.json}` (and `scores.jsonl`, each episode's metrics, when the split has goals)
    /// and returns the metrics entry.
    pub fn evaluate(
        &self,
        evaluator: &Evaluator,
        eps: &[me_env::Episode],
        infos: &[me_train::setup::EpisodeInfo],
    ) -> Result<Value> {
        let name = self.name();
        let pb = ProgressBar::new(eps.len() as u64);
        pb.set_style(
            ProgressStyle::with_template("{bar:30} {pos}/{len} episodes [{eta}] {msg}").unwrap(),
        );
        pb.set_message(format!("{} {name}", self.split));
        let t0 = std::time::Instant::now();
        let r = evaluator.evaluate(eps, infos, self.policy, &|n| pb.inc(n as u64))?;
        pb.finish_and_clear();
        let secs = t0.elapsed().as_secs_f64();
        let stem = format!(
            "{}.{}{}",
            self.split,
            policy_name(self.policy),
            if self.blind { ".blind" } else { "" }
        );
        let file = |ext: &str| self.out.join(format!("{stem}.{ext}"));
        let preds = serde_json::to_string(&r.predictions)?;
        write_atomic(&file("predictions.json"), preds.as_bytes())?;
        let lines: String = r
            .records
            .iter()
            .map(|x| serde_json::to_string(x).map(|s| s + "\n"))
            .collect::<Result<_, _>>()?;
        write_atomic(&file("episodes.jsonl"), lines.as_bytes())?;
        if let Some((_, per)) = &r.scored {
            let lines: String = per
                .iter()
                .map(|x| serde_json::to_string(x).map(|s| s + "\n"))
                .collect::<Result<_, _>>()?;
            write_atomic(&file("scores.jsonl"), lines.as_bytes())?;
        }
        let metrics = r.scored.as_ref().map(|(s, _)| s);
        let entry = json!({
            "split": self.split, "exploit": name, "episodes": eps.len(),
            "features": if self.blind { "zeros" } else { "real" },
            "stop_rule": evaluator.setup.config.train.stop_rule,
            "stop_threshold": evaluator.setup.config.train.stop_threshold,
            "stopped_at_threshold": evaluator.setup.config.train.stop_threshold
                .map(|t| stopped_at_threshold(&r.records, t as f32)),
            "explore_gate": evaluator.setup.config.train.explore_gate,
            "travel_cost": evaluator.setup.config.train.travel_cost,
            "exploited": exploited_share(&r.records),
            "seconds": secs, "metrics": metrics, "chance_grounding": r.chance_grounding,
            "checkpoint": self.checkpoint.display().to_string(),
            "ensemble": self.ensemble.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        });
        write_atomic(
            &file("metrics.json"),
            serde_json::to_string_pretty(&entry)?.as_bytes(),
        )?;
        Ok(entry)
    }
}
