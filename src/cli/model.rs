//! `handme train`, `handme eval` and `handme retrieve`: the retrieval model on rendered crops.

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::anyhow;
use serde_json::{Value, json};

use handme::assets::ScanSource;
use handme::model::{
    ClassRecord, CropSource, EmbeddingModel, EvalConfig, EvalSplit, ModelError, Progress,
    RenderedCrops, ScanCrops, Side, Split, TrainConfig, class_records, default_crop_cache_dir,
    evaluate, load_model_split, load_train_config, train, write_contact_sheet,
};

use super::{CliError, Outcome, library};

/// The held-out side `eval` evaluates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SideArg {
    /// The test classes: once per frozen config.
    Test,
    /// The validation classes: for choosing configs and epochs.
    Val,
}

impl From<SideArg> for Side {
    fn from(s: SideArg) -> Side {
        match s {
            SideArg::Test => Side::Test,
            SideArg::Val => Side::Val,
        }
    }
}

/// Which YCB scans the `ycb` split evaluates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum YcbClasses {
    /// Scans whose proxy class is held out of training (the model's `split.json` test side).
    HeldOut,
    /// Every scan with a proxy class (proxies of some were trained on: transfer to real
    /// scans, not to unseen classes).
    All,
}

fn model_error(e: ModelError) -> CliError {
    match e {
        ModelError::Backend { .. } => CliError::internal(e),
        _ => CliError::user(e),
    }
}

fn crop_error(e: Box<dyn std::error::Error + Send + Sync>) -> CliError {
    CliError::internal(anyhow!("{e}"))
}

/// Runs `train`.
pub fn train_cmd(
    config: Option<PathBuf>,
    out: PathBuf,
    cache: Option<PathBuf>,
) -> Result<Outcome, CliError> {
    let config = match &config {
        Some(p) => TrainConfig::load_file(p).map_err(CliError::user)?,
        None => TrainConfig::new(),
    };
    config.validate().map_err(CliError::user)?;
    let cache = cache.unwrap_or_else(default_crop_cache_dir);
    let crops = RenderedCrops::new(
        library()?,
        config.crops.clone(),
        config.model.image.image_size as u32,
        Some(cache),
    )
    .map_err(crop_error)?;
    let classes = crops.class_records();
    let split = match config.seeded_split(&classes).map_err(CliError::user)? {
        Some(s) => s,
        None => super::split::official_split(&library()?)?.split,
    };
    let tty = std::io::stderr().is_terminal();
    let start = Instant::now();
    let progress = |p: Progress| {
        let mut err = std::io::stderr();
        match p {
            Progress::Crops { done, total } => {
                if tty {
                    let _ = write!(err, "\rcrops {done}/{total} classes");
                    if done == total {
                        let _ = writeln!(err);
                    }
                } else if done == total {
                    let _ = writeln!(
                        err,
                        "crops: {total} classes ready ({:.0} s)",
                        start.elapsed().as_secs_f64()
                    );
                }
            }
            Progress::Step {
                epoch,
                step,
                steps,
                loss,
            } if tty => {
                let _ = write!(
                    err,
                    "\repoch {epoch}/{} step {step}/{steps} loss {loss:.4}   ",
                    config.epochs
                );
            }
            Progress::Epoch(m) => {
                if tty {
                    let _ = write!(err, "\r");
                }
                let val = m.val_top1.map_or(String::new(), |v| {
                    format!(" val top-1 {:.1}% ({} tasks)", 100.0 * v, m.val_tasks)
                });
                let _ = writeln!(
                    err,
                    "epoch {}/{}: loss {:.4}, {} pairs, {:.0} pairs/s{val} ({:.0} s)",
                    m.epoch,
                    config.epochs,
                    m.loss,
                    m.pairs,
                    m.samples_per_s,
                    start.elapsed().as_secs_f64()
                );
            }
            _ => {}
        }
    };
    let summary = train(&config, &classes, &split, &crops, &out, progress).map_err(model_error)?;
    let seconds = start.elapsed().as_secs_f64();
    let mut j = serde_json::to_value(&summary).map_err(CliError::internal)?;
    j["seconds"] = json!(seconds);
    let text = format!(
        "trained {} epochs ({} steps, {} pairs an epoch) in {:.0} s at {:.0} pairs/s\n\
         loss {:.4} -> {:.4}; validation top-1 {}\nmodel written to {}",
        summary.epochs,
        summary.steps,
        summary.train_pairs,
        seconds,
        summary.samples_per_s,
        summary.first_loss,
        summary.final_loss,
        summary
            .val_top1
            .map_or("n/a".to_string(), |v| format!("{:.1}%", 100.0 * v)),
        out.display()
    );
    Ok(Outcome::ok(j, text))
}

