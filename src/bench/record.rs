//! One line of `results.jsonl`: everything about one episode.
//!
//! Every field is a pure function of the run's configuration and the episode's seed,
//! except those under `timing` (wall-clock times), which vary from run to run.

use serde::{Deserialize, Serialize};

use crate::grasp::FailureReason;

use super::policy::PolicyError;

/// Why an episode did not succeed end to end: `failure` in `results.jsonl`, as its
/// snake_case name (`no_visible_candidates`, `slipped`, ...). The grasp's reasons
/// ([`FailureReason`]) and the policy's ([`PolicyError::reason`]) convert into it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum EpisodeFailure {
    /// The scene could not be built (e.g. placement failed) or rendered.
    SetupFailed,
    /// No object of the scene is visible from the camera.
    NoVisibleCandidates,
    /// The policy failed: crashed, replied with garbage, or with the wrong number of scores.
    PolicyError,
    /// The policy did not answer in time.
    PolicyTimeout,
    /// Grasp: no candidate fits the gripper ([`FailureReason::NoGraspCandidate`]).
    NoGraspCandidate,
    /// Grasp: no reachable, collision-free grasp and pre-grasp ([`FailureReason::IkFailed`]).
    IkFailed,
    /// Grasp: no collision-free path ([`FailureReason::PlanFailed`]).
    PlanFailed,
    /// Grasp: the arm hit something or knocked an object off ([`FailureReason::Collision`]).
    Collision,
    /// Grasp: the object was not lifted to the height ([`FailureReason::Slipped`]).
    Slipped,
    /// Grasp: the object was lifted but fell out ([`FailureReason::Dropped`]).
    Dropped,
    /// Grasp: the simulation went unstable ([`FailureReason::SimUnstable`]).
    SimUnstable,
    /// The grasper returned an error instead of an outcome.
    GraspError,
    /// Objects are visible, but none that affords the verb: the episode cannot succeed (the
    /// grasp of the chosen object is still recorded).
    TargetNotVisible,
    /// The grasp succeeded on an object that does not afford the verb.
    WrongObject,
}

impl EpisodeFailure {
    /// Every reason, in declaration order.
    pub const ALL: [EpisodeFailure; 14] = [
        EpisodeFailure::SetupFailed,
        EpisodeFailure::NoVisibleCandidates,
        EpisodeFailure::PolicyError,
        EpisodeFailure::PolicyTimeout,
        EpisodeFailure::NoGraspCandidate,
        EpisodeFailure::IkFailed,
        EpisodeFailure::PlanFailed,
        EpisodeFailure::Collision,
        EpisodeFailure::Slipped,
        EpisodeFailure::Dropped,
        EpisodeFailure::SimUnstable,
        EpisodeFailure::GraspError,
        EpisodeFailure::TargetNotVisible,
        EpisodeFailure::WrongObject,
    ];

    /// The snake_case name used in JSON.
    pub fn as_str(self) -> &'static str {
        match self {
            EpisodeFailure::SetupFailed => "setup_failed",
            EpisodeFailure::NoVisibleCandidates => "no_visible_candidates",
            EpisodeFailure::PolicyError => "policy_error",
            EpisodeFailure::PolicyTimeout => "policy_timeout",
            EpisodeFailure::NoGraspCandidate => "no_grasp_candidate",
            EpisodeFailure::IkFailed => "ik_failed",
            EpisodeFailure::PlanFailed => "plan_failed",
            EpisodeFailure::Collision => "collision",
            EpisodeFailure::Slipped => "slipped",
            EpisodeFailure::Dropped => "dropped",
            EpisodeFailure::SimUnstable => "sim_unstable",
            EpisodeFailure::GraspError => "grasp_error",
            EpisodeFailure::TargetNotVisible => "target_not_visible",
            EpisodeFailure::WrongObject => "wrong_object",
        }
    }
}

impl std::fmt::Display for EpisodeFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl From<FailureReason> for EpisodeFailure {
    fn from(r: FailureReason) -> Self {
        match r {
            FailureReason::NoGraspCandidate => EpisodeFailure::NoGraspCandidate,
            FailureReason::IkFailed => EpisodeFailure::IkFailed,
            FailureReason::PlanFailed => EpisodeFailure::PlanFailed,
            FailureReason::Collision => EpisodeFailure::Collision,
            FailureReason::Slipped => EpisodeFailure::Slipped,
            FailureReason::Dropped => EpisodeFailure::Dropped,
            FailureReason::SimUnstable => EpisodeFailure::SimUnstable,
        }
    }
}

impl From<&PolicyError> for EpisodeFailure {
    fn from(e: &PolicyError) -> Self {
        e.reason()
    }
}

