//! Arm kinematics for grasping: forward kinematics of the TCP, the geometric Jacobian, and
//! inverse kinematics by damped least squares with joint limits, seeded random restarts and
//! a preference for the solution nearest the current configuration.

use nalgebra::{Isometry3, Matrix6, Point3, SMatrix, Vector3, Vector6};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::assets::{Chain, RobotModel, RobotProfile, arm_chain};

use super::error::GraspError;

/// Position tolerance of an IK solution (m).
pub const IK_POSITION_TOL_M: f64 = 1e-3;
/// Orientation tolerance of an IK solution (rad): one degree.
pub const IK_ROTATION_TOL_RAD: f64 = std::f64::consts::PI / 180.0;

/// The arm as grasping sees it: the chain from the robot root to the tool centre point, its
/// limits and where its base stands in the world.
#[derive(Clone, Debug)]
pub struct Arm {
    chain: Chain,
    /// The profile's TCP link.
    tcp_link: String,
    /// The profile's flange link.
    flange_link: String,
    limits: Vec<(f64, f64)>,
    velocity_limits_rad_s: Vec<f64>,
    world_from_base: Isometry3<f64>,
    /// Origin of the second joint (the shoulder) in the base frame, for the reach bound.
    shoulder_m: Point3<f64>,
    /// Longest distance from the shoulder to the tip over all configurations (bound).
    reach_m: f64,
}

/// Settings of [`Arm::ik`].
#[derive(Clone, Debug, PartialEq)]
pub struct IkOptions {
    /// Iterations per attempt.
    pub max_iterations: usize,
    /// Random restarts after the attempt from the seed configuration.
    pub restarts: usize,
    /// Position tolerance (m).
    pub position_tol_m: f64,
    /// Orientation tolerance (rad).
    pub rotation_tol_rad: f64,
    /// Damping of the least-squares step.
    pub damping: f64,
    /// Seed of the random restarts.
    pub seed: u64,
}

impl Default for IkOptions {
    fn default() -> Self {
        Self {
            max_iterations: 60,
            restarts: 20,
            position_tol_m: IK_POSITION_TOL_M,
            rotation_tol_rad: IK_ROTATION_TOL_RAD,
            damping: 0.02,
            seed: 0,
        }
    }
}

/// Why IK gave up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IkFailure {
    /// The target is farther from the shoulder than the arm can reach.
    OutOfReach,
    /// No attempt converged within the tolerances (or none was accepted).
    NotConverged,
}

impl Arm {
    /// The arm of `model` as the bundled robot's profile names it ([`RobotProfile::default`]:
    /// root to `gripper_tcp`, or to `iiwa_flange` without a gripper), with its base at
    /// `world_from_base`; for robots built without files. [`Arm::with_profile`] names the
    /// links from a robot's profile.
    pub fn new(model: &RobotModel, world_from_base: Isometry3<f64>) -> Result<Arm, GraspError> {
        Self::with_profile(model, &RobotProfile::default(), world_from_base)
    }

    /// The arm of `model` (root to the profile's TCP link, or to its flange link without a
    /// gripper) with its base at `world_from_base`.
    pub fn with_profile(
        model: &RobotModel,
        profile: &RobotProfile,
        world_from_base: Isometry3<f64>,
    ) -> Result<Arm, GraspError> {
        let chain = arm_chain(model, profile)?;
        if chain.dof() < 6 {
            return Err(GraspError::Robot {
                robot: model.name.clone(),
                problem: format!(
                    "arm chain {} -> {} has {} movable joints: expected at least 6 for 6-D IK",
                    chain.base_link(),
                    chain.tip_link(),
                    chain.dof()
                ),
            });
        }
        let mut limits = chain.limits();
        for l in &mut limits {
            // Continuous joints: one turn either way is plenty for IK and planning.
            if !l.0.is_finite() {
                l.0 = -std::f64::consts::PI;
            }
            if !l.1.is_finite() {
                l.1 = std::f64::consts::PI;
            }
        }
        let velocity_limits_rad_s = chain
            .joint_names()
            .iter()
            .map(|n| {
                model
                    .joint(n)
                    .and_then(|j| j.limit)
                    .map(|l| l.velocity)
                    .filter(|v| v.is_finite() && *v > 0.0)
                    .unwrap_or(1.0)
            })
            .collect();
        let zero = vec![0.0; chain.dof()];
        let axes = chain.joint_axes_in_base(&zero)?;
        let tip = chain.base_from_tip(&zero)?.translation.vector;
        // Reach bound: the polyline from joint 2's origin through every later joint origin
        // to the tip, stretched straight.
        let mut pts: Vec<Vector3<f64>> = axes.iter().skip(1).map(|a| a.origin_m.coords).collect();
        pts.push(tip);
        let reach_m = pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum::<f64>();
        let shoulder_m = Point3::from(pts[0]);
        Ok(Arm {
            chain,
            tcp_link: profile.tcp_link.clone(),
            flange_link: profile.flange_link.clone(),
            limits,
            velocity_limits_rad_s,
            world_from_base,
            shoulder_m,
            reach_m,
        })
    }

