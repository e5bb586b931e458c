//! Errors of the model crate: every failure names the file and the tensor.

use std::path::Path;

#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{file}: {source}")]
    Io {
        file: String,
        source: std::io::Error,
    },
    /// A weights file does not fit the model: what is missing, unexpected or mismatched.
    #[error("{file}: the weights do not fit the model:\n{problems}")]
    Weights { file: String, problems: String },
    #[error("{0}")]
    Invalid(String),
}

impl ModelError {
    pub fn io(path: &Path, e: std::io::Error) -> Self {
        ModelError::Io {
            file: path.display().to_string(),
            source: e,
        }
    }
}

pub type Result<T> = std::result::Result<T, ModelError>;
