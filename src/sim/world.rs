//! The world: floor, table, robot multibody, free objects; drives, stepping, faults, contacts.

use std::collections::{BTreeMap, HashMap};

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use rapier3d::dynamics::{CoefficientCombineRule, RigidBodyBuilder, RigidBodyHandle};
use rapier3d::geometry::{ColliderBuilder, ColliderHandle, SharedShape};
use rapier3d::math::Vector;
use rapier3d::parry::mass_properties::MassProperties;
use rapier3d::pipeline::PhysicsWorld;

use crate::assets::RobotProfile;

use super::config::{FrictionCombine, WorldConfig};
use super::convert::{to_iso, to_mat, to_na, to_pose, to_vec};
use super::error::SimError;
use super::robot::{self, DriveTarget, Robot};
use super::spec::{ArticulationSpec, ObjectSpec, TableSpec};
use super::validate::{validate_config, validate_object, validate_table};

/// What a body in the world is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum BodyRef {
    /// The floor (z = 0).
    Floor,
    /// The table.
    Table,
    /// A robot body that is not a finger, named by its first link's index in the spec
    /// (links fixed to it are merged into it).
    Link(usize),
    /// Gripper finger 0 or 1 (in the order of the finger joints in the spec).
    Finger(usize),
    /// Object `i` (as returned by [`World::add_object`]).
    Object(usize),
}

/// Aggregated contact between two bodies during the last step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// One body (`a < b`).
    pub a: BodyRef,
    /// The other body.
    pub b: BodyRef,
    /// Sum of the normal contact forces over all contact points (N), from the last step's
    /// impulses divided by `dt_s`.
    pub normal_force_n: f64,
    /// Deepest penetration among the contact points (m; 0 when only touching).
    pub max_penetration_m: f64,
}

/// Linear and angular velocity of a body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Velocity {
    /// Linear velocity of the centre of mass, world frame (m/s).
    pub linear_m_s: Vector3<f64>,
    /// Angular velocity, world frame (rad/s).
    pub angular_rad_s: Vector3<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum GripperCommand {
    Open { width_m: f64 },
    Close { force_cap_n: f64 },
}

#[derive(Clone, Debug)]
pub(super) struct ObjectEntry {
    pub spec: ObjectSpec,
    pub body: RigidBodyHandle,
    pub colliders: Vec<ColliderHandle>,
}

/// The simulated scene. Poses are `world_from_x` isometries, z up, SI units.
pub struct World {
    pub(super) config: WorldConfig,
    pub(super) pw: PhysicsWorld,
    pub(super) table: TableSpec,
    pub(super) robot: Robot,
    /// The robot's profile ([`World::robot_profile`]).
    pub(super) profile: RobotProfile,
    pub(super) objects: Vec<ObjectEntry>,
    body_refs: HashMap<RigidBodyHandle, BodyRef>,
    cmd_q: Vec<f64>,
    cmd_qd: Option<Vec<f64>>,
    setpoint: Vec<f64>,
    /// Integrated tracking error of each arm drive (rad s).
    integral: Vec<f64>,
    /// Scratch for the drive commands of one step.
    targets: Vec<DriveTarget>,
    gripper: GripperCommand,
    steps: u64,
    failed: Option<SimError>,
    combine: CoefficientCombineRule,
}

fn command(command: &str, field: &str, value: impl std::fmt::Debug, expected: &str) -> SimError {
    SimError::InvalidCommand {
        command: command.to_string(),
        field: field.to_string(),
        value: format!("{value:?}"),
        expected: expected.to_string(),
    }
}

