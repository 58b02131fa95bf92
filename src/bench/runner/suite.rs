//! The suite of a run: its scenes, robots and planned episodes, and `run.json`
//! ([`Manifest`]), which says everything that decides the run's results.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::assets::{ObjectLibrary, RobotModel, ScanUse};
use crate::model::{Split, fnv1a};
use crate::render::CropMode;
use crate::scene::{Scene, load_scene};

use super::MANIFEST_FILE;
use super::config::{BenchConfig, Shard, answer_rule};
use crate::bench::builtin::RetrieverSpec;
use crate::bench::episode::{Answers, EpisodeSpec, load_scene_robot, plan_scene_episodes};
use crate::bench::error::BenchError;

/// FNV-1a of bytes, as a hex digest of files in the manifest.
fn digest(bytes: &[u8]) -> String {
    format!("{:016x}", fnv1a(bytes))
}

/// One scene of a run's manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestScene {
    /// Its name.
    pub name: String,
    /// The file as given.
    pub file: String,
    /// FNV-1a digest of the file's bytes.
    pub digest: String,
    /// Episodes of this scene.
    pub episodes: usize,
}

/// `run.json`: everything that decides a run's results (not `jobs`, not the folder), so a
/// `--resume` or a `merge` can check that the pieces belong together.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// handme's version.
    pub handme_version: String,
    /// The scenes, in order.
    pub scenes: Vec<ManifestScene>,
    /// The run seed.
    pub seed: u64,
    /// The retriever's name.
    pub retriever: String,
    /// The model folder and the digest of its weights (embedding retriever only).
    pub model: Option<(String, String)>,
    /// The grasper's name.
    pub grasper: String,
    /// Crop side (px).
    pub crop_size_px: u32,
    /// `masked` or `context`.
    pub crop_mode: String,
    /// Crop margin.
    pub crop_margin_fraction: f64,
    /// External policy timeout (s).
    pub policy_timeout_s: f64,
    /// Episodes of the whole (unsharded) run.
    pub total_episodes: usize,
    /// The shard this folder holds (`None`: all episodes).
    pub shard: Option<Shard>,
    /// The classes whose real scan replaced the proxy, with the scan's YCB id and folder,
    /// sorted by class; empty: proxies only (`--proxies`).
    #[serde(default)]
    pub scans: Vec<ScanUse>,
    /// Level of detail of the drawn meshes in metres (0, what runs before it was recorded
    /// drew: every mesh as loaded).
    #[serde(default)]
    pub lod_error_m: f32,
    /// Which classes episodes ask for.
    #[serde(default)]
    pub answers: Answers,
    /// The class split the answers' sides come from.
    #[serde(default)]
    pub split: Option<Split>,
    /// Scenes left out because none of their verbs can be asked for with answers of the
    /// `answers` side: scene name → why.
    #[serde(default)]
    pub skipped_scenes: BTreeMap<String, String>,
}

impl Manifest {
    /// The manifest with the shard removed: what shards of one run share.
    pub fn unsharded(&self) -> Manifest {
        Manifest {
            shard: None,
            ..self.clone()
        }
    }

    /// Reads `dir/run.json`.
    pub fn load(dir: &Path) -> Result<Manifest, BenchError> {
        let p = dir.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&p).map_err(|e| BenchError::io(&p, e))?;
        serde_json::from_str(&text).map_err(|e| BenchError::Malformed {
            path: p,
            line: e.line(),
            message: e.to_string(),
        })
    }
}

/// A loaded suite: scenes, their robots, the episode list.
pub struct Suite {
    /// The scenes, in order.
    pub scenes: Vec<Scene>,
    /// Each scene's robot.
    pub robots: Vec<RobotModel>,
    /// Every episode of the (unsharded) run, in order.
    pub episodes: Vec<EpisodeSpec>,
    /// The manifest.
    pub manifest: Manifest,
}

/// Loads the scenes and plans every episode.
pub fn load_suite(cfg: &BenchConfig, lib: &ObjectLibrary) -> Result<Suite, BenchError> {
    if cfg.scenes.is_empty() {
        return Err(BenchError::InvalidArgument {
            field: "SCENE".into(),
            value: String::new(),
            expected: "at least one scene file".into(),
        });
    }
    let mut scenes = Vec::new();
    let mut robots = Vec::new();
    let mut episodes = Vec::new();
    let mut mscenes = Vec::new();
    let mut names = BTreeSet::new();
    let rule = answer_rule(cfg)?;
    let mut skipped = BTreeMap::new();
    for path in &cfg.scenes {
        let i = scenes.len();
        let scene = load_scene(path).map_err(|e| BenchError::Scene {
            file: path.display().to_string(),
            message: e.to_string(),
        })?;
        if !names.insert(scene.name.clone()) {
            return Err(BenchError::Scene {
                file: path.display().to_string(),
                message: format!(
                    "name {:?} is used by another scene of the run; expected unique scene names",
                    scene.name
                ),
            });
        }
        let count = cfg.episodes_per_scene.unwrap_or(scene.episodes.count);
        let planned =
            match plan_scene_episodes(&scene, i, lib, cfg.seed, count, episodes.len(), &rule) {
                Err(BenchError::NoAnswer { message, .. }) if cfg.answers != Answers::Any => {
                    skipped.insert(scene.name.clone(), message);
                    continue;
                }
                other => other?,
            };
        let bytes = std::fs::read(path).map_err(|e| BenchError::io(path, e))?;
        mscenes.push(ManifestScene {
            name: scene.name.clone(),
            file: path.display().to_string(),
            digest: digest(&bytes),
            episodes: count,
        });
        episodes.extend(planned);
        robots.push(load_scene_robot(&scene)?);
        scenes.push(scene);
    }
    let model = match &cfg.retriever {
        RetrieverSpec::Embedding { model_dir } => {
            let p = model_dir.join("model.bpk");
            let bytes = std::fs::read(&p).map_err(|e| BenchError::Policy {
                policy: "embedding".into(),
                message: format!("{}: {e}", p.display()),
            })?;
            Some((model_dir.display().to_string(), digest(&bytes)))
        }
        _ => None,
    };
    let manifest = Manifest {
        handme_version: env!("CARGO_PKG_VERSION").into(),
        scenes: mscenes,
        seed: cfg.seed,
        retriever: cfg.retriever.name(),
        model,
        grasper: "scripted".into(),
        crop_size_px: cfg.crop_size_px,
        crop_mode: match cfg.crop_mode {
            CropMode::Masked => "masked".into(),
            CropMode::Context => "context".into(),
        },
        crop_margin_fraction: cfg.crop_margin_fraction,
        policy_timeout_s: cfg.policy_timeout_s,
        total_episodes: episodes.len(),
        shard: cfg.shard,
        scans: lib.scan_uses(),
        lod_error_m: cfg.lod_error_m,
        answers: cfg.answers,
        split: cfg.split.clone(),
        skipped_scenes: skipped,
    };
    if episodes.is_empty() && !manifest.skipped_scenes.is_empty() {
        let why: Vec<String> = manifest
            .skipped_scenes
            .iter()
            .map(|(k, v)| format!("{k}: {v}"))
            .collect();
        return Err(BenchError::InvalidArgument {
            field: "--answers".into(),
            value: format!("{:?}", cfg.answers).to_lowercase(),
            expected: format!(
                "scenes with a class of that side to ask for (or --answers any); {}",
                why.join("; ")
            ),
        });
    }
    Ok(Suite {
        scenes,
        robots,
        episodes,
        manifest,
    })
}
