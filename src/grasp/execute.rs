//! One grasp in the physics world: synthesis, IK and planning (timed as `plan_ms`; in
//! `plan.rs`), then execution by the arm's joint drives (home → pre-grasp by a planned path, straight
//! approach, close with the force cap, lift, hold) and the outcome.

use std::time::Instant;

use nalgebra::{Isometry3, Point3};
use serde::{Deserialize, Serialize};

use crate::assets::{Mesh, RobotModel};
use crate::sim::{BodyRef, PlacedObject, SimError, World};

use super::error::GraspError;
use super::kinematics::{Arm, IkOptions};
use super::plan::{Plan, plan_grasp};
use super::planner::PlannerConfig;
use super::synthesis::{ApproachKind, SynthesisConfig};
use super::trajectory::Trajectory;

/// Why a grasp failed (design.md's reasons that belong to grasping).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureReason {
    /// No candidate fits the gripper (too wide everywhere, or no antipodal pair).
    NoGraspCandidate,
    /// No candidate had reachable, collision-free grasp and pre-grasp poses.
    IkFailed,
    /// Reachable candidates, but no collision-free path to any of them.
    PlanFailed,
    /// The arm hit something, or another object was knocked off the table.
    Collision,
    /// The fingers closed but the object was not lifted to the height (it slid in the
    /// fingers or was never held).
    Slipped,
    /// The object was lifted but fell out.
    Dropped,
    /// The simulation went unstable.
    SimUnstable,
}

impl FailureReason {
    /// The snake_case name used in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            FailureReason::NoGraspCandidate => "no_grasp_candidate",
            FailureReason::IkFailed => "ik_failed",
            FailureReason::PlanFailed => "plan_failed",
            FailureReason::Collision => "collision",
            FailureReason::Slipped => "slipped",
            FailureReason::Dropped => "dropped",
            FailureReason::SimUnstable => "sim_unstable",
        }
    }
}

/// Which surface of the object grasps are planned on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspSurface {
    /// The outer surface of the object's collision pieces, what the pads touch in the
    /// physics world ([`super::sample_collision_surface`]); the visual mesh when the object
    /// has no pieces. For a scan, whose V-HACD pieces do not follow its textured mesh.
    Collision,
    /// The object's visual meshes. For a proxy, whose collision pieces are built from the
    /// same parts (the surfaces agree up to faceting).
    Visual,
}

