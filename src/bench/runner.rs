//! Runs: the episode list of a suite (or one shard of it), episodes in parallel over worker
//! threads, `results.jsonl` appended and flushed as each episode finishes, `--resume`, and
//! the final files.

use std::collections::{BTreeMap, BTreeSet};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::assets::{ObjectLibrary, RobotModel, ScanUse};
use crate::model::{Split, bundled_model_dir, fnv1a};
use crate::render::{AdapterChoice, CropConfig, CropMode, RenderConfig, Renderer};
use crate::scene::{Scene, load_scene};

use super::builtin::{
    EmbeddingRetriever, GroundTruth, OracleRetriever, RandomRetriever, RetrieverSpec,
    ScriptedGrasper,
};
use super::episode::{
    AnswerRule, Answers, EpisodeContext, EpisodeSpec, load_scene_robot, plan_scene_episodes,
};
use super::error::BenchError;
use super::external::ExternalRetriever;
use super::lock::{LOCK_FILE, RunLock};
use super::metrics::{RunInfo, Summary, summarize};
use super::phases::run_episode;
use super::policy::Retriever;
use super::record::EpisodeRecord;
use super::report::{write_atomic, write_summary_files};

/// The results file of a run folder.
pub const RESULTS_FILE: &str = "results.jsonl";
/// The run's resolved configuration, written when it starts.
pub const MANIFEST_FILE: &str = "run.json";
/// Where external policies' stderr goes, in the run folder.
pub const POLICY_LOG_FILE: &str = "policy_stderr.log";
/// Wall seconds spent on the run folder so far (all calls of a resumed run).
const WALL_FILE: &str = ".wall_s";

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
fn answer_rule(cfg: &BenchConfig) -> Result<AnswerRule<'_>, BenchError> {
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

/// Reads a results file; a last line cut short by an interruption is dropped (and its
/// length returned, so that appending can start after the last complete line).
pub fn read_results(path: &Path) -> Result<(Vec<EpisodeRecord>, u64), BenchError> {
    let file = std::fs::File::open(path).map_err(|e| BenchError::io(path, e))?;
    let mut reader = std::io::BufReader::new(file);
    let mut out = Vec::new();
    let mut good_len = 0u64;
    let mut line = String::new();
    let mut n = 0;
    loop {
        line.clear();
        let read = reader
            .read_line(&mut line)
            .map_err(|e| BenchError::io(path, e))?;
        if read == 0 {
            break;
        }
        n += 1;
        if !line.ends_with('\n') {
            // Cut short: the episode will run again.
            break;
        }
        if line.trim().is_empty() {
            good_len += read as u64;
            continue;
        }
        let rec: EpisodeRecord =
            serde_json::from_str(line.trim_end()).map_err(|e| BenchError::Malformed {
                path: path.to_path_buf(),
                line: n,
                message: format!("{e}: expected one episode record per line"),
            })?;
        out.push(rec);
        good_len += read as u64;
    }
    Ok((out, good_len))
}

/// Records sorted by index, one JSON object per line.
pub fn results_text(records: &[EpisodeRecord]) -> Result<String, BenchError> {
    let mut sorted: Vec<&EpisodeRecord> = records.iter().collect();
    sorted.sort_by_key(|r| r.index);
    let mut text = String::new();
    for r in sorted {
        let line = serde_json::to_string(r).map_err(|e| BenchError::Setup(e.to_string()))?;
        text.push_str(&line);
        text.push('\n');
    }
    Ok(text)
}

/// What a finished run produced.
#[derive(Clone, Debug)]
pub struct RunOutput {
    /// All records of the run folder (earlier ones of a resumed run included), by index.
    pub records: Vec<EpisodeRecord>,
    /// Episodes this call ran.
    pub ran: usize,
    /// Wall time of this call (s).
    pub wall_s: f64,
    /// The manifest.
    pub manifest: Manifest,
    /// The renderer's adapter (empty when no episode ran).
    pub adapter: String,
    /// Restarts of external policy processes.
    pub policy_restarts: usize,
    /// The summary written to `summary.json`.
    pub summary: Summary,
}

/// Progress after each episode: done, total, the record.
pub type ProgressFn<'a> = dyn Fn(usize, usize, &EpisodeRecord) + Sync + 'a;