/// One candidate of an episode, as recorded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CandidateRecord {
    /// The object's name in the world (`mug_2`).
    pub name: String,
    /// Its class id.
    pub class_id: String,
    /// The YCB id of the real scan it is (`025_mug`), `None` for a procedural proxy.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scan: Option<String>,
    /// Whether its class affords the command's verb (the ground truth).
    pub affords: bool,
    /// Whether it was visible, i.e. a candidate the retriever scored.
    pub visible: bool,
    /// The retriever's score (`None` when not visible or the policy failed).
    pub score: Option<f64>,
    /// Visible pixels in the frame.
    pub visible_px: u64,
    /// Fraction hidden by other things (0 = fully visible, 1 = hidden).
    pub occluded_fraction: f64,
    /// Below the visibility thresholds (kept, flagged).
    pub flagged_low_visibility: bool,
    /// The crop file, relative to the run folder (`None` when not visible).
    pub crop: Option<String>,
}

/// The grasp of the chosen object, as recorded (wall times are in [`Timing`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspRecord {
    /// The grasped object's name.
    pub object: String,
    /// Its class id.
    pub class_id: String,
    /// Grasp success as design.md defines it.
    pub success: bool,
    /// The failure reason (`None` on success).
    pub failure: Option<FailureReason>,
    /// Rise of the object's lowest point at the end of the hold (m).
    pub lift_m: f64,
    /// Lowest point above the table top at the end (m).
    pub lowest_above_table_m: f64,
    /// Simulated seconds of the grasp.
    pub sim_s: f64,
    /// Grasp candidates synthesised.
    pub candidates: usize,
    /// Rank of the candidate executed.
    pub candidate_rank: Option<usize>,
    /// `top_down` or `side`.
    pub approach: Option<String>,
    /// Whether each finger touched the object at the end.
    pub finger_contacts: [bool; 2],
    /// Largest joint tracking error (rad).
    pub tracking_error_max_rad: f64,
    /// Other objects that ended off the table.
    pub knocked_off: Vec<String>,
    /// A note on the failure.
    pub detail: String,
}

/// Wall-clock times of an episode's stages (s): the only fields that vary between runs.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Timing {
    /// Building the world and settling the objects.
    pub setup_s: f64,
    /// Rendering the frame and cutting the crops.
    pub render_s: f64,
    /// The retriever.
    pub retrieve_s: f64,
    /// Grasp synthesis, IK and planning.
    pub plan_s: f64,
    /// Executing the grasp in simulation.
    pub execute_s: f64,
    /// The whole episode.
    pub total_s: f64,
}

/// One episode's result: one line of `results.jsonl`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeRecord {
    /// `<scene>/<index>`, e.g. `kitchen_counter/0007`.
    pub episode_id: String,
    /// Position in the run's episode list (0-based; shards keep it).
    pub index: usize,
    /// The scene's name.
    pub scene: String,
    /// The episode's number within its scene.
    pub episode: usize,
    /// The episode's seed (layout, instances, command, grasp).
    pub seed: u64,
    /// The command.
    pub command: String,
    /// The command's verb.
    pub verb: String,
    /// The template it was made from.
    pub template: String,
    /// `verb-only` or `noun-and-verb`.
    pub command_style: String,
    /// The class planned as the answer.
    #[serde(default)]
    pub answer_class: String,
    /// Its side of the official class split: `train` (seen by the bundled model), `val` or
    /// `test` (unseen); `None` when the split does not list it.
    #[serde(default)]
    pub answer_side: Option<crate::model::Side>,
    /// The retriever's name.
    pub retriever: String,
    /// The grasper's name.
    pub grasper: String,
    /// Every object on the table, in world order.
    pub candidates: Vec<CandidateRecord>,
    /// The chosen candidate's name (`None` when nothing was chosen).
    pub chosen: Option<String>,
    /// The names of the objects that afford the verb.
    pub truth: Vec<String>,
    /// The chosen object affords the verb.
    pub retrieval_top1: bool,
    /// One of the two best-scored candidates affords the verb.
    pub retrieval_top2: bool,
    /// The grasp of the chosen object (`None` when no grasp was attempted).
    pub grasp: Option<GraspRecord>,
    /// The grasp succeeded.
    pub grasp_success: bool,
    /// Retrieval correct and grasp success.
    pub end_to_end_success: bool,
    /// Why the episode did not succeed end to end (`None` on success).
    pub failure: Option<EpisodeFailure>,
    /// A human-readable note on the failure (empty on success).
    pub failure_detail: String,
    /// Simulated seconds: settling plus the grasp.
    pub sim_s: f64,
    /// Wall-clock times.
    pub timing: Timing,
}