/// Settings of a grasp.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspConfig {
    /// Candidate generation.
    pub synthesis: SynthesisConfig,
    /// IK settings (the seed is replaced per call from the grasp seed).
    pub ik: IkOptions,
    /// Planner settings (the seed is replaced from the grasp seed).
    pub planner: PlannerConfig,
    /// Surface samples taken from the object's mesh.
    pub surface_points: usize,
    /// Most candidates tried (best first).
    pub max_candidates_tried: usize,
    /// Pre-grasp distance back along the approach (m).
    pub pregrasp_back_m: f64,
    /// Lift height (m).
    pub lift_m: f64,
    /// Hold time after the lift (s).
    pub hold_s: f64,
    /// Largest finger force cap when closing (N): the squeeze each pad presses with, within
    /// the Robotiq 2F-85's grip force of 20 to 235 N (the 85 mm stroke gripper the bundled
    /// one is modelled on) and the bundled fingers' 100 N effort limit. Planned on the
    /// collision surface, the scans hold at 40 N; 100 N held no more of them
    /// (`docs/grasp-bench.md`).
    pub force_cap_n: f64,
    /// Smallest finger force cap (N). The cap used is `force_safety` times the squeeze that
    /// holds the object by friction at the planned grasp, `m g (1 + d / r) / (2 mu)` (mu the
    /// smaller of the object's and the pads' friction, d the horizontal distance from the TCP
    /// to the centre of mass, r [`GraspConfig::pad_patch_radius_m`]), within these bounds:
    /// squeezing a light object harder only pushes the pads into (or through) it through the
    /// soft contacts. Candidates whose squeeze exceeds [`GraspConfig::force_cap_n`] are tried
    /// last.
    pub min_force_cap_n: f64,
    /// Deepest the pads may sink into a light object at the force floor (m). Rapier's
    /// contacts are soft per unit mass (stiffness `m (2 pi f)^2`, f
    /// [`crate::sim::WorldConfig::contact_frequency_hz`]), so [`GraspConfig::min_force_cap_n`]
    /// sinks a pad about 12 mm into a 2.3 g toy brick and the pads meet through it: the floor
    /// is lowered to the squeeze that sinks a pad this deep (the holding squeeze still wins).
    pub max_pad_sink_m: f64,
    /// Safety factor on the holding force.
    pub force_safety: f64,
    /// Radius of the pads' contact patch assumed for the friction torque that keeps an
    /// object grasped off its centre of mass from turning in the pads (m).
    pub pad_patch_radius_m: f64,
    /// Time given to the fingers to close (s), after they have been brought to the object.
    pub close_time_s: f64,
    /// Speed at which the pad gap is narrowed down to the planned object width (m/s).
    pub close_speed_m_s: f64,
    /// The gap is first narrowed to the planned width less this (m), by position, before
    /// the force-capped squeeze.
    pub preclose_squeeze_m: f64,
    /// Fraction of the URDF velocity limits used in transit.
    pub velocity_scale: f64,
    /// Fraction used on the approach and the lift.
    pub slow_velocity_scale: f64,
    /// Joint acceleration limit (rad/s²).
    pub acceleration_rad_s2: f64,
    /// Cartesian interpolation step of the approach and lift (m).
    pub cartesian_step_m: f64,
    /// Clearance kept from obstacles in transit (m).
    pub transit_margin_m: f64,
    /// Clearance kept from obstacles at and near the grasp (approach, lift) (m); below
    /// [`SynthesisConfig::tip_above_table_m`] so that low grasps of thin objects pass.
    pub near_margin_m: f64,
    /// Lowest point of the object above the table top for success (m).
    pub success_height_m: f64,
}

impl Default for GraspConfig {
    fn default() -> Self {
        Self {
            synthesis: SynthesisConfig::default(),
            ik: IkOptions {
                restarts: 6,
                ..IkOptions::default()
            },
            planner: PlannerConfig::default(),
            surface_points: 3000,
            max_candidates_tried: 25,
            pregrasp_back_m: 0.10,
            lift_m: 0.15,
            hold_s: 1.0,
            force_cap_n: 40.0,
            min_force_cap_n: 1.0,
            max_pad_sink_m: 0.001,
            force_safety: 5.0,
            pad_patch_radius_m: 0.005,
            close_time_s: 0.6,
            close_speed_m_s: 0.2,
            preclose_squeeze_m: 0.002,
            velocity_scale: 0.6,
            slow_velocity_scale: 0.25,
            acceleration_rad_s2: 3.0,
            cartesian_step_m: 0.01,
            transit_margin_m: 0.01,
            near_margin_m: 0.0005,
            success_height_m: 0.10,
        }
    }
}

/// What happened in one grasp.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GraspOutcome {
    /// The object's name in the world.
    pub object: String,
    /// Its class.
    pub class_id: String,
    /// Grasp success as design.md defines it.
    pub success: bool,
    /// The failure reason (`None` on success).
    pub failure: Option<FailureReason>,
    /// Rise of the object's lowest point from its rest height at the end of the hold (m).
    pub lift_m: f64,
    /// Height of the object's lowest point above the table top at the end (m).
    pub lowest_above_table_m: f64,
    /// Synthesis, IK and planning time (ms).
    pub plan_ms: f64,
    /// Simulated time of the execution (s).
    pub sim_s: f64,
    /// Wall time of the whole grasp, planning included (s).
    pub wall_s: f64,
    /// Wall time of the simulated execution alone (s).
    pub exec_wall_s: f64,
    /// Candidates synthesised.
    pub candidates: usize,
    /// Rank (0 = best) of the candidate executed.
    pub candidate_rank: Option<usize>,
    /// Approach of the executed candidate.
    pub approach: Option<ApproachKind>,
    /// Object width between the planned contacts (m).
    pub width_m: Option<f64>,
    /// Whether each finger touched the object at the end.
    pub finger_contacts: [bool; 2],
    /// Width between the pads once the fingers had closed, before the lift (m).
    pub closed_width_m: Option<f64>,
    /// Whether each finger touched the object once the fingers had closed, before the lift.
    pub contacts_after_close: [bool; 2],
    /// Largest joint tracking error during the execution (rad).
    pub tracking_error_max_rad: f64,
    /// RMS joint tracking error during the execution (rad).
    pub tracking_error_rms_rad: f64,
    /// Objects (other than the target) that ended off the table.
    pub knocked_off: Vec<String>,
    /// A human-readable note on the failure.
    pub detail: String,
}

