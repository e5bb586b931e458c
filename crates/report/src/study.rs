//! The recipe study (issue 14, item 1; `scripts/recipe_study.sh`): variants of one recipe,
//! each trained for the same wall time, judged on val_seen. This reads what each variant's
//! folder holds (`metrics.jsonl`, `state.json`, `edits.txt` and `eval/`'s metrics files) into
//! one row, and tables the rows.

use serde::Serialize;
use serde_json::Value;
use std::path::Path;

/// SR and SPL (%) of one evaluation.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Scores {
    pub sr: f64,
    pub spl: f64,
}

/// One variant of the study.
#[derive(Debug, Clone, Serialize)]
pub struct Variant {
    pub name: String,
    /// The config keys it changes (`edits.txt`); empty for the base.
    pub edits: String,
    /// Training iterations (optimiser updates) within the budget.
    pub iters: usize,
    /// Rollout episodes trained on.
    pub episodes: usize,
    /// Wall seconds of the iterations (validations excluded).
    pub iteration_seconds: f64,
    /// The iteration of `best.bpk`: the run's `state.json` (copied beside `metrics.jsonl`),
    /// else the best val_seen SPL of the log's validations.
    pub best_iter: Option<usize>,
    /// `best.bpk` on the full val_seen: policies `none` and `spectral`.
    pub val_seen_none: Option<Scores>,
    pub val_seen_spectral: Option<Scores>,
    /// `best.bpk` on train episodes, policy `none`.
    pub train_none: Option<Scores>,
    /// Learning curve: (episodes trained, selection val_seen SR) at every validation.
    pub curve: Vec<(f64, f64)>,
}

/// The SR and SPL of an `eval` metrics file (`{split}.{policy}.metrics.json`), if present.
fn scores(path: &Path) -> Result<Option<Scores>, String> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(None);
    };
    let v: Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let m = &v["metrics"];
    match (m["sr"].as_f64(), m["spl"].as_f64()) {
        (Some(sr), Some(spl)) => Ok(Some(Scores { sr, spl })),
        _ => Err(format!("{}: no metrics.sr / metrics.spl", path.display())),
    }
}

/// Reads variant `name` from its folder `dir`.
pub fn read_variant(dir: &Path, name: &str) -> Result<Variant, String> {
    let log = dir.join("metrics.jsonl");
    let bytes = me_env::error::read_file_or_gz(&log).map_err(|e| e.to_string())?;
    let text = String::from_utf8_lossy(&bytes);
    let (mut iters, mut episodes, mut secs) = (0, 0usize, 0.0);
    let (mut curve, mut best) = (Vec::new(), None::<(f64, usize)>);
    for (i, line) in text.lines().enumerate() {
        let v: Value = serde_json::from_str(line)
            .map_err(|e| format!("{} line {}: {e}", log.display(), i + 1))?;
        if v["phase"].is_string() {
            iters += 1;
            episodes += v["episodes"].as_u64().unwrap_or(0) as usize;
            secs += v["seconds"].as_f64().unwrap_or(0.0);
        } else if v["split"] == "val_seen" {
            let (sr, spl) = (v["metrics"]["sr"].as_f64(), v["metrics"]["spl"].as_f64());
            let it = v["iter"].as_u64().unwrap_or(0) as usize;
            if let (Some(sr), Some(spl)) = (sr, spl) {
                curve.push((episodes as f64, sr));
                if best.is_none_or(|b| spl > b.0) {
                    best = Some((spl, it));
                }
            }
        }
    }
    // The trainer's own choice of best.bpk (by its `select_split`); the log's val_seen
    // maximum when the run folder is gone.
    let best_iter = std::fs::read_to_string(dir.join("state.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(&t).ok())
        .and_then(|v| v["best_iter"].as_u64())
        .map(|b| b as usize)
        .or(best.map(|b| b.1));
    let eval = dir.join("eval");
    Ok(Variant {
        name: name.to_string(),
        edits: std::fs::read_to_string(dir.join("edits.txt"))
            .unwrap_or_default()
            .trim()
            .to_string(),
        iters,
        episodes,
        iteration_seconds: secs,
        best_iter,
        val_seen_none: scores(&eval.join("val_seen.none.metrics.json"))?,
        val_seen_spectral: scores(&eval.join("val_seen.spectral.metrics.json"))?,
        train_none: scores(&eval.join("train.none.metrics.json"))?,
        curve,
    })
}

/// The study as a Markdown table, in the order given.
pub fn table(rows: &[Variant]) -> String {
    let f =
        |s: Option<Scores>| s.map_or("—".to_string(), |s| format!("{:.2} / {:.2}", s.sr, s.spl));
    let mut md = String::from(
        "| variant | change | iterations | episodes | iteration time (s) | best at | val_seen `none` SR / SPL | val_seen `spectral` SR / SPL | train `none` SR / SPL |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        md += &format!(
            "| {} | {} | {} | {} | {:.0} | {} | {} | {} | {} |\n",
            r.name,
            if r.edits.is_empty() { "—" } else { &r.edits },
            r.iters,
            r.episodes,
            r.iteration_seconds,
            r.best_iter.map_or("—".to_string(), |i| i.to_string()),
            f(r.val_seen_none),
            f(r.val_seen_spectral),
            f(r.train_none),
        );
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_variant_folder_reads_into_its_row() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let log = [
            r#"{"iter":0,"phase":"dagger","episodes":8,"seconds":0.5}"#,
            r#"{"iter":1,"phase":"dagger","episodes":8,"seconds":0.25}"#,
            r#"{"iter":2,"split":"val_seen","metrics":{"sr":20.0,"spl":15.0}}"#,
            r#"{"iter":2,"phase":"dagger","episodes":8,"seconds":0.25}"#,
            r#"{"iter":4,"split":"val_seen","metrics":{"sr":25.0,"spl":14.0}}"#,
        ];
        std::fs::write(d.join("metrics.jsonl"), log.join("\n")).unwrap();
        std::fs::write(d.join("edits.txt"), "detour=0.0\n").unwrap();
        std::fs::create_dir(d.join("eval")).unwrap();
        std::fs::write(
            d.join("eval/val_seen.none.metrics.json"),
            r#"{"metrics":{"sr":30.5,"spl":25.25}}"#,
        )
        .unwrap();
        let v = read_variant(d, "nodetour").unwrap();
        assert_eq!((v.iters, v.episodes), (3, 24));
        assert!((v.iteration_seconds - 1.0).abs() < 1e-12);
        assert_eq!(v.best_iter, Some(2), "best by SPL, not SR");
        assert_eq!(v.curve, vec![(16.0, 20.0), (24.0, 25.0)]);
        assert_eq!(
            v.val_seen_none,
            Some(Scores {
                sr: 30.5,
                spl: 25.25
            })
        );
        assert_eq!(v.val_seen_spectral, None);
        let md = table(&[v]);
        assert!(md.contains("| nodetour | detour=0.0 | 3 | 24 | 1 | 2 | 30.50 / 25.25 | — | — |"));
        std::fs::write(d.join("eval/train.none.metrics.json"), "{}").unwrap();
        let e = read_variant(d, "x").unwrap_err();
        assert!(e.contains("train.none.metrics.json"), "{e}");
    }
}