impl World {
    /// Builds the world: floor at z = 0, the table, and the robot with its base fixed at
    /// `world_from_base`, its arm joints at `home_q` (every revolute/prismatic joint that is
    /// not a finger, in spec order) and its gripper fully open.
    pub fn new(
        config: WorldConfig,
        table: &TableSpec,
        robot: &ArticulationSpec,
        world_from_base: Isometry3<f64>,
        home_q: &[f64],
    ) -> Result<Self, SimError> {
        validate_config(&config)?;
        validate_table(table)?;
        let mut pw = PhysicsWorld::new();
        let g = config.gravity_m_s2;
        pw.gravity = Vector::new(g[0] as f32, g[1] as f32, g[2] as f32);
        let p = &mut pw.integration_parameters;
        p.dt = config.dt_s as f32;
        p.num_solver_iterations = config.substeps;
        p.num_internal_pgs_iterations = config.pgs_iterations;
        p.max_ccd_substeps = usize::from(config.ccd);
        p.contact_recycling = config.contact_recycling;
        p.contact_softness.natural_frequency = config.contact_frequency_hz as f32;
        p.contact_softness.damping_ratio = config.contact_damping_ratio as f32;
        let combine = match config.friction_combine {
            FrictionCombine::Min => CoefficientCombineRule::Min,
            FrictionCombine::Multiply => CoefficientCombineRule::Multiply,
            FrictionCombine::GeometricMean => CoefficientCombineRule::GeometricMean,
            FrictionCombine::Average => CoefficientCombineRule::Average,
        };

        // Floor: a thick slab whose top is z = 0.
        let floor_body = pw
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.5)));
        let floor = ColliderBuilder::cuboid(50.0, 50.0, 0.5)
            .friction(config.floor_friction as f32)
            .friction_combine_rule(combine)
            .build();
        pw.colliders
            .insert_with_parent(floor, floor_body, &mut pw.bodies);
        // Table top slab.
        let table_body = pw
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(Vector::new(
                table.center_xy_m[0] as f32,
                table.center_xy_m[1] as f32,
                (table.top_height_m - table.thickness_m / 2.0) as f32,
            )));
        let top = ColliderBuilder::cuboid(
            (table.size_xy_m[0] / 2.0) as f32,
            (table.size_xy_m[1] / 2.0) as f32,
            (table.thickness_m / 2.0) as f32,
        )
        .friction(table.friction as f32)
        .friction_combine_rule(combine)
        .build();
        pw.colliders
            .insert_with_parent(top, table_body, &mut pw.bodies);

        let built = robot::build(&mut pw, &config, robot, &world_from_base, home_q, combine)?;
        let mut body_refs = HashMap::new();
        body_refs.insert(floor_body, BodyRef::Floor);
        body_refs.insert(table_body, BodyRef::Table);
        for (b, (h, _)) in built.bodies.iter().enumerate() {
            let first_link = built
                .link_body
                .iter()
                .position(|(lb, _)| *lb == b)
                .unwrap_or(0);
            let r = match built.fingers.iter().position(|f| f.body == *h) {
                Some(f) => BodyRef::Finger(f),
                None => BodyRef::Link(first_link),
            };
            body_refs.insert(*h, r);
        }
        let max_width = built.fingers.iter().map(|f| f.upper).sum::<f64>();
        Ok(Self {
            cmd_q: home_q.to_vec(),
            cmd_qd: None,
            setpoint: home_q.to_vec(),
            integral: vec![0.0; home_q.len()],
            targets: Vec::new(),
            gripper: GripperCommand::Open { width_m: max_width },
            config,
            pw,
            table: table.clone(),
            robot: built,
            profile: RobotProfile::default(),
            objects: Vec::new(),
            body_refs,
            steps: 0,
            failed: None,
            combine,
        })
    }

    /// The settings.
    pub fn config(&self) -> &WorldConfig {
        &self.config
    }

    /// The robot's profile: its flange and TCP links, pads and gripper geometry. That of the
    /// scene's robot for [`World::from_scene`] (`NAME.profile.toml` beside its URDF); the
    /// bundled robot's ([`RobotProfile::default`]) for a world built with [`World::new`].
    pub fn robot_profile(&self) -> &RobotProfile {
        &self.profile
    }

    /// The table.
    pub fn table(&self) -> &TableSpec {
        &self.table
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Simulated time so far (s).
    pub fn time_s(&self) -> f64 {
        self.steps as f64 * self.config.dt_s
    }

    /// Number of arm joints (the length of `set_joint_targets`' `q`).
    pub fn num_arm_joints(&self) -> usize {
        self.robot.arm.len()
    }

    /// Names of the arm joints, in order.
    pub fn arm_joint_names(&self) -> Vec<String> {
        self.robot.arm.iter().map(|d| d.name.clone()).collect()
    }

    /// Commands the arm: position drives towards `q` (clamped to the joint limits). With
    /// `qd`, the drives track (`q`, `qd`) directly (a trajectory sampled every step);
    /// without, the drive set-point moves towards `q` at each joint's velocity limit.
    /// Drive force is capped by each joint's effort limit.
    pub fn set_joint_targets(&mut self, q: &[f64], qd: Option<&[f64]>) -> Result<(), SimError> {
        let n = self.robot.arm.len();
        if q.len() != n || q.iter().any(|v| !v.is_finite()) {
            return Err(command(
                "set_joint_targets",
                "q",
                q,
                &format!("{n} finite joint positions"),
            ));
        }
        if let Some(qd) = qd
            && (qd.len() != n || qd.iter().any(|v| !v.is_finite()))
        {
            return Err(command(
                "set_joint_targets",
                "qd",
                qd,
                &format!("{n} finite joint velocities"),
            ));
        }
        self.cmd_q = q
            .iter()
            .zip(&self.robot.arm)
            .map(|(v, d)| v.clamp(d.lower, d.upper))
            .collect();
        self.cmd_qd = qd.map(|v| v.to_vec());
        if self.cmd_qd.is_some() {
            self.setpoint.clone_from(&self.cmd_q);
        }
        Ok(())
    }

    fn require_gripper(&self) -> Result<(), SimError> {
        if self.robot.fingers.len() == 2 {
            Ok(())
        } else {
            Err(SimError::NoGripper {
                articulation: self.robot.name.clone(),
                fingers: self.robot.fingers.len(),
            })
        }
    }

    /// Opens (or closes) the gripper to `width_m` between the pads (each finger moves half),
    /// with the fingers' full effort. Clamped to the finger range.
    pub fn open(&mut self, width_m: f64) -> Result<(), SimError> {
        self.require_gripper()?;
        if !(width_m.is_finite() && width_m >= 0.0) {
            return Err(command("open", "width_m", width_m, ">= 0"));
        }
        self.gripper = GripperCommand::Open { width_m };
        Ok(())
    }

    /// Closes the gripper: both fingers are driven towards width 0 with their force capped at
    /// `force_cap_n` (and at their effort limit), so an object between them is squeezed with
    /// that force and held by friction only.
    pub fn close(&mut self, force_cap_n: f64) -> Result<(), SimError> {
        self.require_gripper()?;
        if !(force_cap_n.is_finite() && force_cap_n > 0.0) {
            return Err(command("close", "force_cap_n", force_cap_n, "> 0"));
        }
        self.gripper = GripperCommand::Close { force_cap_n };
        Ok(())
    }

    /// Width between the pads (sum of the finger joint positions), `None` without a gripper.
    pub fn gripper_width(&self) -> Option<f64> {
        (self.robot.fingers.len() == 2).then(|| self.finger_positions().iter().sum())
    }

    /// Arm joint positions (rad or m).
    pub fn joint_positions(&self) -> Vec<f64> {
        let mut q = self.robot.positions(&self.pw);
        q.truncate(self.robot.arm.len());
        q
    }

    /// Arm joint velocities.
    pub fn joint_velocities(&self) -> Vec<f64> {
        let mut v = self.robot.velocities(&self.pw);
        v.truncate(self.robot.arm.len());
        v
    }

    /// Finger joint positions (m, each from 0 = closed).
    pub fn finger_positions(&self) -> Vec<f64> {
        self.robot
            .positions(&self.pw)
            .split_off(self.robot.arm.len())
    }

    /// World pose of a robot link by name.
    pub fn link_pose(&self, name: &str) -> Option<Isometry3<f64>> {
        let i = self.robot.link_names.iter().position(|n| n == name)?;
        Some(self.link_pose_by_index(i))
    }

    fn link_pose_by_index(&self, i: usize) -> Isometry3<f64> {
        let (b, body_from_link) = self.robot.link_body[i];
        let world_from_body = to_iso(self.pw.bodies[self.robot.bodies[b].0].position());
        world_from_body * body_from_link
    }

    /// World pose of the flange link ([`WorldConfig::flange_link`]).
    pub fn flange_pose(&self) -> Isometry3<f64> {
        self.link_pose_by_index(self.robot.flange_link)
    }

    /// World poses of the two finger links (empty without a gripper).
    pub fn finger_poses(&self) -> Vec<Isometry3<f64>> {
        self.robot
            .fingers
            .iter()
            .map(|f| to_iso(self.pw.bodies[f.body].position()))
            .collect()
    }

    /// Number of objects.
    pub fn num_objects(&self) -> usize {
        self.objects.len()
    }

    /// The spec of object `i`.
    pub fn object_spec(&self, i: usize) -> Option<&ObjectSpec> {
        self.objects.get(i).map(|o| &o.spec)
    }

    /// World pose of object `i` (its object frame).
    pub fn object_pose(&self, i: usize) -> Option<Isometry3<f64>> {
        let o = self.objects.get(i)?;
        Some(to_iso(self.pw.bodies.get(o.body)?.position()))
    }

    /// Velocity of object `i` (linear at the centre of mass).
    pub fn object_velocity(&self, i: usize) -> Option<Velocity> {
        let o = self.objects.get(i)?;
        let rb = self.pw.bodies.get(o.body)?;
        Some(Velocity {
            linear_m_s: to_na(rb.linvel()),
            angular_rad_s: to_na(rb.angvel()),
        })
    }

    /// Sets object `i`'s velocity (for tests and scripted pushes; a runaway speed makes the
    /// next [`World::step`] fail).
    pub fn set_object_velocity(&mut self, i: usize, v: Velocity) -> Result<(), SimError> {
        let n = self.objects.len();
        let o = self.objects.get(i).ok_or_else(|| {
            command(
                "set_object_velocity",
                "i",
                i,
                &format!("an object index < {n}"),
            )
        })?;
        if v.linear_m_s
            .iter()
            .chain(v.angular_rad_s.iter())
            .any(|x| !x.is_finite())
        {
            return Err(command("set_object_velocity", "v", v, "finite"));
        }
        if let Some(rb) = self.pw.bodies.get_mut(o.body) {
            rb.set_linvel(to_vec(&v.linear_m_s), true);
            rb.set_angvel(to_vec(&v.angular_rad_s), true);
        }
        Ok(())
    }

    /// Adds a free object at `world_from_object`. Fails (adding nothing) when the object
    /// overlaps the table, floor, robot or another object by more than
    /// [`WorldConfig::penetration_tolerance_m`]. Returns the object's index.
    pub fn add_object(
        &mut self,
        spec: &ObjectSpec,
        world_from_object: Isometry3<f64>,
    ) -> Result<usize, SimError> {
        let i = self.objects.len();
        self.spawn(None, spec, &world_from_object)?;
        Ok(i)
    }

    /// Inserts the object's body (into `slot` or at the end) after validation and an overlap
    /// check.
    pub(super) fn spawn(
        &mut self,
        slot: Option<usize>,
        spec: &ObjectSpec,
        pose: &Isometry3<f64>,
    ) -> Result<(), SimError> {
        validate_object(spec)?;
        if pose
            .translation
            .vector
            .iter()
            .chain(pose.rotation.coords.iter())
            .any(|v| !v.is_finite())
        {
            return Err(SimError::InvalidObject {
                object: spec.name.clone(),
                field: "pose".into(),
                value: format!("{pose:?}"),
                expected: "finite".into(),
            });
        }
        let mut shapes = Vec::new();
        for (k, piece) in spec.pieces.iter().enumerate() {
            let pts: Vec<Vector> = piece
                .iter()
                .map(|p| Vector::new(p[0], p[1], p[2]))
                .collect();
            let shape = SharedShape::convex_hull(&pts).ok_or_else(|| SimError::InvalidObject {
                object: spec.name.clone(),
                field: format!("pieces[{k}]"),
                value: format!("{} points", piece.len()),
                expected: "points spanning a volume".into(),
            })?;
            shapes.push(shape);
        }
        let world_pose = to_pose(pose);
        if let Some((other, depth_m)) = self.deepest_overlap(&shapes, &world_pose, None) {
            return Err(SimError::Interpenetration {
                object: spec.name.clone(),
                other,
                depth_m,
                tolerance_m: self.config.penetration_tolerance_m,
            });
        }
        let body = self.pw.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(world_pose)
                .can_sleep(self.config.object_sleeping)
                .ccd_enabled(self.config.ccd)
                .additional_mass_properties(MassProperties::with_inertia_matrix(
                    to_vec(&spec.com_m),
                    spec.mass_kg as f32,
                    to_mat(&spec.inertia_kg_m2),
                ))
                .build(),
        );
        let mut colliders = Vec::new();
        for shape in shapes {
            let c = ColliderBuilder::new(shape)
                .density(0.0)
                .friction(spec.friction as f32)
                .friction_combine_rule(self.combine)
                .restitution(spec.restitution as f32)
                .build();
            colliders.push(
                self.pw
                    .colliders
                    .insert_with_parent(c, body, &mut self.pw.bodies),
            );
        }
        let entry = ObjectEntry {
            spec: spec.clone(),
            body,
            colliders,
        };
        let i = match slot {
            Some(i) => {
                self.objects[i] = entry;
                i
            }
            None => {
                self.objects.push(entry);
                self.objects.len() - 1
            }
        };
        self.body_refs.insert(body, BodyRef::Object(i));
        Ok(())
    }

    /// Removes object `i`'s body from the simulation (its slot stays, to be re-spawned).
    pub(super) fn despawn(&mut self, i: usize) {
        let body = self.objects[i].body;
        self.body_refs.remove(&body);
        let pw = &mut self.pw;
        pw.bodies.remove(
            body,
            &mut pw.islands,
            &mut pw.colliders,
            &mut pw.impulse_joints,
            &mut pw.multibody_joints,
            &mut pw.soft_bodies,
            true,
        );
        self.objects[i].colliders.clear();
    }

    /// The deepest overlap (beyond the tolerance) of `shapes` at `pose` with any collider not
    /// on body `skip`: the other body's name and the depth.
    pub(super) fn deepest_overlap(
        &self,
        shapes: &[SharedShape],
        pose: &rapier3d::math::Pose,
        skip: Option<RigidBodyHandle>,
    ) -> Option<(String, f64)> {
        let tol = self.config.penetration_tolerance_m;
        let mut worst: Option<(String, f64)> = None;
        for shape in shapes {
            let aabb = shape.compute_aabb(pose);
            for (_, c) in self.pw.colliders.iter() {
                if c.parent().is_some() && c.parent() == skip {
                    continue;
                }
                if !rapier3d::parry::bounding_volume::BoundingVolume::intersects(
                    &aabb,
                    &c.compute_aabb(),
                ) {
                    continue;
                }
                let Ok(Some(contact)) = rapier3d::parry::query::contact(
                    pose,
                    shape.as_ref(),
                    c.position(),
                    c.shape(),
                    0.0,
                ) else {
                    continue;
                };
                let depth = -(contact.dist as f64);
                if depth > tol && worst.as_ref().is_none_or(|(_, d)| depth > *d) {
                    let name = c
                        .parent()
                        .map(|b| self.body_name(b))
                        .unwrap_or_else(|| "collider".into());
                    worst = Some((name, depth));
                }
            }
        }
        worst
    }

    /// A readable name of a body.
    pub(super) fn body_name(&self, body: RigidBodyHandle) -> String {
        match self.body_refs.get(&body) {
            Some(BodyRef::Floor) => "floor".into(),
            Some(BodyRef::Table) => "table".into(),
            Some(BodyRef::Object(i)) => self.objects[*i].spec.name.clone(),
            Some(BodyRef::Link(_) | BodyRef::Finger(_)) | None => self
                .robot
                .bodies
                .iter()
                .find(|(h, _)| *h == body)
                .map(|(_, n)| format!("{}/{}", self.robot.name, n))
                .unwrap_or_else(|| "unknown body".into()),
        }
    }

    /// Contacts of the last step, one entry per touching body pair, sorted.
    pub fn contacts(&self) -> Vec<Contact> {
        let mut acc: BTreeMap<(BodyRef, BodyRef), (f64, f64)> = BTreeMap::new();
        let inv_dt = 1.0 / self.config.dt_s;
        for pair in self.pw.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let body_of = |c: ColliderHandle| {
                self.pw
                    .colliders
                    .get(c)
                    .and_then(|c| c.parent())
                    .and_then(|b| self.body_refs.get(&b).copied())
            };
            let (Some(r1), Some(r2)) = (body_of(pair.collider1), body_of(pair.collider2)) else {
                continue;
            };
            let key = if r1 <= r2 { (r1, r2) } else { (r2, r1) };
            let depth = pair
                .manifolds()
                .iter()
                .flat_map(|m| m.points.iter())
                .map(|p| -(p.dist as f64))
                .fold(0.0f64, f64::max);
            let e = acc.entry(key).or_insert((0.0, 0.0));
            e.0 += pair.total_impulse_magnitude() as f64 * inv_dt;
            e.1 = e.1.max(depth);
        }
        acc.into_iter()
            .map(|((a, b), (f, d))| Contact {
                a,
                b,
                normal_force_n: f,
                max_penetration_m: d,
            })
            .collect()
    }

    /// Advances the world by `dt_s`. After a fault every later call returns the same error.
    pub fn step(&mut self) -> Result<(), SimError> {
        if let Some(e) = &self.failed {
            return Err(e.clone());
        }
        self.apply_drives();
        self.pw.step();
        self.steps += 1;
        if let Err(e) = self.check() {
            self.failed = Some(e.clone());
            return Err(e);
        }
        Ok(())
    }

    /// Steps `n` times.
    pub fn step_n(&mut self, n: usize) -> Result<(), SimError> {
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    fn apply_drives(&mut self) {
        let dt = self.config.dt_s;
        let c = &self.config;
        let (ka, da) = (c.arm_stiffness, c.arm_damping);
        let (ki, ilim) = (c.arm_integral_gain, c.arm_integral_limit_rad);
        let (kf, df) = (c.finger_stiffness, c.finger_damping);
        let q_now = if ki > 0.0 {
            self.robot.positions(&self.pw)
        } else {
            Vec::new()
        };
        self.targets.clear();
        for (i, d) in self.robot.arm.iter().enumerate() {
            let (pos, vel) = match &self.cmd_qd {
                Some(qd) => (self.cmd_q[i], qd[i]),
                None => {
                    let step = d.velocity_limit * dt;
                    let delta = (self.cmd_q[i] - self.setpoint[i]).clamp(-step, step);
                    self.setpoint[i] += delta;
                    (self.setpoint[i], delta / dt)
                }
            };
            let offset = if ki > 0.0 {
                let bound = ilim / ki;
                self.integral[i] = (self.integral[i] + (pos - q_now[i]) * dt).clamp(-bound, bound);
                ki * self.integral[i]
            } else {
                0.0
            };
            self.targets.push(DriveTarget {
                position: pos + offset,
                velocity: vel,
                stiffness: ka,
                damping: da,
                max_force: d.effort_limit,
            });
        }
        for d in &self.robot.fingers {
            let (position, max_force) = match self.gripper {
                GripperCommand::Open { width_m } => {
                    ((width_m / 2.0).clamp(d.lower, d.upper), d.effort_limit)
                }
                GripperCommand::Close { force_cap_n } => (d.lower, force_cap_n.min(d.effort_limit)),
            };
            self.targets.push(DriveTarget {
                position,
                velocity: 0.0,
                stiffness: kf,
                damping: df,
                max_force,
            });
        }
        self.robot.set_drives(&mut self.pw, &self.targets);
    }

    fn check(&self) -> Result<(), SimError> {
        let step = self.steps;
        if let Some(h) = self.pw.quarantine().bodies().first() {
            return Err(SimError::Unstable {
                body: self.body_name(*h),
                step,
                reason: "non-finite pose or velocity (quarantined by rapier)".into(),
            });
        }
        let vmax = self.config.max_linear_speed_m_s as f32;
        let wmax = self.config.max_angular_speed_rad_s as f32;
        let bodies = self
            .robot
            .bodies
            .iter()
            .skip(1)
            .map(|(h, _)| *h)
            .chain(self.objects.iter().map(|o| o.body));
        for h in bodies {
            let Some(rb) = self.pw.bodies.get(h) else {
                continue;
            };
            let p = rb.position();
            let reason = if !(p.translation.is_finite() && p.rotation.is_finite()) {
                Some("non-finite pose".to_string())
            } else if !(rb.linvel().is_finite() && rb.angvel().is_finite()) {
                Some("non-finite velocity".to_string())
            } else if rb.linvel().length() > vmax {
                Some(format!(
                    "linear speed {} m/s above {vmax}",
                    rb.linvel().length()
                ))
            } else if rb.angvel().length() > wmax {
                Some(format!(
                    "angular speed {} rad/s above {wmax}",
                    rb.angvel().length()
                ))
            } else {
                None
            };
            if let Some(reason) = reason {
                return Err(SimError::Unstable {
                    body: self.body_name(h),
                    step,
                    reason,
                });
            }
        }
        if let Some(mb) = self.pw.multibody_joints.get_multibody(self.robot.multibody)
            && mb.generalized_velocity().iter().any(|v| !v.is_finite())
        {
            return Err(SimError::Unstable {
                body: self.robot.name.clone(),
                step,
                reason: "non-finite joint velocity".into(),
            });
        }
        Ok(())
    }

    /// Angle (rad) between object `i`'s z axis now and in the orientation `reference`.
    pub(super) fn tilt_from(&self, i: usize, reference: &UnitQuaternion<f64>) -> f64 {
        let pose = to_iso(self.pw.bodies[self.objects[i].body].position());
        let z_now = pose.rotation * Vector3::z();
        let z_ref = reference * Vector3::z();
        z_now.dot(&z_ref).clamp(-1.0, 1.0).acos()
    }
}
