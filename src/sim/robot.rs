//! The robot as a rapier multibody: bodies from links (fixed joints merged), joints with
//! limits and position drives, and the two-finger gripper.

use nalgebra::{Isometry3, Matrix3, Vector3};
use rapier3d::dynamics::{
    GenericJoint, JointAxesMask, JointAxis, MultibodyIndex, RigidBodyBuilder, RigidBodyHandle,
};
use rapier3d::geometry::{
    ColliderBuilder, Group, InteractionGroups, InteractionTestMode, SharedShape,
};
use rapier3d::math::Vector;
use rapier3d::parry::mass_properties::MassProperties;
use rapier3d::pipeline::PhysicsWorld;

use super::config::WorldConfig;
use super::convert::{to_mat, to_pose, to_vec, x_to_axis};
use super::error::SimError;
use super::spec::{ArticulationSpec, JointKind, ShapeSpec, bad, finite_iso};

/// One driven joint.
#[derive(Clone, Debug)]
pub(crate) struct Drive {
    pub name: String,
    pub kind: JointKind,
    /// The child body (the multibody link that owns the joint).
    pub body: RigidBodyHandle,
    /// Link id inside the multibody.
    pub link_id: usize,
    pub lower: f64,
    pub upper: f64,
    pub velocity_limit: f64,
    pub effort_limit: f64,
}

impl Drive {
    pub fn axis(&self) -> JointAxis {
        match self.kind {
            JointKind::Prismatic => JointAxis::LinX,
            _ => JointAxis::AngX,
        }
    }
    fn coord_index(&self) -> usize {
        match self.kind {
            JointKind::Prismatic => 0,
            _ => 3,
        }
    }
}

/// The built robot.
#[derive(Clone, Debug)]
pub(crate) struct Robot {
    pub name: String,
    pub multibody: MultibodyIndex,
    /// Per rigid body: handle and a name (its first link's name).
    pub bodies: Vec<(RigidBodyHandle, String)>,
    /// Per spec link: index into `bodies` and the link's pose in that body's frame.
    pub link_body: Vec<(usize, Isometry3<f64>)>,
    pub link_names: Vec<String>,
    /// Revolute/prismatic joints that are not fingers, in spec order.
    pub arm: Vec<Drive>,
    /// The two finger joints, in spec order (empty when there is no gripper).
    pub fingers: Vec<Drive>,
    pub flange_link: usize,
}

/// Rigid-body mass data accumulated in f64.
#[derive(Clone, Copy)]
struct MassAcc {
    mass: f64,
    first_moment: Vector3<f64>,
    /// Sum of inertias about the body origin.
    inertia_origin: Matrix3<f64>,
}

impl MassAcc {
    fn zero() -> Self {
        Self {
            mass: 0.0,
            first_moment: Vector3::zeros(),
            inertia_origin: Matrix3::zeros(),
        }
    }
    fn add(&mut self, mass: f64, com: Vector3<f64>, inertia_com: Matrix3<f64>) {
        self.mass += mass;
        self.first_moment += com * mass;
        self.inertia_origin += inertia_com + shift(mass, &com);
    }
    fn finish(&self) -> (f64, Vector3<f64>, Matrix3<f64>) {
        let com = if self.mass > 0.0 {
            self.first_moment / self.mass
        } else {
            Vector3::zeros()
        };
        (self.mass, com, self.inertia_origin - shift(self.mass, &com))
    }
}

