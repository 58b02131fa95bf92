//! Plain input types for the physics world: the robot, objects and table as data.
//!
//! These are deliberately independent of the URDF loader and the object library; the
//! conversions from those live beside them (`ArticulationSpec::from_robot`,
//! `ObjectSpec::from_instance`, `ObjectSpec::from_scan`, `TableSpec::from_scene`).

use nalgebra::{Isometry3, Matrix3, Vector3};

use super::error::SimError;

/// A collision shape in its own frame.
#[derive(Clone, Debug, PartialEq)]
pub enum ShapeSpec {
    /// A box centred on the frame origin.
    Box {
        /// Half side lengths along x, y, z (m).
        half_extents_m: Vector3<f64>,
    },
    /// A cylinder centred on the frame origin, its axis along z.
    Cylinder {
        /// Radius (m).
        radius_m: f64,
        /// Half of the length along z (m).
        half_height_m: f64,
    },
    /// A sphere centred on the frame origin.
    Sphere {
        /// Radius (m).
        radius_m: f64,
    },
    /// A capsule centred on the frame origin, its axis along z.
    Capsule {
        /// Radius (m).
        radius_m: f64,
        /// Half of the length of the inner segment along z (m), caps excluded.
        half_height_m: f64,
    },
    /// The convex hull of a point set (for example a convex piece of a mesh).
    ConvexPoints {
        /// The points (m), at least four not coplanar.
        points_m: Vec<[f64; 3]>,
    },
}

/// One collider of a link.
#[derive(Clone, Debug, PartialEq)]
pub struct ColliderSpec {
    /// Pose of the shape frame in the link frame.
    pub link_from_shape: Isometry3<f64>,
    /// The shape.
    pub shape: ShapeSpec,
    /// Is this a finger pad? Pads get [`crate::sim::WorldConfig::pad_friction`], and a movable
    /// joint whose child link has a pad is a gripper finger.
    pub is_pad: bool,
}

/// One link (rigid part) of an articulation.
#[derive(Clone, Debug, PartialEq)]
pub struct LinkSpec {
    /// Link name (unique within the articulation).
    pub name: String,
    /// Mass (kg); may be zero for a link rigidly fixed to a massive one.
    pub mass_kg: f64,
    /// Pose of the centre of mass (and of the inertia axes) in the link frame.
    pub link_from_com: Isometry3<f64>,
    /// Inertia tensor about the centre of mass, in the axes of `link_from_com` (kg m²).
    pub inertia_kg_m2: Matrix3<f64>,
    /// Collision shapes.
    pub colliders: Vec<ColliderSpec>,
}

/// The kind of a joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// No motion: the child is welded to the parent (merged into the parent's rigid body).
    Fixed,
    /// Rotation about `axis`.
    Revolute,
    /// Translation along `axis`.
    Prismatic,
}

/// One joint, URDF-style: the child link frame coincides with the joint frame at q = 0.
#[derive(Clone, Debug, PartialEq)]
pub struct JointSpec {
    /// Joint name.
    pub name: String,
    /// Index of the parent link in [`ArticulationSpec::links`].
    pub parent_link: usize,
    /// Index of the child link in [`ArticulationSpec::links`] (greater than `parent_link`).
    pub child_link: usize,
    /// Joint kind.
    pub kind: JointKind,
    /// Pose of the joint frame in the parent link frame.
    pub parent_from_joint: Isometry3<f64>,
    /// Motion axis in the joint frame (need not be unit length; ignored for fixed joints).
    pub axis: Vector3<f64>,
    /// Lower position limit (rad or m).
    pub lower: f64,
    /// Upper position limit (rad or m).
    pub upper: f64,
    /// Velocity limit (rad/s or m/s).
    pub velocity_limit: f64,
    /// Effort limit (N m or N): the cap on the drive's force.
    pub effort_limit: f64,
}

/// A robot as a tree of links; link 0 is the base, fixed to the world.
#[derive(Clone, Debug, PartialEq)]
pub struct ArticulationSpec {
    /// Robot name.
    pub name: String,
    /// Links in topological order (every joint's parent comes before its child).
    pub links: Vec<LinkSpec>,
    /// Joints; each link but the base is the child of exactly one joint.
    pub joints: Vec<JointSpec>,
}

/// A free object on the table.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectSpec {
    /// Instance name (used in errors and reports).
    pub name: String,
    /// Object class id.
    pub class_id: String,
    /// Convex collision pieces, each a point set in the object frame (m).
    pub pieces: Vec<Vec<[f32; 3]>>,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Centre of mass in the object frame (m).
    pub com_m: Vector3<f64>,
    /// Inertia tensor about the centre of mass, in object-frame axes (kg m²).
    pub inertia_kg_m2: Matrix3<f64>,
    /// Friction coefficient.
    pub friction: f64,
    /// Restitution coefficient.
    pub restitution: f64,
}