/// The renderers of one worker: one per camera depth range (near and far planes), made
/// when a scene first needs it.
pub struct Renderers {
    adapter: AdapterChoice,
    lod_error_m: f32,
    made: Vec<((u64, u64), Renderer)>,
}

impl Renderers {
    /// No renderer yet; those made will use `adapter` and draw meshes at `lod_error_m`.
    pub fn new(adapter: AdapterChoice, lod_error_m: f32) -> Self {
        Self {
            adapter,
            lod_error_m,
            made: Vec::new(),
        }
    }

    /// The renderer for `scene`'s first camera.
    pub fn for_scene(&mut self, scene: &Scene) -> Result<&mut Renderer, BenchError> {
        let cam = scene.cameras.first();
        let key = cam.map_or((0, 0), |c| (c.near_m.to_bits(), c.far_m.to_bits()));
        let pos = match self.made.iter().position(|(k, _)| *k == key) {
            Some(p) => p,
            None => {
                let mut rc = RenderConfig {
                    adapter: self.adapter.clone(),
                    ..RenderConfig::default()
                }
                .with_lod_error_m(self.lod_error_m);
                if let Some(c) = cam {
                    rc.near_m = c.near_m;
                    rc.far_m = c.far_m;
                }
                let r = Renderer::new(rc).map_err(|e| BenchError::Setup(e.to_string()))?;
                self.made.push((key, r));
                self.made.len() - 1
            }
        };
        Ok(&mut self.made[pos].1)
    }
}

/// Makes the retriever of one worker thread, for [`RetrieverSpec::Custom`] runs.
pub type RetrieverFactory<'a> = dyn Fn() -> Result<Box<dyn Retriever>, BenchError> + Sync + 'a;

/// The run's retriever; an oracle reads the ground truth from `truth`, a custom one comes
/// from `custom`.
fn make_retriever(
    cfg: &BenchConfig,
    truth: &GroundTruth,
    custom: Option<&RetrieverFactory<'_>>,
) -> Result<Box<dyn Retriever>, BenchError> {
    Ok(match &cfg.retriever {
        RetrieverSpec::Custom { name } => match custom {
            Some(make) => make()?,
            None => {
                return Err(BenchError::InvalidArgument {
                    field: "retriever".into(),
                    value: name.clone(),
                    expected: "a retriever factory for a custom retriever (bench::run_with)".into(),
                });
            }
        },
        RetrieverSpec::Embedding { model_dir } => Box::new(EmbeddingRetriever::load(model_dir)?),
        RetrieverSpec::Random => Box::new(RandomRetriever::new(cfg.seed)),
        RetrieverSpec::Oracle => Box::new(OracleRetriever::new(truth.clone())),
        RetrieverSpec::External { command } => Box::new(ExternalRetriever::new(
            command,
            cfg.policy_timeout_s,
            Some(cfg.out.join(POLICY_LOG_FILE)),
        )?),
    })
}

/// Creates the run folder if need be and takes it for this run ([`RunLock`]): one run per
/// folder.
fn lock_out(out: &Path) -> Result<RunLock, BenchError> {
    if out.exists() && !out.is_dir() {
        return Err(BenchError::InvalidArgument {
            field: "--out".into(),
            value: out.display().to_string(),
            expected: "a folder (this is a file)".into(),
        });
    }
    std::fs::create_dir_all(out).map_err(|e| BenchError::io(out, e))?;
    RunLock::acquire(out)
}

