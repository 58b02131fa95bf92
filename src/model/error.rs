//! Errors of the model stage.

use std::path::PathBuf;

use crate::lang::LangError;

/// What went wrong while training, evaluating, saving or loading the retrieval model.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// handme's data folder (models, objects, scenes, robots) was not found.
    #[error(transparent)]
    DataFolder(#[from] crate::data::DataError),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A JSON file does not parse or has the wrong shape.
    #[error("{path}:{line}:{column}: {message}")]
    Json {
        /// The file.
        path: PathBuf,
        /// 1-based line (0 when unknown).
        line: usize,
        /// 1-based column (0 when unknown).
        column: usize,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A class split file does not parse, or lists a class wrongly.
    #[error("{path}:{line}:{column}: {message}")]
    SplitFile {
        /// The file.
        path: PathBuf,
        /// 1-based line (0 when the problem is the file as a whole).
        line: usize,
        /// 1-based column (0 when the problem is the file as a whole).
        column: usize,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A configuration value is out of range.
    #[error("config field `{field}` = {value}: expected {expected}")]
    Config {
        /// The field, dotted (`model.joint_dim`).
        field: String,
        /// The bad value.
        value: String,
        /// What was expected.
        expected: String,
    },
    /// The model checkpoint does not match its configuration or is damaged.
    #[error("{path}: checkpoint does not fit the model: {message}")]
    Checkpoint {
        /// The checkpoint file.
        path: PathBuf,
        /// What mismatched (tensor path, expected and found shape), or why it could not be read.
        message: String,
    },
    /// The vocabulary file is bad.
    #[error(transparent)]
    Lang(#[from] LangError),
    /// A crop source failed.
    #[error("crops for class `{class_id}`: {source}")]
    Crops {
        /// The class whose crops were asked for.
        class_id: String,
        /// The crop source's error.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// An image cannot be used as a crop.
    #[error("image {index}: {message}")]
    Image {
        /// Index of the image in the call.
        index: usize,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The command has no words.
    #[error(
        "command {command:?} has no words: expected a request such as \"Hand me something to cut\""
    )]
    EmptyCommand {
        /// The command as given.
        command: String,
    },
    /// The class list cannot give what was asked (too few classes, no verbs, ...).
    #[error("data: {message}")]
    Data {
        /// What is missing and what was expected.
        message: String,
    },
    /// A tensor read-back failed (backend error).
    #[error("tensor read-back: {message}")]
    Backend {
        /// The backend's message.
        message: String,
    },
}

impl ModelError {
    pub(crate) fn io(path: &std::path::Path, source: std::io::Error) -> Self {
        ModelError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn json(path: &std::path::Path, e: &serde_json::Error) -> Self {
        ModelError::Json {
            path: path.to_path_buf(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        }
    }

    pub(crate) fn data(message: impl Into<String>) -> Self {
        ModelError::Data {
            message: message.into(),
        }
    }
}

/// Writes `value` as pretty JSON to `path`.
pub(crate) fn write_json<T: serde::Serialize>(
    path: &std::path::Path,
    value: &T,
) -> Result<(), ModelError> {
    let text = serde_json::to_string_pretty(value).map_err(|e| ModelError::json(path, &e))?;
    std::fs::write(path, text + "\n").map_err(|e| ModelError::io(path, e))
}

/// Reads JSON from `path`.
pub(crate) fn read_json<T: serde::de::DeserializeOwned>(
    path: &std::path::Path,
) -> Result<T, ModelError> {
    let text = std::fs::read_to_string(path).map_err(|e| ModelError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| ModelError::json(path, &e))
}