    /// The kinematic chain (root to TCP).
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.chain.dof()
    }

    /// Position limits `(lower, upper)` per joint (continuous joints bounded to ±π).
    pub fn limits(&self) -> &[(f64, f64)] {
        &self.limits
    }

    /// Velocity limit per joint from the URDF (rad/s).
    pub fn velocity_limits_rad_s(&self) -> &[f64] {
        &self.velocity_limits_rad_s
    }

    /// Where the robot base stands.
    pub fn world_from_base(&self) -> Isometry3<f64> {
        self.world_from_base
    }

    /// Whether the tip is the gripper's TCP (else the flange or last link).
    pub fn tip_is_tcp(&self) -> bool {
        self.chain.tip_link() == self.tcp_link
    }

    /// The flange link: links from it on are the gripper's.
    pub fn flange_link(&self) -> &str {
        &self.flange_link
    }

    /// World pose of the tip (TCP) at `q`.
    pub fn world_from_tcp(&self, q: &[f64]) -> Result<Isometry3<f64>, GraspError> {
        Ok(self.world_from_base * self.chain.base_from_tip(q)?)
    }

    /// Geometric Jacobian of the tip at `q` in the base frame: rows 0..3 linear, 3..6
    /// angular velocity; one column per joint.
    pub fn jacobian(&self, q: &[f64]) -> Result<SMatrix<f64, 6, 7>, GraspError> {
        let n = self.dof();
        if n != 7 {
            return Err(GraspError::Robot {
                robot: self.chain.tip_link().to_string(),
                problem: format!("{n} joints: the Jacobian is sized for 7"),
            });
        }
        let tip = self.chain.base_from_tip(q)?.translation.vector;
        let axes = self.chain.joint_axes_in_base(q)?;
        let mut j = SMatrix::<f64, 6, 7>::zeros();
        for (c, a) in axes.iter().enumerate() {
            let z = a.axis.into_inner();
            let (lin, ang) = if a.revolute {
                (z.cross(&(tip - a.origin_m.coords)), z)
            } else {
                (z, Vector3::zeros())
            };
            j.fixed_view_mut::<3, 1>(0, c).copy_from(&lin);
            j.fixed_view_mut::<3, 1>(3, c).copy_from(&ang);
        }
        Ok(j)
    }

    /// A uniformly random configuration within the limits.
    pub fn random_configuration(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        self.limits
            .iter()
            .map(|(lo, hi)| {
                let t: f64 = rng.random();
                lo + (hi - lo) * t
            })
            .collect()
    }

    /// Clamps `q` into the limits.
    pub fn clamp(&self, q: &mut [f64]) {
        for (v, (lo, hi)) in q.iter_mut().zip(&self.limits) {
            *v = v.clamp(*lo, *hi);
        }
    }

    /// Pose error `[position; rotation vector]` of the tip at `q` against `base_target`, in
    /// the base frame.
    fn error(&self, q: &[f64], base_target: &Isometry3<f64>) -> Result<Vector6<f64>, GraspError> {
        let now = self.chain.base_from_tip(q)?;
        let dp = base_target.translation.vector - now.translation.vector;
        let dr = (base_target.rotation * now.rotation.inverse()).scaled_axis();
        Ok(Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z))
    }

    /// Damped least squares from `q` (modified in place); true when it converged.
    fn descend(
        &self,
        q: &mut [f64],
        base_target: &Isometry3<f64>,
        opt: &IkOptions,
    ) -> Result<bool, GraspError> {
        let lambda2 = opt.damping * opt.damping;
        for _ in 0..opt.max_iterations {
            let e = self.error(q, base_target)?;
            let ep = e.fixed_rows::<3>(0).norm();
            let er = e.fixed_rows::<3>(3).norm();
            if ep < opt.position_tol_m * 0.5 && er < opt.rotation_tol_rad * 0.5 {
                return Ok(true);
            }
            // Limit the Cartesian step so the linearisation holds.
            let scale = (0.15 / ep.max(1e-12)).min(0.5 / er.max(1e-12)).min(1.0);
            let e = e * scale;
            let j = self.jacobian(q)?;
            let jjt: Matrix6<f64> = j * j.transpose() + Matrix6::identity() * lambda2;
            let Some(chol) = jjt.cholesky() else {
                return Ok(false);
            };
            let dq = j.transpose() * chol.solve(&e);
            let max = dq.amax();
            let s = if max > 0.4 { 0.4 / max } else { 1.0 };
            for (i, v) in q.iter_mut().enumerate() {
                *v += dq[i] * s;
            }
            self.clamp(q);
        }
        let e = self.error(q, base_target)?;
        Ok(e.fixed_rows::<3>(0).norm() < opt.position_tol_m
            && e.fixed_rows::<3>(3).norm() < opt.rotation_tol_rad)
    }

    /// Inverse kinematics for the world pose `world_target` of the tip: first from `seed_q`
    /// (so the answer stays near the current configuration), then from seeded random
    /// restarts; the first solution within the tolerances that `accept` takes (e.g. one free
    /// of collisions) is returned.
    pub fn ik(
        &self,
        world_target: &Isometry3<f64>,
        seed_q: &[f64],
        opt: &IkOptions,
        mut accept: impl FnMut(&[f64]) -> bool,
    ) -> Result<Result<Vec<f64>, IkFailure>, GraspError> {
        if seed_q.len() != self.dof() {
            return Err(GraspError::InvalidArgument {
                function: "Arm::ik".into(),
                field: "seed_q".into(),
                value: format!("{} values", seed_q.len()),
                expected: format!("{} joint positions", self.dof()),
            });
        }
        let base_target = self.world_from_base.inverse() * world_target;
        if (Point3::from(base_target.translation.vector) - self.shoulder_m).norm()
            > self.reach_m + opt.position_tol_m
        {
            return Ok(Err(IkFailure::OutOfReach));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(opt.seed);
        let mut q = seed_q.to_vec();
        self.clamp(&mut q);
        for attempt in 0..=opt.restarts {
            if attempt > 0 {
                q = self.random_configuration(&mut rng);
            }
            if self.descend(&mut q, &base_target, opt)? && accept(&q) {
                return Ok(Ok(q));
            }
        }
        Ok(Err(IkFailure::NotConverged))
    }
}
