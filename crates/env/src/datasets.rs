//! Loaders for R2R, REVERIE v2 and SOON episode files (docs/DESIGN.md section 6), and the folder
//! layout of a data directory (`../shared/data`, `scripts/fetch_data.sh`, `data synth`).

use crate::episode::{Dataset, Episode, SoonBox, SuccessRule, Target};
use crate::error::{read_file, read_json_records, EnvError, Result};
use crate::objects::Annotations;
use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

pub const SPLITS: [&str; 4] = ["train", "val_seen", "val_unseen", "test"];

/// Paths inside a data directory.
#[derive(Debug, Clone)]
pub struct DataDir {
    pub root: PathBuf,
}

impl DataDir {
    /// A data directory; it must exist and hold `connectivity/`.
    pub fn open(root: &Path) -> Result<Self> {
        if !root.join("connectivity").is_dir() {
            return Err(EnvError::Invalid(format!(
                "data directory {} has no connectivity/ folder (fetch it with scripts/fetch_data.sh DIR, \
                 or write a synthetic one with `meta-explore data synth --out DIR`)",
                root.display()
            )));
        }
        Ok(DataDir {
            root: root.to_path_buf(),
        })
    }

    pub fn connectivity(&self, scan: &str) -> PathBuf {
        self.root
            .join("connectivity")
            .join(format!("{scan}_connectivity.json"))
    }
    pub fn scans_file(&self) -> PathBuf {
        self.root.join("connectivity/scans.txt")
    }
    pub fn episodes(&self, dataset: Dataset, split: &str) -> PathBuf {
        match dataset {
            Dataset::R2r => self.root.join(format!("r2r/R2R_{split}.json")),
            Dataset::Reverie => self.root.join(format!("reverie/REVERIE_{split}.json")),
            // DUET ships JSON Lines (`{split}_enc.jsonl`); either form under this name.
            Dataset::Soon => {
                let json = self.root.join(format!("soon/SOON_{split}.json"));
                let lines = json.with_extension("jsonl");
                if !json.exists() && lines.exists() {
                    lines
                } else {
                    json
                }
            }
        }
    }
    pub fn bbox_dir(&self) -> PathBuf {
        self.root.join("reverie/BBox")
    }
    pub fn objpos(&self) -> PathBuf {
        self.root.join("reverie/objpos.json")
    }
    pub fn category_mapping(&self) -> PathBuf {
        self.root.join("matterport/category_mapping.tsv")
    }
    pub fn scene_split(&self, split: &str) -> PathBuf {
        self.root.join(format!("matterport/scenes_{split}.txt"))
    }

    /// Scans listed in `connectivity/scans.txt`, or every `*_connectivity.json` when absent.
    pub fn scans(&self) -> Result<Vec<String>> {
        let f = self.scans_file();
        let mut scans: Vec<String> = if f.exists() {
            read_lines(&f)?
        } else {
            let dir = self.root.join("connectivity");
            std::fs::read_dir(&dir)
                .map_err(|e| EnvError::io(&dir, e))?
                .filter_map(|e| e.ok())
                .filter_map(|e| {
                    let n = e.file_name().to_string_lossy().to_string();
                    n.strip_suffix("_connectivity.json").map(str::to_string)
                })
                .collect()
        };
        scans.sort();
        Ok(scans)
    }

    /// Which of the data sets' splits exist here: the standard ones, and for SOON every
    /// `soon/SOON_{split}.json[l]` (DUET ships `val_unseen_instrs`, `val_unseen_house`).
    pub fn available(&self, dataset: Dataset) -> Vec<String> {
        let mut out: Vec<String> = SPLITS
            .iter()
            .filter(|s| self.episodes(dataset, s).exists())
            .map(|s| s.to_string())
            .collect();
        if dataset == Dataset::Soon {
            let mut more: Vec<String> = std::fs::read_dir(self.root.join("soon"))
                .into_iter()
                .flatten()
                .flatten()
                .filter_map(|e| {
                    let name = e.file_name().into_string().ok()?;
                    let stem = name.strip_prefix("SOON_")?;
                    let split = stem.strip_suffix(".jsonl").or(stem.strip_suffix(".json"))?;
                    Some(split.to_string())
                })
                .filter(|s| !out.contains(s))
                .collect();
            more.sort();
            more.dedup();
            out.extend(more);
        }
        out
    }
}

