//! Conversions from the asset and scene types into the plain specs of the physics world:
//! URDF robots, object-library instances, real scans ([`crate::assets::ScanSource`]) and the scene's table.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};

use crate::assets::{
    self, Geometry, JointKind as UrdfJointKind, ObjectInstance, RobotModel, ScanObject,
};
use crate::scene;

use super::error::SimError;
use super::spec::{
    ArticulationSpec, ColliderSpec, JointKind, JointSpec, LinkSpec, ObjectSpec, ShapeSpec,
    TableSpec,
};

/// Position limit used for continuous (unlimited) joints (rad).
const CONTINUOUS_LIMIT_RAD: f64 = 1.0e4;

fn unsupported(model: &RobotModel, field: String, value: String, expected: &str) -> SimError {
    SimError::UnsupportedRobot {
        robot: model.name.clone(),
        field,
        value,
        expected: expected.to_string(),
    }
}

fn matrix3(m: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::new(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    )
}

/// The collision shapes of one URDF collision element (a mesh gives one convex piece per
/// closed shell of each of its meshes).
fn collider_shapes(
    model: &RobotModel,
    link: &str,
    index: usize,
    geometry: &Geometry,
) -> Result<Vec<ShapeSpec>, SimError> {
    Ok(match geometry {
        Geometry::Box { size_m } => vec![ShapeSpec::Box {
            half_extents_m: size_m / 2.0,
        }],
        Geometry::Cylinder { radius_m, length_m } => vec![ShapeSpec::Cylinder {
            radius_m: *radius_m,
            half_height_m: length_m / 2.0,
        }],
        Geometry::Capsule { radius_m, length_m } => vec![ShapeSpec::Capsule {
            radius_m: *radius_m,
            half_height_m: length_m / 2.0,
        }],
        Geometry::Sphere { radius_m } => vec![ShapeSpec::Sphere {
            radius_m: *radius_m,
        }],
        Geometry::Mesh { path, scale } => {
            let meshes = assets::load_mesh_file(path).map_err(|e| SimError::Asset {
                file: path.display().to_string(),
                message: e.to_string(),
            })?;
            let mut shapes = Vec::new();
            for mesh in &meshes {
                for shell in mesh.split_closed_shells() {
                    if shell.positions_m.len() < 4 {
                        continue;
                    }
                    let points_m = shell
                        .positions_m
                        .iter()
                        .map(|p| {
                            [
                                f64::from(p[0]) * scale.x,
                                f64::from(p[1]) * scale.y,
                                f64::from(p[2]) * scale.z,
                            ]
                        })
                        .collect();
                    shapes.push(ShapeSpec::ConvexPoints { points_m });
                }
            }
            if shapes.is_empty() {
                return Err(unsupported(
                    model,
                    format!("links `{link}`.collisions[{index}]"),
                    path.display().to_string(),
                    "a mesh with at least one closed shell of >= 4 vertices",
                ));
            }
            shapes
        }
    })
}

impl ArticulationSpec {
    /// The articulation of a loaded URDF robot.
    ///
    /// Links come in topological order from the root (breadth first, children in file
    /// order); inertials and joint limits are copied as the URDF gives them; collision
    /// boxes, cylinders (along z), spheres and capsules map directly, a collision mesh is
    /// loaded ([`assets::load_mesh_file`]) and each closed shell of it becomes one convex
    /// hull ([`crate::assets::Mesh::split_closed_shells`]: one piece for a closed mesh, one
    /// per hull for a V-HACD file). Collision elements named `pad` (the bundled robot's
    /// profile, [`assets::RobotProfile::default`]) are finger pads; see
    /// [`ArticulationSpec::from_robot_with_pads`].
    pub fn from_robot(model: &RobotModel) -> Result<ArticulationSpec, SimError> {
        Self::from_robot_with_pads(model, &assets::RobotProfile::default().pad_collision)
    }

