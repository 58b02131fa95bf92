//! `handme perf`: the speed of each stage on the reference scene.

use std::path::{Path, PathBuf};

use serde_json::json;

use handme::bench;
use handme::grasp;
use handme::render::{self, RenderConfig};
use handme::scene;
use handme::sim;

use super::{CliError, Outcome};

/// The bundled reference scene.
pub fn reference_scene() -> Result<PathBuf, CliError> {
    handme::data::data_path("scenes/reference.toml").map_err(CliError::user)
}

/// Steps per second while the robot grasps: one scripted grasp of the scene's first object
/// (seed 0), its simulated steps over its execution's wall time (planning excluded).
struct GraspSpeed {
    object: String,
    success: bool,
    steps_per_s: f64,
}

fn grasp_steps_per_s(
    scene: &scene::Scene,
    lib: &handme::assets::ObjectLibrary,
) -> Result<GraspSpeed, CliError> {
    let o = grasp::grasp_in_scene(scene, lib, "0", 0, &grasp::GraspConfig::default())
        .map_err(CliError::internal)?;
    let steps = o.sim_s / scene.sim.dt_s;
    Ok(GraspSpeed {
        object: o.object,
        success: o.success,
        steps_per_s: if o.exec_wall_s > 0.0 {
            steps / o.exec_wall_s
        } else {
            0.0
        },
    })
}

/// `handme perf`'s own flags, as clap parses them.
#[derive(Debug, clap::Args)]
pub struct PerfFlags {
    /// Scene to measure (default: scenes/reference.toml).
    #[arg(long, value_name = "SCENE")]
    pub scene: Option<PathBuf>,
    /// Physics steps per round.
    #[arg(long, default_value_t = 2400)]
    pub steps: usize,
    /// Rendered frames per round.
    #[arg(long, default_value_t = 10)]
    pub frames: u32,
    /// Rounds; the best is reported.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Whole benchmark episodes of the scene timed (one job; 0 skips them).
    #[arg(long, default_value_t = 4)]
    pub episodes: usize,
    /// Colour samples per pixel of the timed frames (1 or 4; the benchmark renders with 4).
    #[arg(long, default_value_t = 4)]
    pub msaa: u32,
}

impl PerfFlags {
    /// The options of the run: these flags with the global `--lod-error-mm` (in metres) and
    /// the scan folders.
    pub fn into_args(self, lod_error_m: f32, scan_dirs: Vec<PathBuf>) -> PerfArgs {
        PerfArgs {
            scene: self.scene,
            steps: self.steps,
            frames: self.frames,
            repeats: self.repeats,
            episodes: self.episodes,
            msaa_samples: self.msaa,
            lod_error_m,
            scan_dirs,
        }
    }
}

/// The options of `handme perf`.
#[derive(Debug)]
pub struct PerfArgs {
    /// Scene file (default: the reference scene).
    pub scene: Option<PathBuf>,
    /// Physics steps per round.
    pub steps: usize,
    /// Rendered frames per round.
    pub frames: u32,
    /// Rounds (the best is reported).
    pub repeats: usize,
    /// Whole benchmark episodes timed (0 skips them).
    pub episodes: usize,
    /// Colour samples per pixel of the timed frames.
    pub msaa_samples: u32,
    /// Level of detail of the drawn meshes, metres.
    pub lod_error_m: f32,
    /// Assets folders whose scans replace the proxies that have one (like the peers' YCB
    /// meshes); empty: proxies only.
    pub scan_dirs: Vec<PathBuf>,
}