/// Parallel-axis term `m (|d|² I - d dᵀ)`.
fn shift(mass: f64, d: &Vector3<f64>) -> Matrix3<f64> {
    (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mass
}

/// Shape of one collider in rapier terms (rapier's cylinder and capsule default to y; ours are z).
pub(crate) fn shared_shape(shape: &ShapeSpec) -> Option<(SharedShape, Isometry3<f64>)> {
    let y_to_z = Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
    let ok = |v: f64| v.is_finite() && v > 0.0;
    Some(match shape {
        ShapeSpec::Box { half_extents_m: h } => {
            if !(ok(h.x) && ok(h.y) && ok(h.z)) {
                return None;
            }
            (
                SharedShape::cuboid(h.x as f32, h.y as f32, h.z as f32),
                Isometry3::identity(),
            )
        }
        ShapeSpec::Cylinder {
            radius_m,
            half_height_m,
        } => {
            if !(ok(*radius_m) && ok(*half_height_m)) {
                return None;
            }
            (
                SharedShape::cylinder(*half_height_m as f32, *radius_m as f32),
                y_to_z,
            )
        }
        ShapeSpec::Sphere { radius_m } => {
            if !ok(*radius_m) {
                return None;
            }
            (SharedShape::ball(*radius_m as f32), Isometry3::identity())
        }
        ShapeSpec::Capsule {
            radius_m,
            half_height_m,
        } => {
            if !(ok(*radius_m) && half_height_m.is_finite() && *half_height_m >= 0.0) {
                return None;
            }
            (
                SharedShape::capsule_z(*half_height_m as f32, *radius_m as f32),
                Isometry3::identity(),
            )
        }
        ShapeSpec::ConvexPoints { points_m } => {
            if points_m.iter().flatten().any(|v| !v.is_finite()) {
                return None;
            }
            let pts: Vec<Vector> = points_m
                .iter()
                .map(|p| Vector::new(p[0] as f32, p[1] as f32, p[2] as f32))
                .collect();
            (SharedShape::convex_hull(&pts)?, Isometry3::identity())
        }
    })
}

/// One rigid body of the robot: links joined by fixed joints are merged into one.
struct BodyPlan {
    name: String,
    /// (parent body, body_from_joint in the parent body, joint index)
    joint: Option<(usize, Isometry3<f64>, usize)>,
    mass: MassAcc,
}

/// Builds the robot into `pw`; the base (link 0) is fixed at `world_from_base`.
pub(crate) fn build(
    pw: &mut PhysicsWorld,
    cfg: &WorldConfig,
    spec: &ArticulationSpec,
    world_from_base: &Isometry3<f64>,
    home_q: &[f64],
    combine: rapier3d::dynamics::CoefficientCombineRule,
) -> Result<Robot, SimError> {
    let parent_joint = spec.check(world_from_base)?;
    let (plans, link_body) = plan_bodies(spec, &parent_joint);
    // Fingers: movable joints whose child body carries a pad collider.
    let mut has_pad = vec![false; plans.len()];
    for (i, l) in spec.links.iter().enumerate() {
        if l.colliders.iter().any(|c| c.is_pad) {
            has_pad[link_body[i].0] = true;
        }
    }
    let bodies = insert_bodies(pw, spec, &plans, world_from_base)?;
    let groups = collision_groups(cfg, &plans);
    let ctx = ColliderContext {
        cfg,
        link_body: &link_body,
        bodies: &bodies,
        groups: groups.as_deref(),
        combine,
    };
    insert_colliders(pw, spec, &ctx)?;
    let (mut arm, mut fingers) = insert_joints(pw, cfg, spec, &plans, &bodies, &has_pad)?;
    if !(fingers.is_empty() || fingers.len() == 2) {
        return Err(SimError::NoGripper {
            articulation: spec.name.clone(),
            fingers: fingers.len(),
        });
    }
    if home_q.len() != arm.len() || home_q.iter().any(|q| !q.is_finite()) {
        return Err(bad(
            spec,
            "home_q".into(),
            format!("{home_q:?}"),
            &format!("{} finite joint positions", arm.len()),
        ));
    }
    let Some(flange_link) = spec.links.iter().position(|l| l.name == cfg.flange_link) else {
        return Err(SimError::UnknownLink {
            name: cfg.flange_link.clone(),
            articulation: spec.name.clone(),
        });
    };
    let multibody = the_multibody(pw, spec, &arm, &fingers, &bodies)?;
    // More than 31 bodies: no group bits left, so no self-collision at all.
    if (!cfg.self_collision || groups.is_none())
        && let Some(mb) = pw.multibody_joints.get_multibody_mut(multibody)
    {
        mb.set_self_contacts_enabled(false);
    }
    for d in arm.iter_mut().chain(fingers.iter_mut()) {
        d.link_id = pw
            .multibody_joints
            .rigid_body_link(d.body)
            .map(|l| l.id)
            .unwrap_or(0);
    }

    let robot = Robot {
        name: spec.name.clone(),
        multibody,
        bodies,
        link_body,
        link_names: spec.links.iter().map(|l| l.name.clone()).collect(),
        arm,
        fingers,
        flange_link,
    };
    // Start at home with the gripper fully open.
    let mut q0: Vec<f64> = home_q.to_vec();
    q0.extend(robot.fingers.iter().map(|f| f.upper));
    robot.set_positions(pw, &q0, cfg.joint_damping);
    Ok(robot)
}

/// The robot's bodies (fixed joints merge the child into the parent's body) with their
/// accumulated mass, and per link its body and pose in that body's frame.
fn plan_bodies(
    spec: &ArticulationSpec,
    parent_joint: &[Option<usize>],
) -> (Vec<BodyPlan>, Vec<(usize, Isometry3<f64>)>) {
    let n = spec.links.len();
    let mut link_body: Vec<(usize, Isometry3<f64>)> = vec![(0, Isometry3::identity()); n];
    let mut plans = vec![BodyPlan {
        name: spec.links[0].name.clone(),
        joint: None,
        mass: MassAcc::zero(),
    }];
    for i in 1..n {
        let j = parent_joint[i].unwrap_or(0);
        let joint = &spec.joints[j];
        let (pb, pb_from_parent) = link_body[joint.parent_link];
        let pb_from_joint = pb_from_parent * joint.parent_from_joint;
        if joint.kind == JointKind::Fixed {
            link_body[i] = (pb, pb_from_joint);
        } else {
            plans.push(BodyPlan {
                name: spec.links[i].name.clone(),
                joint: Some((pb, pb_from_joint, j)),
                mass: MassAcc::zero(),
            });
            link_body[i] = (plans.len() - 1, Isometry3::identity());
        }
    }
    for (i, l) in spec.links.iter().enumerate() {
        let (b, body_from_link) = link_body[i];
        let body_from_com = body_from_link * l.link_from_com;
        let r = body_from_com.rotation.to_rotation_matrix();
        let inertia = r.matrix() * l.inertia_kg_m2 * r.matrix().transpose();
        plans[b]
            .mass
            .add(l.mass_kg, body_from_com.translation.vector, inertia);
    }
    (plans, link_body)
}

/// Inserts the bodies: the base fixed, the others dynamic with their merged mass.
fn insert_bodies(
    pw: &mut PhysicsWorld,
    spec: &ArticulationSpec,
    plans: &[BodyPlan],
    world_from_base: &Isometry3<f64>,
) -> Result<Vec<(RigidBodyHandle, String)>, SimError> {
    let mut bodies = Vec::with_capacity(plans.len());
    for (b, plan) in plans.iter().enumerate() {
        let builder = if b == 0 {
            RigidBodyBuilder::fixed()
        } else {
            let (m, com, inertia) = plan.mass.finish();
            if m <= 0.0 {
                return Err(bad(
                    spec,
                    format!("links ({} and links fixed to it).mass_kg", plan.name),
                    m.to_string(),
                    "> 0 for a moving body",
                ));
            }
            RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .additional_mass_properties(MassProperties::with_inertia_matrix(
                    to_vec(&com),
                    m as f32,
                    to_mat(&inertia),
                ))
        };
        let h = pw
            .bodies
            .insert(builder.pose(to_pose(world_from_base)).build());
        bodies.push((h, plan.name.clone()));
    }
    Ok(bodies)
}

/// Self-collision filter: robot body b is in group bit b + 1 (bit 0 is the environment's
/// default group) and ignores the robot bodies within `self_collision_skip_hops` joints.
/// `None` with more than 31 bodies (no group bits left).
fn collision_groups(cfg: &WorldConfig, plans: &[BodyPlan]) -> Option<Vec<InteractionGroups>> {
    let parent: Vec<Option<usize>> = plans.iter().map(|p| p.joint.map(|j| j.0)).collect();
    let chain = |mut b: usize| {
        let mut up = vec![b];
        while let Some(p) = parent[b] {
            up.push(p);
            b = p;
        }
        up
    };
    let hops = |a: usize, b: usize| {
        let (ca, cb) = (chain(a), chain(b));
        let common = ca.iter().position(|x| cb.contains(x)).unwrap_or(ca.len());
        let lca = ca.get(common).copied().unwrap_or(0);
        common + cb.iter().position(|x| *x == lca).unwrap_or(cb.len())
    };
    (plans.len() <= 31).then(|| {
        (0..plans.len())
            .map(|a| {
                let mut filter = u32::MAX;
                for b in 0..plans.len() {
                    if !cfg.self_collision || hops(a, b) <= cfg.self_collision_skip_hops {
                        filter &= !(1u32 << (b + 1));
                    }
                }
                InteractionGroups::new(
                    Group::from_bits_truncate(1u32 << (a + 1)),
                    Group::from_bits_truncate(filter),
                    InteractionTestMode::And,
                )
            })
            .collect()
    })
}

/// What [`insert_colliders`] attaches the colliders to.
struct ColliderContext<'a> {
    cfg: &'a WorldConfig,
    link_body: &'a [(usize, Isometry3<f64>)],
    bodies: &'a [(RigidBodyHandle, String)],
    groups: Option<&'a [InteractionGroups]>,
    combine: rapier3d::dynamics::CoefficientCombineRule,
}

