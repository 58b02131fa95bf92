//! URDF robots as plain data: [`load_robot`] parses a file with urdf-rs, resolves mesh paths
//! and named materials, checks numbers and the kinematic tree, and returns a [`RobotModel`]
//! in nalgebra `f64` types (metres, kilograms, radians).
//!
//! urdf-rs keeps only `<link>`, `<joint>` and `<material>` at robot level, so extension tags
//! such as Drake's `<frame>`, `<drake:...>` attributes, `<gazebo>` and `<transmission>` are
//! ignored, as are unknown link children like `<self_collision_checking>`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

use super::package::PackagePath;

mod convert;
mod error;

use convert::{Ctx, check_mimics, check_tree, convert_joint, convert_link, rgba, xml_error};
pub use error::UrdfError;

/// Mass properties of a link.
#[derive(Clone, Debug, PartialEq)]
pub struct Inertial {
    /// Mass in kilograms (0 for massless frames such as `base`).
    pub mass_kg: f64,
    /// Pose of the centre-of-mass frame in the link frame.
    pub link_from_com: Isometry3<f64>,
    /// Inertia tensor about the centre of mass, in the centre-of-mass frame (kg m²).
    pub inertia_kg_m2: Matrix3<f64>,
}

/// The primitive or mesh geometry of a visual or collision element.
#[derive(Clone, Debug, PartialEq)]
pub enum Geometry {
    /// A box centred on its frame.
    Box {
        /// Full edge lengths along x, y, z.
        size_m: Vector3<f64>,
    },
    /// A cylinder along z centred on its frame.
    Cylinder {
        /// Radius.
        radius_m: f64,
        /// Full length along z.
        length_m: f64,
    },
    /// A capsule along z centred on its frame (URDF 1.2 / Drake extension).
    Capsule {
        /// Radius.
        radius_m: f64,
        /// Length of the cylindrical part along z.
        length_m: f64,
    },
    /// A sphere centred on its frame.
    Sphere {
        /// Radius.
        radius_m: f64,
    },
    /// A mesh file.
    Mesh {
        /// The resolved path (checked to exist when loaded).
        path: PathBuf,
        /// Scale along x, y, z.
        scale: Vector3<f64>,
    },
}

/// One visual or collision element of a link.
#[derive(Clone, Debug, PartialEq)]
pub struct Shape {
    /// The element's `name` attribute (finger pads are `<collision name="pad">`).
    pub name: Option<String>,
    /// Pose of the geometry in the link frame.
    pub link_from_shape: Isometry3<f64>,
    /// The geometry.
    pub geometry: Geometry,
    /// Linear RGBA colour (visuals with a material colour; named materials resolved).
    pub color_rgba: Option<[f32; 4]>,
}

/// A rigid body of the robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Unique link name.
    pub name: String,
    /// Mass properties.
    pub inertial: Inertial,
    /// What is drawn.
    pub visuals: Vec<Shape>,
    /// What collides.
    pub collisions: Vec<Shape>,
}

/// The supported joint types.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rigid connection.
    Fixed,
    /// Rotation about the axis within limits.
    Revolute,
    /// Unlimited rotation about the axis.
    Continuous,
    /// Translation along the axis.
    Prismatic,
}

/// Position, velocity and effort limits of a joint (rad or m; rad/s or m/s; N m or N).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimit {
    /// Lowest position (may be `-inf` for continuous joints).
    pub lower: f64,
    /// Highest position (may be `inf` for continuous joints).
    pub upper: f64,
    /// Maximum speed.
    pub velocity: f64,
    /// Maximum torque or force.
    pub effort: f64,
}

/// `position = multiplier * position(joint) + offset`.
#[derive(Clone, Debug, PartialEq)]
pub struct Mimic {
    /// The joint that is followed.
    pub joint: String,
    /// Gain (1 when omitted).
    pub multiplier: f64,
    /// Offset in rad or m (0 when omitted).
    pub offset: f64,
}

/// A joint between two links.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Unique joint name.
    pub name: String,
    /// The type.
    pub kind: JointKind,
    /// Parent link name.
    pub parent: String,
    /// Child link name (its frame is the joint frame moved by the joint position).
    pub child: String,
    /// Pose of the joint frame in the parent link frame (the URDF `<origin>`).
    pub parent_from_joint: Isometry3<f64>,
    /// Unit axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Limits, when the URDF gives a `<limit>` element (never for fixed joints).
    pub limit: Option<JointLimit>,
    /// Mimic relation, when the joint follows another.
    pub mimic: Option<Mimic>,
}