fn lowest_z(world: &World, i: usize) -> f64 {
    let (Some(pose), Some(spec)) = (world.object_pose(i), world.object_spec(i)) else {
        return f64::NAN;
    };
    spec.pieces
        .iter()
        .flatten()
        .map(|p| (pose * Point3::new(p[0] as f64, p[1] as f64, p[2] as f64)).z)
        .fold(f64::INFINITY, f64::min)
}

fn off_table(world: &World, i: usize) -> bool {
    let t = world.table();
    let Some(p) = world.object_pose(i) else {
        return false;
    };
    let v = p.translation.vector;
    v.z < t.top_height_m - 0.05
        || (v.x - t.center_xy_m[0]).abs() > t.size_xy_m[0] / 2.0
        || (v.y - t.center_xy_m[1]).abs() > t.size_xy_m[1] / 2.0
}

/// The object to grasp.
#[derive(Clone, Copy, Debug)]
pub struct GraspTarget<'a> {
    /// Its index in the world.
    pub index: usize,
    /// Its class id (for the report).
    pub class_id: &'a str,
    /// Its visual meshes in the object frame.
    pub visual: &'a [Mesh],
    /// The surface grasps are synthesised from.
    pub surface: GraspSurface,
}

impl<'a> From<&'a PlacedObject> for GraspTarget<'a> {
    /// An object of a scene world ([`World::from_scene`]).
    fn from(p: &'a PlacedObject) -> Self {
        Self {
            index: p.index,
            class_id: &p.class_id,
            visual: &p.instance.visual,
            surface: if p.instance.collision_decomposed {
                GraspSurface::Collision
            } else {
                GraspSurface::Visual
            },
        }
    }
}

/// Executes one scripted grasp of `target` in `world`, with the robot `model` standing at
/// `world_from_base`. Planning uses a collision model of the table and every object at its
/// current pose. `seed` drives surface sampling, IK restarts and the planner. The arm's TCP
/// and flange links and the gripper's geometry are the world's robot profile's
/// ([`World::robot_profile`]; it replaces `cfg.synthesis.gripper`).
pub fn grasp_object(
    world: &mut World,
    model: &RobotModel,
    world_from_base: Isometry3<f64>,
    target_object: GraspTarget<'_>,
    cfg: &GraspConfig,
    seed: u64,
) -> Result<GraspOutcome, GraspError> {
    let target = target_object.index;
    let wall = Instant::now();
    let name = world
        .object_spec(target)
        .map(|s| s.name.clone())
        .ok_or_else(|| GraspError::InvalidArgument {
            function: "grasp_object".into(),
            field: "target".into(),
            value: target.to_string(),
            expected: format!("an object index < {}", world.num_objects()),
        })?;
    let mut out = GraspOutcome::unplanned(name, target_object.class_id);
    let table_top = world.table().top_height_m;
    let rest_low = lowest_z(world, target);

    // ---- planning ----
    let t_plan = Instant::now();
    let plan = plan_grasp(
        world,
        model,
        world_from_base,
        target,
        target_object,
        cfg,
        seed,
        &mut out,
    )?;
    out.plan_ms = t_plan.elapsed().as_secs_f64() * 1e3;
    let Some(plan) = plan else {
        out.wall_s = wall.elapsed().as_secs_f64();
        out.lowest_above_table_m = rest_low - table_top;
        return Ok(out);
    };
    out.candidate_rank = Some(plan.rank);
    out.approach = Some(plan.cand.kind);
    out.width_m = Some(plan.cand.width_m);

    // ---- execution ----
    let exec = execute(
        world,
        model,
        world_from_base,
        target,
        &plan,
        rest_low,
        cfg,
        &mut out,
    )?;
    if let Some(e) = exec.sim_error {
        out.failure = Some(FailureReason::SimUnstable);
        out.detail = e.to_string();
        out.wall_s = wall.elapsed().as_secs_f64();
        return Ok(out);
    }

    // ---- outcome ----
    judge(
        world, target, &exec, rest_low, table_top, &plan, cfg, &mut out,
    );
    out.wall_s = wall.elapsed().as_secs_f64();
    Ok(out)
}

