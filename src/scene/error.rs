//! Diagnostics: one problem in a scene file, located by file, line, column and field.

use std::fmt;
use std::path::PathBuf;

/// One problem found in a scene file.
///
/// `line` and `column` are 1-based; both are 0 when the problem concerns the whole file (it
/// could not be read, say). `field` is the dotted path of the offending value, e.g.
/// `cameras[0].fov_y_deg`, or empty for the whole file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostic {
    /// The scene file.
    pub file: PathBuf,
    /// 1-based line, 0 when unknown.
    pub line: usize,
    /// 1-based column (in characters), 0 when unknown.
    pub column: usize,
    /// Dotted path of the field, e.g. `objects.placed[2].xy_m`; empty for the whole file.
    pub field: String,
    /// What is wrong: the value found and what was expected.
    pub message: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.column)?;
        }
        if self.field.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": {}: {}", self.field, self.message)
        }
    }
}

/// Why a scene could not be loaded or laid out.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// The file could not be read, parsed or failed its checks: every problem found.
    #[error("{}", join(diagnostics))]
    Invalid {
        /// All problems, in file order.
        diagnostics: Vec<Diagnostic>,
    },
    /// Objects could not be sampled into the region with the required spacing.
    #[error(
        "{}: objects.sample: placed {placed} of {wanted} objects in the region \
         (spacing {min_spacing_m} m and footprints leave no room; tried {attempts} times each, \
         starting over {restarts} times); \
         expected a larger region, a smaller count or a smaller min_spacing_m",
        file.display()
    )]
    NoRoom {
        /// The scene file.
        file: PathBuf,
        /// How many objects (placed + sampled) fitted.
        placed: usize,
        /// How many were asked for.
        wanted: usize,
        /// The scene's `min_spacing_m`.
        min_spacing_m: f64,
        /// Rejection-sampling attempts per object.
        attempts: usize,
        /// Fresh starts of the whole sampled placement.
        restarts: usize,
    },
}

impl SceneError {
    /// The located problems (one whole-file diagnostic for errors that are not tied to a field).
    pub fn diagnostics(&self) -> Vec<Diagnostic> {
        match self {
            SceneError::Invalid { diagnostics } => diagnostics.clone(),
            SceneError::NoRoom { file, .. } => vec![Diagnostic {
                file: file.clone(),
                line: 0,
                column: 0,
                field: "objects.sample".into(),
                message: self.to_string(),
            }],
        }
    }
}

fn join(d: &[Diagnostic]) -> String {
    d.iter()
        .map(|d| d.to_string())
        .collect::<Vec<_>>()
        .join("\n")
}