    /// [`ArticulationSpec::from_robot`] with the collision elements named `pad_collision`
    /// (a robot profile's) as the finger pads.
    /// Continuous joints become revolute joints limited to ±1e4 rad.
    ///
    /// Errors: a movable joint without `<limit>`, or a mimic joint that is not one of the two
    /// gripper fingers following the other with multiplier 1 and offset 0 (the world drives
    /// the two pad fingers together itself), or a collision mesh that cannot be loaded.
    pub fn from_robot_with_pads(
        model: &RobotModel,
        pad_collision: &str,
    ) -> Result<ArticulationSpec, SimError> {
        let order = link_order(model)?;
        let index: BTreeMap<&str, usize> = order.iter().enumerate().map(|(i, n)| (*n, i)).collect();
        let links = link_specs(model, &order, pad_collision)?;
        let mut joints = Vec::with_capacity(order.len().saturating_sub(1));
        for name in order.iter().skip(1) {
            let Some(j) = model.parent_joint(name) else {
                continue;
            };
            joints.push(joint_spec(model, j, name, &index, pad_collision)?);
        }
        Ok(ArticulationSpec {
            name: model.name.clone(),
            links,
            joints,
        })
    }
}

/// The robot's link names in breadth-first order from the root (children in file order).
fn link_order(model: &RobotModel) -> Result<Vec<&str>, SimError> {
    let root = model.root_link().ok_or_else(|| {
        unsupported(
            model,
            "links".into(),
            "no root".into(),
            "one link that is no joint's child",
        )
    })?;
    let mut order: Vec<&str> = vec![root.name.as_str()];
    let mut k = 0;
    while k < order.len() {
        let name = order[k];
        for j in model.child_joints(name) {
            if !order.contains(&j.child.as_str()) {
                order.push(j.child.as_str());
            }
        }
        k += 1;
        if order.len() > model.links.len() {
            break;
        }
    }
    Ok(order)
}

/// The links named in `order`, with their inertials and colliders (those of collision
/// elements named `pad_collision` are finger pads).
fn link_specs(
    model: &RobotModel,
    order: &[&str],
    pad_collision: &str,
) -> Result<Vec<LinkSpec>, SimError> {
    let mut links = Vec::with_capacity(order.len());
    for name in order {
        let Some(link) = model.link(name) else {
            return Err(unsupported(
                model,
                format!("joints (child `{name}`)"),
                name.to_string(),
                "a link defined in the URDF",
            ));
        };
        let mut colliders = Vec::new();
        for (c, col) in link.collisions.iter().enumerate() {
            let is_pad = col.name.as_deref() == Some(pad_collision);
            for shape in collider_shapes(model, name, c, &col.geometry)? {
                colliders.push(ColliderSpec {
                    link_from_shape: col.link_from_shape,
                    shape,
                    is_pad,
                });
            }
        }
        links.push(LinkSpec {
            name: link.name.clone(),
            mass_kg: link.inertial.mass_kg,
            link_from_com: link.inertial.link_from_com,
            inertia_kg_m2: link.inertial.inertia_kg_m2,
            colliders,
        });
    }
    Ok(links)
}

/// The joint `j` whose child is link `name`, with its limits (a continuous joint's are
/// ±[`CONTINUOUS_LIMIT_RAD`]); a mimic joint must be one pad finger following the other
/// with multiplier 1 and offset 0.
fn joint_spec(
    model: &RobotModel,
    j: &assets::Joint,
    name: &str,
    index: &BTreeMap<&str, usize>,
    pad_collision: &str,
) -> Result<JointSpec, SimError> {
    let has_pad = |link: &str| {
        model.link(link).is_some_and(|l| {
            l.collisions
                .iter()
                .any(|c| c.name.as_deref() == Some(pad_collision))
        })
    };
    let field = |s: &str| format!("joints `{}`.{s}", j.name);
    if let Some(m) = &j.mimic {
        let leader_is_finger = model.joint(&m.joint).is_some_and(|l| has_pad(&l.child));
        if !(has_pad(&j.child) && leader_is_finger) {
            return Err(unsupported(
                model,
                field("mimic"),
                m.joint.clone(),
                "mimic only between the two gripper fingers (links with `pad` collisions)",
            ));
        }
        if m.multiplier != 1.0 || m.offset != 0.0 {
            return Err(unsupported(
                model,
                field("mimic"),
                format!("multiplier {} offset {}", m.multiplier, m.offset),
                "multiplier 1 and offset 0 (both fingers open by the same amount)",
            ));
        }
    }
    let kind = match j.kind {
        UrdfJointKind::Fixed => JointKind::Fixed,
        UrdfJointKind::Revolute | UrdfJointKind::Continuous => JointKind::Revolute,
        UrdfJointKind::Prismatic => JointKind::Prismatic,
    };
    let (lower, upper, velocity_limit, effort_limit) = match (j.kind, j.limit) {
        (UrdfJointKind::Fixed, _) => (0.0, 0.0, 1.0, 1.0),
        (UrdfJointKind::Continuous, Some(l)) => (
            -CONTINUOUS_LIMIT_RAD,
            CONTINUOUS_LIMIT_RAD,
            l.velocity,
            l.effort,
        ),
        (_, Some(l)) => (l.lower, l.upper, l.velocity, l.effort),
        (_, None) => {
            return Err(unsupported(
                model,
                field("limit"),
                "absent".into(),
                "a <limit> with velocity and effort (the drive caps)",
            ));
        }
    };
    Ok(JointSpec {
        name: j.name.clone(),
        parent_link: index.get(j.parent.as_str()).copied().unwrap_or(0),
        child_link: index.get(name).copied().unwrap_or(0),
        kind,
        parent_from_joint: j.parent_from_joint,
        axis: j.axis.into_inner(),
        lower,
        upper,
        velocity_limit,
        effort_limit,
    })
}