impl GraspOutcome {
    /// The outcome before planning: nothing tried, nothing measured.
    fn unplanned(object: String, class_id: &str) -> Self {
        GraspOutcome {
            object,
            class_id: class_id.to_string(),
            success: false,
            failure: None,
            lift_m: 0.0,
            lowest_above_table_m: 0.0,
            plan_ms: 0.0,
            sim_s: 0.0,
            wall_s: 0.0,
            exec_wall_s: 0.0,
            candidates: 0,
            candidate_rank: None,
            approach: None,
            width_m: None,
            finger_contacts: [false; 2],
            closed_width_m: None,
            contacts_after_close: [false; 2],
            tracking_error_max_rad: 0.0,
            tracking_error_rms_rad: 0.0,
            knocked_off: Vec::new(),
            detail: String::new(),
        }
    }
}

/// What [`execute`] leaves for [`judge`].
struct Execution {
    /// The other objects on the table before the motion.
    others: Vec<usize>,
    /// The highest the target's lowest point got (m, world z).
    max_lowest: f64,
    /// An arm link that touched something during the motion.
    arm_hit: Option<String>,
    /// The simulation's error, when it stopped the motion (a `sim_unstable` failure).
    sim_error: Option<SimError>,
}

/// The motions of a planned grasp: transit, approach, close at a bounded speed, squeeze,
/// lift and hold. Fills `out`'s execution fields (timing, closing, tracking).
#[allow(clippy::too_many_arguments)]
fn execute(
    world: &mut World,
    model: &RobotModel,
    world_from_base: Isometry3<f64>,
    target: usize,
    plan: &Plan,
    rest_low: f64,
    cfg: &GraspConfig,
    out: &mut GraspOutcome,
) -> Result<Execution, GraspError> {
    let t_exec = Instant::now();
    let sim0 = world.time_s();
    let others: Vec<usize> = (0..world.num_objects())
        .filter(|&i| i != target && !off_table(world, i))
        .collect();
    let arm = Arm::with_profile(model, world.robot_profile(), world_from_base)?;
    let vel: Vec<f64> = arm
        .velocity_limits_rad_s()
        .iter()
        .map(|v| v * cfg.velocity_scale)
        .collect();
    let slow: Vec<f64> = arm
        .velocity_limits_rad_s()
        .iter()
        .map(|v| v * cfg.slow_velocity_scale)
        .collect();
    let acc = vec![cfg.acceleration_rad_s2; arm.dof()];
    let mut tracker = Tracker::default();
    let force_cap = squeeze_n(world, target, &plan.cand.world_from_tcp, cfg);
    let mut max_lowest = rest_low;
    let mut closed_width = None;
    let mut closed_contacts = [false; 2];
    let res = (|| -> Result<(), SimError> {
        // Pre-shape the opening on the way (the synthesis checked the fingers there).
        world.open(plan.cand.opening_m)?;
        let transit = Trajectory::stop_at_waypoints(&plan.transit, &vel, &acc);
        run(world, &transit, &mut tracker, 0.0, target, &mut max_lowest)?;
        let approach = Trajectory::through_samples(&plan.approach, &slow, &acc);
        run(world, &approach, &mut tracker, 0.2, target, &mut max_lowest)?;
        let q_grasp = plan.approach.last().cloned().unwrap_or_default();
        let zero = vec![0.0; q_grasp.len()];
        world.set_joint_targets(&q_grasp, Some(&zero))?;
        // Bring the pads to the object at a bounded speed (a fast close tunnels through
        // thin parts: in one step a finger would move farther than the few millimetres of
        // pad that overlap a thin object), then squeeze with the force cap.
        let dt = world.config().dt_s;
        let stop_m = (plan.cand.width_m - cfg.preclose_squeeze_m).max(0.0);
        let w0 = world.gripper_width().unwrap_or(stop_m);
        // Bounded by steps, not by a loop on the width (a zero or NaN speed must not hang).
        let per_step = cfg.close_speed_m_s * dt;
        let n_steps = if per_step > 0.0 && w0 > stop_m {
            ((w0 - stop_m) / per_step).ceil().min(1e6) as usize
        } else {
            0
        };
        for k in 1..=n_steps {
            world.open((w0 - per_step * k as f64).max(stop_m))?;
            world.step()?;
        }
        world.close(force_cap)?;
        tracker.holding = true;
        let n = (cfg.close_time_s / world.config().dt_s).ceil() as usize;
        world.step_n(n)?;
        closed_width = world.gripper_width();
        closed_contacts = finger_contacts(world, target);
        let lift = Trajectory::through_samples(&plan.lift, &slow, &acc);
        run(
            world,
            &lift,
            &mut tracker,
            cfg.hold_s,
            target,
            &mut max_lowest,
        )?;
        Ok(())
    })();
    out.exec_wall_s = t_exec.elapsed().as_secs_f64();
    out.closed_width_m = closed_width;
    out.contacts_after_close = closed_contacts;
    out.sim_s = world.time_s() - sim0;
    out.tracking_error_max_rad = tracker.max;
    out.tracking_error_rms_rad = if tracker.n > 0 {
        (tracker.sum_sq / tracker.n as f64).sqrt()
    } else {
        0.0
    };
    Ok(Execution {
        others,
        max_lowest,
        arm_hit: tracker.arm_hit,
        sim_error: res.err(),
    })
}

