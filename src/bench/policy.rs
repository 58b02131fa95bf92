//! The policy interfaces: a [`Retriever`] scores the visible candidates of an episode for
//! its command; a [`Grasper`] grasps the chosen one in the physics world.

use std::path::PathBuf;

use image::RgbImage;
use nalgebra::Isometry3;

use crate::assets::RobotModel;
use crate::grasp::{GraspError, GraspOutcome, GraspTarget};
use crate::sim::World;

use super::record::EpisodeFailure;

/// One candidate object as a policy sees it: its crop and where it is in the frame.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// The object's name in the world (`mug_2`): the candidate's id in the episode.
    pub name: String,
    /// Its instance id in the frame's segmentation.
    pub instance_id: u32,
    /// The crop at the model's input size.
    pub crop: RgbImage,
    /// The crop as a PNG file (absolute path), for external policies.
    pub crop_png: PathBuf,
    /// The crop's square in frame pixels before resizing: `[x_min, y_min, side]`.
    pub box_px: [i64; 3],
    /// Visible pixels of the object in the frame.
    pub visible_px: u64,
    /// Fraction of the object hidden by others (0 = fully visible).
    pub occluded_fraction: f64,
    /// Below the visibility thresholds (kept as a candidate, flagged).
    pub flagged_low_visibility: bool,
}

/// What a retriever is given for one episode.
#[derive(Clone, Debug)]
pub struct Observation {
    /// The episode's id (`<scene>/<index>`, e.g. `kitchen_counter/0007`).
    pub episode_id: String,
    /// The command, e.g. "Hand me something to cut".
    pub command: String,
    /// The visible candidates, in world order.
    pub candidates: Vec<Candidate>,
    /// The camera ([`crate::render::camera_json`]: K, `world_from_camera`, convention).
    pub camera: serde_json::Value,
    /// The full colour frame as a PNG file (absolute path), when the run keeps frames.
    pub rgb_png: Option<PathBuf>,
    /// The 16-bit depth PNG (millimetres), when the run keeps frames.
    pub depth_png: Option<PathBuf>,
}

/// Why a policy produced no usable answer for an episode.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PolicyError {
    /// The policy failed: crashed, replied with garbage, or with the wrong number of scores.
    #[error("{0}")]
    Failed(String),
    /// The policy did not answer in time.
    #[error("no reply within {timeout_s} s")]
    Timeout {
        /// The time allowed (s).
        timeout_s: f64,
    },
}

impl PolicyError {
    /// The episode failure reason: `policy_error` or `policy_timeout`.
    pub fn reason(&self) -> EpisodeFailure {
        match self {
            PolicyError::Failed(_) => EpisodeFailure::PolicyError,
            PolicyError::Timeout { .. } => EpisodeFailure::PolicyTimeout,
        }
    }
}

/// Scores the candidates of an episode for its command; the benchmark takes the highest.
///
/// One retriever serves one worker thread and sees its episodes one at a time, so it may
/// keep state (a loaded model, a child process). Scores are finite numbers, one per
/// candidate, in the candidates' order; higher means a better fit.
pub trait Retriever: Send {
    /// The retriever's name as reported (`embedding`, `random`, `oracle`, `external:...`).
    fn name(&self) -> String;

    /// Scores for `obs.candidates` (same length, same order). The observation holds no
    /// ground truth; the `oracle` gets it through its own constructor
    /// ([`crate::bench::OracleRetriever::new`]).
    fn score(&mut self, obs: &Observation) -> Result<Vec<f64>, PolicyError>;

    /// How many times the retriever had to restart (external processes); 0 for others.
    fn restarts(&self) -> usize {
        0
    }
}

/// Grasps the chosen object in the settled world.
pub trait Grasper: Send {
    /// The grasper's name as reported (`scripted`).
    fn name(&self) -> String;

    /// Grasps `target` with the robot `model` standing at `world_from_base`; `seed` drives
    /// every random choice of the grasp.
    fn grasp(
        &mut self,
        world: &mut World,
        model: &RobotModel,
        world_from_base: Isometry3<f64>,
        target: GraspTarget<'_>,
        seed: u64,
    ) -> Result<GraspOutcome, GraspError>;
}
