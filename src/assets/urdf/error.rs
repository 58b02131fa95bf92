//! Why a URDF could not be loaded or used, with `file:line:column` where known.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Why a URDF could not be loaded or used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum UrdfError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", file.display())]
    Io {
        /// The URDF file.
        file: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The XML is malformed or does not have the URDF structure.
    #[error("{}: invalid URDF: {message}", at(file, *line, *column))]
    Xml {
        /// The URDF file.
        file: PathBuf,
        /// 1-based line, when the parser reported one.
        line: Option<usize>,
        /// Column, when the parser reported one.
        column: Option<usize>,
        /// The parser's message.
        message: String,
    },
    /// A mesh named by a link does not exist.
    #[error(
        "{}: link `{link}`: mesh file `{filename}` not found (tried {})",
        at(file, *line, None), list(tried)
    )]
    MissingMesh {
        /// The URDF file.
        file: PathBuf,
        /// Line of the link, when found.
        line: Option<usize>,
        /// The link whose visual or collision names the mesh.
        link: String,
        /// The file name as written in the URDF.
        filename: String,
        /// The resolved paths that were tried.
        tried: Vec<PathBuf>,
    },
    /// A `package://` URI names a package that no search directory holds.
    #[error(
        "unknown package `{package}` in `{uri}` (searched {}; add directories with \
         HANDME_PACKAGE_PATH or the scene's package path)",
        list(searched)
    )]
    UnknownPackage {
        /// The URI as written.
        uri: String,
        /// The package name.
        package: String,
        /// The search directories.
        searched: Vec<PathBuf>,
    },
    /// A resolved file name does not exist.
    #[error("`{uri}` not found (tried {})", list(tried))]
    FileNotFound {
        /// The URI or path as written.
        uri: String,
        /// The resolved paths that were tried.
        tried: Vec<PathBuf>,
    },
    /// Resolving a mesh's file name failed (for example an unknown package).
    #[error("{}: link `{link}`: {source}", at(file, *line, None))]
    MeshPath {
        /// The URDF file.
        file: PathBuf,
        /// Line of the link, when found.
        line: Option<usize>,
        /// The link whose visual or collision names the mesh.
        link: String,
        /// The resolution error.
        source: Box<UrdfError>,
    },
    /// The links and joints do not form one tree.
    #[error("{}: not a kinematic tree: {reason}", at(file, *line, None))]
    NotATree {
        /// The URDF file.
        file: PathBuf,
        /// Line of the offending element, when found.
        line: Option<usize>,
        /// What is wrong (unknown link, cycle, several roots, duplicate name...).
        reason: String,
    },
    /// A number is NaN or infinite, or out of its range (such as a negative mass).
    #[error("{}: {element}: {field} = {value} is invalid, expected {expected}", at(file, *line, None))]
    BadNumber {
        /// The URDF file.
        file: PathBuf,
        /// Line of the link or joint, when found.
        line: Option<usize>,
        /// The element, such as "joint `j1` origin".
        element: String,
        /// The attribute or component, such as "xyz[2]".
        field: String,
        /// The offending value.
        value: f64,
        /// What was expected.
        expected: &'static str,
    },
    /// A joint's lower position limit is above its upper limit.
    #[error("{}: joint `{joint}`: limit lower = {lower} is above upper = {upper}", at(file, *line, None))]
    BadLimit {
        /// The URDF file.
        file: PathBuf,
        /// Line of the joint, when found.
        line: Option<usize>,
        /// The joint.
        joint: String,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A joint type this project does not support (floating, planar, spherical).
    #[error(
        "{}: joint `{joint}`: type `{kind}` is not supported, expected fixed, revolute, \
         continuous or prismatic",
        at(file, *line, None)
    )]
    UnsupportedJoint {
        /// The URDF file.
        file: PathBuf,
        /// Line of the joint, when found.
        line: Option<usize>,
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// A `<mimic>` names a joint that does not exist, or mimic joints form a loop.
    #[error("{}: joint `{joint}`: mimic joint `{mimic}` {problem}", file.display())]
    BadMimic {
        /// The URDF file.
        file: PathBuf,
        /// The mimicking joint.
        joint: String,
        /// The mimicked joint.
        mimic: String,
        /// What is wrong.
        problem: &'static str,
    },
    /// A link name asked for does not exist in the model.
    #[error("robot `{robot}` has no link `{link}`")]
    UnknownLink {
        /// The robot's name.
        robot: String,
        /// The link asked for.
        link: String,
    },
    /// A joint name given (for example in joint positions) does not exist in the model.
    #[error("robot `{robot}` has no joint `{joint}`")]
    UnknownJoint {
        /// The robot's name.
        robot: String,
        /// The joint given.
        joint: String,
    },
    /// The tip link of a chain does not descend from its base link.
    #[error("robot `{robot}`: link `{tip}` does not descend from link `{base}`")]
    NotAChain {
        /// The robot's name.
        robot: String,
        /// The chain's base link.
        base: String,
        /// The chain's tip link.
        tip: String,
    },
    /// A chain passes through a mimic joint (chains treat every joint as independent).
    #[error("chain `{base}` -> `{tip}` passes through mimic joint `{joint}`, which is unsupported")]
    MimicInChain {
        /// The chain's base link.
        base: String,
        /// The chain's tip link.
        tip: String,
        /// The mimic joint.
        joint: String,
    },
    /// The number of joint positions differs from the chain's degrees of freedom.
    #[error("chain `{base}` -> `{tip}` has {expected} joints, got {got} joint positions")]
    DofMismatch {
        /// The chain's base link.
        base: String,
        /// The chain's tip link.
        tip: String,
        /// The chain's degrees of freedom.
        expected: usize,
        /// The number of positions given.
        got: usize,
    },
    /// A joint position is NaN or infinite.
    #[error("joint `{joint}`: position {value} is not finite")]
    NonFinitePosition {
        /// The joint.
        joint: String,
        /// The value given.
        value: f64,
    },
}

impl UrdfError {
    /// The URDF file, 1-based line and column the error points at, as far as known (for
    /// `handme validate`'s `errors[] {file,line,column,message}`).
    pub fn location(&self) -> (Option<&Path>, Option<usize>, Option<usize>) {
        match self {
            UrdfError::Io { file, .. } => (Some(file), None, None),
            UrdfError::Xml {
                file, line, column, ..
            } => (Some(file), *line, *column),
            UrdfError::MissingMesh { file, line, .. }
            | UrdfError::MeshPath { file, line, .. }
            | UrdfError::NotATree { file, line, .. }
            | UrdfError::BadNumber { file, line, .. }
            | UrdfError::BadLimit { file, line, .. }
            | UrdfError::UnsupportedJoint { file, line, .. } => (Some(file), *line, None),
            UrdfError::BadMimic { file, .. } => (Some(file), None, None),
            _ => (None, None, None),
        }
    }
}

/// `file:line:column` as far as known.
fn at(file: &Path, line: Option<usize>, column: Option<usize>) -> String {
    let mut s = file.display().to_string();
    if let Some(l) = line {
        let _ = write!(s, ":{l}");
        if let Some(c) = column {
            let _ = write!(s, ":{c}");
        }
    }
    s
}

/// Paths as a comma-separated list, or "nothing".
fn list(paths: &[PathBuf]) -> String {
    if paths.is_empty() {
        return "no directories".into();
    }
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}
