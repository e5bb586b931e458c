//! One error type for everything the environment reads. Every data error names the file, and
//! where it can, the record and the field, so a user can open the file and fix it.

use std::fmt;
use std::path::{Path, PathBuf};

/// Where in a data file a problem was found.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Location {
    pub file: PathBuf,
    /// The record: an array index, an `instr_id`, a viewpoint id, ...
    pub record: Option<String>,
    pub field: Option<String>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(r) = &self.record {
            write!(f, ", record {r}")?;
        }
        if let Some(k) = &self.field {
            write!(f, ", field `{k}`")?;
        }
        Ok(())
    }
}

#[derive(Debug, thiserror::Error)]
pub enum EnvError {
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{loc}: {msg}")]
    Data { loc: Location, msg: String },
    #[error("{0}")]
    Invalid(String),
}

pub type Result<T> = std::result::Result<T, EnvError>;

impl EnvError {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        EnvError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// A data error in `file`; refine it with [`EnvError::record`] and [`EnvError::field`].
    pub fn data(file: &Path, msg: impl Into<String>) -> Self {
        EnvError::Data {
            loc: Location {
                file: file.to_path_buf(),
                ..Default::default()
            },
            msg: msg.into(),
        }
    }

    pub fn record(mut self, record: impl fmt::Display) -> Self {
        if let EnvError::Data { loc, .. } = &mut self {
            loc.record = Some(record.to_string());
        }
        self
    }

    pub fn field(mut self, field: impl Into<String>) -> Self {
        if let EnvError::Data { loc, .. } = &mut self {
            loc.field = Some(field.into());
        }
        self
    }
}

/// Reads a whole file, naming it on failure.
pub fn read_file(path: &Path) -> Result<Vec<u8>> {
    let bytes = std::fs::read(path).map_err(|e| EnvError::io(path, e))?;
    if path.extension().is_some_and(|e| e == "gz") {
        return crate::io::gunzip(&bytes)
            .map_err(|e| EnvError::data(path, format!("not gzip: {e}")));
    }
    Ok(bytes)
}

/// [`read_file`] of `path`, or of `{path}.gz` where only that exists: a long run's
/// `metrics.jsonl` is committed gzipped once it grows past a few MB.
pub fn read_file_or_gz(path: &Path) -> Result<Vec<u8>> {
    let mut gz = path.as_os_str().to_owned();
    gz.push(".gz");
    let gz = std::path::PathBuf::from(gz);
    if path.exists() || !gz.exists() {
        read_file(path)
    } else {
        read_file(&gz)
    }
}

/// Parses a JSON file (gzip-compressed when its name ends in `.gz`) into a generic value; a syntax error or truncation names the file and
/// the line/column serde reports. `NaN` and `Infinity` (which Python's `json` writes but JSON
/// forbids) are read as `null`, so that the typed parse that follows names the record and
/// field holding them.
pub fn read_json(path: &Path) -> Result<serde_json::Value> {
    let bytes = read_file(path)?;
    match serde_json::from_slice(&bytes) {
        Ok(v) => Ok(v),
        Err(e) => {
            let text = String::from_utf8_lossy(&bytes);
            if text.contains("NaN") || text.contains("Infinity") {
                let fixed = text
                    .replace("-Infinity", "null")
                    .replace("Infinity", "null")
                    .replace("NaN", "null");
                if let Ok(v) = serde_json::from_str(&fixed) {
                    return Ok(v);
                }
            }
            Err(EnvError::data(path, format!("invalid JSON: {e}")))
        }
    }
}

/// JSON Lines records (DUET's SOON files): one object per non-empty line; an error names the
/// line, the record's id and the field.
fn read_json_lines<T: serde::de::DeserializeOwned>(
    path: &Path,
    id_of: impl Fn(&serde_json::Value) -> Option<String>,
) -> Result<Vec<T>> {
    let text =
        String::from_utf8(read_file(path)?).map_err(|_| EnvError::data(path, "not UTF-8"))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            let item: serde_json::Value = serde_json::from_str(l).map_err(|e| {
                EnvError::data(path, e.to_string()).record(format!("line {}", i + 1))
            })?;
            let name = match id_of(&item) {
                Some(id) => format!("line {} ({id})", i + 1),
                None => format!("line {}", i + 1),
            };
            record_at(path, name, item)
        })
        .collect()
}

/// One record of a file, its error naming the file, the record and the field.
fn record_at<T: serde::de::DeserializeOwned>(
    path: &Path,
    name: String,
    item: serde_json::Value,
) -> Result<T> {
    from_value_at(item).map_err(|(field, msg)| {
        let err = EnvError::data(path, msg).record(name);
        if field == "." {
            err
        } else {
            err.field(field)
        }
    })
}

/// Deserialises a value, reporting the path of the offending field (`pose[3]`,
/// `instructions[0]`) on failure.
pub fn from_value_at<T: serde::de::DeserializeOwned>(
    value: serde_json::Value,
) -> std::result::Result<T, (String, String)> {
    serde_path_to_error::deserialize(value).map_err(|e| {
        let field = e.path().to_string();
        let mut msg = e.into_inner().to_string();
        if msg.contains("null") {
            msg.push_str(" (NaN, Infinity and null are not numbers here)");
        }
        (field, msg)
    })
}

/// Parses a JSON array file of records. The fast path parses straight into `T`; when that
/// fails, the file is parsed again record by record so the error names the record index (and
/// the record's id when `id_of` finds one) and the field, rather than a byte offset.
pub fn read_json_records<T: serde::de::DeserializeOwned>(
    path: &Path,
    id_of: impl Fn(&serde_json::Value) -> Option<String>,
) -> Result<Vec<T>> {
    if path.extension().is_some_and(|e| e == "jsonl") {
        return read_json_lines(path, id_of);
    }
    let bytes = read_file(path)?;
    if let Ok(v) = serde_json::from_slice::<Vec<T>>(&bytes) {
        return Ok(v);
    }
    drop(bytes);
    let value = read_json(path)?;
    let serde_json::Value::Array(items) = value else {
        return Err(EnvError::data(path, "expected a JSON array of records"));
    };
    items
        .into_iter()
        .enumerate()
        .map(|(i, item)| {
            let name = match id_of(&item) {
                Some(id) => format!("#{i} ({id})"),
                None => format!("#{i}"),
            };
            record_at(path, name, item)
        })
        .collect()
}