/// Inserts every link's colliders on its body, pads with the pad friction.
fn insert_colliders(
    pw: &mut PhysicsWorld,
    spec: &ArticulationSpec,
    ctx: &ColliderContext<'_>,
) -> Result<(), SimError> {
    for (i, l) in spec.links.iter().enumerate() {
        let (b, body_from_link) = ctx.link_body[i];
        for (c, col) in l.colliders.iter().enumerate() {
            let (shape, shape_from_rapier) = shared_shape(&col.shape).ok_or_else(|| {
                bad(
                    spec,
                    format!("links[{i}] ({}).colliders[{c}].shape", l.name),
                    format!("{:?}", col.shape),
                    "positive finite sizes (a hull of >= 4 non-coplanar points)",
                )
            })?;
            if !finite_iso(&col.link_from_shape) {
                return Err(bad(
                    spec,
                    format!("links[{i}] ({}).colliders[{c}].link_from_shape", l.name),
                    format!("{:?}", col.link_from_shape),
                    "finite",
                ));
            }
            let pose = body_from_link * col.link_from_shape * shape_from_rapier;
            let friction = if col.is_pad {
                ctx.cfg.pad_friction
            } else {
                ctx.cfg.robot_friction
            };
            let group = ctx.groups.map_or(InteractionGroups::default(), |g| g[b]);
            let collider = ColliderBuilder::new(shape)
                .collision_groups(group)
                .position(to_pose(&pose))
                .density(0.0)
                .friction(friction as f32)
                .friction_combine_rule(ctx.combine)
                .build();
            pw.colliders
                .insert_with_parent(collider, ctx.bodies[b].0, &mut pw.bodies);
        }
    }
    Ok(())
}

