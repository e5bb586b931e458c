//! The train crate's error: what went wrong, with the file / record / field named by the layer
//! that found it.

#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(transparent)]
    Env(#[from] me_env::EnvError),
    #[error(transparent)]
    Model(#[from] me_model::ModelError),
    #[error(transparent)]
    Config(#[from] crate::config::ConfigError),
    #[error("{path}: {err}")]
    Io { path: String, err: std::io::Error },
    #[error("{0}")]
    Invalid(String),
}

pub type Result<T> = std::result::Result<T, TrainError>;

/// An I/O error naming its file.
pub fn io_err(path: &std::path::Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |err| TrainError::Io {
        path: path.display().to_string(),
        err,
    }
}
