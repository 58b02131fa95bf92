//! `handme render SCENE --out DIR` (one settled frame with its crops and metadata) and
//! `handme gallery --out FILE.png` (a contact sheet of every object class).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::anyhow;
use serde_json::{Value, json};

use handme::render::{
    self, AdapterChoice, CropConfig, CropMode, RenderConfig, RenderError, Renderer, SceneSetup,
};
use handme::scene;

use super::{CliError, Outcome, library};

/// What a crop shows (`--crop-mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CropModeArg {
    /// The pixels in the object's box (neighbours included).
    Context,
    /// The object alone on a neutral grey.
    Masked,
}

/// `handme render`'s own flags, as clap parses them.
#[derive(Debug, clap::Args)]
pub struct RenderFlags {
    /// Scene file.
    pub scene: PathBuf,
    /// Output folder (replaced as a whole when the render succeeds).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Episode seed (object instances, sampled layout).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Camera name (default: the scene's first camera).
    #[arg(long, value_name = "NAME")]
    pub camera: Option<String>,
    /// Side of the square object crops in pixels.
    #[arg(long, value_name = "PX", default_value_t = 96)]
    pub crop_size: u32,
    /// What the crops show.
    #[arg(long, value_enum, default_value = "context")]
    pub crop_mode: CropModeArg,
    /// Graphics adapter: a substring of its name (default: HANDME_ADAPTER, else the best).
    #[arg(long, value_name = "SUBSTR")]
    pub adapter: Option<String>,
}

impl RenderFlags {
    /// The options of the render: these flags with the global `--lod-error-mm` (in metres)
    /// and the scan folders.
    pub fn into_args(self, lod_error_m: f32, scan_dirs: Vec<PathBuf>) -> RenderArgs {
        RenderArgs {
            scene: self.scene,
            out: self.out,
            seed: self.seed,
            camera: self.camera,
            crop_size: self.crop_size,
            crop_mode: self.crop_mode,
            adapter: self.adapter,
            lod_error_m,
            scan_dirs,
        }
    }
}

/// The options of `handme render`.
#[derive(Debug)]
pub struct RenderArgs {
    /// Scene file.
    pub scene: PathBuf,
    /// Assets folders whose scans replace the proxies that have one; empty: proxies only.
    pub scan_dirs: Vec<PathBuf>,
    /// Output folder.
    pub out: PathBuf,
    /// Episode seed (object instances and sampled layout).
    pub seed: u64,
    /// Camera name (default: the scene's first camera).
    pub camera: Option<String>,
    /// Crop side in pixels.
    pub crop_size: u32,
    /// Crop mode.
    pub crop_mode: CropModeArg,
    /// Adapter name substring.
    pub adapter: Option<String>,
    /// Level of detail of the drawn meshes, metres.
    pub lod_error_m: f32,
}

fn adapter_choice(adapter: &Option<String>) -> AdapterChoice {
    match adapter {
        Some(s) if !s.trim().is_empty() => AdapterChoice::NameContains(s.clone()),
        _ => AdapterChoice::FromEnv,
    }
}

/// Render errors: setup problems (files) and a missing adapter are the user's; the rest
/// are handme's.
fn render_error(e: RenderError) -> CliError {
    match e {
        RenderError::Setup { .. } | RenderError::NoAdapter { .. } => CliError::user(e),
        _ => CliError::internal(e),
    }
}

fn write_err(path: &Path, e: impl std::fmt::Display) -> CliError {
    CliError::internal(anyhow!("cannot write {}: {e}", path.display()))
}

/// A sibling of `out` in its parent folder: `.<name>.<tag>-<pid>`.
fn sibling(out: &Path, tag: &str) -> Result<PathBuf, CliError> {
    let name = out
        .file_name()
        .ok_or_else(|| CliError::user(anyhow!("--out {}: expected a folder name", out.display())))?
        .to_string_lossy()
        .to_string();
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Ok(parent.join(format!(".{name}.{tag}-{}", std::process::id())))
}

