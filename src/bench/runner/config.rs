//! What a run does: [`BenchConfig`] with its defaults, the default suite, [`Shard`] and the
//! answer rule the episodes are planned by.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::assets::ObjectLibrary;
use crate::model::{Split, bundled_model_dir};
use crate::render::{AdapterChoice, CropMode, RenderConfig};

use crate::bench::builtin::RetrieverSpec;
use crate::bench::episode::{AnswerRule, Answers};
use crate::bench::error::BenchError;

/// One shard of a run: `index` of `count`, 1-based (`--shard 2/3`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// 1..=count.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// Parses `I/N` with 1 <= I <= N.
    pub fn parse(text: &str) -> Result<Self, BenchError> {
        let bad = || BenchError::InvalidArgument {
            field: "--shard".into(),
            value: text.into(),
            expected: "I/N with 1 <= I <= N, e.g. 2/8".into(),
        };
        let (i, n) = text.trim().split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }

    /// Whether the episode at `index` of the full list belongs to this shard (round robin,
    /// so every shard gets a share of every scene).
    pub fn contains(&self, index: usize) -> bool {
        index % self.count == self.index - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// What a run does.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    /// Scene files, in order.
    pub scenes: Vec<PathBuf>,
    /// Episodes per scene (`None`: each scene's `[episodes] count`).
    pub episodes_per_scene: Option<usize>,
    /// The run seed.
    pub seed: u64,
    /// The retriever.
    pub retriever: RetrieverSpec,
    /// Time an external policy gets per episode (s).
    pub policy_timeout_s: f64,
    /// Worker threads.
    pub jobs: usize,
    /// Run only this shard.
    pub shard: Option<Shard>,
    /// The run folder.
    pub out: PathBuf,
    /// Complete an interrupted run in `out` instead of starting afresh.
    pub resume: bool,
    /// Crop side (px).
    pub crop_size_px: u32,
    /// Crop mode.
    pub crop_mode: CropMode,
    /// Crop margin (fraction of the mask box's longer side).
    pub crop_margin_fraction: f64,
    /// Keep each episode's `rgb.png` and `depth.png` (always on for external policies).
    pub keep_frames: bool,
    /// Adapter choice for the renderers.
    pub adapter: AdapterChoice,
    /// Level of detail of the drawn meshes ([`RenderConfig::with_lod_error_m`]), metres.
    pub lod_error_m: f32,
    /// The class split records name the answer's side by (the official one; `None`: sides
    /// are not recorded and `answers` must be `any`).
    pub split: Option<Split>,
    /// Which classes may be asked for.
    pub answers: Answers,
}

/// The default suite: every scene in the data folder's `scenes/` ([`crate::data::data_dir`]),
/// by name.
pub fn default_suite() -> Result<Vec<PathBuf>, BenchError> {
    let dir = crate::data::data_path("scenes")?;
    let rd = std::fs::read_dir(&dir).map_err(|e| BenchError::io(&dir, e))?;
    let mut out: Vec<PathBuf> = rd
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    out.sort();
    Ok(out)
}

impl BenchConfig {
    /// The defaults of `handme bench` with no arguments: the default suite, the bundled
    /// model, seed 0, one job per core, 64 px masked crops (the model's input), answers of
    /// the official split's `test` classes, `out`.
    pub fn defaults(out: PathBuf) -> Result<Self, BenchError> {
        Ok(Self {
            scenes: default_suite()?,
            episodes_per_scene: None,
            seed: 0,
            retriever: RetrieverSpec::Embedding {
                model_dir: bundled_model_dir()?,
            },
            policy_timeout_s: 10.0,
            jobs: std::thread::available_parallelism().map_or(1, |n| n.get()),
            shard: None,
            out,
            resume: false,
            crop_size_px: 64,
            crop_mode: CropMode::Masked,
            crop_margin_fraction: 0.08,
            keep_frames: false,
            adapter: AdapterChoice::FromEnv,
            lod_error_m: RenderConfig::default().lod_error_m,
            split: Some(official_split()?),
            answers: Answers::Test,
        })
    }
}

/// The official class split of the bundled object library.
fn official_split() -> Result<Split, BenchError> {
    let lib = ObjectLibrary::bundled().map_err(|e| BenchError::Scene {
        file: ObjectLibrary::bundled_dir()
            .map_or_else(|d| d.to_string(), |p| p.display().to_string()),
        message: e.to_string(),
    })?;
    let path = crate::model::official_split_path(lib.dir());
    crate::model::SplitFile::load(&path, &crate::model::class_records(&lib))
        .map(|f| f.split)
        .map_err(|e| BenchError::Scene {
            file: path.display().to_string(),
            message: e.to_string(),
        })
}

/// The answer rule of a run; `answers` other than `any` need a split.
pub(super) fn answer_rule(cfg: &BenchConfig) -> Result<AnswerRule<'_>, BenchError> {
    if cfg.answers != Answers::Any && cfg.split.is_none() {
        return Err(BenchError::InvalidArgument {
            field: "answers".into(),
            value: format!("{:?}", cfg.answers).to_lowercase(),
            expected: "`any` when the run has no class split".into(),
        });
    }
    Ok(AnswerRule {
        split: cfg.split.as_ref(),
        answers: cfg.answers,
    })
}
