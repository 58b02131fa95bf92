//! YCB object folders: finding the scanned objects under a root and loading their meshes.
//!
//! handme ships 23 scans in `objects/ycb/` of its data folder (an assets folder of its own:
//! [`crate::data::bundled_assets_dir`]); more are given with `--assets DIR` or
//! `HANDME_ASSETS=DIR`, a folder holding `ycb/`. [`ycb_root`] gives the `ycb/` folder.
//! Under that root every folder named `<digits>_<name>` (e.g. `025_mug`) is one object, in
//! either layout:
//!
//! - **A** (the project's assets): `<id>/textured.obj` (+ `textured.mtl`,
//!   `texture_map.jpg`), `<id>/textured_vhacd.stl` (convex decomposition), `<id>/model.urdf`.
//! - **B** (the standard YCB download): `<id>/google_16k/textured.obj` (+ `textured.mtl`,
//!   `texture_map.png`), optional `nontextured.stl`. A `textured_vhacd.stl` or `model.urdf`
//!   beside the OBJ or in `<id>/` is used when present. `nontextured.stl` is *not* taken as
//!   collision geometry: it is the whole non-convex scan, not a set of convex pieces.
//!
//! Anything else under the root (licence files, other folders) is skipped. Meshes stay in the
//! scan frame, in metres.

use std::fs;
use std::path::{Path, PathBuf};

use super::mesh_file::MeshError;
use super::obj::load_obj;
use super::scan_source::{ScanEntry, ScanObject};
use super::stl::load_stl;

/// The YCB folder of an assets folder (`assets_dir/ycb`); see the module documentation.
pub fn ycb_root(assets_dir: &Path) -> PathBuf {
    assets_dir.join("ycb")
}

/// Why YCB objects could not be found or loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum YcbError {
    /// A folder could not be listed.
    #[error("{}: cannot list the YCB folder: {source}", path.display())]
    ReadDir {
        /// The folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A `<id>_<name>` folder has no OBJ scan.
    #[error(
        "{}: YCB object folder has no scan (expected textured.obj or google_16k/textured.obj)",
        dir.display()
    )]
    MissingObj {
        /// The object's folder.
        dir: PathBuf,
    },
    /// `model.urdf` could not be read or parsed.
    #[error("{}: cannot read the object's URDF: {message}", path.display())]
    Urdf {
        /// The URDF file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// A mesh file of the object failed to load.
    #[error("YCB object {}: {source}", dir.display())]
    Mesh {
        /// The object's folder (its name is the object's id).
        dir: PathBuf,
        /// The mesh error (names the file and line).
        source: MeshError,
    },
}

impl YcbError {
    /// The folder or file the error is about.
    pub fn path(&self) -> Option<&Path> {
        match self {
            YcbError::ReadDir { path, .. } | YcbError::Urdf { path, .. } => Some(path),
            YcbError::MissingObj { dir } | YcbError::Mesh { dir, .. } => Some(dir),
        }
    }
}

/// Splits `"025_mug"` into `"mug"`; `None` for names that are not `<digits>_<name>`.
fn ycb_name(folder: &str) -> Option<&str> {
    let (digits, name) = folder.split_once('_')?;
    (!digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) && !name.is_empty())
        .then_some(name)
}

/// The YCB objects of several assets folders (each a folder with `ycb/`, see [`ycb_root`]),
/// sorted by id: an object of a later folder replaces one of the same id from an earlier
/// folder (the bundled scans first, then the user's `--assets`). No folders: no objects.
pub fn discover_ycb_in(assets_dirs: &[PathBuf]) -> Result<Vec<ScanEntry>, YcbError> {
    let mut by_id = std::collections::BTreeMap::new();
    for dir in assets_dirs {
        for entry in discover_ycb(&ycb_root(dir))? {
            by_id.insert(entry.id.clone(), entry);
        }
    }
    Ok(by_id.into_values().collect())
}

/// Finds the YCB objects under `root` (see the module documentation), sorted by id. A root
/// with no object folders gives an empty list.
pub fn discover_ycb(root: &Path) -> Result<Vec<ScanEntry>, YcbError> {
    let read_dir = |path: &Path| {
        fs::read_dir(path).map_err(|source| YcbError::ReadDir {
            path: path.to_path_buf(),
            source,
        })
    };
    let mut entries = Vec::new();
    for item in read_dir(root)? {
        let item = item.map_err(|source| YcbError::ReadDir {
            path: root.to_path_buf(),
            source,
        })?;
        let dir = item.path();
        if !dir.is_dir() {
            continue;
        }
        let Some(id) = item.file_name().to_str().map(str::to_owned) else {
            continue;
        };
        let Some(name) = ycb_name(&id).map(str::to_owned) else {
            continue;
        };
        let obj_dir = if dir.join("textured.obj").is_file() {
            dir.clone()
        } else if dir.join("google_16k").join("textured.obj").is_file() {
            dir.join("google_16k")
        } else {
            return Err(YcbError::MissingObj { dir });
        };
        let first_file = |file: &str| {
            [obj_dir.join(file), dir.join(file)]
                .into_iter()
                .find(|p| p.is_file())
        };
        let urdf = first_file("model.urdf");
        let mass_kg = match &urdf {
            Some(path) => urdf_mass_kg(path)?,
            None => None,
        };
        entries.push(ScanEntry {
            id,
            name,
            visual_obj: obj_dir.join("textured.obj"),
            collision: first_file("textured_vhacd.stl"),
            urdf,
            mass_kg,
            dir,
        });
    }
    entries.sort_by(|a, b| a.id.cmp(&b.id));
    Ok(entries)
}

/// Sum of the links' inertial masses, `None` when it is not positive.
fn urdf_mass_kg(path: &Path) -> Result<Option<f64>, YcbError> {
    let err = |message: String| YcbError::Urdf {
        path: path.to_path_buf(),
        message,
    };
    let text = fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let robot = urdf_rs::read_from_string(&text).map_err(|e| err(e.to_string()))?;
    let total: f64 = robot.links.iter().map(|l| l.inertial.mass.value).sum();
    if !total.is_finite() {
        return Err(err(format!(
            "total link mass {total} (expected a finite mass in kg)"
        )));
    }
    Ok((total > 0.0).then_some(total))
}

/// Loads an object's visual meshes (with textures) and its convex collision pieces.
pub fn load_ycb(entry: &ScanEntry) -> Result<ScanObject, YcbError> {
    let mesh_err = |source| YcbError::Mesh {
        dir: entry.dir.clone(),
        source,
    };
    let visual = load_obj(&entry.visual_obj).map_err(mesh_err)?;
    let collision_pieces = match &entry.collision {
        Some(stl) => load_stl(stl).map_err(mesh_err)?.split_closed_shells(),
        None => Vec::new(),
    };
    Ok(ScanObject {
        id: entry.id.clone(),
        name: entry.name.clone(),
        visual,
        collision_pieces,
        mass_kg: entry.mass_kg,
    })
}
