//! Planning a grasp: candidates synthesised from the object's surface (those the fingers
//! cannot hold last), IK at the grasp and the pre-grasp, the straight approach and lift, and
//! the transit to the pre-grasp (RRT-Connect). [`super::execute`] runs the plan.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use crate::assets::RobotModel;
use crate::sim::World;

use super::collision::{CollisionModel, ObstacleId};
use super::error::GraspError;
use super::execute::{
    FailureReason, GraspConfig, GraspOutcome, GraspSurface, GraspTarget, holding_force_n,
};
use super::kinematics::{Arm, IkOptions};
use super::planner::{PlannerConfig, plan_path};
use super::surface::sample_collision_surface;
use super::synthesis::{GraspCandidate, SynthesisConfig, sample_surface, synthesize};

/// A planned grasp, ready to execute.
pub(super) struct Plan {
    /// The candidate's rank in the ordered list.
    pub(super) rank: usize,
    /// The candidate (possibly flipped).
    pub(super) cand: GraspCandidate,
    /// Joint waypoints from the start to the pre-grasp.
    pub(super) transit: Vec<Vec<f64>>,
    /// Joint states of the straight approach, pre-grasp to grasp.
    pub(super) approach: Vec<Vec<f64>>,
    /// Joint states of the straight lift from the grasp.
    pub(super) lift: Vec<Vec<f64>>,
}

/// Synthesis, IK and planning; `None` (with `out.failure` set) when no candidate works.
#[allow(clippy::too_many_arguments)]
pub(super) fn plan_grasp(
    world: &World,
    model: &RobotModel,
    world_from_base: Isometry3<f64>,
    target: usize,
    object: GraspTarget<'_>,
    cfg: &GraspConfig,
    seed: u64,
    out: &mut GraspOutcome,
) -> Result<Option<Plan>, GraspError> {
    let arm = Arm::with_profile(model, world.robot_profile(), world_from_base)?;
    let (cm, tight) = collision_models(world, model, &arm, cfg)?;
    let Some(cands) = ordered_candidates(world, world_from_base, target, object, cfg, seed, out)
    else {
        return Ok(None);
    };
    let planning = Planning {
        model,
        arm: &arm,
        cm: &cm,
        tight: &tight,
        tid: ObstacleId::Object(target),
        q0: world.joint_positions(),
        cfg,
        seed,
    };
    let mut any_ik = false;
    let mut last_detail = String::new();
    for (rank, c) in cands.iter().take(cfg.max_candidates_tried).enumerate() {
        // At and near the grasp the fingers stand at the candidate's pre-shaped opening (the
        // same for both ways round).
        let tight =
            planning
                .tight
                .with_finger_opening(planning.model, planning.arm, c.opening_m)?;
        for cand in [c.clone(), flipped(c)] {
            match planning.attempt(rank, cand, &tight)? {
                Attempt::Planned(plan) => return Ok(Some(plan)),
                Attempt::NoMotion(detail) => last_detail = detail,
                Attempt::NoTransit(detail) => {
                    any_ik = true;
                    last_detail = detail;
                }
            }
        }
    }
    out.failure = Some(if any_ik {
        FailureReason::PlanFailed
    } else {
        FailureReason::IkFailed
    });
    out.detail = last_detail;
    Ok(None)
}

/// The collision models of the table and every object at its current pose: one with the
/// transit margin and a copy with the near margin (for poses where the fingers touch).
fn collision_models(
    world: &World,
    model: &RobotModel,
    arm: &Arm,
    cfg: &GraspConfig,
) -> Result<(CollisionModel, CollisionModel), GraspError> {
    let stroke = world.robot_profile().gripper.stroke_m;
    let mut cm = CollisionModel::new(model, arm, stroke, cfg.transit_margin_m)?;
    let t = world.table();
    cm.add_table(t.center_xy_m, t.size_xy_m, t.top_height_m, t.thickness_m);
    for i in 0..world.num_objects() {
        if let (Some(spec), Some(pose)) = (world.object_spec(i), world.object_pose(i)) {
            cm.add_object(i, &spec.pieces, &pose);
        }
    }
    let mut tight = cm.clone();
    tight.margin_m = cfg.near_margin_m;
    Ok((cm, tight))
}

