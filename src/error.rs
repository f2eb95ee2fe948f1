//! The crate's error type: what went wrong and where (file, line, key).
//!
//! Every error prints as one line; `main` prefixes it with `error: ` and picks the exit code
//! from [`Error::exit_code`] (2 for bad input, 1 for a run that failed).

use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// A text input file (`.in`, `.setup`) has a bad line.
    #[error("{path}:{line}: {msg}")]
    Parse {
        path: PathBuf,
        line: usize,
        msg: String,
    },
    /// A binary dump is not what it should be.
    #[error("{path}: {msg}")]
    Dump { path: PathBuf, msg: String },
    /// A parameter or option has a value that cannot be used.
    #[error("{0}")]
    Input(String),
    /// The run itself failed (blow-up, timestep collapse).
    #[error("{0}")]
    Run(String),
}

impl Error {
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }
    pub fn parse(path: &Path, line: usize, msg: impl Into<String>) -> Self {
        Error::Parse {
            path: path.to_path_buf(),
            line,
            msg: msg.into(),
        }
    }
    pub fn dump(path: &Path, msg: impl Into<String>) -> Self {
        Error::Dump {
            path: path.to_path_buf(),
            msg: msg.into(),
        }
    }
    /// Exit code: 1 for a failed run, 2 for anything the user gave us.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Run(_) => 1,
            _ => 2,
        }
    }
}

pub type Result<T> = std::result::Result<T, Error>;
