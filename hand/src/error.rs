//! Typed errors of model loading, saving and export; every variant names the file and, where it
//! applies, the array and what was wrong with it.

use std::path::PathBuf;

/// What went wrong reading or writing a hand model or a mesh file.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a readable archive / pickle at all.
    #[error("{path}: not a valid {format} file: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// "npz", "npy", "pkl".
        format: &'static str,
        /// What the parser found.
        message: String,
    },
    /// A required array is absent.
    #[error("{path}: array `{array}` is missing")]
    MissingArray {
        /// The file.
        path: PathBuf,
        /// Name of the array.
        array: String,
    },
    /// An array is present but wrong: bad header, dtype, shape, non-finite values, bad indices.
    #[error("{path}: array `{array}`: {message}")]
    BadArray {
        /// The file.
        path: PathBuf,
        /// Name of the array.
        array: String,
        /// What was wrong, with the expected and found values.
        message: String,
    },
    /// An array's `.npy` member does not parse.
    #[error("{path}: array `{array}`: {source}")]
    Npy {
        /// The file.
        path: PathBuf,
        /// Name of the array.
        array: String,
        /// What the `.npy` reader found.
        #[source]
        source: crate::npy::NpyError,
    },
}

impl ModelError {
    /// Shorthand for [`ModelError::BadArray`].
    pub(crate) fn bad(path: &std::path::Path, array: &str, message: impl Into<String>) -> Self {
        ModelError::BadArray {
            path: path.to_path_buf(),
            array: array.to_string(),
            message: message.into(),
        }
    }

    /// Shorthand for [`ModelError::Io`].
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        ModelError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}