/// Moves the finished `tmp` folder to `out`, replacing an existing folder.
fn publish(tmp: &Path, out: &Path) -> Result<(), CliError> {
    if out.exists() {
        if !out.is_dir() {
            return Err(CliError::user(anyhow!(
                "--out {}: exists and is not a folder",
                out.display()
            )));
        }
        let old = sibling(out, "old")?;
        std::fs::rename(out, &old).map_err(|e| write_err(out, e))?;
        std::fs::rename(tmp, out).map_err(|e| write_err(out, e))?;
        let _ = std::fs::remove_dir_all(&old);
    } else {
        std::fs::rename(tmp, out).map_err(|e| write_err(out, e))?;
    }
    Ok(())
}

/// Runs `render`.
pub fn run(args: &RenderArgs) -> Result<Outcome, CliError> {
    let t0 = Instant::now();
    let scene = scene::load_scene(&args.scene).map_err(CliError::user)?;
    let cam = pick_camera(args, &scene)?;
    if args.crop_size == 0 || args.crop_size > 4096 {
        return Err(CliError::user(anyhow!(
            "--crop-size {}: expected 1..=4096 pixels",
            args.crop_size
        )));
    }
    let lib = super::library_with_scans(&args.scan_dirs, Some(&scene))?;
    let mut renderer = Renderer::new(
        RenderConfig {
            adapter: adapter_choice(&args.adapter),
            near_m: cam.near_m,
            far_m: cam.far_m,
            ..RenderConfig::default()
        }
        .with_lod_error_m(args.lod_error_m),
    )
    .map_err(render_error)?;
    eprintln!(
        "rendering on {}",
        render::adapter_summary(renderer.adapter_info())
    );
    let setup = SceneSetup::new(&mut renderer, &scene, &lib, args.seed).map_err(render_error)?;
    for l in &setup.meshes.missing_links {
        eprintln!("warning: robot link {l} is not in the physics world; not drawn");
    }
    let camera = render::camera_from_scene(cam);
    let draw = setup.render_scene();
    let crop_config = CropConfig {
        size_px: args.crop_size,
        mode: match args.crop_mode {
            CropModeArg::Context => CropMode::Context,
            CropModeArg::Masked => CropMode::Masked,
        },
        ..CropConfig::default()
    };
    let t_render = Instant::now();
    let (frame, crops) = renderer
        .render_with_crops(&draw, &camera, &crop_config)
        .map_err(render_error)?;
    let render_ms = t_render.elapsed().as_secs_f64() * 1e3;

    // Everything goes into a temporary sibling folder first, then replaces --out at once.
    let tmp = sibling(&args.out, "tmp")?;
    let _ = std::fs::remove_dir_all(&tmp);
    let written = Rendered {
        scene: &scene,
        cam,
        camera: &camera,
        frame: &frame,
        crops: &crops,
        setup: &setup,
    };
    let rows = match write_outputs(args, &tmp, &written) {
        Ok(rows) => rows,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&tmp);
            return Err(e);
        }
    };
    let total_ms = t0.elapsed().as_secs_f64() * 1e3;
    let text = summary_text(args, &frame, cam, &rows, render_ms, total_ms);
    Ok(Outcome::ok(
        json!({
            "out": args.out.display().to_string(),
            "objects": rows,
            "width": frame.width,
            "height": frame.height,
            "ms": render_ms,
            "total_ms": total_ms,
            "adapter": render::adapter_summary(renderer.adapter_info()),
        }),
        text,
    ))
}

/// The camera `--camera` names, else the scene's first.
fn pick_camera<'a>(
    args: &RenderArgs,
    scene: &'a scene::Scene,
) -> Result<&'a scene::Camera, CliError> {
    Ok(match &args.camera {
        Some(name) => scene.camera(name).ok_or_else(|| {
            let names: Vec<&str> = scene.cameras.iter().map(|c| c.name.as_str()).collect();
            CliError::user(anyhow!(
                "{}: --camera {name:?}: no such camera (expected one of {names:?})",
                args.scene.display()
            ))
        })?,
        None => scene.cameras.first().ok_or_else(|| {
            CliError::user(anyhow!("{}: the scene has no camera", args.scene.display()))
        })?,
    })
}

