//! Errors of the benchmark layer.

use std::path::PathBuf;

/// What can go wrong setting up or running a benchmark (an episode's own failures are
/// recorded in its result line, not returned as errors).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum BenchError {
    /// handme's data folder (models, objects, scenes, robots) was not found.
    #[error(transparent)]
    DataFolder(#[from] crate::data::DataError),
    /// A bad option value.
    #[error("{field} {value:?}: expected {expected}")]
    InvalidArgument {
        /// The option or field, e.g. `--shard`.
        field: String,
        /// The value given.
        value: String,
        /// What was expected.
        expected: String,
    },
    /// A file could not be read or written.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// A results or summary file is malformed.
    #[error("{}:{line}: {message}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// Line (1-based; 0 when unknown).
        line: usize,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A scene cannot be used for the benchmark.
    #[error("{file}: {message}")]
    Scene {
        /// The scene (or robot) file.
        file: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// No verb of a scene can be asked for under its candidate rule and the answer rule.
    #[error("{file}: {message}")]
    NoAnswer {
        /// The scene file.
        file: String,
        /// Why, and what was expected.
        message: String,
    },
    /// A policy could not be set up (not an episode failure: e.g. the model does not load).
    #[error("policy {policy}: {message}")]
    Policy {
        /// The policy's name.
        policy: String,
        /// What failed.
        message: String,
    },
    /// Another run writes into the run folder (its `bench.lock` names it).
    #[error(
        "{}: another handme bench ({owner}) is writing into this folder; wait for it to \
         finish or use another --out (if that run is gone, remove {})",
        path.parent().unwrap_or(path).display(),
        path.display()
    )]
    Locked {
        /// The lock file.
        path: PathBuf,
        /// The run that holds it: `pid N on host NAME`.
        owner: String,
    },
    /// Something below the benchmark failed outside an episode.
    #[error("{0}")]
    Setup(String),
}

impl BenchError {
    /// Whether the error is the user's (a bad option, scene, answer side, file, policy, a
    /// locked run folder, a missing data folder) rather than handme's own failure.
    pub fn is_user_error(&self) -> bool {
        matches!(
            self,
            BenchError::InvalidArgument { .. }
                | BenchError::Scene { .. }
                | BenchError::NoAnswer { .. }
                | BenchError::Malformed { .. }
                | BenchError::Policy { .. }
                | BenchError::Locked { .. }
                | BenchError::DataFolder(_)
        )
    }

    /// An I/O error on `path`.
    pub fn io(path: impl Into<PathBuf>, e: impl std::fmt::Display) -> Self {
        BenchError::Io {
            path: path.into(),
            message: e.to_string(),
        }
    }
}
