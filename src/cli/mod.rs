//! The `handme` command line: clap parsing, `--json` output, exit codes.

mod bench;
mod grasp;
mod model;
mod objects;
mod output;
mod perf;
mod render;
mod robot;
mod runtime_dir;
mod split;
mod validate;
mod variation;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub use output::{CliError, Outcome};

/// The bundled object library. Its failing is handme's fault (exit 2), unless
/// `HANDME_OBJECTS` points at the user's own folder (exit 1).
pub fn library() -> Result<handme::assets::ObjectLibrary, CliError> {
    use handme::assets::ObjectLibrary;
    ObjectLibrary::bundled().map_err(|e| {
        if std::env::var_os(ObjectLibrary::ENV_DIR).is_some()
            || matches!(e, handme::assets::ObjectError::DataFolder(_))
        {
            CliError::user(e)
        } else {
            CliError::internal(e)
        }
    })
}

/// `model`, else the bundled model's folder (`$HANDME_MODEL` or the data folder's
/// `models/default`); a data folder that cannot be found is the user's setup to fix.
pub fn model_dir_or_bundled(model: Option<PathBuf>) -> Result<PathBuf, CliError> {
    match model {
        Some(d) => Ok(d),
        None => handme::model::bundled_model_dir().map_err(CliError::user),
    }
}

/// Where the real scans come from: the bundled `objects/ycb` unless `--proxies`, then the
/// `--assets` folder (whose scans replace bundled ones of the same YCB id).
#[derive(Clone, Debug)]
pub struct ScanChoice {
    /// `--proxies`: no scans at all.
    pub proxies: bool,
    /// `--assets DIR` (or `HANDME_ASSETS`).
    pub assets: Option<PathBuf>,
}

impl ScanChoice {
    /// The assets folders to take scans from, in order (later ones override); empty with
    /// `--proxies`.
    pub fn dirs(&self) -> Result<Vec<PathBuf>, CliError> {
        if self.proxies {
            return Ok(Vec::new());
        }
        let mut dirs = vec![handme::data::bundled_assets_dir().map_err(CliError::user)?];
        if let Some(a) = &self.assets {
            if !handme::assets::ycb_root(a).is_dir() {
                return Err(CliError::user(anyhow::anyhow!(
                    "--assets {}: expected a folder with ycb/ inside (like objects/ of handme's \
                     data folder)",
                    a.display()
                )));
            }
            dirs.push(a.clone());
        }
        Ok(dirs)
    }
}

/// The bundled library with the real scan of every class that has one in `scan_dirs` (see
/// [`ScanChoice::dirs`]) standing in for its proxy: of every class, or of those a `scene`
/// names (placed or in its sample pool) when one is given. Says on stderr which classes use
/// scans.
pub fn library_with_scans(
    scan_dirs: &[PathBuf],
    scene: Option<&handme::scene::Scene>,
) -> Result<handme::assets::ObjectLibrary, CliError> {
    let mut lib = library()?;
    if scan_dirs.is_empty() {
        eprintln!("proxies only (--proxies): no real scans");
        return Ok(lib);
    }
    let only: Option<Vec<String>> =
        scene.map(|s| s.class_ids().into_iter().map(String::from).collect());
    let used = lib
        .use_scans_of_source(&handme::assets::ScanSource::ycb(scan_dirs), only.as_deref())
        .map_err(CliError::user)?;
    eprintln!(
        "real scans from {}: {} of {} classes ({})",
        scan_dirs
            .iter()
            .map(|d| d.display().to_string())
            .collect::<Vec<_>>()
            .join(" + "),
        used.len(),
        only.as_ref().map_or(lib.classes().len(), Vec::len),
        if used.is_empty() {
            "none: no class's ycb id has a scan there".to_string()
        } else {
            used.join(", ")
        }
    );
    Ok(lib)
}