/// Non-empty trimmed lines of a text file.
pub fn read_lines(path: &Path) -> Result<Vec<String>> {
    let text =
        String::from_utf8(read_file(path)?).map_err(|_| EnvError::data(path, "not UTF-8"))?;
    Ok(text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(str::to_string)
        .collect())
}

fn str_field(v: &serde_json::Value, k: &str) -> Option<String> {
    match v.get(k)? {
        serde_json::Value::String(s) => Some(s.clone()),
        serde_json::Value::Number(n) => Some(n.to_string()),
        _ => None,
    }
}

/// A path id may be a number (R2R) or a string (SOON); kept as its decimal text.
#[derive(Deserialize)]
#[serde(untagged)]
enum IdValue {
    Num(u64),
    Text(String),
}

impl IdValue {
    fn text(&self) -> String {
        match self {
            IdValue::Num(n) => n.to_string(),
            IdValue::Text(s) => s.clone(),
        }
    }
}

#[derive(Deserialize)]
struct R2rRecord {
    scan: String,
    path_id: IdValue,
    path: Vec<String>,
    heading: f64,
    instructions: Vec<String>,
    #[serde(default)]
    distance: Option<f64>,
}

fn check_record(path: &Path, rec: &str, scan_path: &[String], heading: f64) -> Result<()> {
    if scan_path.is_empty() {
        return Err(EnvError::data(path, "path is empty")
            .record(rec)
            .field("path"));
    }
    if !heading.is_finite() {
        return Err(EnvError::data(path, "heading is not finite")
            .record(rec)
            .field("heading"));
    }
    Ok(())
}

/// R2R: one episode per instruction, `instr_id = "{path_id}_{j}"`; the goal is the path's
/// last viewpoint, except in `test`, whose records carry only the start.
pub fn load_r2r(path: &Path, split: &str) -> Result<Vec<Episode>> {
    let records: Vec<R2rRecord> = read_json_records(path, |v| str_field(v, "path_id"))?;
    let mut out = Vec::new();
    for r in records {
        let pid = r.path_id.text();
        check_record(path, &pid, &r.path, r.heading)?;
        let goals = if split == "test" {
            vec![]
        } else {
            vec![r.path.last().unwrap().clone()]
        };
        for (j, instr) in r.instructions.iter().enumerate() {
            out.push(Episode {
                instr_id: format!("{pid}_{j}"),
                dataset: Dataset::R2r,
                scan: r.scan.clone(),
                path_id: pid.clone(),
                path: r.path.clone(),
                heading: r.heading,
                instruction: instr.clone(),
                goals: goals.clone(),
                target: Target::None,
                rule: SuccessRule::Radius,
                distance: r.distance,
            });
        }
    }
    Ok(out)
}

#[derive(Deserialize)]
struct ReverieRecord {
    id: IdValue,
    scan: String,
    /// Absent from test records.
    #[serde(default)]
    path_id: Option<IdValue>,
    path: Vec<String>,
    #[serde(rename = "objId")]
    obj_id: Option<IdValue>,
    instructions: Vec<String>,
    heading: f64,
}