/// Prepares the run folder (locked by this run): a new run clears an earlier handme run
/// there (never a folder that is not one); a resumed run checks that its manifest matches
/// and keeps its complete records. Returns the records kept.
fn prepare_out(cfg: &BenchConfig, manifest: &Manifest) -> Result<Vec<EpisodeRecord>, BenchError> {
    let out = &cfg.out;
    let results = out.join(RESULTS_FILE);
    let man = out.join(MANIFEST_FILE);
    if cfg.resume && man.exists() {
        let old = Manifest::load(out)?;
        if &old != manifest {
            let a = serde_json::to_value(&old).unwrap_or_default();
            let b = serde_json::to_value(manifest).unwrap_or_default();
            let mut diff = Vec::new();
            if let (Some(a), Some(b)) = (a.as_object(), b.as_object()) {
                for (k, v) in a {
                    if b.get(k) != Some(v) {
                        diff.push(format!("{k}: {v} in the folder, {} now", b[k]));
                    }
                }
            }
            return Err(BenchError::InvalidArgument {
                field: "--resume".into(),
                value: out.display().to_string(),
                expected: format!(
                    "the same settings as the interrupted run; they differ in {}",
                    diff.join("; ")
                ),
            });
        }
        if !results.exists() {
            return Ok(Vec::new());
        }
        let (records, good_len) = read_results(&results)?;
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&results)
            .map_err(|e| BenchError::io(&results, e))?;
        f.set_len(good_len)
            .map_err(|e| BenchError::io(&results, e))?;
        return Ok(records);
    }
    if out.is_dir() {
        let has_files = std::fs::read_dir(out)
            .map_err(|e| BenchError::io(out, e))?
            .any(|e| e.is_ok_and(|e| e.file_name() != LOCK_FILE));
        if has_files && !man.exists() {
            return Err(BenchError::InvalidArgument {
                field: "--out".into(),
                value: out.display().to_string(),
                expected: "an empty folder, a new one or an earlier handme run folder (this one \
                           has other files; nothing was changed)"
                    .into(),
            });
        }
        for f in [
            RESULTS_FILE,
            MANIFEST_FILE,
            "summary.json",
            "summary.md",
            "report.html",
            POLICY_LOG_FILE,
            WALL_FILE,
        ] {
            let p = out.join(f);
            if p.exists() {
                std::fs::remove_file(&p).map_err(|e| BenchError::io(&p, e))?;
            }
        }
        let eps = out.join("episodes");
        if eps.exists() {
            std::fs::remove_dir_all(&eps).map_err(|e| BenchError::io(&eps, e))?;
        }
    }
    std::fs::create_dir_all(out).map_err(|e| BenchError::io(out, e))?;
    Ok(Vec::new())
}

/// Runs the benchmark (or the shard of it that `cfg.shard` names) into `cfg.out`, calling
/// `progress` after each episode. Episodes already in the folder are skipped when
/// `cfg.resume`. At the end `results.jsonl` holds every record of the folder sorted by
/// index (the same bytes, timing apart, whatever `jobs`, interruptions and resumes). The
/// folder is locked while the run lasts (`bench.lock`): a folder another live run holds is
/// [`BenchError::Locked`].
pub fn run(
    cfg: &BenchConfig,
    lib: &ObjectLibrary,
    progress: &ProgressFn<'_>,
) -> Result<RunOutput, BenchError> {
    run_with(cfg, lib, progress, None)
}