/// What one render produced, for the files written from it.
struct Rendered<'a> {
    scene: &'a scene::Scene,
    cam: &'a scene::Camera,
    camera: &'a render::Camera,
    frame: &'a render::Frame,
    crops: &'a [render::Crop],
    setup: &'a SceneSetup,
}

/// Writes the frame, `camera.json`, the crops and `objects.json` into `tmp`, then puts `tmp`
/// in place of `--out`. Returns the objects' rows.
fn write_outputs(args: &RenderArgs, tmp: &Path, r: &Rendered<'_>) -> Result<Vec<Value>, CliError> {
    let (frame, cam, camera, scene) = (r.frame, r.cam, r.camera, r.scene);
    std::fs::create_dir_all(tmp.join("crops")).map_err(|e| write_err(tmp, e))?;
    let p = tmp.join("rgb.png");
    frame
        .rgb
        .save_with_format(&p, image::ImageFormat::Png)
        .map_err(|e| write_err(&p, e))?;
    frame
        .save_depth_png_mm(&tmp.join("depth.png"))
        .map_err(CliError::internal)?;
    let p = tmp.join("seg.png");
    frame
        .seg_false_colour()
        .save_with_format(&p, image::ImageFormat::Png)
        .map_err(|e| write_err(&p, e))?;
    let mut cam_json = render::camera_json(camera);
    cam_json["name"] = Value::from(cam.name.clone());
    cam_json["near_m"] = Value::from(cam.near_m);
    cam_json["far_m"] = Value::from(cam.far_m);
    let p = tmp.join("camera.json");
    std::fs::write(
        &p,
        serde_json::to_string_pretty(&cam_json).unwrap_or_default() + "\n",
    )
    .map_err(|e| write_err(&p, e))?;
    let rows = object_rows(tmp, r)?;
    let objects_json = json!({
        "scene": scene.source.display().to_string(),
        "seed": args.seed,
        "camera": cam.name,
        "crop_size": args.crop_size,
        "crop_mode": format!("{:?}", args.crop_mode).to_lowercase(),
        "reserved_ids": {
            "background": render::ID_BACKGROUND,
            "table": render::ID_TABLE,
            "robot": render::ID_ROBOT,
            "floor": render::ID_FLOOR,
        },
        "objects": rows,
    });
    let p = tmp.join("objects.json");
    std::fs::write(
        &p,
        serde_json::to_string_pretty(&objects_json).unwrap_or_default() + "\n",
    )
    .map_err(|e| write_err(&p, e))?;
    publish(tmp, &args.out)?;
    Ok(rows)
}

/// One row per object (id, class, pose, visibility, crop file), its crop written into
/// `tmp/crops/`.
fn object_rows(tmp: &Path, r: &Rendered<'_>) -> Result<Vec<Value>, CliError> {
    let (crops, setup) = (r.crops, r.setup);
    let mut rows = Vec::new();
    for o in setup.meshes.objects() {
        let crop = crops.iter().find(|c| c.instance_id == o.instance_id);
        let pose = setup.world.object_pose(o.world_index);
        let mut crop_file = Value::Null;
        if let Some(img) = crop.and_then(|c| c.image.as_ref()) {
            let rel = format!("crops/{}.png", o.name);
            let p = tmp.join(&rel);
            img.save_with_format(&p, image::ImageFormat::Png)
                .map_err(|e| write_err(&p, e))?;
            crop_file = Value::from(rel);
        }
        rows.push(json!({
            "id": o.instance_id,
            "class": o.class_id,
            "instance": o.name,
            "seg_color": render::id_colour(o.instance_id),
            "pose": pose.as_ref().map(render::pose_json),
            "visible_px": crop.map_or(0, |c| c.visible_px),
            "unoccluded_px": crop.map_or(0, |c| c.unoccluded_px),
            "occluded_fraction": crop.map_or(1.0, |c| c.occluded_fraction),
            "flagged": crop.is_none_or(|c| c.flagged_low_visibility),
            "crop": crop_file,
        }));
    }
    Ok(rows)
}

