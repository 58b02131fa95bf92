//! World settings: time step, solver, drives, friction, fault and placement thresholds.

use serde::{Deserialize, Serialize};

/// How two friction coefficients combine at a contact (the same rule for every collider).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrictionCombine {
    /// `min(a, b)`: the more slippery surface wins (a 0.05 object slips out of 1.5 pads).
    Min,
    /// `a * b` (PyBullet's rule).
    Multiply,
    /// `sqrt(a * b)`.
    GeometricMean,
    /// `(a + b) / 2` (rapier's default).
    Average,
}

/// Settings of a [`crate::sim::World`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldConfig {
    /// Fixed time step of one [`crate::sim::World::step`] (s) (default: 1/240).
    pub dt_s: f64,
    /// Solver substeps per step: rapier's `num_solver_iterations`, each a TGS substep. The
    /// cost is nearly linear in it (the arm multibody is solved per substep); 2 holds the
    /// friction grasps with < 5 mm slip at about twice the speed of 4 (default: 2).
    pub substeps: usize,
    /// Projected Gauss-Seidel iterations inside each substep (default: 1).
    pub pgs_iterations: usize,
    /// Gravity (m/s²), z up (default: [0, 0, -9.81]).
    pub gravity_m_s2: [f64; 3],
    /// Natural frequency of contacts between moving bodies, rapier's contact softness (Hz)
    /// (default: 30).
    pub contact_frequency_hz: f64,
    /// Damping ratio of contacts between moving bodies (default: 10).
    pub contact_damping_ratio: f64,
    /// Friction coefficient of finger pad colliders (default: 1.5).
    pub pad_friction: f64,
    /// Friction coefficient of the robot's other colliders (default: 0.5).
    pub robot_friction: f64,
    /// Friction coefficient of the floor (default: 0.5).
    pub floor_friction: f64,
    /// How friction coefficients combine (default: min).
    pub friction_combine: FrictionCombine,
    /// Stiffness of the arm joints' position drives, acceleration-based (1/s²) (default: 1e5).
    pub arm_stiffness: f64,
    /// Damping of the arm joints' position drives, acceleration-based (1/s) (default: 700).
    pub arm_damping: f64,
    /// Integral gain of the arm drives: the set-point is offset by this times the integrated
    /// tracking error, removing the steady-state sag under gravity and payload (1/s)
    /// (default: 20).
    pub arm_integral_gain: f64,
    /// Bound on the integral offset of each arm drive (rad) (default: 0.02).
    pub arm_integral_limit_rad: f64,
    /// Stiffness of the finger drives, acceleration-based (1/s²) (default: 1e4).
    pub finger_stiffness: f64,
    /// Damping of the finger drives, acceleration-based (1/s) (default: 200).
    pub finger_damping: f64,
    /// Passive viscous damping on every robot joint (N m s/rad or N s/m) (default: 0.1).
    pub joint_damping: f64,
    /// Contacts between robot bodies more than `self_collision_skip_hops` joints apart
    /// (default: true).
    pub self_collision: bool,
    /// Robot bodies this many joints apart or closer never collide: 1 excludes adjacent
    /// links only; 2 also links two joints apart and the two fingers, whose near-touching
    /// speculative contacts otherwise cost more than half the step time at rest (default: 2).
    pub self_collision_skip_hops: usize,
    /// Continuous collision detection for objects (default: false: objects move slowly).
    pub ccd: bool,
    /// Let objects at rest sleep (default: true).
    pub object_sleeping: bool,
    /// Reuse contacts of pairs that barely moved (rapier's contact recycling). Off because
    /// with it a cylinder resting on the table keeps rocking at about 3 rad/s and never
    /// sleeps (default: false).
    pub contact_recycling: bool,
    /// Linear speed above which a body counts as running away (m/s) (default: 20).
    pub max_linear_speed_m_s: f64,
    /// Angular speed above which a body counts as running away (rad/s) (default: 200).
    pub max_angular_speed_rad_s: f64,
    /// Name of the link whose pose [`crate::sim::World::flange_pose`] returns;
    /// [`crate::sim::World::from_scene`] replaces it with the robot profile's `flange_link`
    /// (default: "iiwa_flange", the bundled robot profile's).
    pub flange_link: String,
    /// Overlap beyond which a spawned or settled object counts as interpenetrating (m)
    /// (default: 0.002).
    pub penetration_tolerance_m: f64,
    /// Height of an object's lowest point above the table top when it is dropped (m)
    /// (default: 0: touching, so no impact sinks it into the soft contact, which then takes
    /// about 0.3 s to push it back out to rest).
    pub drop_height_m: f64,
    /// Linear speed under which an object is at rest (m/s) (default: 0.005).
    pub rest_linear_speed_m_s: f64,
    /// Angular speed under which an object is at rest (rad/s) (default: 0.05).
    pub rest_angular_speed_rad_s: f64,
    /// Longest settling per placement try (s) (default: 2.0).
    pub settle_time_cap_s: f64,
    /// Shortest settling per placement try (s) (default: 0.05).
    pub settle_min_s: f64,
    /// Settling ends once every new object has been at rest this long without a break (s)
    /// (default: 0.025, six steps of 1/240 s).
    pub settle_rest_run_s: f64,
    /// Tilt of an object's z axis from its spawn orientation beyond which it has tipped over
    /// (rad) (default: 0.5, about 29 deg: an object that falls over turns about 1.57 rad, while
    /// a fruit lying on its side may roll a quarter of that about its own axis).
    pub max_tilt_rad: f64,
    /// Placement rounds of [`crate::sim::World::from_scene`] before it gives up (default: 5).
    pub placement_tries: usize,
}

impl Default for WorldConfig {
    fn default() -> Self {
        Self {
            dt_s: 1.0 / 240.0,
            substeps: 2,
            pgs_iterations: 1,
            gravity_m_s2: [0.0, 0.0, -9.81],
            contact_frequency_hz: 30.0,
            contact_damping_ratio: 10.0,
            pad_friction: 1.5,
            robot_friction: 0.5,
            floor_friction: 0.5,
            friction_combine: FrictionCombine::Min,
            arm_stiffness: 1e5,
            arm_damping: 700.0,
            arm_integral_gain: 20.0,
            arm_integral_limit_rad: 0.02,
            finger_stiffness: 1e4,
            finger_damping: 200.0,
            joint_damping: 0.1,
            self_collision: true,
            self_collision_skip_hops: 2,
            ccd: false,
            object_sleeping: true,
            contact_recycling: false,
            max_linear_speed_m_s: 20.0,
            max_angular_speed_rad_s: 200.0,
            flange_link: crate::assets::RobotProfile::default().flange_link,
            penetration_tolerance_m: 0.002,
            drop_height_m: 0.0,
            rest_linear_speed_m_s: 0.005,
            rest_angular_speed_rad_s: 0.05,
            settle_time_cap_s: 2.0,
            settle_min_s: 0.05,
            settle_rest_run_s: 0.025,
            max_tilt_rad: 0.5,
            placement_tries: 5,
        }
    }
}
