//! Runs: the episode list of a suite (or one shard of it), episodes in parallel over worker
//! threads, `results.jsonl` appended and flushed as each episode finishes, `--resume`, and
//! the final files. [`run_with`] is the outline; the steps live in `config.rs` (what a run
//! does, shards), `suite.rs` (scenes, episodes, `run.json`), `folder.rs` (the run folder:
//! lock, clearing, resume), `workers.rs` (the worker threads), `results.rs`
//! (`results.jsonl`, wall time), `environment.rs` (where it ran) and `merge.rs` (shards into
//! one folder).

mod config;
mod environment;
mod folder;
mod merge;
mod results;
mod suite;
mod workers;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

use crate::assets::ObjectLibrary;
use crate::render::CropConfig;

use super::builtin::{GroundTruth, RetrieverSpec};
use super::episode::EpisodeSpec;
use super::error::BenchError;
use super::metrics::{Summary, summarize};
use super::record::EpisodeRecord;
use super::report::{write_atomic, write_summary_files};

pub use config::{BenchConfig, Shard, default_suite};
pub use merge::merge;
pub use results::{read_results, results_text};
pub use suite::{Manifest, ManifestScene, Suite, load_suite};
pub use workers::{Renderers, RetrieverFactory};

use environment::{environment, run_info};
use folder::{lock_out, prepare_out};
use results::{Collector, Wall};
use workers::{WorkerShared, worker};

/// The results file of a run folder.
pub const RESULTS_FILE: &str = "results.jsonl";
/// The run's resolved configuration, written when it starts.
pub const MANIFEST_FILE: &str = "run.json";
/// Where external policies' stderr goes, in the run folder.
pub const POLICY_LOG_FILE: &str = "policy_stderr.log";
/// Wall seconds spent on the run folder so far (all calls of a resumed run).
const WALL_FILE: &str = ".wall_s";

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
    check_run_settings(cfg)?;
    let suite = load_suite(cfg, lib)?;
    // Held until the run returns; a killed run's lock is taken over by the next.
    let _lock = lock_out(&cfg.out)?;
    let kept = prepare_out(cfg, &suite.manifest)?;
    write_manifest(&cfg.out, &suite.manifest)?;

    let mine: Vec<&EpisodeSpec> = suite
        .episodes
        .iter()
        .filter(|e| cfg.shard.is_none_or(|s| s.contains(e.index)))
        .collect();
    let done = kept_records(kept, &mine);
    let todo: Vec<&EpisodeSpec> = mine
        .iter()
        .copied()
        .filter(|e| !done.contains_key(&e.index))
        .collect();
    let shared = WorkerShared {
        cfg,
        lib,
        suite: &suite,
        todo: &todo,
        crop: CropConfig {
            size_px: cfg.crop_size_px,
            mode: cfg.crop_mode,
            margin_fraction: cfg.crop_margin_fraction,
            ..CropConfig::default()
        },
        keep_frames: cfg.keep_frames || matches!(cfg.retriever, RetrieverSpec::External { .. }),
        custom,
        truth: GroundTruth::new(),
        next: AtomicUsize::new(0),
        restarts: AtomicUsize::new(0),
    };
    let wall = Wall::load(&cfg.out, t0);
    let mut collector = Collector::open(&cfg.out, done, mine.len(), &wall, progress)?;
    run_workers(&shared, &mut collector, cfg.jobs.min(todo.len()).max(1));
    if let Some(e) = collector.first_error {
        return Err(e);
    }
    let policy_restarts = shared.restarts.load(Ordering::SeqCst);
    let records: Vec<EpisodeRecord> = collector.done.into_values().collect();
    write_atomic(
        &cfg.out.join(RESULTS_FILE),
        results_text(&records)?.as_bytes(),
    )?;
    let wall_s = wall.total_s();
    wall.write(wall_s);
    let environment = environment(
        &collector.adapter,
        cfg.jobs,
        cfg.shard,
        collector.ran,
        policy_restarts,
    );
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
        ran: collector.ran,
        wall_s,
        manifest: suite.manifest,
        adapter: collector.adapter,
        policy_restarts,
        summary,
    })
}

/// Checks the settings [`load_suite`] does not: at least one job, a positive, finite policy
/// timeout.
fn check_run_settings(cfg: &BenchConfig) -> Result<(), BenchError> {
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
    Ok(())
}

/// Writes `dir/run.json` (pretty JSON and a newline), atomically.
fn write_manifest(dir: &Path, manifest: &Manifest) -> Result<(), BenchError> {
    let text =
        serde_json::to_string_pretty(manifest).map_err(|e| BenchError::Setup(e.to_string()))?;
    write_atomic(&dir.join(MANIFEST_FILE), (text + "\n").as_bytes())
}

/// The kept records of a resumed run that belong to the episodes of this folder (`mine`), by
/// index.
fn kept_records(kept: Vec<EpisodeRecord>, mine: &[&EpisodeSpec]) -> BTreeMap<usize, EpisodeRecord> {
    let wanted: BTreeSet<usize> = mine.iter().map(|e| e.index).collect();
    kept.into_iter()
        .filter(|r| wanted.contains(&r.index))
        .map(|r| (r.index, r))
        .collect()
}

/// Runs `jobs` worker threads over `shared.todo`, the main thread collecting their records
/// until every worker has finished.
fn run_workers(shared: &WorkerShared<'_>, collector: &mut Collector<'_>, jobs: usize) {
    let (tx, rx) = mpsc::channel();
    std::thread::scope(|s| {
        for _ in 0..jobs {
            let tx = tx.clone();
            s.spawn(move || worker(shared, &tx));
        }
        drop(tx);
        for msg in rx {
            collector.receive(msg, shared);
        }
    });
}