impl ObjectSpec {
    /// The object of a built object-library instance: its convex pieces, mass properties,
    /// friction and restitution. Named after its class (callers with several objects of one
    /// class rename them).
    pub fn from_instance(instance: &ObjectInstance) -> ObjectSpec {
        ObjectSpec {
            name: instance.class_id.clone(),
            class_id: instance.class_id.clone(),
            pieces: instance
                .collision
                .iter()
                .map(|p| p.points_m.clone())
                .collect(),
            mass_kg: instance.mass_kg,
            com_m: Vector3::from(instance.com_m),
            inertia_kg_m2: matrix3(&instance.inertia_kg_m2),
            friction: instance.friction,
            restitution: instance.restitution,
        }
    }

    /// The object of a real scan ([`crate::assets::ScanSource::load`]): its V-HACD collision pieces (scan frame), the mass
    /// from its URDF, and centre of mass and inertia of the pieces' hulls at uniform density.
    ///
    /// Errors: no collision pieces, no mass, or degenerate pieces.
    pub fn from_scan(
        object: &ScanObject,
        friction: f64,
        restitution: f64,
    ) -> Result<ObjectSpec, SimError> {
        let bad = |field: &str, value: String, expected: &str| SimError::InvalidObject {
            object: object.id.clone(),
            field: field.to_string(),
            value,
            expected: expected.to_string(),
        };
        let pieces = object.convex_pieces();
        if pieces.is_empty() {
            return Err(bad(
                "collision_pieces",
                format!("{} pieces", object.collision_pieces.len()),
                "a V-HACD decomposition (textured_vhacd.stl) with pieces of >= 4 vertices",
            ));
        }
        let mass_kg = object.mass_kg.ok_or_else(|| {
            bad(
                "mass_kg",
                "none".into(),
                "a mass from the object's model.urdf",
            )
        })?;
        let props =
            assets::compound_mass_properties(&pieces, Some(mass_kg), 1.0).ok_or_else(|| {
                bad(
                    "collision_pieces",
                    "degenerate hulls".into(),
                    "pieces with volume",
                )
            })?;
        Ok(ObjectSpec {
            name: object.id.clone(),
            class_id: object.name.clone(),
            pieces: pieces.into_iter().map(|p| p.points_m).collect(),
            mass_kg: props.mass_kg,
            com_m: Vector3::from(props.com_m),
            inertia_kg_m2: matrix3(&props.inertia_kg_m2),
            friction,
            restitution,
        })
    }
}

impl TableSpec {
    /// The table of a scene.
    pub fn from_scene(table: &scene::Table) -> TableSpec {
        TableSpec {
            center_xy_m: table.center_xy_m,
            size_xy_m: table.size_xy_m,
            top_height_m: table.top_height_m,
            thickness_m: table.thickness_m,
            friction: table.friction,
        }
    }
}