/// What one evaluation runs on: the evaluated classes, the model's training classes and the
/// crop source.
struct EvalSource {
    classes: Vec<ClassRecord>,
    train: Vec<ClassRecord>,
    crops: Box<dyn CropSource>,
}

/// The classes and crop source of one evaluation split on one held-out side.
fn split_source(
    dir: &Path,
    args: &EvalArgs,
    scan_dirs: &[PathBuf],
    cache: PathBuf,
    size_px: u32,
) -> Result<EvalSource, CliError> {
    let config = load_train_config(dir).map_err(model_error)?;
    let split_file = load_model_split(dir).map_err(model_error)?;
    let lib = library()?;
    let all = class_records(&lib);
    let train = Split::select(&split_file.train, &all).map_err(CliError::user)?;
    let side_ids = split_file.ids(args.side);
    let (classes, crops) = match args.split {
        EvalSplit::Unseen | EvalSplit::UnseenNouns => {
            let test = Split::select(side_ids, &all).map_err(CliError::user)?;
            let crops = RenderedCrops::new(lib, config.crops.clone(), size_px, Some(cache))
                .map_err(crop_error)?;
            (test, Box::new(crops) as Box<dyn CropSource>)
        }
        EvalSplit::Ycb => {
            if scan_dirs.is_empty() {
                return Err(CliError::user(anyhow!(
                    "--split ycb evaluates on crops of the real scans: drop --proxies"
                )));
            }
            let source = ScanSource::ycb(scan_dirs);
            let root = source
                .roots()
                .iter()
                .map(|d| d.display().to_string())
                .collect::<Vec<_>>()
                .join(" + ");
            // A scan folder that cannot be listed is the user's error, before any rendering.
            source.discover().map_err(CliError::user)?;
            let crops = ScanCrops::new(&lib, &source, config.crops.clone(), size_px, Some(cache))
                .map_err(crop_error)?;
            let ids: Vec<String> = crops
                .class_ids()
                .into_iter()
                .filter(|id| args.ycb_classes == YcbClasses::All || side_ids.contains(id))
                .collect();
            let classes = Split::select(&ids, &all).map_err(CliError::user)?;
            if classes.len() < 5 {
                return Err(CliError::user(anyhow!(
                    "{}: {} YCB scans with a proxy class{} (need 5 for 5-candidate tasks); \
                     try --ycb-classes all",
                    root,
                    classes.len(),
                    if args.ycb_classes == YcbClasses::HeldOut {
                        " on the held-out side"
                    } else {
                        ""
                    }
                )));
            }
            (classes, Box::new(crops) as Box<dyn CropSource>)
        }
    };
    Ok(EvalSource {
        classes,
        train,
        crops,
    })
}

