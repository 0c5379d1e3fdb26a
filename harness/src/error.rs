//! One error type for the library; every message says what was wrong and where.

use std::path::{Path, PathBuf};

pub type Result<T, E = Error> = std::result::Result<T, E>;

#[derive(thiserror::Error, Debug)]
pub enum Error {
    #[error("{path}: {message}")]
    File { path: PathBuf, message: String },
    #[error("{path}:{line}: {message}")]
    Line {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{what}: {message}")]
    Mesh { what: String, message: String },
    #[error("{0}")]
    Input(String),
    #[error("simulation: {0}")]
    Sim(#[from] sim::SimError),
}

impl Error {
    pub fn file(path: &Path, message: impl std::fmt::Display) -> Error {
        Error::File {
            path: path.to_path_buf(),
            message: message.to_string(),
        }
    }

    pub fn line(path: &Path, line: usize, message: impl std::fmt::Display) -> Error {
        Error::Line {
            path: path.to_path_buf(),
            line,
            message: message.to_string(),
        }
    }

    pub fn mesh(what: &str, message: impl std::fmt::Display) -> Error {
        Error::Mesh {
            what: what.to_string(),
            message: message.to_string(),
        }
    }

    pub fn input(message: impl std::fmt::Display) -> Error {
        Error::Input(message.to_string())
    }
}
