//! Where handme's data lives: the folder holding `models/default`, `objects/` (with the
//! bundled YCB scans in `objects/ycb/`), `scenes/` and `robots/`.
//!
//! Nothing is compiled in from the source folder, so a copied or installed binary works as
//! long as it can find the data. [`data_dir`] looks, in order:
//!
//! 1. in `$HANDME_DATA` ([`DATA_ENV`]) when it is set (and only there: a setting that names
//!    the wrong folder is an error, not a reason to look elsewhere);
//! 2. beside the executable: its folder, the two folders above it (a checkout's
//!    `target/release/handme`), and `../share/handme` (an install prefix's `bin/handme`);
//! 3. in the current folder (`cargo run` from a checkout built into another target folder).
//!
//! A folder is taken when it holds all of [`DATA_ENTRIES`]. When none does, the error names
//! every folder tried and what it lacked.

use std::fmt;
use std::path::{Path, PathBuf};

/// The environment variable naming the data folder.
pub const DATA_ENV: &str = "HANDME_DATA";

/// What a data folder holds (relative paths, all folders).
pub const DATA_ENTRIES: [&str; 4] = ["models/default", "objects", "scenes", "robots"];

/// One folder [`data_dir`] looked in.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Tried {
    /// The folder.
    pub dir: PathBuf,
    /// Why it was a candidate (`$HANDME_DATA`, `beside the executable`, `current folder`).
    pub source: &'static str,
    /// The entries of [`DATA_ENTRIES`] it lacked.
    pub missing: Vec<&'static str>,
}

impl fmt::Display for Tried {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} ({}: no {})",
            self.dir.display(),
            self.source,
            self.missing.join(", no ")
        )
    }
}

/// The data folder could not be found.
#[derive(Debug, thiserror::Error)]
#[error(
    "handme's data folder (holding models/default, objects, scenes and robots) was not found; \
     tried: {}. Set {DATA_ENV} to that folder (a source checkout, or where the data was \
     installed), or put it beside the executable",
    tried.iter().map(Tried::to_string).collect::<Vec<_>>().join("; ")
)]
pub struct DataError {
    /// Every folder looked in, in order.
    pub tried: Vec<Tried>,
}

/// The entries of [`DATA_ENTRIES`] that `dir` lacks.
fn missing_in(dir: &Path) -> Vec<&'static str> {
    DATA_ENTRIES
        .into_iter()
        .filter(|e| !dir.join(e).is_dir())
        .collect()
}

/// The folders looked in when `$HANDME_DATA` is unset, in order, with why.
fn candidates() -> Vec<(PathBuf, &'static str)> {
    let mut out = Vec::new();
    if let Some(exe_dir) = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
    {
        for dir in exe_dir.ancestors().take(3) {
            out.push((dir.to_path_buf(), "beside the executable"));
        }
        if let Some(prefix) = exe_dir.parent() {
            out.push((prefix.join("share/handme"), "beside the executable"));
        }
    }
    if let Ok(cwd) = std::env::current_dir() {
        out.push((cwd, "current folder"));
    }
    out
}

/// Finds the data folder (see the module documentation).
pub fn data_dir() -> Result<PathBuf, DataError> {
    if let Some(d) = std::env::var_os(DATA_ENV).filter(|d| !d.is_empty()) {
        let dir = PathBuf::from(d);
        let missing = missing_in(&dir);
        return if missing.is_empty() {
            Ok(dir)
        } else {
            Err(DataError {
                tried: vec![Tried {
                    dir,
                    source: "$HANDME_DATA",
                    missing,
                }],
            })
        };
    }
    let mut tried = Vec::new();
    for (dir, source) in candidates() {
        let missing = missing_in(&dir);
        if missing.is_empty() {
            return Ok(dir);
        }
        tried.push(Tried {
            dir,
            source,
            missing,
        });
    }
    Err(DataError { tried })
}

/// `rel` inside the data folder, e.g. `data_path("scenes/reference.toml")`.
pub fn data_path(rel: impl AsRef<Path>) -> Result<PathBuf, DataError> {
    Ok(data_dir()?.join(rel))
}

/// The assets folder of the bundled YCB scans: the data folder's `objects/`, whose `ycb/`
/// holds them (see [`crate::assets::ycb_root`]).
pub fn bundled_assets_dir() -> Result<PathBuf, DataError> {
    data_path("objects")
}