/// The grasp candidates synthesised from the target's surface, in the order they are tried
/// ([`hardest_last`]); `None` (with `out.failure` set) when there are none.
fn ordered_candidates(
    world: &World,
    world_from_base: Isometry3<f64>,
    target: usize,
    object: GraspTarget<'_>,
    cfg: &GraspConfig,
    seed: u64,
    out: &mut GraspOutcome,
) -> Option<Vec<GraspCandidate>> {
    let Some(pose) = world.object_pose(target) else {
        out.failure = Some(FailureReason::NoGraspCandidate);
        return None;
    };
    let pieces = world
        .object_spec(target)
        .map(|s| s.pieces.as_slice())
        .unwrap_or_default();
    let points = match object.surface {
        GraspSurface::Collision if !pieces.is_empty() => {
            sample_collision_surface(pieces, &pose, cfg.surface_points, seed)
        }
        _ => sample_surface(object.visual, &pose, cfg.surface_points, seed),
    };
    let base = world_from_base.translation.vector;
    let synthesis = SynthesisConfig {
        gripper: world.robot_profile().gripper.clone(),
        ..cfg.synthesis.clone()
    };
    let top = world.table().top_height_m;
    let cands = synthesize(&points, top, [base.x, base.y], &synthesis);
    out.candidates = cands.len();
    if cands.is_empty() {
        out.failure = Some(FailureReason::NoGraspCandidate);
        out.detail = "no candidate fits the gripper".into();
        return None;
    }
    Some(hardest_last(world, target, cands, cfg))
}

/// Candidates the fingers cannot hold (the squeeze they need, weight and lever arm counted,
/// exceeds the force cap: a heavy pan by the end of its handle) go last, the least demanding
/// of them first (the one nearest the centre of mass turns least in the pads); the others
/// keep their order.
fn hardest_last(
    world: &World,
    target: usize,
    cands: Vec<GraspCandidate>,
    cfg: &GraspConfig,
) -> Vec<GraspCandidate> {
    let need = |c: &GraspCandidate| {
        holding_force_n(world, target, &c.world_from_tcp, cfg)
            .filter(|f| *f > cfg.force_cap_n)
            .unwrap_or(0.0)
    };
    let mut cands: Vec<(f64, GraspCandidate)> = cands.into_iter().map(|c| (need(&c), c)).collect();
    cands.sort_by(|a, b| a.0.total_cmp(&b.0));
    cands.into_iter().map(|(_, c)| c).collect()
}

/// What trying one candidate needs: the arm, the two collision models, the start.
struct Planning<'a> {
    model: &'a RobotModel,
    arm: &'a Arm,
    /// The model with the transit margin.
    cm: &'a CollisionModel,
    /// The model with the near margin, fingers wide open (each candidate's opening is set
    /// from it).
    tight: &'a CollisionModel,
    /// The target, which the fingers may touch.
    tid: ObstacleId,
    /// The joint state planning starts from.
    q0: Vec<f64>,
    cfg: &'a GraspConfig,
    seed: u64,
}

/// How trying one candidate ended.
enum Attempt {
    /// Every motion found: the plan.
    Planned(Plan),
    /// No collision-free IK or straight motion (the detail says which).
    NoMotion(String),
    /// The IK and straight motions were found but the transit planner failed.
    NoTransit(String),
}

