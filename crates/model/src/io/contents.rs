//! What an export holds besides the map's weights, and how its metadata says so: the
//! language encoder's tensors it keeps ([`LanguageKept`]) and the float type it stores
//! ([`Precision`]).

use super::read_metadata;
use crate::agent::Agent;
use crate::error::{ModelError, Result};
use burn::module::Module;
use burn::store::ApplyResult;
use burn::tensor::DType;
use std::collections::HashMap;
use std::path::Path;

/// Metadata key of an export without the language encoder's tensors (`"true"`): a frozen
/// pretrained encoder (MiniLM) is the published file itself, so the export need not repeat it.
pub const WITHOUT_LANGUAGE: &str = "without_language";

/// Metadata key of an export [`WITHOUT_LANGUAGE`] that still holds the encoder's top layers,
/// trained on the frozen rest (their number).
pub const LANGUAGE_TOP_LAYERS: &str = "language_top_layers";

/// The language encoder's tensors an export keeps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LanguageKept {
    /// All of them: the file is the whole agent.
    All,
    /// Only its top `n` layers (0: none), the ones trained on a frozen pretrained encoder
    /// that the loader reads first ([`WITHOUT_LANGUAGE`]).
    Top(usize),
}

impl LanguageKept {
    /// The indices of `agent`'s encoder layers kept (with `All`, also its embeddings).
    pub(super) fn layers(self, agent: &Agent) -> std::ops::Range<usize> {
        match self {
            LanguageKept::All => 0..agent.lang.layers.len(),
            LanguageKept::Top(top) => agent.lang.top_range(top),
        }
    }

    /// How many of `agent`'s language encoder weights an export keeps.
    pub fn parameters(self, agent: &Agent) -> usize {
        match self {
            LanguageKept::All => agent.lang.num_params(),
            LanguageKept::Top(_) => agent.lang.layers[self.layers(agent)]
                .iter()
                .map(|l| l.num_params())
                .sum(),
        }
    }
}

/// Metadata key of the float type an export stores its weights in ([`Precision`]).
pub const PRECISION: &str = "precision";

/// The float type an export stores its weights in. The agent always computes in f32; `F16`
/// halves the file (an export to commit, or to ship) at a rounding of every weight to 11
/// significant bits, and loading widens it back to f32.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    #[default]
    F32,
    F16,
}

impl Precision {
    pub(super) fn dtype(self) -> DType {
        match self {
            Precision::F32 => DType::F32,
            Precision::F16 => DType::F16,
        }
    }

    /// Its name in configs, flags and the export's metadata.
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F16 => "f16",
        }
    }
}

impl std::str::FromStr for Precision {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "f32" => Ok(Precision::F32),
            "f16" => Ok(Precision::F16),
            _ => Err(format!("precision {s:?}: expected \"f32\" or \"f16\"")),
        }
    }
}

/// What an export writes besides the map: the language tensors it keeps, and the float type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExportOptions {
    pub language: LanguageKept,
    pub precision: Precision,
}

impl ExportOptions {
    /// The whole agent in f32.
    pub const ALL: ExportOptions = ExportOptions {
        language: LanguageKept::All,
        precision: Precision::F32,
    };
}

impl From<LanguageKept> for ExportOptions {
    fn from(language: LanguageKept) -> Self {
        ExportOptions {
            language,
            precision: Precision::F32,
        }
    }
}

/// How many of the language encoder's top layers an export without it still holds, trained
/// ([`LANGUAGE_TOP_LAYERS`]; 0 when none, or when it holds the whole encoder).
pub fn language_top_layers(path: &Path) -> Result<usize> {
    top_layers_of(path, &read_metadata(path)?)
}

/// [`language_top_layers`] from the metadata of `path`, already read.
pub(super) fn top_layers_of(path: &Path, meta: &HashMap<String, String>) -> Result<usize> {
    match meta.get(LANGUAGE_TOP_LAYERS) {
        None => Ok(0),
        Some(n) => n.parse().map_err(|_| {
            ModelError::Invalid(format!(
                "{}: metadata `{LANGUAGE_TOP_LAYERS}` = {n:?} is not a layer count",
                path.display()
            ))
        }),
    }
}

/// The language tensors an export holds, as its metadata says ([`WITHOUT_LANGUAGE`],
/// [`LANGUAGE_TOP_LAYERS`]): what writing it again keeps.
pub fn language_kept(path: &Path) -> Result<LanguageKept> {
    let meta = read_metadata(path)?;
    Ok(if holds_language(&meta) {
        LanguageKept::All
    } else {
        LanguageKept::Top(top_layers_of(path, &meta)?)
    })
}

/// Whether an export holds the language encoder (see [`WITHOUT_LANGUAGE`]).
pub fn has_language(path: &Path) -> Result<bool> {
    Ok(holds_language(&read_metadata(path)?))
}

/// [`has_language`] from an export's metadata.
pub(super) fn holds_language(meta: &HashMap<String, String>) -> bool {
    meta.get(WITHOUT_LANGUAGE).map(String::as_str) != Some("true")
}

pub(super) fn is_language(path: &str) -> bool {
    path.starts_with("lang.")
}

/// An export without the language encoder must hold exactly the encoder's top `top` layers
/// its metadata names ([`LANGUAGE_TOP_LAYERS`]), `kept` by index: a file whose tensors and
/// metadata disagree (edited by hand, or cut short) would otherwise load with the pretrained
/// layers in place of trained ones, or trained ones the metadata does not own up to.
pub(super) fn check_language_layers(
    path: &Path,
    r: &ApplyResult,
    top: usize,
    kept: std::ops::Range<usize>,
) -> Result<()> {
    let layer = |name: &str| -> Option<usize> {
        name.strip_prefix("lang.layers.")?
            .split('.')
            .next()?
            .parse()
            .ok()
    };
    let owned = |name: &str| layer(name).is_some_and(|i| kept.contains(&i));
    let mut problems: Vec<String> = r
        .missing
        .iter()
        .filter(|(name, _)| owned(name))
        .map(|(name, _)| format!("  missing tensor {name}"))
        .collect();
    problems.extend(
        r.applied
            .iter()
            .filter(|name| is_language(name) && !owned(name))
            .map(|name| format!("  unexpected tensor {name}")),
    );
    if problems.is_empty() {
        return Ok(());
    }
    Err(ModelError::Weights {
        file: path.display().to_string(),
        problems: format!(
            "  metadata `{LANGUAGE_TOP_LAYERS}` = {top}: the file must hold the language encoder's top {top} layers ({kept:?}) and no other language tensor\n{}",
            problems.join("\n")
        ),
    })
}
