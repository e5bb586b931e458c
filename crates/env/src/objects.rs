//! Object annotations: REVERIE's per-viewpoint `BBox/{scan}_{viewpoint}.json` files (2D boxes
//! in the 36 discrete views) and `objpos.json` (3D object centres).

use crate::categories::CategoryMap;
use crate::error::{from_value_at, read_json, EnvError, Result};
use crate::geometry::{IMAGE_HEIGHT, IMAGE_WIDTH, VIEWS};
use rayon::prelude::*;
use serde::Deserialize;
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// A box `[x, y, w, h]` in pixels of view `view`'s 640x480 image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewBox {
    pub view: u8,
    pub bbox: [f64; 4],
}

/// One object as seen from one viewpoint.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectAnnot {
    /// The object id, unique within a scan (REVERIE's `objId`).
    pub id: String,
    /// The raw name with `#` joining words, e.g. `bath#cabinet`.
    pub name: String,
    /// mpcat40 index 1..=40, or 0 when the raw name maps to no category.
    pub category: u8,
    /// One box per view the object is visible in.
    pub boxes: Vec<ViewBox>,
}

/// All object annotations of a data set, keyed by scan then viewpoint.
#[derive(Debug, Clone, Default)]
pub struct Annotations {
    by_viewpoint: HashMap<String, HashMap<String, Vec<ObjectAnnot>>>,
    /// (scan, object id) -> viewpoints the object is visible from, sorted.
    visible_from: HashMap<(String, String), Vec<String>>,
    /// scan -> object id -> 3D centre.
    pub objpos: HashMap<String, HashMap<String, [f64; 3]>>,
    /// Raw names that `category_mapping.tsv` does not know, with their counts (their objects
    /// get category 0).
    pub unknown_names: BTreeMap<String, usize>,
    pub files: usize,
}

#[derive(Deserialize)]
struct RawObject {
    name: String,
    visible_pos: Vec<i64>,
    bbox2d: Vec<Vec<f64>>,
}

/// Splits `{scan}_{viewpoint}.json` (scan ids hold no `_`).
fn split_bbox_name(path: &Path) -> Option<(String, String)> {
    let stem = path.file_stem()?.to_str()?;
    let (scan, vp) = stem.split_once('_')?;
    Some((scan.to_string(), vp.to_string()))
}

/// Parses one BBox file into (scan, viewpoint, objects).
pub fn load_bbox_file(
    path: &Path,
    categories: &CategoryMap,
) -> Result<(String, String, Vec<ObjectAnnot>)> {
    let (scan, vp) = split_bbox_name(path)
        .ok_or_else(|| EnvError::data(path, "file name is not {scan}_{viewpoint}.json"))?;
    let value = read_json(path)?;
    let inner = value.get(&vp).ok_or_else(|| {
        EnvError::data(path, format!("expected a top-level key for viewpoint {vp}"))
    })?;
    let map: BTreeMap<String, RawObject> = from_value_at(inner.clone())
        .map_err(|(field, msg)| EnvError::data(path, msg).record(&vp).field(field))?;
    let mut objects = Vec::with_capacity(map.len());
    for (id, raw) in map {
        let err = |msg: String, field: &str| {
            EnvError::data(path, msg)
                .record(format!("{vp} object {id}"))
                .field(field)
        };
        if raw.visible_pos.len() != raw.bbox2d.len() {
            return Err(err(
                format!(
                    "{} views but {} boxes",
                    raw.visible_pos.len(),
                    raw.bbox2d.len()
                ),
                "bbox2d",
            ));
        }
        let mut boxes = Vec::with_capacity(raw.bbox2d.len());
        for (&v, b) in raw.visible_pos.iter().zip(&raw.bbox2d) {
            if !(0..VIEWS as i64).contains(&v) {
                return Err(err(
                    format!("view index {v} is outside 0..36"),
                    "visible_pos",
                ));
            }
            let ok = b.len() == 4
                && b.iter().all(|x| x.is_finite())
                && b[2] > 0.0
                && b[3] > 0.0
                && b[0] >= -1.0
                && b[1] >= -1.0
                && b[0] + b[2] <= IMAGE_WIDTH + 1.0
                && b[1] + b[3] <= IMAGE_HEIGHT + 1.0;
            if !ok {
                return Err(err(
                    format!("box {b:?} is not [x, y, w, h] with w, h > 0 inside the 640x480 image"),
                    "bbox2d",
                ));
            }
            boxes.push(ViewBox {
                view: v as u8,
                bbox: [b[0], b[1], b[2], b[3]],
            });
        }
        let category = categories.lookup(&raw.name);
        objects.push((id, raw.name, category, boxes));
    }
    Ok((
        scan,
        vp,
        objects
            .into_iter()
            .map(|(id, name, cat, boxes)| ObjectAnnot {
                id,
                name,
                category: cat.unwrap_or(0),
                boxes,
            })
            .collect(),
    ))
}

