//! `eval`'s table: the paper's Table 3 layout.

use crate::table;
use serde_json::Value;

/// Table 3's layout (Table 4's for SOON): one row per policy, the metric columns of each split
/// side by side; with grounding, the chance level of a random object at the same stops.
pub fn eval_table(all: &[Value], dataset: me_env::Dataset) -> String {
    let cols: &[&str] = match dataset {
        me_env::Dataset::Reverie => &["sr", "spl", "rgs", "rgspl", "chance", "osr", "tl"],
        me_env::Dataset::Soon => &["sr", "spl", "osr", "fsr", "fspl", "chance"],
        me_env::Dataset::R2r => &["sr", "spl", "osr", "tl", "ne"],
    };
    let mut splits: Vec<&str> = Vec::new();
    let mut policies: Vec<&str> = Vec::new();
    for e in all {
        let s = e["split"].as_str().unwrap_or("");
        let p = e["exploit"].as_str().unwrap_or("");
        if !splits.contains(&s) {
            splits.push(s);
        }
        if !policies.contains(&p) {
            policies.push(p);
        }
    }
    let mut header = vec!["exploit".to_string()];
    for s in &splits {
        header.extend(cols.iter().map(|&c| match (c, dataset) {
            ("chance", me_env::Dataset::Soon) => format!("{s} FSR@random"),
            ("chance", _) => format!("{s} RGS@random"),
            _ => format!("{s} {}", c.to_uppercase()),
        }));
    }
    header.push("episodes/s".into());
    let rows: Vec<Vec<String>> = policies
        .iter()
        .map(|p| {
            let mut row = vec![p.to_string()];
            let (mut n, mut secs) = (0.0, 0.0);
            for s in &splits {
                let e = all.iter().find(|e| e["split"] == *s && e["exploit"] == *p);
                for c in cols {
                    let v = match *c {
                        "chance" => e.and_then(|e| e["chance_grounding"].as_f64()),
                        _ => e.and_then(|e| e["metrics"][c].as_f64()),
                    };
                    row.push(v.map_or("-".into(), table::num));
                }
                if let Some(e) = e {
                    n += e["episodes"].as_f64().unwrap_or(0.0);
                    secs += e["seconds"].as_f64().unwrap_or(0.0);
                }
            }
            row.push(format!("{:.1}", n / secs.max(1e-9)));
            row
        })
        .collect();
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    table::render(&h, &rows)
}