impl Joint {
    /// Pose of the child link in the joint frame at position `q` (rad or m).
    pub fn joint_from_child(&self, q: f64) -> Isometry3<f64> {
        match self.kind {
            JointKind::Fixed => Isometry3::identity(),
            JointKind::Revolute | JointKind::Continuous => Isometry3::from_parts(
                Translation3::identity(),
                UnitQuaternion::from_axis_angle(&self.axis, q),
            ),
            JointKind::Prismatic => Isometry3::from_parts(
                Translation3::from(self.axis.into_inner() * q),
                UnitQuaternion::identity(),
            ),
        }
    }

    /// Pose of the child link in the parent link frame at position `q`.
    pub fn parent_from_child(&self, q: f64) -> Isometry3<f64> {
        self.parent_from_joint * self.joint_from_child(q)
    }
}

/// A robot loaded from a URDF file.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotModel {
    /// The `<robot name>`.
    pub name: String,
    /// The file it was loaded from.
    pub source: PathBuf,
    /// Links in file order.
    pub links: Vec<Link>,
    /// Joints in file order.
    pub joints: Vec<Joint>,
}

impl RobotModel {
    /// The link called `name`.
    pub fn link(&self, name: &str) -> Option<&Link> {
        self.links.iter().find(|l| l.name == name)
    }

    /// The joint called `name`.
    pub fn joint(&self, name: &str) -> Option<&Joint> {
        self.joints.iter().find(|j| j.name == name)
    }

    /// The link that is no joint's child (a loaded model has exactly one).
    pub fn root_link(&self) -> Option<&Link> {
        self.links
            .iter()
            .find(|l| !self.joints.iter().any(|j| j.child == l.name))
    }

    /// Every non-fixed joint (mimic joints included), in file order.
    pub fn movable_joints(&self) -> Vec<&Joint> {
        self.joints
            .iter()
            .filter(|j| j.kind != JointKind::Fixed)
            .collect()
    }

    /// The joint whose child is `link` (none for the root).
    pub fn parent_joint(&self, link: &str) -> Option<&Joint> {
        self.joints.iter().find(|j| j.child == link)
    }

    /// The joints whose parent is `link`, in file order.
    pub fn child_joints(&self, link: &str) -> Vec<&Joint> {
        self.joints.iter().filter(|j| j.parent == link).collect()
    }

    /// The sum of all link masses (kg).
    pub fn total_mass_kg(&self) -> f64 {
        self.links.iter().map(|l| l.inertial.mass_kg).sum()
    }
}

/// Loads the URDF at `path`, resolving `package://` URIs with `packages` and relative mesh
/// names against the URDF's folder.
pub fn load_robot(path: &Path, packages: &PackagePath) -> Result<RobotModel, UrdfError> {
    let text = std::fs::read_to_string(path).map_err(|source| UrdfError::Io {
        file: path.to_path_buf(),
        source,
    })?;
    let base_dir = path.parent().unwrap_or(Path::new("."));
    parse_robot(&text, path, base_dir, packages)
}

/// Parses URDF text as if it came from `file` (used in messages), resolving relative mesh
/// names against `base_dir`.
pub fn parse_robot(
    text: &str,
    file: &Path,
    base_dir: &Path,
    packages: &PackagePath,
) -> Result<RobotModel, UrdfError> {
    let robot =
        urdf_rs::read_from_string(text).map_err(|e| xml_error(file, text, &e.to_string()))?;
    let cx = Ctx { file, text };

    let materials: BTreeMap<&str, [f32; 4]> = robot
        .materials
        .iter()
        .filter_map(|m| m.color.as_ref().map(|c| (m.name.as_str(), rgba(&c.rgba))))
        .collect();

    let mut links = Vec::with_capacity(robot.links.len());
    for l in &robot.links {
        links.push(convert_link(&cx, l, &materials, base_dir, packages)?);
    }
    let mut joints = Vec::with_capacity(robot.joints.len());
    for j in &robot.joints {
        joints.push(convert_joint(&cx, j)?);
    }
    let model = RobotModel {
        name: robot.name.clone(),
        source: file.to_path_buf(),
        links,
        joints,
    };
    check_tree(&cx, &model)?;
    check_mimics(&cx, &model)?;
    Ok(model)
}
