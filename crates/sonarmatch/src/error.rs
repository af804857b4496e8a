//! The library's error: the two layers' errors, and what the layer above adds.

use std::path::PathBuf;

/// Result alias of the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong fitting, loading or reproducing.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Pair files, data, baselines, evaluation.
    #[error(transparent)]
    Core(#[from] sonarmatch_core::Error),
    /// The networks.
    #[error(transparent)]
    Nets(#[from] sonarmatch_nets::Error),
    /// A run directory that no loader reads.
    #[error("{path}: {message}")]
    RunDir { path: PathBuf, message: String },
    /// A reproduction that cannot go on (a step record that disagrees with the plan, ...).
    #[error("{0}")]
    Reproduce(String),
}

impl Error {
    pub(crate) fn run_dir(path: impl Into<PathBuf>, message: impl Into<String>) -> Error {
        Error::RunDir {
            path: path.into(),
            message: message.into(),
        }
    }
}
