//! The one error type of the core crate. Every variant names the file or value at fault,
//! because the user has to find it and fix it.

use std::path::PathBuf;

/// Result alias for the core crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in the core crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// An image file could not be decoded.
    #[error("{path}: not a readable image: {source}")]
    Image {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    /// An annotation file is malformed.
    #[error("{path}: {message}")]
    Annotation { path: PathBuf, message: String },
    /// A file has the wrong format, version or shape.
    #[error("{path}: {message}")]
    Format { path: PathBuf, message: String },
    /// The data set as a whole cannot give what was asked for.
    #[error("{0}")]
    Dataset(String),
    /// A parameter is out of range or inconsistent.
    #[error("invalid parameter: {0}")]
    Config(String),
    /// A scorer failed (a network backend, a model file, ...).
    #[error("scorer {scorer}: {message}")]
    Scorer { scorer: String, message: String },
}

impl Error {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            source,
        }
    }

    /// A format error for `path`.
    pub fn format(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Error::Format {
            path: path.into(),
            message: message.into(),
        }
    }
}