/// The table: a fixed box whose top face is at `top_height_m`.
#[derive(Clone, Debug, PartialEq)]
pub struct TableSpec {
    /// Centre of the top face in world x, y (m).
    pub center_xy_m: [f64; 2],
    /// Size of the top along x, y (m).
    pub size_xy_m: [f64; 2],
    /// Height of the top face above the floor (m).
    pub top_height_m: f64,
    /// Thickness of the table top slab (m).
    pub thickness_m: f64,
    /// Friction coefficient of the top.
    pub friction: f64,
}

/// An [`ArticulationSpec`] field that the world cannot be built from.
pub(super) fn bad(
    spec: &ArticulationSpec,
    field: String,
    value: String,
    expected: &str,
) -> SimError {
    SimError::InvalidArticulation {
        articulation: spec.name.clone(),
        field,
        value,
        expected: expected.to_string(),
    }
}

/// Whether every component of `iso` is finite.
pub(super) fn finite_iso(iso: &Isometry3<f64>) -> bool {
    iso.translation.vector.iter().all(|v| v.is_finite())
        && iso.rotation.coords.iter().all(|v| v.is_finite())
}

impl ArticulationSpec {
    /// Checks that the world can be built from the spec with its base at `world_from_base`
    /// (links in topological order, every link but the base a joint's child, finite poses,
    /// limits and inertias), and returns the index of each link's parent joint (`None` for
    /// the base).
    pub(super) fn check(
        &self,
        world_from_base: &Isometry3<f64>,
    ) -> Result<Vec<Option<usize>>, SimError> {
        let n = self.links.len();
        if n == 0 {
            return Err(bad(
                self,
                "links".into(),
                "[]".into(),
                "at least one link (the base)",
            ));
        }
        if !finite_iso(world_from_base) {
            return Err(bad(
                self,
                "base_pose".into(),
                format!("{world_from_base:?}"),
                "finite",
            ));
        }
        let mut parent_joint: Vec<Option<usize>> = vec![None; n];
        for (j, joint) in self.joints.iter().enumerate() {
            self.check_joint(j, joint, &mut parent_joint)?;
        }
        for (i, pj) in parent_joint.iter().enumerate().skip(1) {
            if pj.is_none() {
                return Err(bad(
                    self,
                    format!("links[{i}] ({})", self.links[i].name),
                    "no parent joint".into(),
                    "every link but the base to be a joint's child",
                ));
            }
        }
        self.check_links()?;
        Ok(parent_joint)
    }

    /// Checks joint `j` and records it as the parent joint of its child link.
    fn check_joint(
        &self,
        j: usize,
        joint: &JointSpec,
        parent_joint: &mut [Option<usize>],
    ) -> Result<(), SimError> {
        let n = self.links.len();
        let f = |s: &str| format!("joints[{j}] ({}).{s}", joint.name);
        if joint.child_link >= n || joint.child_link == 0 {
            return Err(bad(
                self,
                f("child_link"),
                joint.child_link.to_string(),
                "1..links.len()",
            ));
        }
        if joint.parent_link >= joint.child_link {
            return Err(bad(
                self,
                f("parent_link"),
                joint.parent_link.to_string(),
                "an index below child_link (links in topological order)",
            ));
        }
        if parent_joint[joint.child_link].replace(j).is_some() {
            return Err(bad(
                self,
                f("child_link"),
                joint.child_link.to_string(),
                "a link that is the child of no other joint",
            ));
        }
        if !finite_iso(&joint.parent_from_joint) {
            return Err(bad(
                self,
                f("parent_from_joint"),
                format!("{:?}", joint.parent_from_joint),
                "finite",
            ));
        }
        if joint.kind == JointKind::Fixed {
            return Ok(());
        }
        if !(joint.axis.iter().all(|v| v.is_finite()) && joint.axis.norm() > 1e-9) {
            return Err(bad(
                self,
                f("axis"),
                format!("{:?}", joint.axis),
                "a finite non-zero vector",
            ));
        }
        if !(joint.lower.is_finite() && joint.upper.is_finite() && joint.lower <= joint.upper) {
            return Err(bad(
                self,
                f("lower/upper"),
                format!("[{}, {}]", joint.lower, joint.upper),
                "finite limits with lower <= upper",
            ));
        }
        for (field, v) in [
            ("effort_limit", joint.effort_limit),
            ("velocity_limit", joint.velocity_limit),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(self, f(field), v.to_string(), "> 0"));
            }
        }
        Ok(())
    }

    /// Checks every link's mass and inertia.
    fn check_links(&self) -> Result<(), SimError> {
        for (i, l) in self.links.iter().enumerate() {
            if !(l.mass_kg.is_finite() && l.mass_kg >= 0.0) {
                return Err(bad(
                    self,
                    format!("links[{i}] ({}).mass_kg", l.name),
                    l.mass_kg.to_string(),
                    "finite and >= 0",
                ));
            }
            if !finite_iso(&l.link_from_com) || l.inertia_kg_m2.iter().any(|v| !v.is_finite()) {
                return Err(bad(
                    self,
                    format!("links[{i}] ({}).inertia", l.name),
                    format!("{:?}", l.inertia_kg_m2),
                    "finite",
                ));
            }
        }
        Ok(())
    }
}