/// Runs `perf`: builds and settles the scene (untimed), then times `steps` physics steps,
/// best of `repeats` rounds (the machines are shared: the best round is the least disturbed).
pub fn run(args: &PerfArgs) -> Result<Outcome, CliError> {
    let (steps, frames, repeats, episodes) = (args.steps, args.frames, args.repeats, args.episodes);
    if !matches!(args.msaa_samples, 1 | 4) {
        return Err(CliError::user(anyhow::anyhow!(
            "--msaa {}: expected 1 or 4 samples per pixel",
            args.msaa_samples
        )));
    }
    let path = match &args.scene {
        Some(s) => s.clone(),
        None => reference_scene()?,
    };
    let scene = scene::load_scene(&path).map_err(CliError::user)?;
    let lib = super::library_with_scans(&args.scan_dirs, None)?;
    let mut rounds = Vec::new();
    for _ in 0..repeats.max(1) {
        let sps =
            sim::perf::physics_steps_per_s(&scene, &lib, steps).map_err(CliError::internal)?;
        rounds.push(sps);
    }
    let best = rounds.iter().copied().fold(0.0f64, f64::max);
    // Like for like with the peers: the same scene with sleeping off.
    let mut awake = 0.0f64;
    for _ in 0..repeats.max(1) {
        let sps = sim::perf::physics_steps_per_s_awake(&scene, &lib, steps)
            .map_err(CliError::internal)?;
        awake = awake.max(sps);
    }
    let grasp = grasp_steps_per_s(&scene, &lib)?;
    // Rendering: 640x480 colour + depth + segmentation of the same scene, then crops.
    let render_config = RenderConfig {
        msaa_samples: args.msaa_samples,
        ..RenderConfig::default()
    }
    .with_lod_error_m(args.lod_error_m);
    let mut perf_scene = render::perf::PerfScene::load_with_library(&path, render_config, &lib)
        .map_err(CliError::internal)?;
    let render = perf_scene
        .measure(frames, repeats.max(1) as u32)
        .map_err(CliError::internal)?;
    let mut json = json!({
        "scene": path.display().to_string(),
        "physics_steps_per_s": best,
        "physics_rounds_steps_per_s": rounds,
        "physics_awake_steps_per_s": awake,
        "physics_grasp_steps_per_s": grasp.steps_per_s,
        "physics_grasp_object": grasp.object,
        "physics_grasp_success": grasp.success,
        "steps": steps,
        "dt_s": scene.sim.dt_s,
        "substeps": scene.sim.substeps,
        "threads": 1,
        "render_msaa_samples": args.msaa_samples,
        // The f32 as written (0.0002), not its f64 widening (0.00019999999494757503).
        "render_lod_error_m": args.lod_error_m.to_string().parse::<f64>().unwrap_or(f64::NAN),
        "scans": lib.scan_classes(),
    });
    if let (Some(obj), serde_json::Value::Object(r)) = (json.as_object_mut(), render.to_json()) {
        for (k, v) in r {
            obj.insert(k, v);
        }
    }
    // Whole episodes of the scene (one job): episodes/s and the medians of the retriever
    // (the bundled model) and of grasp planning.
    let episode_text = if episodes > 0 {
        time_episodes(&path, episodes, args.lod_error_m, &lib, &mut json)?
    } else {
        String::new()
    };
    let text = format!(
        "{}: physics {:.0} steps/s (best of {} rounds of {} steps; dt {:.5} s, {} substep(s))\n",
        path.display(),
        best,
        rounds.len(),
        steps,
        scene.sim.dt_s,
        scene.sim.substeps
    ) + &format!(
        "physics awake (sleeping off): {awake:.0} steps/s; during the grasp of {}: {:.0} steps/s\n",
        grasp.object, grasp.steps_per_s
    ) + &format!(
        "render: {:.1} frames/s at {}x{} (colour + depth + seg, {} triangles, {}x MSAA), {:.1} crops/s \
         drawn as crop views ({:.1} ms a scene; {:.1} crops/s cut from frames), adapter {}\n",
        render.render_fps,
        render.width,
        render.height,
        render.triangles,
        args.msaa_samples,
        render.crops_per_s,
        render.crop_views_s * 1e3,
        render.frame_crops_per_s,
        render.adapter
    ) + &episode_text;
    Ok(Outcome::ok(json, text))
}

/// Times `episodes` whole benchmark episodes of the scene at `path` (one job, the bundled
/// model): adds episodes/s and the medians of the retriever and of grasp planning to `json`
/// and gives their line of text.
fn time_episodes(
    path: &Path,
    episodes: usize,
    lod_error_m: f32,
    lib: &handme::assets::ObjectLibrary,
    json: &mut serde_json::Value,
) -> Result<String, CliError> {
    let out = std::env::temp_dir().join(format!("handme-perf-{}", std::process::id()));
    let mut cfg = bench::BenchConfig::defaults(out.clone()).map_err(CliError::internal)?;
    cfg.scenes = vec![path.to_path_buf()];
    cfg.episodes_per_scene = Some(episodes);
    cfg.jobs = 1;
    cfg.lod_error_m = lod_error_m;
    let run = bench::run(&cfg, lib, &|_, _, _| {});
    let _ = std::fs::remove_dir_all(&out);
    let run = run.map_err(CliError::internal)?;
    let t = &run.summary.timing;
    let retrieve_ms = t.retrieve.median_s * 1e3;
    let plan_ms = t.plan.median_s * 1e3;
    if let Some(obj) = json.as_object_mut() {
        obj.insert("episodes".into(), json!(episodes));
        obj.insert("episodes_per_s".into(), json!(t.episodes_per_s));
        obj.insert("retrieve_ms".into(), json!(retrieve_ms));
        obj.insert("plan_ms".into(), json!(plan_ms));
        obj.insert("sim_to_wall".into(), json!(t.sim_to_wall));
    }
    Ok(format!(
        "episodes: {:.2} episodes/s (one job, {episodes} episodes), retrieve {:.1} ms, \
         plan {:.1} ms (medians), simulated/wall {:.1}\n",
        t.episodes_per_s, retrieve_ms, plan_ms, t.sim_to_wall
    ))
}
