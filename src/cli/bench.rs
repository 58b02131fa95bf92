//! `handme bench` (the benchmark) and `handme merge` (shards into one summary).

use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use anyhow::anyhow;

use handme::bench::{self, BenchConfig, BenchError, EpisodeRecord, Floors, RetrieverSpec, Shard};
use handme::render::{AdapterChoice, CropMode};

use super::render::CropModeArg;
use super::{CliError, Outcome};

/// `handme bench`'s own flags, as clap parses them.
#[derive(Debug, clap::Args)]
pub struct BenchFlags {
    /// Scene files (default: every scene in scenes/).
    pub scenes: Vec<PathBuf>,
    /// Episodes per scene (default: each scene's [episodes] count).
    #[arg(long, value_name = "N")]
    pub episodes: Option<usize>,
    /// Run seed.
    #[arg(long, value_name = "S", default_value_t = 0)]
    pub seed: u64,
    /// embedding, random, oracle or external:CMD.
    #[arg(long, value_name = "R", default_value = "embedding")]
    pub retriever: String,
    /// Model directory for the embedding retriever (default: the bundled models/default).
    #[arg(long, value_name = "DIR")]
    pub model: Option<PathBuf>,
    /// Episodes run in parallel (default: one per core).
    #[arg(long, value_name = "J")]
    pub jobs: Option<usize>,
    /// Run one deterministic share of the episodes, I of N (1-based).
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Run folder.
    #[arg(long, value_name = "DIR", default_value = "bench-out")]
    pub out: PathBuf,
    /// Complete an interrupted run in --out.
    #[arg(long)]
    pub resume: bool,
    /// Seconds an external policy may take per episode.
    #[arg(long, value_name = "S", default_value_t = 10.0)]
    pub policy_timeout: f64,
    /// Side of the square crops given to the retriever (the model's input: 64).
    #[arg(long, value_name = "PX", default_value_t = 64)]
    pub crop_size: u32,
    /// What the crops show (the model was trained on masked crops).
    #[arg(long, value_enum, default_value = "masked")]
    pub crop_mode: CropModeArg,
    /// Keep every episode's rgb.png and depth.png (always kept for external policies).
    #[arg(long)]
    pub keep_frames: bool,
    /// Which classes episodes ask for, by their side of the official class split
    /// (objects/splits/v1.toml): test (unseen by the bundled model; the default), train,
    /// val or any.
    #[arg(long, value_enum, default_value = "test")]
    pub answers: AnswersArg,
    /// Graphics adapter: a substring of its name (default: HANDME_ADAPTER, else the best).
    #[arg(long, value_name = "SUBSTR")]
    pub adapter: Option<String>,
    /// CI gate: exit 3 when a rate falls below its floor, e.g. top1=0.5,e2e=0.45 (rates
    /// top1, top2, grasp, e2e; fractions in [0, 1]).
    #[arg(long, value_name = "RATE=MIN,...")]
    pub fail_under: Option<String>,
}

impl BenchFlags {
    /// The options of the run: these flags with the global `--lod-error-mm` (in metres) and
    /// the scan folders.
    pub fn into_args(self, lod_error_m: f32, scan_dirs: Vec<PathBuf>) -> BenchArgs {
        BenchArgs {
            scenes: self.scenes,
            episodes: self.episodes,
            seed: self.seed,
            retriever: self.retriever,
            model: self.model,
            jobs: self.jobs,
            shard: self.shard,
            out: self.out,
            resume: self.resume,
            policy_timeout_s: self.policy_timeout,
            crop_size: self.crop_size,
            crop_mode: self.crop_mode,
            keep_frames: self.keep_frames,
            adapter: self.adapter,
            lod_error_m,
            scan_dirs,
            answers: self.answers,
            fail_under: self.fail_under,
        }
    }
}

/// The options of `handme bench`.
#[derive(Debug)]
pub struct BenchArgs {
    /// Scene files (none: the default suite).
    pub scenes: Vec<PathBuf>,
    /// Assets folders whose scans replace the proxies that have one; empty: proxies only.
    pub scan_dirs: Vec<PathBuf>,
    /// Episodes per scene.
    pub episodes: Option<usize>,
    /// Run seed.
    pub seed: u64,
    /// `embedding`, `random`, `oracle` or `external:CMD`.
    pub retriever: String,
    /// Model folder for `embedding`.
    pub model: Option<PathBuf>,
    /// Worker threads (None: one per core).
    pub jobs: Option<usize>,
    /// `I/N`.
    pub shard: Option<String>,
    /// Run folder.
    pub out: PathBuf,
    /// Complete an interrupted run.
    pub resume: bool,
    /// Seconds an external policy gets per episode.
    pub policy_timeout_s: f64,
    /// Crop side (px).
    pub crop_size: u32,
    /// Crop mode.
    pub crop_mode: CropModeArg,
    /// Keep each episode's rgb.png and depth.png.
    pub keep_frames: bool,
    /// Adapter name substring.
    pub adapter: Option<String>,
    /// Level of detail of the drawn meshes, metres.
    pub lod_error_m: f32,
    /// Which side of the official class split episodes ask for.
    pub answers: AnswersArg,
    /// `--fail-under`: floors under the run's rates.
    pub fail_under: Option<String>,
}