/// handme: a benchmark in which a simulated KUKA iiwa fetches objects asked for by their use.
#[derive(Debug, Parser)]
#[command(name = "handme", version, about, long_about = None)]
struct Cli {
    /// Print exactly one JSON object on stdout (logs go to stderr).
    #[arg(long, global = true)]
    json: bool,
    /// More real scans: a folder with `ycb/<id>_<name>/` inside, added to the bundled
    /// `objects/ycb` (a scan of the same id replaces the bundled one).
    #[arg(long, global = true, env = "HANDME_ASSETS", value_name = "DIR")]
    assets: Option<PathBuf>,
    /// Procedural proxies only: no real scan replaces any class (by default every class with
    /// a bundled YCB scan is the scan).
    #[arg(long, global = true, conflicts_with = "assets")]
    proxies: bool,
    /// Level of detail of drawn meshes: the most a simplified mesh may deviate from its
    /// surface, in millimetres (0: every mesh as loaded); shadow casters get four times this.
    /// For render, gallery, perf and bench (train and eval crops draw meshes as loaded).
    #[arg(long, global = true, value_name = "MM",
          default_value_t = handme::render::DEFAULT_LOD_ERROR_MM)]
    lod_error_mm: f64,
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Check scene, object class, robot and mesh files (folders are searched).
    Validate {
        /// Files or folders.
        paths: Vec<PathBuf>,
    },
    /// List the object classes (nouns, verbs, source, size); `--check` builds and checks each.
    Objects {
        /// Build every class and report any that fail a check (exit 1 if one does).
        #[arg(long)]
        check: bool,
        /// Measure how much each class's instances differ in shape (eight seeds; exit 1 if a
        /// class neither varies in two independent proportions nor gives `fixed_shape_reason`).
        #[arg(long, conflicts_with = "check")]
        variation: bool,
    },
    /// The official class split (objects/splits/v1.toml): sides, head-noun groups, verb
    /// twins, checks; `--seed N` draws the same procedure's split for another seed.
    Split {
        /// Draw the split of this seed (cross-validation) instead of reading the file.
        #[arg(long, value_name = "N")]
        seed: Option<u64>,
        /// Write the drawn split (of --seed, else of the file's own seed) as the official file.
        #[arg(long)]
        write: bool,
        /// Also check that the procedure reproduces the file from its seed (exit 1 if not).
        #[arg(long)]
        check: bool,
    },
    /// Speed of each stage on the reference scene (physics steps/s, render frames/s, crops/s).
    Perf(perf::PerfFlags),
    /// Show a robot's links, joints, limits and the flange/tool pose at home.
    Robot {
        /// URDF file (default: the bundled iiwa 14 with gripper).
        urdf: Option<PathBuf>,
        /// Take home joint angles (and the URDF, unless given) from this scene.
        #[arg(long, value_name = "SCENE")]
        scene: Option<PathBuf>,
    },
    /// One scripted grasp of an object in a scene.
    Grasp {
        /// Scene file.
        scene: PathBuf,
        /// The object: its name in the world (`mug_2`), class id or index.
        #[arg(long)]
        object: String,
        /// Episode seed (object layout and variation, grasp sampling).
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Grasps every graspable object class in seeded scenes with distractors.
    GraspBench {
        /// Trials per class.
        #[arg(long, default_value_t = 2)]
        trials: usize,
        /// Benchmark seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Only these classes (`ycb:<id>` for a scan); all when absent.
        #[arg(long = "class", value_name = "ID")]
        classes: Vec<String>,
    },
    /// Render a scene's settled world: rgb.png, depth.png (16-bit mm), seg.png (false
    /// colour), crops/<object>.png, camera.json and objects.json in DIR.
    Render(render::RenderFlags),
    /// Draw every object class (the real scan where there is one) into one labelled contact
    /// sheet.
    Gallery {
        /// Output PNG file.
        #[arg(long, value_name = "FILE.png")]
        out: PathBuf,
        /// Tile side in pixels.
        #[arg(long, value_name = "PX", default_value_t = 128)]
        tile_px: u32,
        /// Tiles per row (default 8; with --instances, the number of instances).
        #[arg(long)]
        columns: Option<u32>,
        /// Draw each class's shape family instead: N tiles a class, the nominal proxy and the
        /// proxy's instances of seeds 1..N-1, one class a row (scans are not drawn).
        #[arg(long, value_name = "N")]
        instances: Option<u32>,
        /// Graphics adapter: a substring of its name (default: HANDME_ADAPTER, else the best).
        #[arg(long, value_name = "SUBSTR")]
        adapter: Option<String>,
    },
    /// Train the retrieval model on rendered crops of the object library.
    Train {
        /// Training config (JSON; fields left out take their defaults).
        #[arg(long, value_name = "FILE")]
        config: Option<PathBuf>,
        /// Model directory to write.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Crop cache folder (default: $HANDME_CACHE or ~/.cache/handme/crops).
        #[arg(long, value_name = "DIR")]
        cache: Option<PathBuf>,
    },
    /// Evaluate a model with the paper's protocol (5 candidates a task, runs averaged).
    Eval(model::EvalFlags),
    /// Run the benchmark: episodes of retrieval and grasping, results in DIR (results.jsonl,
    /// summary.json, summary.md, report.html). No arguments: the default suite.
    Bench(bench::BenchFlags),
    /// Merge the run folders of shards into one summary (equal to one unsharded run).
    Merge {
        /// Shard run folders.
        dirs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
    },
    /// Score image files (object crops) for one command, like the paper's robot demo.
    Retrieve {
        /// The request, e.g. "Hand me something to cut".
        command: String,
        /// Crop images (PNG or JPEG).
        crops: Vec<PathBuf>,
        /// Model directory (default: the bundled models/default).
        #[arg(long, value_name = "DIR")]
        model: Option<PathBuf>,
    },
}

