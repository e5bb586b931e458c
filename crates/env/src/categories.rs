//! The 40 mpcat40 categories and the raw-name mapping of `category_mapping.tsv`.

use crate::error::{read_file, EnvError, Result};
use std::collections::HashMap;
use std::path::Path;

/// Number of object categories (mpcat40 indices 1..=40, wall .. misc).
pub const NUM_CATEGORIES: usize = 40;

/// mpcat40 names by index; index 0 is `void`. Fixed by the Matterport3D benchmark.
pub const MPCAT40: [&str; 41] = [
    "void",
    "wall",
    "floor",
    "chair",
    "door",
    "table",
    "picture",
    "cabinet",
    "cushion",
    "window",
    "sofa",
    "bed",
    "curtain",
    "chest_of_drawers",
    "plant",
    "sink",
    "stairs",
    "ceiling",
    "toilet",
    "stool",
    "towel",
    "mirror",
    "tv_monitor",
    "shower",
    "column",
    "bathtub",
    "counter",
    "fireplace",
    "lighting",
    "beam",
    "railing",
    "shelving",
    "blinds",
    "gym_equipment",
    "seating",
    "board_panel",
    "furniture",
    "appliances",
    "clothes",
    "objects",
    "misc",
];

/// mpcat40 index (1..=40) of a category name, e.g. `"tv_monitor"`.
pub fn category_index(name: &str) -> Option<u8> {
    MPCAT40
        .iter()
        .position(|&c| c == name)
        .filter(|&i| i > 0)
        .map(|i| i as u8)
}

/// Raw object name -> mpcat40 index. Raw names are matched lower-case with `#` and `_` read
/// as spaces (REVERIE writes `bath#cabinet`).
#[derive(Debug, Clone, Default)]
pub struct CategoryMap {
    raw: HashMap<String, u8>,
}

pub fn normalize_raw(name: &str) -> String {
    name.trim().to_lowercase().replace(['#', '_'], " ")
}

impl CategoryMap {
    /// Reads `category_mapping.tsv` by its header (`raw_category`, `mpcat40index`).
    pub fn load(path: &Path) -> Result<Self> {
        let text = String::from_utf8(read_file(path)?)
            .map_err(|_| EnvError::data(path, "not UTF-8 text"))?;
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap_or("").split('\t').collect();
        let col = |name: &str| {
            header.iter().position(|h| *h == name).ok_or_else(|| {
                EnvError::data(path, format!("header has no `{name}` column")).record("header")
            })
        };
        let (raw_col, idx_col) = (col("raw_category")?, col("mpcat40index")?);
        let mut raw = HashMap::new();
        for (i, line) in lines.enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            let cells: Vec<&str> = line.split('\t').collect();
            let rec = format!("line {}", i + 2);
            let name = cells.get(raw_col).ok_or_else(|| {
                EnvError::data(path, "missing cell")
                    .record(&rec)
                    .field("raw_category")
            })?;
            let idx: u8 = cells
                .get(idx_col)
                .and_then(|c| c.trim().parse().ok())
                .filter(|&k: &u8| (k as usize) <= NUM_CATEGORIES + 1)
                .ok_or_else(|| {
                    EnvError::data(path, "expected an mpcat40 index 0..=41")
                        .record(&rec)
                        .field("mpcat40index")
                })?;
            // 41 = unlabeled: treated like void (no category).
            raw.insert(
                normalize_raw(name),
                if idx as usize > NUM_CATEGORIES {
                    0
                } else {
                    idx
                },
            );
        }
        Ok(CategoryMap { raw })
    }

    pub fn from_pairs<'a>(pairs: impl IntoIterator<Item = (&'a str, u8)>) -> Self {
        CategoryMap {
            raw: pairs
                .into_iter()
                .map(|(n, k)| (normalize_raw(n), k))
                .collect(),
        }
    }

    /// mpcat40 index of a raw name: the mapping first, then the name itself if it is an mpcat40
    /// name. `None` for unknown names; `Some(0)` for names mapped to void.
    pub fn lookup(&self, raw_name: &str) -> Option<u8> {
        let key = normalize_raw(raw_name);
        self.raw
            .get(&key)
            .copied()
            .or_else(|| category_index(&key.replace(' ', "_")))
    }

    pub fn len(&self) -> usize {
        self.raw.len()
    }

    pub fn is_empty(&self) -> bool {
        self.raw.is_empty()
    }

    /// Every (raw name, index) pair, sorted by name.
    pub fn pairs(&self) -> Vec<(&str, u8)> {
        let mut v: Vec<_> = self.raw.iter().map(|(k, &v)| (k.as_str(), v)).collect();
        v.sort();
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_and_raw_lookup() {
        assert_eq!(category_index("wall"), Some(1));
        assert_eq!(category_index("misc"), Some(40));
        assert_eq!(category_index("void"), None);
        let m = CategoryMap::from_pairs([("bath cabinet", 7), ("kitchen counter", 26)]);
        assert_eq!(m.lookup("bath#cabinet"), Some(7));
        assert_eq!(m.lookup("Kitchen_Counter"), Some(26));
        assert_eq!(m.lookup("sofa"), Some(10));
        assert_eq!(m.lookup("spaceship"), None);
    }
}