/// Scores an executed grasp into `out`: lift, contacts, objects knocked off, success, and
/// the failure reason with its detail.
#[allow(clippy::too_many_arguments)]
fn judge(
    world: &World,
    target: usize,
    exec: &Execution,
    rest_low: f64,
    table_top: f64,
    plan: &Plan,
    cfg: &GraspConfig,
    out: &mut GraspOutcome,
) {
    let max_lowest = exec.max_lowest;
    let low = lowest_z(world, target);
    out.lowest_above_table_m = low - table_top;
    out.lift_m = low - rest_low;
    out.finger_contacts = finger_contacts(world, target);
    out.knocked_off = exec
        .others
        .iter()
        .filter(|&&i| off_table(world, i))
        .filter_map(|&i| world.object_spec(i).map(|s| s.name.clone()))
        .collect();
    let held = out.finger_contacts[0] && out.finger_contacts[1];
    let high = out.lowest_above_table_m >= cfg.success_height_m;
    out.success = held && high && out.knocked_off.is_empty();
    if !out.success {
        out.failure = Some(if !out.knocked_off.is_empty() {
            out.detail = format!("knocked off the table: {:?}", out.knocked_off);
            FailureReason::Collision
        } else if max_lowest - rest_low > 0.05 && !held {
            out.detail = format!(
                "lifted {:.3} m, then fell (fingers in contact: {:?})",
                max_lowest - rest_low,
                out.finger_contacts
            );
            FailureReason::Dropped
        } else if let Some(hit) = &exec.arm_hit {
            out.detail = format!("arm link touched {hit} during the motion");
            FailureReason::Collision
        } else {
            out.detail = format!(
                "lowest point {:.3} m above the table after the hold (fingers in contact: {:?}; \
                 after closing: {:?} at {:.1} mm, planned {:.1} mm)",
                out.lowest_above_table_m,
                out.finger_contacts,
                out.contacts_after_close,
                out.closed_width_m.unwrap_or(f64::NAN) * 1e3,
                plan.cand.width_m * 1e3
            );
            FailureReason::Slipped
        });
    }
}