/// Entry point used by `main.rs`.
pub fn main() -> ExitCode {
    // Before anything touches the graphics stack (may re-execute handme).
    runtime_dir::ensure();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            use clap::error::ErrorKind;
            let code = match e.kind() {
                ErrorKind::DisplayHelp | ErrorKind::DisplayVersion => 0,
                _ => 1,
            };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    let json = cli.json;
    let result = run(cli);
    output::finish(result, json)
}

/// `--lod-error-mm` in metres, checked.
fn lod_error_m(mm: f64) -> Result<f32, CliError> {
    if !(0.0..=10.0).contains(&mm) {
        return Err(CliError::user(anyhow::anyhow!(
            "--lod-error-mm {mm}: expected millimetres from 0 (meshes as loaded) to 10"
        )));
    }
    Ok((mm * 1e-3) as f32)
}

/// Runs the parsed command line: one match arm per subcommand, each handing its flags (with
/// the global ones it uses) to that command's module.
fn run(cli: Cli) -> Result<Outcome, CliError> {
    let lod_error_m = lod_error_m(cli.lod_error_mm)?;
    let scans = ScanChoice {
        proxies: cli.proxies,
        assets: cli.assets.clone(),
    };
    match cli.command {
        Command::Objects {
            variation: true, ..
        } => variation::run(),
        Command::Objects { check, .. } => objects::run(check, &scans.dirs()?),
        Command::Validate { paths } => validate::run(&paths),
        Command::Split { seed, write, check } => {
            split::run(&split::SplitArgs { seed, write, check })
        }
        Command::Perf(flags) => perf::run(&flags.into_args(lod_error_m, scans.dirs()?)),
        Command::Robot { urdf, scene } => robot::run(urdf, scene),
        Command::Grasp {
            scene,
            object,
            seed,
        } => grasp::run_grasp(&scene, &object, seed, &scans.dirs()?),
        Command::GraspBench {
            trials,
            seed,
            classes,
        } => grasp::run_bench(trials, seed, &scans.dirs()?, &classes),
        Command::Render(flags) => render::run(&flags.into_args(lod_error_m, scans.dirs()?)),
        Command::Gallery {
            out,
            tile_px,
            columns,
            instances,
            adapter,
        } => render::gallery(
            &out,
            &render::GalleryArgs {
                scan_dirs: scans.dirs()?,
                tile_px,
                columns: columns.or(instances).unwrap_or(8),
                instances,
            },
            &adapter,
            lod_error_m,
        ),
        Command::Train { config, out, cache } => model::train_cmd(config, out, cache),
        Command::Eval(flags) => model::eval_cmd(flags.into_args(), &scans.dirs()?),
        Command::Bench(flags) => bench::run(&flags.into_args(lod_error_m, scans.dirs()?)),
        Command::Merge { dirs, out } => bench::merge(&dirs, &out),
        Command::Retrieve {
            command,
            crops,
            model: dir,
        } => model::retrieve_cmd(command, crops, dir),
    }
}
