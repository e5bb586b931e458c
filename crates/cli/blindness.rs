//! The blindness check's report (`eval --blind`): per split and policy, what zeroing every
//! view feature costs in SR and SPL.

use crate::table;
use serde_json::{json, Value};

/// Per split and policy: SR and SPL with real features, with zeros, and what the zeros cost.
pub fn drops(all: &[Value]) -> Vec<Value> {
    all.iter()
        .filter(|e| e["features"] == "real")
        .filter_map(|real| {
            let name = real["exploit"].as_str()?;
            let blind = all.iter().find(|e| {
                e["split"] == real["split"]
                    && e["exploit"].as_str() == Some(&format!("{name} (blind)"))
            })?;
            let m = |e: &Value, k: &str| e["metrics"][k].as_f64();
            let (sr, spl) = (m(real, "sr")?, m(real, "spl")?);
            let (bsr, bspl) = (m(blind, "sr")?, m(blind, "spl")?);
            Some(json!({
                "split": real["split"], "exploit": name,
                "sr": sr, "blind_sr": bsr, "sr_drop": sr - bsr,
                "spl": spl, "blind_spl": bspl, "spl_drop": spl - bspl,
            }))
        })
        .collect()
}

/// The drops as a readable table.
pub fn table(drops: &[Value]) -> String {
    let cols = ["sr", "blind_sr", "sr_drop", "spl", "blind_spl", "spl_drop"];
    let rows: Vec<Vec<String>> = drops
        .iter()
        .map(|d| {
            let mut row = vec![
                d["split"].as_str().unwrap_or("").to_string(),
                d["exploit"].as_str().unwrap_or("").to_string(),
            ];
            row.extend(
                cols.iter()
                    .map(|c| d[c].as_f64().map_or("-".into(), table::num)),
            );
            row
        })
        .collect();
    table::render(
        &[
            "split",
            "exploit",
            "SR",
            "blind SR",
            "SR drop",
            "SPL",
            "blind SPL",
            "SPL drop",
        ],
        &rows,
    )
}
