//! One error type for the library; every message says what was wrong and where.

use std::path::{Path, PathBuf};

/// The library's result, with [`Error`] by default.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// What went wrong; the message starts with the file, line or mesh it concerns, if any.
#[derive(thiserror::Error, Debug)]
pub enum Error {
    /// A file or folder that is missing or cannot be read, written or parsed.
    #[error("{path}: {message}")]
    File {
        /// Its path, as given.
        path: PathBuf,
        /// What was wrong with it.
        message: String,
    },
    /// One line of a text file (a grasp file, a sweep file, ...).
    #[error("{path}:{line}: {message}")]
    Line {
        /// The file's path, as given.
        path: PathBuf,
        /// The line's number, from 1.
        line: usize,
        /// What was wrong on it.
        message: String,
    },
    /// A mesh that cannot be used (no faces, out-of-range indices, non-finite vertices...).
    #[error("{what}: {message}")]
    Mesh {
        /// Which mesh, as the message names it (an object, `hand mesh`, ...).
        what: String,
        /// What was wrong with it.
        message: String,
    },
    /// Bad input that belongs to no file or mesh: an unknown name, a bad option.
    #[error("{0}")]
    Input(String),
    /// A drop or squeeze test that could not be set up or run.
    #[error("simulation: {0}")]
    Sim(#[from] sim::SimError),
}

impl Error {
    /// [`Error::File`] for `path`.
    pub fn file(path: &Path, message: impl std::fmt::Display) -> Error {
        Error::File {
            path: path.to_path_buf(),
            message: message.to_string(),
        }
    }

    /// [`Error::Line`] for line `line` of `path`.
    pub fn line(path: &Path, line: usize, message: impl std::fmt::Display) -> Error {
        Error::Line {
            path: path.to_path_buf(),
            line,
            message: message.to_string(),
        }
    }

    /// [`Error::Mesh`] for the mesh called `what`.
    pub fn mesh(what: &str, message: impl std::fmt::Display) -> Error {
        Error::Mesh {
            what: what.to_string(),
            message: message.to_string(),
        }
    }

    /// [`Error::Input`].
    pub fn input(message: impl std::fmt::Display) -> Error {
        Error::Input(message.to_string())
    }
}