/// [`run`], with `custom` making each worker's retriever when `cfg.retriever` is
/// [`RetrieverSpec::Custom`] (a Python callable, say); other retrievers ignore it.
pub fn run_with(
    cfg: &BenchConfig,
    lib: &ObjectLibrary,
    progress: &ProgressFn<'_>,
    custom: Option<&RetrieverFactory<'_>>,
) -> Result<RunOutput, BenchError> {
    let t0 = Instant::now();
    if cfg.jobs == 0 {
        return Err(BenchError::InvalidArgument {
            field: "--jobs".into(),
            value: "0".into(),
            expected: "at least 1".into(),
        });
    }
    if !(cfg.policy_timeout_s > 0.0 && cfg.policy_timeout_s.is_finite()) {
        return Err(BenchError::InvalidArgument {
            field: "--policy-timeout".into(),
            value: cfg.policy_timeout_s.to_string(),
            expected: "a positive number of seconds".into(),
        });
    }
    let suite = load_suite(cfg, lib)?;
    // Held until the run returns; a killed run's lock is taken over by the next.
    let _lock = lock_out(&cfg.out)?;
    let kept = prepare_out(cfg, &suite.manifest)?;
    let manifest_text = serde_json::to_string_pretty(&suite.manifest)
        .map_err(|e| BenchError::Setup(e.to_string()))?;
    write_atomic(
        &cfg.out.join(MANIFEST_FILE),
        (manifest_text + "\n").as_bytes(),
    )?;

    let mine: Vec<&EpisodeSpec> = suite
        .episodes
        .iter()
        .filter(|e| cfg.shard.is_none_or(|s| s.contains(e.index)))
        .collect();
    let wanted: BTreeSet<usize> = mine.iter().map(|e| e.index).collect();
    let mut done: BTreeMap<usize, EpisodeRecord> = BTreeMap::new();
    for r in kept {
        if wanted.contains(&r.index) {
            done.insert(r.index, r);
        }
    }
    let todo: Vec<&EpisodeSpec> = mine
        .iter()
        .copied()
        .filter(|e| !done.contains_key(&e.index))
        .collect();
    let total = mine.len();
    let crop = CropConfig {
        size_px: cfg.crop_size_px,
        mode: cfg.crop_mode,
        margin_fraction: cfg.crop_margin_fraction,
        ..CropConfig::default()
    };
    let keep_frames = cfg.keep_frames || matches!(cfg.retriever, RetrieverSpec::External { .. });

    let wall_path = cfg.out.join(WALL_FILE);
    let wall_before: f64 = std::fs::read_to_string(&wall_path)
        .ok()
        .and_then(|t| t.trim().parse().ok())
        .filter(|w: &f64| w.is_finite() && *w >= 0.0)
        .unwrap_or(0.0);
    let restarts = AtomicUsize::new(0);
    // Only the oracle is given the episodes' ground truth.
    let truth = GroundTruth::new();
    let oracle_truth = matches!(cfg.retriever, RetrieverSpec::Oracle).then_some(&truth);
    let results_path = cfg.out.join(RESULTS_FILE);
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&results_path)
        .map_err(|e| BenchError::io(&results_path, e))?;
    let next = AtomicUsize::new(0);
    let jobs = cfg.jobs.min(todo.len()).max(1);
    let (tx, rx) = mpsc::channel::<Result<(EpisodeRecord, String), BenchError>>();
    let mut ran = 0;
    let mut adapter = String::new();
    let mut first_error: Option<BenchError> = None;
    std::thread::scope(|s| {
        for _ in 0..jobs {
            let tx = tx.clone();
            let (todo, next, suite, restarts, truth) = (&todo, &next, &suite, &restarts, &truth);
            s.spawn(move || {
                let result = (|| -> Result<(), BenchError> {
                    if next.load(Ordering::SeqCst) >= todo.len() {
                        return Ok(());
                    }
                    let mut retriever = make_retriever(cfg, truth, custom)?;
                    let mut grasper = ScriptedGrasper::default();
                    let mut renderers = Renderers::new(cfg.adapter.clone(), cfg.lod_error_m);
                    loop {
                        let i = next.fetch_add(1, Ordering::SeqCst);
                        let Some(spec) = todo.get(i) else { break };
                        let scene = &suite.scenes[spec.scene_index];
                        let renderer = renderers.for_scene(scene)?;
                        let ctx = EpisodeContext {
                            scene,
                            robot: &suite.robots[spec.scene_index],
                            library: lib,
                            run_dir: &cfg.out,
                            crop,
                            keep_frames,
                            full_frame: false,
                            ground_truth: oracle_truth,
                        };
                        let rec =
                            run_episode(spec, &ctx, renderer, retriever.as_mut(), &mut grasper)?;
                        let adapter = crate::render::adapter_summary(renderer.adapter_info());
                        if tx.send(Ok((rec, adapter))).is_err() {
                            break;
                        }
                    }
                    restarts.fetch_add(retriever.restarts(), Ordering::SeqCst);
                    Ok(())
                })();
                if let Err(e) = result {
                    // Stop the others: no more episodes are handed out.
                    next.store(usize::MAX / 2, Ordering::SeqCst);
                    let _ = tx.send(Err(e));
                }
            });
        }
        drop(tx);
        for msg in rx {
            match msg {
                Ok((rec, a)) => {
                    if first_error.is_some() {
                        continue;
                    }
                    adapter = a;
                    let line = match serde_json::to_string(&rec) {
                        Ok(l) => l,
                        Err(e) => {
                            first_error = Some(BenchError::Setup(e.to_string()));
                            continue;
                        }
                    };
                    if let Err(e) = writeln!(file, "{line}").and_then(|_| file.flush()) {
                        first_error = Some(BenchError::io(&results_path, e));
                        next.store(usize::MAX / 2, Ordering::SeqCst);
                        continue;
                    }
                    ran += 1;
                    let _ = std::fs::write(
                        &wall_path,
                        format!("{}\n", wall_before + t0.elapsed().as_secs_f64()),
                    );
                    progress(done.len() + 1, total, &rec);
                    done.insert(rec.index, rec);
                }
                Err(e) => {
                    if first_error.is_none() {
                        first_error = Some(e);
                    }
                }
            }
        }
    });
    if let Some(e) = first_error {
        return Err(e);
    }
    let records: Vec<EpisodeRecord> = done.into_values().collect();
    write_atomic(&results_path, results_text(&records)?.as_bytes())?;
    let wall_s = wall_before + t0.elapsed().as_secs_f64();
    let _ = std::fs::write(&wall_path, format!("{wall_s}\n"));
    let policy_restarts = restarts.load(Ordering::SeqCst);
    let environment = environment(&adapter, cfg.jobs, cfg.shard, ran, policy_restarts);
    let info = run_info(
        cfg.out.display().to_string(),
        wall_s,
        environment,
        &suite.manifest,
    )?;
    let summary = summarize(&records, &info);
    write_summary_files(&cfg.out, &summary, &records)?;
    Ok(RunOutput {
        records,
        ran,
        wall_s,
        manifest: suite.manifest,
        adapter,
        policy_restarts,
        summary,
    })
}