/// Inserts the movable joints with their limits and position drives; returns the arm's
/// drives and the fingers' (joints whose child body has a pad), each in spec order.
fn insert_joints(
    pw: &mut PhysicsWorld,
    cfg: &WorldConfig,
    spec: &ArticulationSpec,
    plans: &[BodyPlan],
    bodies: &[(RigidBodyHandle, String)],
    has_pad: &[bool],
) -> Result<(Vec<Drive>, Vec<Drive>), SimError> {
    let mut arm = Vec::new();
    let mut fingers = Vec::new();
    for (b, plan) in plans.iter().enumerate() {
        let Some((pb, pb_from_joint, j)) = plan.joint else {
            continue;
        };
        let joint = &spec.joints[j];
        let axis = joint.axis.normalize();
        let r = Isometry3::from_parts(Default::default(), x_to_axis(&axis));
        let (locked, jaxis) = match joint.kind {
            JointKind::Prismatic => (JointAxesMask::LOCKED_PRISMATIC_AXES, JointAxis::LinX),
            _ => (JointAxesMask::LOCKED_REVOLUTE_AXES, JointAxis::AngX),
        };
        let is_finger = has_pad[b];
        let mut g = GenericJoint::new(locked);
        g.set_local_frame1(to_pose(&(pb_from_joint * r)))
            .set_local_frame2(to_pose(&r))
            .set_limits(jaxis, [joint.lower as f32, joint.upper as f32])
            .set_contacts_enabled(false);
        let (k, d) = if is_finger {
            (cfg.finger_stiffness, cfg.finger_damping)
        } else {
            (cfg.arm_stiffness, cfg.arm_damping)
        };
        g.set_motor_position(jaxis, 0.0, k as f32, d as f32);
        g.set_motor_max_force(jaxis, joint.effort_limit as f32);
        pw.multibody_joints
            .insert(bodies[pb].0, bodies[b].0, g, true)
            .ok_or_else(|| {
                bad(
                    spec,
                    format!("joints[{j}] ({})", joint.name),
                    "rejected by rapier".into(),
                    "a tree",
                )
            })?;
        let drive = Drive {
            name: joint.name.clone(),
            kind: joint.kind,
            body: bodies[b].0,
            link_id: 0,
            lower: joint.lower,
            upper: joint.upper,
            velocity_limit: joint.velocity_limit,
            effort_limit: joint.effort_limit,
        };
        if is_finger {
            fingers.push(drive)
        } else {
            arm.push(drive)
        }
    }
    Ok((arm, fingers))
}

