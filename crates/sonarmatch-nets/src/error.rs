//! The networks crate's error type. Every variant names the file or value at fault.

use std::path::PathBuf;

/// Result alias for the networks crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong training, saving, loading or running a network.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An error from the core crate (pair files, atomic writes, ...).
    #[error(transparent)]
    Core(#[from] sonarmatch_core::Error),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A `--model` name that is none of the four networks.
    #[error("unknown network {0:?} (expected one of {names})", names = sonarmatch_core::Method::names(Some(sonarmatch_core::Family::Network)).join(", "))]
    UnknownArchitecture(String),
    /// A `--device` name that this build does not offer.
    #[error("unknown or unavailable device {0:?} ({1})")]
    Device(String, String),
    /// A run directory that is not one of ours, or not usable.
    #[error("{path}: {message}")]
    RunDir { path: PathBuf, message: String },
    /// A weights or optimizer file that burn's store could not read or write.
    #[error("{path}: {message}")]
    Weights { path: PathBuf, message: String },
    /// A training setting out of range, or data that cannot be trained on.
    #[error("invalid training setting: {0}")]
    Config(String),
}

impl Error {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// A run-directory error for `path`.
    pub fn run_dir(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::RunDir {
            path: path.into(),
            message: message.into(),
        }
    }

    /// A weights-file error for `path`.
    pub fn weights(path: impl Into<PathBuf>, message: impl std::fmt::Display) -> Self {
        Error::Weights {
            path: path.into(),
            message: message.to_string(),
        }
    }
}
