//! The benchmark: episodes (scene + seed → settled world → frame and crops → retriever
//! scores → scripted grasp → outcome), swappable policies (the [`Retriever`] and
//! [`Grasper`] traits, built-ins and external processes), runs over many episodes in
//! parallel with results appended as they finish, metrics with Wilson intervals, reports
//! (`summary.json`, `summary.md`, `report.html`) and shards.

mod builtin;
mod episode;
mod error;
mod external;
mod gate;
mod lock;
mod markdown;
mod metrics;
mod phases;
mod policy;
mod record;
mod report;
mod runner;

pub use builtin::{
    EmbeddingRetriever, GroundTruth, OracleRetriever, RandomRetriever, RetrieverSpec,
    ScriptedGrasper,
};
pub use episode::{
    AnswerRule, Answers, EpisodeContext, EpisodeSpec, episode_dir, episode_scene, load_scene_robot,
    plan_scene_episodes,
};
pub use error::BenchError;
pub use external::{ExternalRetriever, PROTOCOL_VERSION, kill_policy_processes};
pub use gate::{Floors, Rate, Shortfall};
pub use lock::{LOCK_FILE, LockOwner, RunLock, host_name, release_run_lock};
pub use markdown::summary_markdown;
pub use metrics::{
    ClusterInterval, GraspClassStats, GroupStats, RunInfo, SideStats, StageTiming, Summary,
    TimingSummary, cluster_bootstrap, summarize, wilson_interval,
};
pub use phases::{Episode, Setup, run_episode};
pub use policy::{Candidate, Grasper, Observation, PolicyError, Retriever};
pub use record::{CandidateRecord, EpisodeFailure, EpisodeRecord, GraspRecord, Timing};
pub use report::{write_atomic, write_report_html, write_summary_files};
pub use runner::{
    BenchConfig, MANIFEST_FILE, Manifest, ManifestScene, POLICY_LOG_FILE, ProgressFn, RESULTS_FILE,
    Renderers, RetrieverFactory, RunOutput, Shard, Suite, default_suite, load_suite, merge,
    read_results, results_text, run, run_with,
};
