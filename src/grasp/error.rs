//! Errors of the grasping stage (bad input and internal faults; a grasp that simply fails
//! is a [`crate::grasp::FailureReason`], not an error).

use std::path::PathBuf;

/// What can go wrong setting up or running a grasp.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GraspError {
    /// handme's data folder (models, objects, scenes, robots) was not found.
    #[error(transparent)]
    DataFolder(#[from] crate::data::DataError),
    /// The robot file could not be used for grasping.
    #[error("robot `{robot}`: {problem}")]
    Robot {
        /// Robot name or URDF path.
        robot: String,
        /// What is missing or wrong.
        problem: String,
    },
    /// A URDF or kinematics error.
    #[error(transparent)]
    Urdf(#[from] crate::assets::UrdfError),
    /// A scan could not be found or loaded (it names the folder and the file).
    #[error(transparent)]
    Scan(#[from] crate::assets::ScanError),
    /// An object class could not be built.
    #[error(transparent)]
    Object(#[from] crate::assets::ObjectError),
    /// A scene file problem.
    #[error(transparent)]
    Scene(#[from] crate::scene::SceneError),
    /// The physics world refused a setting or command (not a mid-grasp instability, which
    /// is the failure reason `sim_unstable`).
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    /// An argument had a bad value.
    #[error("{function}: {field} = {value}: expected {expected}")]
    InvalidArgument {
        /// The function.
        function: String,
        /// The argument.
        field: String,
        /// Its value.
        value: String,
        /// What was expected.
        expected: String,
    },
    /// The object named for a grasp is not in the scene.
    #[error("scene `{scene}`: no object `{object}` (objects: {available:?})")]
    UnknownObject {
        /// Scene file.
        scene: PathBuf,
        /// The requested object (index or class id).
        object: String,
        /// The objects there are.
        available: Vec<String>,
    },
}
