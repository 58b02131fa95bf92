//! The built-in policies: retrievers `embedding` (the trained model), `random` and `oracle`,
//! and the `scripted` grasper (the grasp planner of [`crate::grasp`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use nalgebra::Isometry3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::assets::RobotModel;
use crate::grasp::{GraspConfig, GraspError, GraspOutcome, GraspTarget, grasp_object};
use crate::model::{EmbeddingModel, fnv1a};
use crate::seed::derive_seed;
use crate::sim::World;

use super::error::BenchError;
use super::policy::{Grasper, Observation, PolicyError, Retriever};

/// Which retriever a run uses (`--retriever`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RetrieverSpec {
    /// The trained embedding model in this folder.
    Embedding {
        /// The model folder.
        model_dir: PathBuf,
    },
    /// Uniform random scores (seeded per episode): the chance baseline.
    Random,
    /// The ground truth: an upper bound that isolates grasping.
    Oracle,
    /// A process speaking the JSON-lines policy protocol (`docs/policy-protocol.md`).
    External {
        /// The command line, run by `sh -c`.
        command: String,
    },
    /// A retriever the caller of [`crate::bench::run_with`] makes (a Python callable);
    /// never parsed from `--retriever`.
    Custom {
        /// The name results report (e.g. `python:my_policy`).
        name: String,
    },
}

impl RetrieverSpec {
    /// Parses `embedding`, `random`, `oracle` or `external:CMD`; `embedding` uses
    /// `model_dir`.
    pub fn parse(text: &str, model_dir: &Path) -> Result<Self, BenchError> {
        let t = text.trim();
        if let Some(cmd) = t.strip_prefix("external:") {
            if cmd.trim().is_empty() {
                return Err(BenchError::InvalidArgument {
                    field: "--retriever".into(),
                    value: text.into(),
                    expected: "a command after external:, e.g. external:python3 examples/policy.py"
                        .into(),
                });
            }
            return Ok(RetrieverSpec::External {
                command: cmd.trim().to_string(),
            });
        }
        match t {
            "embedding" => Ok(RetrieverSpec::Embedding {
                model_dir: model_dir.to_path_buf(),
            }),
            "random" => Ok(RetrieverSpec::Random),
            "oracle" => Ok(RetrieverSpec::Oracle),
            _ => Err(BenchError::InvalidArgument {
                field: "--retriever".into(),
                value: text.into(),
                expected: "one of embedding, random, oracle, external:CMD".into(),
            }),
        }
    }

    /// The name results report (`embedding`, `random`, `oracle`, `external:CMD`).
    pub fn name(&self) -> String {
        match self {
            RetrieverSpec::Embedding { .. } => "embedding".into(),
            RetrieverSpec::Random => "random".into(),
            RetrieverSpec::Oracle => "oracle".into(),
            RetrieverSpec::External { command } => format!("external:{command}"),
            RetrieverSpec::Custom { name } => name.clone(),
        }
    }
}

/// The trained model: cosine similarity of the command's and each crop's embedding.
pub struct EmbeddingRetriever {
    model: EmbeddingModel,
}

impl EmbeddingRetriever {
    /// Loads the model in `dir`.
    pub fn load(dir: &Path) -> Result<Self, BenchError> {
        let model = EmbeddingModel::load(dir).map_err(|e| BenchError::Policy {
            policy: "embedding".into(),
            message: e.to_string(),
        })?;
        Ok(Self { model })
    }

    /// A retriever around a loaded model.
    pub fn new(model: EmbeddingModel) -> Self {
        Self { model }
    }
}

impl Retriever for EmbeddingRetriever {
    fn name(&self) -> String {
        "embedding".into()
    }

    fn score(&mut self, obs: &Observation) -> Result<Vec<f64>, PolicyError> {
        let crops: Vec<_> = obs.candidates.iter().map(|c| c.crop.clone()).collect();
        self.model
            .score(&obs.command, &crops)
            .map(|s| s.into_iter().map(f64::from).collect())
            .map_err(|e| PolicyError::Failed(e.to_string()))
    }
}

/// Uniform random scores, seeded by the run seed and the episode id (so they do not depend
/// on which worker runs the episode).
pub struct RandomRetriever {
    seed: u64,
}

impl RandomRetriever {
    /// A random retriever for the run seed `seed`.
    pub fn new(seed: u64) -> Self {
        Self { seed }
    }
}

impl Retriever for RandomRetriever {
    fn name(&self) -> String {
        "random".into()
    }

    fn score(&mut self, obs: &Observation) -> Result<Vec<f64>, PolicyError> {
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(
            self.seed,
            0x7a4d,
            fnv1a(obs.episode_id.as_bytes()),
        ));
        Ok(obs.candidates.iter().map(|_| rng.random::<f64>()).collect())
    }
}

/// The ground truth of the episodes of a run: for each episode, which of its objects afford
/// the command's verb. [`crate::bench::run_episode`] writes each episode's before asking the
/// retriever (when its context has one); only the [`OracleRetriever`] is given it. Clones
/// share one table.
#[derive(Clone, Debug, Default)]
pub struct GroundTruth {
    /// Episode id → (object name, affords the verb), for episodes not yet scored.
    episodes: Arc<Mutex<BTreeMap<String, BTreeMap<String, bool>>>>,
}

impl GroundTruth {
    /// An empty table.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets the truth of `episode_id`: whether each named object affords its verb.
    pub fn set(&self, episode_id: &str, affords: impl IntoIterator<Item = (String, bool)>) {
        if let Ok(mut t) = self.episodes.lock() {
            t.insert(episode_id.to_string(), affords.into_iter().collect());
        }
    }

    /// Takes the truth of `episode_id` out of the table.
    pub fn take(&self, episode_id: &str) -> Option<BTreeMap<String, bool>> {
        self.episodes.lock().ok()?.remove(episode_id)
    }
}

/// The ground truth: 1 for candidates that afford the verb, 0 for the others.
pub struct OracleRetriever {
    truth: GroundTruth,
}

impl OracleRetriever {
    /// An oracle reading the episodes' truth from `truth` (the table the episodes' context
    /// writes to).
    pub fn new(truth: GroundTruth) -> Self {
        Self { truth }
    }
}

impl Retriever for OracleRetriever {
    fn name(&self) -> String {
        "oracle".into()
    }

    fn score(&mut self, obs: &Observation) -> Result<Vec<f64>, PolicyError> {
        let missing = |what: String| {
            PolicyError::Failed(format!(
                "the oracle has no ground truth for {what}: expected the episode's context to \
                 hold the oracle's GroundTruth"
            ))
        };
        let truth = self
            .truth
            .take(&obs.episode_id)
            .ok_or_else(|| missing(format!("episode {}", obs.episode_id)))?;
        obs.candidates
            .iter()
            .map(|c| match truth.get(&c.name) {
                Some(&affords) => Ok(if affords { 1.0 } else { 0.0 }),
                None => Err(missing(format!("{} of episode {}", c.name, obs.episode_id))),
            })
            .collect()
    }
}

/// The scripted grasp planner ([`grasp_object`]).
#[derive(Clone, Debug, Default)]
pub struct ScriptedGrasper {
    /// Its settings.
    pub config: GraspConfig,
}

impl Grasper for ScriptedGrasper {
    fn name(&self) -> String {
        "scripted".into()
    }

    fn grasp(
        &mut self,
        world: &mut World,
        model: &RobotModel,
        world_from_base: Isometry3<f64>,
        target: GraspTarget<'_>,
        seed: u64,
    ) -> Result<GraspOutcome, GraspError> {
        grasp_object(world, model, world_from_base, target, &self.config, seed)
    }
}