/// The squeeze that holds object `target` grasped at `world_from_tcp` by friction:
/// `force_safety` times `m g (1 + d / r) / (2 mu)`, where mu is the smaller of the object's
/// and the pads' friction, d the horizontal distance from the TCP to the object's centre of
/// mass and r [`GraspConfig::pad_patch_radius_m`] (off the centre of mass the weight also
/// twists the object in the pads, and the pads' friction torque, about mu N r, must hold
/// m g d). Not capped; `None` when the object is unknown.
pub(super) fn holding_force_n(
    world: &World,
    target: usize,
    world_from_tcp: &Isometry3<f64>,
    cfg: &GraspConfig,
) -> Option<f64> {
    let (s, pose) = (world.object_spec(target)?, world.object_pose(target)?);
    let mu = s.friction.min(world.config().pad_friction).max(0.05);
    let g = world.config().gravity_m_s2[2].abs();
    let com = pose * Point3::from(s.com_m);
    let d = (com.coords - world_from_tcp.translation.vector).xy().norm();
    let lever = 1.0 + d / cfg.pad_patch_radius_m;
    Some(cfg.force_safety * s.mass_kg * g * lever / (2.0 * mu))
}

/// The finger force cap of a grasp at `world_from_tcp`: the holding squeeze
/// ([`holding_force_n`]) within the force cap and a floor, [`GraspConfig::min_force_cap_n`]
/// or, on a light object, the squeeze that sinks a pad [`GraspConfig::max_pad_sink_m`] into
/// its soft contact, if less.
fn squeeze_n(
    world: &World,
    target: usize,
    world_from_tcp: &Isometry3<f64>,
    cfg: &GraspConfig,
) -> f64 {
    let omega = 2.0 * std::f64::consts::PI * world.config().contact_frequency_hz;
    let sink_n = world.object_spec(target).map_or(f64::INFINITY, |s| {
        s.mass_kg * omega * omega * cfg.max_pad_sink_m
    });
    let floor = cfg.min_force_cap_n.min(sink_n).min(cfg.force_cap_n);
    holding_force_n(world, target, world_from_tcp, cfg)
        .map_or(cfg.force_cap_n, |f| f.clamp(floor, cfg.force_cap_n))
}

/// Whether each finger touches object `target` now.
fn finger_contacts(world: &World, target: usize) -> [bool; 2] {
    let mut out = [false; 2];
    for c in world.contacts() {
        for (f, o) in [(c.a, c.b), (c.b, c.a)] {
            if let (BodyRef::Finger(k), BodyRef::Object(i)) = (f, o)
                && i == target
                && k < 2
            {
                out[k] = true;
            }
        }
    }
    out
}

#[derive(Default)]
struct Tracker {
    max: f64,
    sum_sq: f64,
    n: usize,
    arm_hit: Option<String>,
    /// The fingers have closed on the target.
    holding: bool,
}

/// Plays `traj` through the joint drives (position + velocity feed-forward every step),
/// then holds its end for `hold_s`.
fn run(
    world: &mut World,
    traj: &Trajectory,
    tr: &mut Tracker,
    hold_s: f64,
    target: usize,
    max_lowest: &mut f64,
) -> Result<(), SimError> {
    let dt = world.config().dt_s;
    let steps = ((traj.duration_s() + hold_s) / dt).ceil() as usize;
    for k in 1..=steps {
        let t = k as f64 * dt;
        let (q, qd) = traj.sample(t);
        if t > traj.duration_s() {
            let zero = vec![0.0; q.len()];
            world.set_joint_targets(&q, Some(&zero))?;
        } else {
            world.set_joint_targets(&q, Some(&qd))?;
        }
        world.step()?;
        let now = world.joint_positions();
        for (a, b) in now.iter().zip(&q) {
            let e = (a - b).abs();
            tr.max = tr.max.max(e);
            tr.sum_sq += e * e;
            tr.n += 1;
        }
        if k % 8 == 0 {
            *max_lowest = max_lowest.max(lowest_z(world, target));
            if tr.arm_hit.is_none() {
                for c in world.contacts() {
                    // Once the fingers hold the target, the palm touching it is part of the
                    // grasp (an object turning in the pads), not a collision.
                    let hit = match (c.a, c.b) {
                        (BodyRef::Link(_), BodyRef::Object(i))
                        | (BodyRef::Object(i), BodyRef::Link(_))
                            if !(tr.holding && i == target) =>
                        {
                            Some(format!("object {i}"))
                        }
                        _ => None,
                    };
                    if let Some(h) = hit
                        && c.normal_force_n > 1.0
                    {
                        tr.arm_hit = Some(h);
                    }
                }
            }
        }
    }
    Ok(())
}