/// `--answers`: the side of the official class split whose classes episodes ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AnswersArg {
    /// Test classes only, unseen by the bundled model (the headline, like the paper's).
    Test,
    /// Training classes only (seen by the bundled model).
    Train,
    /// Validation classes only.
    Val,
    /// Any class: seen and unseen answers mixed (reported apart in the summary).
    Any,
}

impl From<AnswersArg> for bench::Answers {
    fn from(a: AnswersArg) -> Self {
        match a {
            AnswersArg::Test => bench::Answers::Test,
            AnswersArg::Train => bench::Answers::Train,
            AnswersArg::Val => bench::Answers::Val,
            AnswersArg::Any => bench::Answers::Any,
        }
    }
}

/// Bad options, scenes and folders are the user's errors; the rest are handme's.
fn bench_error(e: BenchError) -> CliError {
    if e.is_user_error() {
        CliError::user(e)
    } else {
        CliError::internal(e)
    }
}

/// The shard from `--shard`, else from `JOB_COMPLETION_INDEX` (Kubernetes Indexed Job,
/// 0-based) or `SLURM_ARRAY_TASK_ID` (1-based unless `SLURM_ARRAY_TASK_MIN` is 0) with
/// `HANDME_SHARDS` giving N.
fn shard(arg: &Option<String>) -> Result<Option<Shard>, CliError> {
    let from_env = |var: &str, zero_based: bool| -> Result<Option<Shard>, CliError> {
        let Ok(i) = std::env::var(var) else {
            return Ok(None);
        };
        let Ok(n) = std::env::var("HANDME_SHARDS") else {
            return Ok(None);
        };
        let idx: usize = i
            .trim()
            .parse()
            .map_err(|_| CliError::user(anyhow!("{var}={i:?}: expected a whole number")))?;
        let text = format!("{}/{}", if zero_based { idx + 1 } else { idx }, n.trim());
        Shard::parse(&text)
            .map(Some)
            .map_err(|e| CliError::user(anyhow!("{var} and HANDME_SHARDS: {e}")))
    };
    match arg {
        Some(s) => Shard::parse(s).map(Some).map_err(bench_error),
        None => {
            if let Some(s) = from_env("JOB_COMPLETION_INDEX", true)? {
                return Ok(Some(s));
            }
            let zero = std::env::var("SLURM_ARRAY_TASK_MIN").is_ok_and(|m| m.trim() == "0");
            from_env("SLURM_ARRAY_TASK_ID", zero)
        }
    }
}

fn pct(x: f64) -> String {
    format!("{:.1}%", 100.0 * x)
}

/// Runs `bench`.
pub fn run(args: &BenchArgs) -> Result<Outcome, CliError> {
    let floors = args
        .fail_under
        .as_deref()
        .map(Floors::parse)
        .transpose()
        .map_err(bench_error)?;
    let mut cfg = BenchConfig::defaults(args.out.clone()).map_err(bench_error)?;
    cfg.lod_error_m = args.lod_error_m;
    if !args.scenes.is_empty() {
        cfg.scenes = args.scenes.clone();
    }
    for s in &cfg.scenes {
        if !s.is_file() {
            return Err(CliError::user(anyhow!(
                "{}: no such scene file (expected a scene TOML, e.g. scenes/kitchen_counter.toml)",
                s.display()
            )));
        }
    }
    if args.episodes == Some(0) {
        return Err(CliError::user(anyhow!(
            "--episodes 0: expected at least 1 episode per scene"
        )));
    }
    cfg.episodes_per_scene = args.episodes;
    cfg.seed = args.seed;
    let model_dir = super::model_dir_or_bundled(args.model.clone())?;
    cfg.retriever = RetrieverSpec::parse(&args.retriever, &model_dir).map_err(bench_error)?;
    if let Some(j) = args.jobs {
        cfg.jobs = j;
    }
    cfg.shard = shard(&args.shard)?;
    cfg.resume = args.resume;
    cfg.policy_timeout_s = args.policy_timeout_s;
    if args.crop_size == 0 || args.crop_size > 1024 {
        return Err(CliError::user(anyhow!(
            "--crop-size {}: expected 1..=1024 pixels",
            args.crop_size
        )));
    }
    cfg.crop_size_px = args.crop_size;
    cfg.crop_mode = match args.crop_mode {
        CropModeArg::Context => CropMode::Context,
        CropModeArg::Masked => CropMode::Masked,
    };
    cfg.keep_frames = args.keep_frames;
    cfg.adapter = match &args.adapter {
        Some(s) if !s.trim().is_empty() => AdapterChoice::NameContains(s.clone()),
        _ => AdapterChoice::FromEnv,
    };
    let lib = super::library_with_scans(&args.scan_dirs, None)?;
    cfg.split = Some(super::split::official_split(&lib)?.split);
    cfg.answers = args.answers.into();

    let tty = std::io::stderr().is_terminal();
    let tally = Mutex::new((0usize, 0usize, 0usize));
    let start = Instant::now();
    eprintln!(
        "bench: {} scene(s), retriever {}, {} job(s){} -> {}",
        cfg.scenes.len(),
        cfg.retriever.name(),
        cfg.jobs,
        cfg.shard.map_or(String::new(), |s| format!(", shard {s}")),
        cfg.out.display()
    );
    let progress = |done: usize, total: usize, r: &EpisodeRecord| {
        let Ok(mut t) = tally.lock() else { return };
        t.0 += usize::from(r.retrieval_top1);
        t.1 += usize::from(r.end_to_end_success);
        t.2 += 1;
        let rate = t.2 as f64 / start.elapsed().as_secs_f64().max(1e-9);
        let mut err = std::io::stderr();
        if tty {
            let left = (total - done) as f64 / rate.max(1e-9);
            let _ = write!(
                err,
                "\r[{done}/{total}] top-1 {} end-to-end {} | {rate:.2} episodes/s, {left:.0} s left   ",
                pct(t.0 as f64 / t.2 as f64),
                pct(t.1 as f64 / t.2 as f64),
            );
            if done == total {
                let _ = writeln!(err);
            }
        }
    };
    end_policies_on_signal(&cfg.out);
    let out = bench::run(&cfg, &lib, &progress).map_err(bench_error)?;
    if let Some(skipped) = out.summary.config["skipped_scenes"].as_object() {
        for (scene, why) in skipped {
            eprintln!(
                "scene {scene} left out: {}",
                why.as_str().unwrap_or_default()
            );
        }
    }
    if out.policy_restarts > 0 {
        eprintln!(
            "the external policy was restarted {} time(s); its stderr is in {}",
            out.policy_restarts,
            cfg.out.join(bench::POLICY_LOG_FILE).display()
        );
    }
    let mut outcome = summary_outcome(&out.summary, &cfg.out)?;
    if let Some(floors) = floors {
        gate(&floors, &out.summary, &mut outcome);
    }
    Ok(outcome)
}