impl Annotations {
    /// Loads every `*.json` in `bbox_dir` (in parallel), optionally only for `scans`, and
    /// `objpos` when given.
    pub fn load(
        bbox_dir: &Path,
        objpos: Option<&Path>,
        categories: &CategoryMap,
        scans: Option<&[String]>,
    ) -> Result<Self> {
        let entries = std::fs::read_dir(bbox_dir).map_err(|e| EnvError::io(bbox_dir, e))?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "json"))
            .filter(|p| match (scans, split_bbox_name(p)) {
                (Some(s), Some((scan, _))) => s.contains(&scan),
                _ => true,
            })
            .collect();
        files.sort();
        let parsed: Vec<_> = files
            .par_iter()
            .map(|p| load_bbox_file(p, categories))
            .collect::<Result<_>>()?;
        let mut ann = Annotations {
            files: parsed.len(),
            ..Default::default()
        };
        for (scan, vp, objects) in parsed {
            ann.insert(&scan, &vp, objects);
        }
        for names in ann.by_viewpoint.values().flat_map(|m| m.values()).flatten() {
            if categories.lookup(&names.name).is_none() {
                *ann.unknown_names.entry(names.name.clone()).or_default() += 1;
            }
        }
        if let Some(p) = objpos {
            ann.objpos = load_objpos(p)?;
        }
        Ok(ann)
    }

    /// Adds one viewpoint's objects (used by loaders and the synthetic world), ordered by id
    /// so that every source lists them alike.
    pub fn insert(&mut self, scan: &str, vp: &str, mut objects: Vec<ObjectAnnot>) {
        objects.sort_by(|a, b| a.id.cmp(&b.id));
        for o in &objects {
            let e = self
                .visible_from
                .entry((scan.to_string(), o.id.clone()))
                .or_default();
            if let Err(pos) = e.binary_search_by(|x| x.as_str().cmp(vp)) {
                e.insert(pos, vp.to_string());
            }
        }
        self.by_viewpoint
            .entry(scan.to_string())
            .or_default()
            .insert(vp.to_string(), objects);
    }

    /// Objects visible from a viewpoint (empty when it has no BBox entry).
    pub fn objects(&self, scan: &str, vp: &str) -> &[ObjectAnnot] {
        self.by_viewpoint
            .get(scan)
            .and_then(|m| m.get(vp))
            .map_or(&[], |v| v.as_slice())
    }

    /// Viewpoints from which object `obj_id` of `scan` is visible, sorted.
    pub fn visible_from(&self, scan: &str, obj_id: &str) -> &[String] {
        self.visible_from
            .get(&(scan.to_string(), obj_id.to_string()))
            .map_or(&[], |v| v.as_slice())
    }

    pub fn scans(&self) -> impl Iterator<Item = &str> {
        self.by_viewpoint.keys().map(|s| s.as_str())
    }

    pub fn viewpoints(&self, scan: &str) -> impl Iterator<Item = (&str, &[ObjectAnnot])> {
        self.by_viewpoint
            .get(scan)
            .into_iter()
            .flat_map(|m| m.iter().map(|(k, v)| (k.as_str(), v.as_slice())))
    }

    pub fn object_count(&self) -> usize {
        self.visible_from.len()
    }
}

/// Reads `objpos.json`: `{scan: {obj_id: [x, y, z]}}`.
pub fn load_objpos(path: &Path) -> Result<HashMap<String, HashMap<String, [f64; 3]>>> {
    let raw: HashMap<String, HashMap<String, Vec<f64>>> = from_value_at(read_json(path)?)
        .map_err(|(field, msg)| EnvError::data(path, msg).field(field))?;
    let mut out = HashMap::new();
    for (scan, objs) in raw {
        let mut m = HashMap::new();
        for (id, p) in objs {
            if p.len() != 3 || p.iter().any(|x| !x.is_finite()) {
                return Err(EnvError::data(
                    path,
                    format!("position {p:?} is not 3 finite numbers"),
                )
                .record(format!("{scan} object {id}")));
            }
            m.insert(id, [p[0], p[1], p[2]]);
        }
        out.insert(scan, m);
    }
    Ok(out)
}