impl Planning<'_> {
    /// Tries `cand` (of rank `rank`): IK at the grasp and the pre-grasp, the straight
    /// approach and lift, then the transit from the start to the pre-grasp. `tight` is the
    /// near-margin model with the fingers at the candidate's opening.
    fn attempt(
        &self,
        rank: usize,
        cand: GraspCandidate,
        tight: &CollisionModel,
    ) -> Result<Attempt, GraspError> {
        let (arm, cm, tid, cfg) = (self.arm, self.cm, self.tid, self.cfg);
        let q0 = &self.q0;
        let ik = IkOptions {
            seed: crate::seed::xor_seed(self.seed, rank as u64, 8),
            ..cfg.ik.clone()
        };
        let g = cand.world_from_tcp;
        let back = g * Translation3::new(0.0, 0.0, -cfg.pregrasp_back_m);
        // Grasp pose: fingers may touch the target, nothing else (tight margin).
        let Ok(q_g) = arm.ik(&g, q0, &ik, |q| {
            matches!(tight.check(arm, q, &[], Some(tid)), Ok(None))
        })?
        else {
            return Ok(Attempt::NoMotion(format!(
                "candidate {rank}: no collision-free IK at the grasp"
            )));
        };
        let Ok(q_pre) = arm.ik(&back, &q_g, &ik, |q| cm.is_free(arm, q, &[]))? else {
            return Ok(Attempt::NoMotion(format!(
                "candidate {rank}: no collision-free IK at the pre-grasp"
            )));
        };
        let approach_poses = cartesian(&back, &g, cfg.cartesian_step_m);
        let Some(approach) = follow(arm, &approach_poses, &q_pre, &ik, |q| {
            matches!(tight.check(arm, q, &[], Some(tid)), Ok(None))
        })?
        else {
            return Ok(Attempt::NoMotion(format!(
                "candidate {rank}: straight approach blocked or not continuous"
            )));
        };
        let up = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, cfg.lift_m),
            UnitQuaternion::identity(),
        ) * g;
        let lift_poses = cartesian(&g, &up, cfg.cartesian_step_m);
        let q_end = approach.last().cloned().unwrap_or_else(|| q_g.clone());
        let Some(lift) = follow(arm, &lift_poses, &q_end, &ik, |q| {
            matches!(tight.check(arm, q, &[tid], None), Ok(None))
        })?
        else {
            return Ok(Attempt::NoMotion(format!(
                "candidate {rank}: lift blocked or not continuous"
            )));
        };
        let pcfg = PlannerConfig {
            seed: crate::seed::xor_seed(self.seed, rank as u64, 0),
            ..cfg.planner.clone()
        };
        // The start may sit within the transit margin (e.g. home close to the table):
        // then plan with the tight model.
        let model_for_start = if cm.is_free(arm, q0, &[]) { cm } else { tight };
        let pp = plan_path(q0, &q_pre, arm.limits(), &pcfg, |q| {
            model_for_start.is_free(arm, q, &[])
        });
        Ok(match pp {
            Ok(transit) => Attempt::Planned(Plan {
                rank,
                cand,
                transit,
                approach,
                lift,
            }),
            Err(e) => Attempt::NoTransit(format!("candidate {rank}: planner: {e:?}")),
        })
    }
}

/// Straight-line TCP poses from `a` to `b` (both included) at most `step_m` apart.
fn cartesian(a: &Isometry3<f64>, b: &Isometry3<f64>, step_m: f64) -> Vec<Isometry3<f64>> {
    let d = (b.translation.vector - a.translation.vector).norm();
    let n = (d / step_m).ceil().max(1.0) as usize;
    (0..=n)
        .map(|k| {
            let t = k as f64 / n as f64;
            Isometry3::from_parts(
                Translation3::from(a.translation.vector.lerp(&b.translation.vector, t)),
                a.rotation.slerp(&b.rotation, t),
            )
        })
        .collect()
}

/// Follows `poses` by IK seeded from the previous solution (no restarts, so the path stays
/// continuous); each state must pass `free` and no joint may jump more than 0.25 rad.
fn follow(
    arm: &Arm,
    poses: &[Isometry3<f64>],
    q0: &[f64],
    opt: &IkOptions,
    mut free: impl FnMut(&[f64]) -> bool,
) -> Result<Option<Vec<Vec<f64>>>, GraspError> {
    let mut out = vec![q0.to_vec()];
    let local = IkOptions {
        restarts: 0,
        max_iterations: 40,
        ..opt.clone()
    };
    for p in poses.iter().skip(1) {
        let Some(prev) = out.last() else { break };
        let Ok(q) = arm.ik(p, prev, &local, &mut free)? else {
            return Ok(None);
        };
        if q.iter().zip(prev).any(|(a, b)| (a - b).abs() > 0.25) {
            return Ok(None);
        }
        out.push(q);
    }
    Ok(Some(out))
}

/// The candidate turned by a half turn about its approach (the same grasp, fingers swapped).
fn flipped(c: &GraspCandidate) -> GraspCandidate {
    let mut f = c.clone();
    f.world_from_tcp = c.world_from_tcp
        * Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI),
        );
    f
}
