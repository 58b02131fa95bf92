//! Where real object scans come from: the [`ScanSource`] seam, the scans it finds
//! ([`ScanEntry`]) and loads ([`ScanObject`]).
//!
//! Every caller outside `assets` (the object library's `use_scans`, grasp-bench, the
//! gallery, the model's scan crops, the command line) goes through a [`ScanSource`] instead
//! of a source's folder layout. There is one source today, [`ScanSource::Ycb`] (the layout
//! is in `ycb.rs`: `ycb/<digits>_<name>/` under each assets folder, `--assets`).
//!
//! `ScanSource` is an enum, not a trait: the set of sources is closed (a class file names its
//! scan under the source's key, `ycb = "025_mug"`, so a new source changes the class format
//! too), callers keep a source in plain `Clone + Debug + Send` settings that cross worker
//! threads without boxing, and a new variant makes the compiler point at every `match`.

use std::path::PathBuf;

use super::mesh::Mesh;
use super::ycb::{YcbError, discover_ycb_in, load_ycb, ycb_root};

/// A source of real object scans.
#[derive(Clone, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ScanSource {
    /// YCB object folders under `ycb/` of each assets folder, in order: a scan of a later
    /// folder replaces one of the same id from an earlier folder (the bundled scans first,
    /// then the user's `--assets`). No folders: no scans.
    Ycb {
        /// The assets folders (each holds `ycb/`).
        assets_dirs: Vec<PathBuf>,
    },
}

impl ScanSource {
    /// The YCB scans of these assets folders.
    pub fn ycb(assets_dirs: &[PathBuf]) -> Self {
        ScanSource::Ycb {
            assets_dirs: assets_dirs.to_vec(),
        }
    }

    /// The source's name: the key of a class file's scan id (`ycb = "025_mug"`), the prefix
    /// of a scan's id in grasp-bench (`ycb:025_mug`) and the `source` of listings.
    pub fn name(&self) -> &'static str {
        match self {
            ScanSource::Ycb { .. } => "ycb",
        }
    }

    /// Whether the source has no folders to look in (so no scans).
    pub fn is_empty(&self) -> bool {
        match self {
            ScanSource::Ycb { assets_dirs } => assets_dirs.is_empty(),
        }
    }

    /// The folders the scans are looked for in (for messages), in order.
    pub fn roots(&self) -> Vec<PathBuf> {
        match self {
            ScanSource::Ycb { assets_dirs } => assets_dirs.iter().map(|d| ycb_root(d)).collect(),
        }
    }

    /// `<name>:<id>`: a scan's id among class ids (grasp-bench's `ycb:025_mug`).
    pub fn qualified_id(&self, id: &str) -> String {
        format!("{}:{id}", self.name())
    }

    /// The id of the scan standing in for a class, from its class file (`None`: no scan).
    pub fn class_scan_id<'a>(&self, class: &'a super::ObjectClass) -> Option<&'a str> {
        match self {
            ScanSource::Ycb { .. } => class.ycb.as_deref(),
        }
    }

    /// The scans found (nothing loaded but the mass), sorted by id.
    pub fn discover(&self) -> Result<Vec<ScanEntry>, ScanError> {
        match self {
            ScanSource::Ycb { assets_dirs } => Ok(discover_ycb_in(assets_dirs)?),
        }
    }

    /// Loads one scan found by [`ScanSource::discover`].
    pub fn load(&self, entry: &ScanEntry) -> Result<ScanObject, ScanError> {
        match self {
            ScanSource::Ycb { .. } => Ok(load_ycb(entry)?),
        }
    }
}

/// Why scans could not be found or loaded; each names the folder or file and what failed.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScanError {
    /// A YCB folder or object could not be read.
    #[error(transparent)]
    Ycb(#[from] YcbError),
}

impl ScanError {
    /// The folder or file the error is about.
    pub fn path(&self) -> Option<&std::path::Path> {
        match self {
            ScanError::Ycb(e) => e.path(),
        }
    }
}

/// One scan found on disk (nothing loaded but the URDF mass).
#[derive(Clone, Debug, PartialEq)]
pub struct ScanEntry {
    /// Folder name, e.g. `"025_mug"`.
    pub id: String,
    /// The name part of the id, e.g. `"mug"`.
    pub name: String,
    /// The object's folder.
    pub dir: PathBuf,
    /// The textured OBJ scan.
    pub visual_obj: PathBuf,
    /// The V-HACD convex decomposition (`textured_vhacd.stl`), if present.
    pub collision: Option<PathBuf>,
    /// `model.urdf`, if present.
    pub urdf: Option<PathBuf>,
    /// Total `<inertial><mass>` of the URDF's links in kilograms, if it gives one (> 0).
    pub mass_kg: Option<f64>,
}

/// A loaded scan, in the scan frame, in metres.
#[derive(Clone, Debug)]
pub struct ScanObject {
    /// Folder name, e.g. `"025_mug"`.
    pub id: String,
    /// The name part of the id, e.g. `"mug"`.
    pub name: String,
    /// The textured scan, one mesh per material.
    pub visual: Vec<Mesh>,
    /// Convex collision pieces: the hulls of the V-HACD STL, cut with
    /// [`Mesh::split_closed_shells`] (its hulls share vertices and edges, so connected
    /// components would merge them), or empty when the object has none.
    pub collision_pieces: Vec<Mesh>,
    /// Mass from the URDF, if any.
    pub mass_kg: Option<f64>,
}

impl ScanObject {
    /// The collision pieces usable as convex hulls (4 or more vertices), as [`ConvexPiece`]s,
    /// merged as [`PieceMerge::SCANS`] allows; empty when the object has no V-HACD
    /// decomposition.
    ///
    /// [`ConvexPiece`]: super::ConvexPiece
    /// [`PieceMerge::SCANS`]: super::PieceMerge::SCANS
    pub fn convex_pieces(&self) -> Vec<super::ConvexPiece> {
        self.convex_pieces_with(super::PieceMerge::SCANS)
    }

    /// [`ScanObject::convex_pieces`] merged as `merge` allows ([`super::PieceMerge::NONE`]:
    /// the decomposition's pieces as they are).
    pub fn convex_pieces_with(&self, merge: super::PieceMerge) -> Vec<super::ConvexPiece> {
        let pieces: Vec<super::ConvexPiece> = self
            .collision_pieces
            .iter()
            .filter(|m| m.positions_m.len() >= 4)
            .map(|m| super::ConvexPiece {
                points_m: m.positions_m.clone(),
            })
            .collect();
        super::merge_convex_pieces(&pieces, merge)
    }
}