/// `handme eval`'s flags, as clap parses them.
#[derive(Debug, clap::Args)]
pub struct EvalFlags {
    /// Model directory (default: the bundled models/default).
    #[arg(long, value_name = "DIR")]
    pub model: Option<PathBuf>,
    /// unseen, unseen-nouns or ycb (crops of the real scans).
    #[arg(long)]
    pub split: EvalSplit,
    /// Which held-out side of the model's class split to evaluate: test (once per frozen
    /// config) or val (for choosing configs).
    #[arg(long, value_enum, default_value = "test")]
    pub side: SideArg,
    /// Independent runs averaged.
    #[arg(long, default_value_t = 5)]
    pub runs: usize,
    /// Seed of the tasks and crops.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Write a contact sheet of example successes and failures (PNG, + a JSON sidecar).
    #[arg(long, value_name = "FILE.png")]
    pub sheet: Option<PathBuf>,
    /// For --split ycb: scans of held-out proxy classes only, or all scans.
    #[arg(long, value_enum, default_value = "held-out")]
    pub ycb_classes: YcbClasses,
    /// Crop cache folder (default: $HANDME_CACHE or ~/.cache/handme/crops).
    #[arg(long, value_name = "DIR")]
    pub cache: Option<PathBuf>,
}

impl EvalFlags {
    /// The arguments of `eval`: these flags, the side as the library's [`Side`].
    pub fn into_args(self) -> EvalArgs {
        EvalArgs {
            model: self.model,
            split: self.split,
            side: self.side.into(),
            runs: self.runs,
            seed: self.seed,
            sheet: self.sheet,
            ycb_classes: self.ycb_classes,
            cache: self.cache,
        }
    }
}

/// The arguments of `eval`.
#[derive(Debug)]
pub struct EvalArgs {
    /// Model directory (default: the bundled one).
    pub model: Option<PathBuf>,
    /// The split.
    pub split: EvalSplit,
    /// The held-out side of the model's class split.
    pub side: Side,
    /// Runs.
    pub runs: usize,
    /// Seed of the tasks.
    pub seed: u64,
    /// Contact sheet PNG.
    pub sheet: Option<PathBuf>,
    /// Which YCB scans.
    pub ycb_classes: YcbClasses,
    /// Crop cache folder.
    pub cache: Option<PathBuf>,
}

/// Runs `eval`.
pub fn eval_cmd(args: EvalArgs, scan_dirs: &[PathBuf]) -> Result<Outcome, CliError> {
    let dir = super::model_dir_or_bundled(args.model.clone())?;
    let model = EmbeddingModel::load(&dir).map_err(model_error)?;
    let size = model.config().image.image_size as u32;
    let cache = args.cache.clone().unwrap_or_else(default_crop_cache_dir);
    let src = split_source(&dir, &args, scan_dirs, cache, size)?;
    let classes = src.classes;
    let config = EvalConfig::new()
        .with_runs(args.runs)
        .with_seed(args.seed)
        .with_examples(if args.sheet.is_some() { 6 } else { 0 });
    let start = Instant::now();
    let report = evaluate(
        &model,
        args.split,
        &classes,
        &src.train,
        src.crops.as_ref(),
        &config,
    )
    .map_err(model_error)?;
    if let Some(sheet) = &args.sheet {
        write_contact_sheet(&report.examples, sheet).map_err(CliError::user)?;
    }
    let mut j = serde_json::to_value(&report).map_err(CliError::internal)?;
    j["model"] = json!(dir.display().to_string());
    j["classes"] = json!(classes.iter().map(|c| c.id.clone()).collect::<Vec<_>>());
    j["seed"] = json!(args.seed);
    j["side"] = json!(args.side);
    j["seconds"] = json!(start.elapsed().as_secs_f64());
    if args.split == EvalSplit::Ycb {
        j["ycb_classes"] = json!(match args.ycb_classes {
            YcbClasses::HeldOut => "held-out",
            YcbClasses::All => "all",
        });
    }
    if let Some(s) = &args.sheet {
        j["sheet"] = json!(s.display().to_string());
    }
    let mut text = format!(
        "split {} on the {} side ({} classes, {} tasks a run, {} runs)\n\
         top-1 {:.1}% ± {:.1}   top-2 {:.1}% ± {:.1}   (random {:.0}% / {:.0}%)\n\n\
         {:<14} {:>6} {:>7} {:>7}\n",
        report.split,
        args.side,
        classes.len(),
        report.tasks,
        report.runs,
        100.0 * report.top1,
        100.0 * report.top1_se,
        100.0 * report.top2,
        100.0 * report.top2_se,
        100.0 * report.random_top1,
        100.0 * report.random_top2,
        "verb",
        "tasks",
        "top-1",
        "top-2"
    );
    for row in &report.per_verb {
        text.push_str(&format!(
            "{:<14} {:>6} {:>6.1}% {:>6.1}%\n",
            row.verb,
            row.tasks,
            100.0 * row.top1,
            100.0 * row.top2
        ));
    }
    text.push_str(&eval_footer(&report));
    Ok(Outcome::ok(j, text))
}