/// The [`RunInfo`] of a run: its configuration is the unsharded manifest (so shards and
/// one whole run summarise alike).
fn run_info(
    out: String,
    wall_s: f64,
    environment: serde_json::Value,
    manifest: &Manifest,
) -> Result<RunInfo, BenchError> {
    Ok(RunInfo {
        out,
        wall_s,
        environment,
        config: serde_json::to_value(manifest.unsharded())
            .map_err(|e| BenchError::Setup(e.to_string()))?,
        retriever: manifest.retriever.clone(),
        grasper: manifest.grasper.clone(),
        seed: manifest.seed,
    })
}

/// The first `model name` line of `/proc/cpuinfo` (empty elsewhere).
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_default()
}

/// The commit of the source tree handme was built from (`git rev-parse HEAD` in the crate
/// folder; `unknown` without git), with `-dirty` when it has uncommitted changes.
fn git_commit() -> String {
    let dir = env!("CARGO_MANIFEST_DIR");
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(dir)
            .stderr(std::process::Stdio::null())
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match run(&["rev-parse", "HEAD"]) {
        Some(c) if !c.is_empty() => {
            let dirty = run(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty { format!("{c}-dirty") } else { c }
        }
        _ => "unknown".into(),
    }
}

/// Where and how a run ran (not compared between runs).
fn environment(
    adapter: &str,
    jobs: usize,
    shard: Option<Shard>,
    ran: usize,
    policy_restarts: usize,
) -> serde_json::Value {
    serde_json::json!({
        "handme_version": env!("CARGO_PKG_VERSION"),
        "git_commit": git_commit(),
        "adapter": adapter,
        "cpu": cpu_model(),
        "cpu_threads": std::thread::available_parallelism().map_or(1, |n| n.get()),
        "jobs": jobs,
        "os": std::env::consts::OS,
        "arch": std::env::consts::ARCH,
        "profile": if cfg!(debug_assertions) { "debug" } else { "release" },
        "shard": shard.map(|s| s.to_string()),
        "episodes_this_call": ran,
        "policy_restarts": policy_restarts,
    })
}

/// Merges the run folders of shards of one run into `out`: checks that they are shards of
/// the same run (same manifest but for the shard, distinct shards, all of them), that every
/// episode is there exactly once, copies the episodes' files and writes the results and the
/// summary, which equal those of one unsharded run (timing apart). Wall time is the sum of
/// the shards' (the time one machine would have needed). `out` is locked like a run's
/// folder ([`BenchError::Locked`] while a run writes there).
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(Vec<EpisodeRecord>, Summary), BenchError> {
    if dirs.is_empty() {
        return Err(BenchError::InvalidArgument {
            field: "DIR".into(),
            value: String::new(),
            expected: "at least one shard run folder".into(),
        });
    }
    let mut base: Option<(PathBuf, Manifest)> = None;
    let mut shards: BTreeMap<usize, PathBuf> = BTreeMap::new();
    let mut records: BTreeMap<usize, EpisodeRecord> = BTreeMap::new();
    let mut wall_s = 0.0;
    let mut adapter = String::new();
    for d in dirs {
        if std::fs::canonicalize(d).ok() == std::fs::canonicalize(out).ok() {
            return Err(BenchError::InvalidArgument {
                field: "--out".into(),
                value: out.display().to_string(),
                expected: "a folder other than the shards'".into(),
            });
        }
        let m = Manifest::load(d)?;
        let n = m.shard.map_or(1, |s| s.count);
        let i = m.shard.map_or(1, |s| s.index);
        match &base {
            None => base = Some((d.clone(), m.clone())),
            Some((d0, m0)) => {
                if m0.unsharded() != m.unsharded()
                    || m0.shard.map(|s| s.count) != m.shard.map(|s| s.count)
                {
                    return Err(BenchError::InvalidArgument {
                        field: "DIR".into(),
                        value: d.display().to_string(),
                        expected: format!(
                            "a shard of the same run as {} (same scenes, seed, retriever,                              settings and shard count)",
                            d0.display()
                        ),
                    });
                }
            }
        }
        if let Some(prev) = shards.insert(i, d.clone()) {
            return Err(BenchError::InvalidArgument {
                field: "DIR".into(),
                value: d.display().to_string(),
                expected: format!("each shard once; shard {i}/{n} is also {}", prev.display()),
            });
        }
        let (recs, _) = read_results(&d.join(RESULTS_FILE))?;
        for r in recs {
            if m.shard.is_some_and(|s| !s.contains(r.index)) {
                return Err(BenchError::Malformed {
                    path: d.join(RESULTS_FILE),
                    line: 0,
                    message: format!("episode {} does not belong to this shard", r.episode_id),
                });
            }
            records.insert(r.index, r);
        }
        if let Ok(text) = std::fs::read_to_string(d.join("summary.json"))
            && let Ok(s) = serde_json::from_str::<Summary>(&text)
        {
            wall_s += s.timing.wall_s;
            if adapter.is_empty() {
                adapter = s.environment["adapter"]
                    .as_str()
                    .unwrap_or_default()
                    .to_string();
            }
        }
    }
    let Some((_, manifest)) = base else {
        return Err(BenchError::Setup("no shard".into()));
    };
    let n = manifest.shard.map_or(1, |s| s.count);
    let missing_shards: Vec<String> = (1..=n)
        .filter(|i| !shards.contains_key(i))
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing_shards.is_empty() {
        return Err(BenchError::InvalidArgument {
            field: "DIR".into(),
            value: format!("{} folder(s)", dirs.len()),
            expected: format!("all {n} shards; missing {}", missing_shards.join(", ")),
        });
    }
    let missing: Vec<usize> = (0..manifest.total_episodes)
        .filter(|i| !records.contains_key(i))
        .collect();
    if !missing.is_empty() {
        return Err(BenchError::InvalidArgument {
            field: "DIR".into(),
            value: format!("{} folder(s)", dirs.len()),
            expected: format!(
                "every episode of the run; {} are missing (indices {:?}...): finish the shards \
                 with --resume first",
                missing.len(),
                &missing[..missing.len().min(5)]
            ),
        });
    }
    // The merged folder is a run folder too: nothing else may write into it meanwhile.
    let _lock = lock_out(out)?;
    // The episodes' files (crops, frames), so that the merged report shows them.
    for d in shards.values() {
        copy_tree(&d.join("episodes"), &out.join("episodes"))?;
    }
    let records: Vec<EpisodeRecord> = records.into_values().collect();
    let unsharded = manifest.unsharded();
    let text =
        serde_json::to_string_pretty(&unsharded).map_err(|e| BenchError::Setup(e.to_string()))?;
    write_atomic(&out.join(MANIFEST_FILE), (text + "\n").as_bytes())?;
    write_atomic(&out.join(RESULTS_FILE), results_text(&records)?.as_bytes())?;
    let mut env = environment(&adapter, 0, None, 0, 0);
    env["merged_shards"] = serde_json::json!(n);
    let info = run_info(out.display().to_string(), wall_s, env, &unsharded)?;
    let summary = summarize(&records, &info);
    write_summary_files(out, &summary, &records)?;
    Ok((records, summary))
}

/// Copies the files under `from` into `to` (folders created; files replaced).
fn copy_tree(from: &Path, to: &Path) -> Result<(), BenchError> {
    if !from.is_dir() {
        return Ok(());
    }
    std::fs::create_dir_all(to).map_err(|e| BenchError::io(to, e))?;
    for entry in std::fs::read_dir(from).map_err(|e| BenchError::io(from, e))? {
        let entry = entry.map_err(|e| BenchError::io(from, e))?;
        let p = entry.path();
        let q = to.join(entry.file_name());
        if p.is_dir() {
            copy_tree(&p, &q)?;
        } else {
            std::fs::copy(&p, &q).map_err(|e| BenchError::io(&q, e))?;
        }
    }
    Ok(())
}
