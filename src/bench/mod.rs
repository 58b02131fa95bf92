//! The benchmark: episodes (scene + seed → settled world → frame and crops → retriever
//! scores → scripted grasp → outcome), swappable policies (the [`Retriever`] and
//! [`Grasper`] traits, built-ins and external processes), runs over many episodes in
//! parallel with results appended as they finish, metrics with Wilson intervals, reports
//! (`summary.json`, `summary.md`, `report.html`) and shards.

mod error;
mod external;
mod policy;
mod record;

pub use error::BenchError;
pub use external::{ExternalRetriever, PROTOCOL_VERSION};
pub use policy::{Candidate, Grasper, Observation, PolicyError, Retriever};
pub use record::{CandidateRecord, EpisodeRecord, GraspRecord, Timing};