/// The human output: the frame and one line per object.
fn summary_text(
    args: &RenderArgs,
    frame: &render::Frame,
    cam: &scene::Camera,
    rows: &[Value],
    render_ms: f64,
    total_ms: f64,
) -> String {
    let mut text = format!(
        "{}: {}x{} from camera {} (seed {}) in {:.0} ms render, {:.0} ms total\n",
        args.out.display(),
        frame.width,
        frame.height,
        cam.name,
        args.seed,
        render_ms,
        total_ms
    );
    for r in rows {
        text.push_str(&format!(
            "  id {:>3}  {:<24} visible {:>6} px  occluded {:>4.0}%{}\n",
            r["id"],
            r["instance"].as_str().unwrap_or(""),
            r["visible_px"],
            r["occluded_fraction"].as_f64().unwrap_or(1.0) * 100.0,
            if r["flagged"].as_bool().unwrap_or(false) {
                "  FLAGGED"
            } else {
                ""
            }
        ));
    }
    text
}

/// What `gallery` draws.
pub struct GalleryArgs {
    /// Folders of real scans (drawn instead of their proxies, unless `instances` is given).
    pub scan_dirs: Vec<PathBuf>,
    /// Tile side (px).
    pub tile_px: u32,
    /// Tiles per row.
    pub columns: u32,
    /// Each class's shape family, this many tiles a class ([`render::family_entries`]).
    pub instances: Option<u32>,
}

/// Runs `gallery`: every class (the real scan where `scan_dirs` have it) in one sheet, or
/// every class's shape family.
pub fn gallery(
    out: &Path,
    args: &GalleryArgs,
    adapter: &Option<String>,
    lod_error_m: f32,
) -> Result<Outcome, CliError> {
    let t0 = Instant::now();
    let lib = library()?;
    let (tile_px, columns) = (args.tile_px, args.columns);
    let scans = handme::assets::ScanSource::ycb(&args.scan_dirs);
    let entries = match args.instances {
        Some(n) => render::family_entries(&lib, n),
        None => render::gallery_entries(&lib, &scans),
    }
    .map_err(render_error)?;
    let mut renderer = Renderer::new(
        RenderConfig {
            adapter: adapter_choice(adapter),
            ..RenderConfig::default()
        }
        .with_lod_error_m(lod_error_m),
    )
    .map_err(render_error)?;
    let sheet =
        render::contact_sheet(&mut renderer, &entries, tile_px, columns).map_err(|e| match e {
            RenderError::InvalidInput { .. } => CliError::user(e),
            e => render_error(e),
        })?;
    if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| write_err(dir, e))?;
    }
    let tmp = PathBuf::from(format!("{}.tmp-{}", out.display(), std::process::id()));
    let saved = sheet
        .save_with_format(&tmp, image::ImageFormat::Png)
        .map_err(|e| write_err(&tmp, e))
        .and_then(|()| std::fs::rename(&tmp, out).map_err(|e| write_err(out, e)));
    if let Err(e) = saved {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    let classes: Vec<Value> = entries
        .iter()
        .map(|e| json!({"id": e.label, "source": e.source}))
        .collect();
    let n_scans = entries.iter().filter(|e| e.source == scans.name()).count();
    Ok(Outcome::ok(
        json!({
            "classes": classes,
            "out": out.display().to_string(),
            "width": sheet.width(),
            "height": sheet.height(),
            "ms": t0.elapsed().as_secs_f64() * 1e3,
        }),
        format!(
            "{}: {} classes ({} real scans), {}x{} px\n",
            out.display(),
            entries.len(),
            n_scans,
            sheet.width(),
            sheet.height()
        ),
    ))
}