/// The lines under the per-verb table: excluded pairs and the verb-twin breakdown.
fn eval_footer(report: &handme::model::EvalReport) -> String {
    let pct = |x: Option<f64>| x.map_or("n/a".to_string(), |v| format!("{:.1}%", 100.0 * v));
    let mut text = format!(
        "\ntop-1 with an identical-verb-set training twin {} ({} tasks), without {} ({} tasks)\n",
        pct(report.top1_with_twin),
        report.tasks_with_twin,
        pct(report.top1_without_twin),
        report.tasks_without_twin
    );
    if report.uncovered_pairs > 0 {
        text.push_str(&format!(
            "excluded: {} (class, verb) pairs whose verb no training class affords ({})\n",
            report.uncovered_pairs,
            report.uncovered_verbs.join(", ")
        ));
    }
    if report.known_noun_pairs > 0 {
        text.push_str(&format!(
            "excluded: {} pairs whose class has no noun unknown to the model\n",
            report.known_noun_pairs
        ));
    }
    text
}

/// Runs `retrieve`.
pub fn retrieve_cmd(
    command: String,
    images: Vec<PathBuf>,
    model: Option<PathBuf>,
) -> Result<Outcome, CliError> {
    if command.trim().is_empty() {
        return Err(CliError::user(anyhow!(
            "the command is empty: expected a request such as \"Hand me something to cut\""
        )));
    }
    if images.is_empty() {
        return Err(CliError::user(anyhow!(
            "no crop images given: expected one or more PNG files after the command"
        )));
    }
    let dir = super::model_dir_or_bundled(model)?;
    let model = EmbeddingModel::load(&dir).map_err(model_error)?;
    let crops = images
        .iter()
        .map(|p| {
            image::open(p)
                .map(|im| im.to_rgb8())
                .map_err(|e| CliError::user(anyhow!("{}: cannot read the image: {e}", p.display())))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let start = Instant::now();
    let scores = model.score(&command, &crops).map_err(model_error)?;
    let ms = start.elapsed().as_secs_f64() * 1e3;
    let best = scores
        .iter()
        .enumerate()
        .fold(None::<(usize, f32)>, |acc, (i, &s)| match acc {
            Some((_, b)) if b >= s => acc,
            _ => Some((i, s)),
        })
        .map(|(i, _)| i)
        .unwrap_or(0);
    let rows: Vec<Value> = images
        .iter()
        .zip(&scores)
        .map(|(p, s)| json!({ "image": p.display().to_string(), "score": s }))
        .collect();
    let j = json!({
        "command": command,
        "scores": rows,
        "best": images[best].display().to_string(),
        "best_index": best,
        "model": dir.display().to_string(),
        "retrieve_ms": ms,
    });
    let mut text = format!("{command}\n");
    for (k, (p, s)) in images.iter().zip(&scores).enumerate() {
        let mark = if k == best { "*" } else { " " };
        text.push_str(&format!("{mark} {s:+.3}  {}\n", p.display()));
    }
    Ok(Outcome::ok(j, text))
}