/// The multibody the joints were inserted into (an error when there is no movable joint).
fn the_multibody(
    pw: &PhysicsWorld,
    spec: &ArticulationSpec,
    arm: &[Drive],
    fingers: &[Drive],
    bodies: &[(RigidBodyHandle, String)],
) -> Result<MultibodyIndex, SimError> {
    if arm.is_empty() && fingers.is_empty() {
        return Err(bad(
            spec,
            "joints".into(),
            "no movable joint".into(),
            "at least one revolute or prismatic joint",
        ));
    }
    let h = arm
        .first()
        .or(fingers.first())
        .map(|d| d.body)
        .unwrap_or(bodies[0].0);
    pw.multibody_joints
        .rigid_body_link(h)
        .map(|l| l.multibody)
        .ok_or_else(|| bad(spec, "joints".into(), "no multibody".into(), "a multibody"))
}

impl Robot {
    /// All drives: arm then fingers.
    pub fn drives(&self) -> impl Iterator<Item = &Drive> {
        self.arm.iter().chain(self.fingers.iter())
    }

    /// Teleports every joint (arm then fingers) to `q` with zero velocity, and sets damping.
    pub fn set_positions(&self, pw: &mut PhysicsWorld, q: &[f64], damping: f64) {
        let Some(mb) = pw.multibody_joints.get_multibody_mut(self.multibody) else {
            return;
        };
        let ndofs = mb.ndofs();
        let mut disp = vec![0.0f32; ndofs];
        for (d, &qi) in self.drives().zip(q) {
            if let Some(link) = mb.link(d.link_id) {
                let cur = link.joint.coords()[d.coord_index()];
                disp[link.assembly_id()] = qi as f32 - cur;
            }
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.damping_mut().fill(damping as f32);
        mb.forward_kinematics(&pw.bodies, true);
        mb.update_rigid_bodies(&mut pw.bodies, true);
    }

    /// Joint positions (arm then fingers).
    pub fn positions(&self, pw: &PhysicsWorld) -> Vec<f64> {
        let mb = pw.multibody_joints.get_multibody(self.multibody);
        self.drives()
            .map(|d| {
                mb.and_then(|mb| mb.link(d.link_id))
                    .map(|l| l.joint.coords()[d.coord_index()] as f64)
                    .unwrap_or(f64::NAN)
            })
            .collect()
    }

    /// Joint velocities (arm then fingers).
    pub fn velocities(&self, pw: &PhysicsWorld) -> Vec<f64> {
        let mb = pw.multibody_joints.get_multibody(self.multibody);
        self.drives()
            .map(|d| {
                mb.and_then(|mb| mb.link(d.link_id).map(|l| mb.joint_velocity(l)[0] as f64))
                    .unwrap_or(f64::NAN)
            })
            .collect()
    }

    /// Sets every position drive (arm then fingers) from `targets`: (position, velocity,
    /// stiffness, damping, max force), in one pass over the multibody.
    pub fn set_drives(&self, pw: &mut PhysicsWorld, targets: &[DriveTarget]) {
        let Some(mb) = pw.multibody_joints.get_multibody_mut(self.multibody) else {
            return;
        };
        for (d, t) in self.drives().zip(targets) {
            let axis = d.axis();
            if let Some(link) = mb.link_mut(d.link_id) {
                link.joint.data.set_motor(
                    axis,
                    t.position as f32,
                    t.velocity as f32,
                    t.stiffness as f32,
                    t.damping as f32,
                );
                link.joint
                    .data
                    .set_motor_max_force(axis, t.max_force as f32);
            }
        }
    }
}

/// One drive command.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct DriveTarget {
    pub position: f64,
    pub velocity: f64,
    pub stiffness: f64,
    pub damping: f64,
    pub max_force: f64,
}