/// The CI gate: says on stderr which rates fell below their floors (and that all passed),
/// adds them to the JSON (`fail_under`), and makes the exit status
/// [`super::output::EXIT_BELOW_FLOOR`] when any did.
fn gate(floors: &Floors, summary: &bench::Summary, outcome: &mut Outcome) {
    let short = floors.check(summary);
    for s in &short {
        eprintln!("fail-under: {s}");
    }
    if short.is_empty() {
        let passed: Vec<String> = floors
            .floors
            .iter()
            .map(|(r, f)| format!("{}={f}", r.key()))
            .collect();
        eprintln!(
            "fail-under: every rate is at or above its floor ({})",
            passed.join(",")
        );
    }
    outcome.json["fail_under"] = serde_json::json!({
        "floors": floors.floors.iter().map(|(r, f)| (r.key(), *f)).collect::<std::collections::BTreeMap<_, _>>(),
        "below": short,
        "passed": short.is_empty(),
    });
    outcome.below_floor = !short.is_empty();
}

/// The summary as the command's result: JSON, or the table and where the files are.
fn summary_outcome(summary: &bench::Summary, out: &std::path::Path) -> Result<Outcome, CliError> {
    let json = serde_json::to_value(summary).map_err(CliError::internal)?;
    let text = format!(
        "{}\nresults: {}\nreport:  {}\n",
        bench::summary_markdown(summary),
        out.join(bench::RESULTS_FILE).display(),
        out.join("report.html").display()
    );
    Ok(Outcome::ok(json, text))
}

/// Runs `merge`.
pub fn merge(dirs: &[PathBuf], out: &std::path::Path) -> Result<Outcome, CliError> {
    for d in dirs {
        if !d.is_dir() {
            return Err(CliError::user(anyhow!(
                "{}: no such run folder (expected the --out folder of a `handme bench --shard` run)",
                d.display()
            )));
        }
    }
    let (_, summary) = bench::merge(dirs, out).map_err(bench_error)?;
    summary_outcome(&summary, out)
}

/// On Ctrl-C or SIGTERM (a scheduler preempting the job), ends every external policy
/// process (they lead their own process groups, so the signal does not reach them), removes
/// the folder's `bench.lock`, says how to continue, and exits 130. Finished episodes are
/// already in `results.jsonl`; `--resume` drops a half-written last line and runs the rest.
/// A handler that cannot be installed (one is already set) leaves the default behaviour.
fn end_policies_on_signal(out_dir: &std::path::Path) {
    let out = out_dir.display().to_string();
    let dir = out_dir.to_path_buf();
    let _ = ctrlc::set_handler(move || {
        // The lock before the policies: once they are gone the episode fails and the run
        // can end on its own, racing this exit; that window stays as short as it was.
        bench::release_run_lock(&dir);
        let n = bench::kill_policy_processes();
        eprintln!(
            "\nhandme bench: interrupted; ended {n} policy process(es). \
             Continue with the same command and --resume --out {out}"
        );
        std::process::exit(130);
    });
}
