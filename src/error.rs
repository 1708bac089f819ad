//! One error type per boundary, each with a message a user can act on.

use std::path::PathBuf;

/// Everything that can go wrong between the user and a result.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A setting (flag or config file) that makes no sense.
    #[error("invalid setting: {0}")]
    Config(String),
    /// Malformed user input (gains, CSV files).
    #[error("invalid input: {0}")]
    Input(String),
    /// A file or directory could not be read or written.
    #[error("{action} {path}: {source}")]
    Io {
        /// What was being done ("cannot read", …).
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The GPU (or its absence) stopped the work.
    #[error("gpu: {0}")]
    Device(String),
    /// The operating system refused something the work needs (threads, signal handlers).
    #[error("{0}")]
    System(String),
    /// A signal (SIGTERM, SIGINT) or the caller stopped the work; what was finished is kept.
    #[error("{message}")]
    Interrupted {
        /// What stopped and what was kept, as one line.
        message: String,
        /// The process exit code it calls for (128 + the signal's number).
        exit_code: i32,
    },
}

/// The crate's result: [`Error`] unless said otherwise.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// The process exit code for this error: 128 + the signal for an interruption, else 1.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Interrupted { exit_code, .. } => *exit_code,
            _ => 1,
        }
    }
    /// An [`Error::Config`].
    pub fn config(msg: impl Into<String>) -> Self {
        Error::Config(msg.into())
    }
    /// An [`Error::Input`].
    pub fn input(msg: impl Into<String>) -> Self {
        Error::Input(msg.into())
    }
    /// An [`Error::Device`].
    pub fn device(msg: impl Into<String>) -> Self {
        Error::Device(msg.into())
    }
    /// An [`Error::Io`]: `action` on `path` failed with `source`.
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            action,
            path: path.into(),
            source,
        }
    }
}