/// REVERIE v2: `instr_id = "{id}_{j}"`; the goals are the viewpoints from which the target
/// object is visible (its BBox entries). Test records have no target.
pub fn load_reverie(path: &Path, ann: &Annotations) -> Result<Vec<Episode>> {
    let records: Vec<ReverieRecord> = read_json_records(path, |v| str_field(v, "id"))?;
    let mut out = Vec::new();
    for r in records {
        let id = r.id.text();
        check_record(path, &id, &r.path, r.heading)?;
        let (goals, target) = match &r.obj_id {
            Some(o) => {
                let obj = o.text();
                (
                    ann.visible_from(&r.scan, &obj).to_vec(),
                    Target::Object(obj),
                )
            }
            None => (vec![], Target::None),
        };
        for (j, instr) in r.instructions.iter().enumerate() {
            out.push(Episode {
                instr_id: format!("{id}_{j}"),
                dataset: Dataset::Reverie,
                scan: r.scan.clone(),
                path_id: r.path_id.as_ref().map_or_else(|| id.clone(), IdValue::text),
                path: r.path.clone(),
                heading: r.heading,
                instruction: instr.clone(),
                goals: goals.clone(),
                target: target.clone(),
                rule: SuccessRule::AtGoal,
                distance: None,
            });
        }
    }
    Ok(out)
}

#[derive(Deserialize)]
struct Angle {
    heading: f64,
    elevation: f64,
}

#[derive(Deserialize)]
struct RawSoonBox {
    center: Angle,
    left_top: Angle,
    right_top: Angle,
    left_bottom: Angle,
    right_bottom: Angle,
}

#[derive(Deserialize)]
struct SoonBoxEntry {
    #[serde(default)]
    image_id: Option<String>,
    target: RawSoonBox,
}

/// SOON `bboxes`: keyed by goal viewpoint, or a list of entries that carry `image_id`.
#[derive(Deserialize)]
#[serde(untagged)]
enum SoonBoxes {
    Keyed(HashMap<String, SoonBoxEntry>),
    List(Vec<SoonBoxEntry>),
}

/// A SOON instruction: a string, or DUET's object with the full text under `full`.
#[derive(Deserialize)]
#[serde(untagged)]
enum SoonInstruction {
    Text(String),
    Full { full: String },
}

#[derive(Deserialize)]
struct SoonRecord {
    path_id: IdValue,
    scan: String,
    path: Vec<String>,
    instructions: Vec<SoonInstruction>,
    #[serde(default)]
    heading: f64,
    bboxes: SoonBoxes,
}

fn to_box(b: &RawSoonBox) -> SoonBox {
    let a = |x: &Angle| [x.heading, x.elevation];
    SoonBox {
        center: a(&b.center),
        left_top: a(&b.left_top),
        right_top: a(&b.right_top),
        left_bottom: a(&b.left_bottom),
        right_bottom: a(&b.right_bottom),
    }
}

/// SOON in DUET's preprocessed form: the goals are the viewpoints that carry a target box;
/// success follows [`SuccessRule::Soon`].
pub fn load_soon(path: &Path) -> Result<Vec<Episode>> {
    let records: Vec<SoonRecord> = read_json_records(path, |v| str_field(v, "path_id"))?;
    let mut out = Vec::new();
    for r in records {
        let pid = r.path_id.text();
        check_record(path, &pid, &r.path, r.heading)?;
        let mut boxes = HashMap::new();
        match &r.bboxes {
            SoonBoxes::Keyed(m) => {
                for (vp, e) in m {
                    boxes.insert(vp.clone(), to_box(&e.target));
                }
            }
            SoonBoxes::List(list) => {
                for e in list {
                    let vp = e.image_id.clone().ok_or_else(|| {
                        EnvError::data(path, "a bboxes entry has no image_id")
                            .record(&pid)
                            .field("bboxes")
                    })?;
                    boxes.insert(vp, to_box(&e.target));
                }
            }
        }
        let mut goals: Vec<String> = boxes.keys().cloned().collect();
        goals.sort();
        for (j, instr) in r.instructions.iter().enumerate() {
            let text = match instr {
                SoonInstruction::Text(s) => s.clone(),
                SoonInstruction::Full { full } => full.clone(),
            };
            out.push(Episode {
                instr_id: format!("{pid}_{j}"),
                dataset: Dataset::Soon,
                scan: r.scan.clone(),
                path_id: pid.clone(),
                path: r.path.clone(),
                heading: r.heading,
                instruction: text,
                goals: goals.clone(),
                target: Target::SoonBoxes(boxes.clone()),
                rule: SuccessRule::Soon,
                distance: None,
            });
        }
    }
    Ok(out)
}
