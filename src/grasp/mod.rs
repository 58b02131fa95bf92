//! Grasping: arm kinematics and IK, a parry3d collision model, grasp synthesis from the
//! object's surface (a scan's collision pieces, a proxy's mesh), joint-space planning
//! (RRT-Connect), time parameterisation, execution in the physics world and the grasp
//! outcome.

mod bench;
mod collision;
mod error;
mod execute;
mod kinematics;
mod plan;
mod planner;
mod surface;
mod synthesis;
mod trajectory;

pub use bench::{
    BENCH_SCENE, ClassResult, DISTRACTORS, GraspBenchReport, find_object, grasp_bench,
    grasp_in_scene, scene_robot,
};
pub use collision::{CollisionModel, Hit, ObstacleId};
pub use error::GraspError;
pub use execute::{
    FailureReason, GraspConfig, GraspOutcome, GraspSurface, GraspTarget, grasp_object,
};
pub use kinematics::{Arm, IK_POSITION_TOL_M, IK_ROTATION_TOL_RAD, IkFailure, IkOptions};
pub use planner::{PlanFailure, PlannerConfig, edge_is_free, path_length, plan_path, shortcut};
pub use surface::sample_collision_surface;
pub use synthesis::{
    ApproachKind, GraspCandidate, GripperGeometry, SurfacePoint, SynthesisConfig, principal_axes,
    sample_surface, synthesize,
};
pub use trajectory::Trajectory;
