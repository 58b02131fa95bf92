//! Errors of the object library: problems in class files (with file, line, column, field)
//! and failures while building geometry.

use std::fmt;
use std::path::PathBuf;

/// One problem found in one class file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FileIssue {
    /// The class file.
    pub file: PathBuf,
    /// 1-based line of the offending key or value, when known.
    pub line: Option<usize>,
    /// 1-based column (in characters) of the offending key or value, when known.
    pub column: Option<usize>,
    /// Dotted path of the field, e.g. `parts[1].radius_m` (empty for whole-file problems).
    pub field: String,
    /// What is wrong: the bad value and what was expected.
    pub message: String,
}

impl fmt::Display for FileIssue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(col) = self.column {
                write!(f, ":{col}")?;
            }
        }
        if self.field.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": {}: {}", self.field, self.message)
        }
    }
}

fn join_issues(issues: &[FileIssue]) -> String {
    issues
        .iter()
        .map(|i| i.to_string())
        .collect::<Vec<_>>()
        .join("\n")
}

/// Everything that can go wrong loading or building object classes.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ObjectError {
    /// handme's data folder (models, objects, scenes, robots) was not found.
    #[error(transparent)]
    DataFolder(#[from] crate::data::DataError),
    /// A folder could not be listed.
    #[error("{}: cannot read folder: {source}", dir.display())]
    ReadDir {
        /// The folder.
        dir: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A folder holds no `*.toml` class files.
    #[error("{}: no *.toml object class files", dir.display())]
    NoClasses {
        /// The folder.
        dir: PathBuf,
    },
    /// One or more class files are unreadable or invalid (every problem of every file).
    #[error("{}", join_issues(issues))]
    Invalid {
        /// The problems, in file order.
        issues: Vec<FileIssue>,
    },
    /// No class with this id in the library.
    #[error("no object class {id:?}; known: {}", known.join(", "))]
    UnknownClass {
        /// The id asked for.
        id: String,
        /// The ids the library has.
        known: Vec<String>,
    },
    /// A part could not be turned into geometry (degenerate after scaling, hull failure...).
    #[error("class {class}: part {part}: {message}")]
    Geometry {
        /// Class id.
        class: String,
        /// Index of the part in `parts`.
        part: usize,
        /// What failed.
        message: String,
    },
    /// The built object has more triangles than the per-object budget.
    #[error(
        "class {class}: {triangles} triangles exceed the budget of {budget}; lower `segments` or simplify the parts"
    )]
    TriangleBudget {
        /// Class id.
        class: String,
        /// Triangles built.
        triangles: usize,
        /// The budget.
        budget: usize,
    },
    /// A real scan that should replace a proxy could not be found or used.
    #[error("class {class}: its YCB scan in {}: {message}", path.display())]
    Scan {
        /// Class id (`-` when the scan folder itself failed).
        class: String,
        /// The scan's folder (or the YCB root).
        path: PathBuf,
        /// What failed, and what was expected.
        message: String,
    },
}
