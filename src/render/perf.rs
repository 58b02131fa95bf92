//! Speed figures of the render stage on a scene (`handme perf`, `benches/render.rs`).

use std::path::Path;
use std::time::Instant;

use super::Camera;
use super::crops::CropConfig;
use super::device::adapter_summary;
use super::error::RenderError;
use super::renderer::{RenderConfig, RenderTimings, Renderer};
use super::scene::RenderScene;
use super::world::{SceneSetup, camera_from_scene};
use crate::assets::ObjectLibrary;
use crate::scene;

/// Frames per second of [`Renderer::render`] (colour + ids + depth read back) over `frames`
/// frames after one warm-up frame.
pub fn render_fps(
    renderer: &mut Renderer,
    scene: &RenderScene,
    camera: &Camera,
    frames: u32,
) -> Result<f64, RenderError> {
    let frames = frames.max(1);
    renderer.render(scene, camera)?;
    let t = Instant::now();
    for _ in 0..frames {
        renderer.render(scene, camera)?;
    }
    Ok(f64::from(frames) / t.elapsed().as_secs_f64())
}

/// How [`crops_per_s`] makes crops.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CropPath {
    /// Each crop drawn as its own sub-frustum view ([`Renderer::render_crops`], what `bench`
    /// does).
    Direct,
    /// The frame drawn and the crops cut from it ([`Renderer::render_with_crops`]).
    FromFrame,
}

/// Object crops per second end to end (visibility counts included) over `rounds` rounds
/// after one warm-up round, and the median wall time of a round in seconds.
pub fn crops_per_s(
    renderer: &mut Renderer,
    scene: &RenderScene,
    camera: &Camera,
    config: &CropConfig,
    rounds: u32,
    path: CropPath,
) -> Result<(f64, f64), RenderError> {
    let round = |r: &mut Renderer| match path {
        CropPath::Direct => r.render_crops(scene, camera, config).map(|c| c.len()),
        CropPath::FromFrame => r
            .render_with_crops(scene, camera, config)
            .map(|(_, c)| c.len()),
    };
    let rounds = rounds.max(1);
    round(renderer)?;
    let mut crops = 0usize;
    let mut times = Vec::with_capacity(rounds as usize);
    for _ in 0..rounds {
        let t = Instant::now();
        crops += round(renderer)?;
        times.push(t.elapsed().as_secs_f64());
    }
    let total: f64 = times.iter().sum();
    times.sort_by(f64::total_cmp);
    Ok((crops as f64 / total, times[times.len() / 2]))
}

/// The render figures of one scene.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderPerf {
    /// Frames per second (colour + ids + depth), see [`render_fps`].
    pub render_fps: f64,
    /// Frames per second of the same camera and targets with nothing drawn: clears, resolves,
    /// copies and readback only, the most [`Self::render_fps`] could reach on this adapter.
    pub empty_fps: f64,
    /// Crops per second drawn directly as sub-frustum views (what `bench` does), see
    /// [`crops_per_s`].
    pub crops_per_s: f64,
    /// Median wall time of one scene's crop views (visibility tiles and crops), seconds.
    pub crop_views_s: f64,
    /// Crops per second cut from a drawn frame (the way before crop views).
    pub frame_crops_per_s: f64,
    /// Image width (px).
    pub width: u32,
    /// Image height (px).
    pub height: u32,
    /// Draw items per frame.
    pub items: usize,
    /// Triangles the camera pass draws per frame (at the level of detail, before culling).
    pub triangles: u64,
    /// Triangles of the same meshes as uploaded.
    pub source_triangles: u64,
    /// Triangles the shadow pass draws per frame.
    pub shadow_triangles: u64,
    /// The adapter ([`adapter_summary`]).
    pub adapter: String,
    /// Where the time of the last frame went.
    pub last_frame: RenderTimings,
}

impl RenderPerf {
    /// The figures as JSON (`render_fps`, `render_width`, `render_height`, `crops_per_s`,
    /// ...), the field names of `handme perf`.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "render_fps": self.render_fps,
            "render_empty_fps": self.empty_fps,
            "render_width": self.width,
            "render_height": self.height,
            "crops_per_s": self.crops_per_s,
            "render_crop_views_ms": self.crop_views_s * 1e3,
            "frame_crops_per_s": self.frame_crops_per_s,
            "render_items": self.items,
            "render_triangles": self.triangles,
            "render_source_triangles": self.source_triangles,
            "render_shadow_triangles": self.shadow_triangles,
            "render_adapter": self.adapter,
            "render_last_frame_s": {
                "encode": self.last_frame.encode_s,
                "gpu_and_map": self.last_frame.gpu_and_map_s,
                "unpack": self.last_frame.unpack_s,
            },
        })
    }
}

/// A renderer with a scene uploaded and settled, for measuring.
pub struct PerfScene {
    /// The renderer.
    pub renderer: Renderer,
    /// The scene's world and meshes.
    pub setup: SceneSetup,
    /// The draw list.
    pub scene: RenderScene,
    /// The scene's first camera.
    pub camera: Camera,
}

impl PerfScene {
    /// Loads the scene file, builds its world (seed 0) with the bundled object library and
    /// uploads it to a new renderer made with `config` (near and far from the camera).
    pub fn load(scene_path: &Path, config: RenderConfig) -> Result<Self, RenderError> {
        let lib = ObjectLibrary::bundled().map_err(|e| RenderError::Setup {
            file: ObjectLibrary::bundled_dir()
                .map_or_else(|_| "objects".into(), |d| d.display().to_string()),
            message: e.to_string(),
        })?;
        Self::load_with_library(scene_path, config, &lib)
    }

    /// [`PerfScene::load`] with the objects of `lib` (e.g. one whose classes use real scans,
    /// [`ObjectLibrary::use_scans`]).
    pub fn load_with_library(
        scene_path: &Path,
        config: RenderConfig,
        lib: &ObjectLibrary,
    ) -> Result<Self, RenderError> {
        let scene = scene::load_scene(scene_path).map_err(|e| RenderError::Setup {
            file: scene_path.display().to_string(),
            message: e.to_string(),
        })?;
        let cam = scene.cameras.first().ok_or_else(|| RenderError::Setup {
            file: scene_path.display().to_string(),
            message: "the scene has no camera".into(),
        })?;
        let mut renderer = Renderer::new(RenderConfig {
            near_m: cam.near_m,
            far_m: cam.far_m,
            ..config
        })?;
        let setup = SceneSetup::new(&mut renderer, &scene, lib, 0)?;
        Ok(Self {
            camera: camera_from_scene(cam),
            scene: setup.render_scene(),
            renderer,
            setup,
        })
    }

    /// Triangles the camera pass draws per frame (before culling).
    pub fn triangles(&self) -> u64 {
        self.scene
            .items
            .iter()
            .map(|it| self.renderer.mesh_triangles(it.mesh).unwrap_or(0))
            .sum()
    }

    /// Triangles per frame as uploaded and as the shadow pass draws them (the floor, which
    /// casts no shadow, counted in both).
    pub fn source_and_shadow_triangles(&self) -> (u64, u64) {
        self.scene
            .items
            .iter()
            .filter_map(|it| self.renderer.mesh_source_and_shadow_triangles(it.mesh))
            .fold((0, 0), |(a, b), (s, h)| (a + s, b + h))
    }

    /// Measures [`render_fps`] over `frames` frames and [`crops_per_s`] over `rounds`
    /// rounds with the default crop settings.
    pub fn measure(&mut self, frames: u32, rounds: u32) -> Result<RenderPerf, RenderError> {
        let fps = render_fps(&mut self.renderer, &self.scene, &self.camera, frames)?;
        let (source_triangles, shadow_triangles) = self.source_and_shadow_triangles();
        let last = self.renderer.last_timings();
        let nothing = RenderScene {
            items: Vec::new(),
            lighting: self.scene.lighting,
        };
        let empty_fps = render_fps(&mut self.renderer, &nothing, &self.camera, frames)?;
        let crops = |r: &mut Renderer, path| {
            crops_per_s(
                r,
                &self.scene,
                &self.camera,
                &CropConfig::default(),
                rounds,
                path,
            )
        };
        let (cps, crop_views_s) = crops(&mut self.renderer, CropPath::Direct)?;
        let (frame_cps, _) = crops(&mut self.renderer, CropPath::FromFrame)?;
        Ok(RenderPerf {
            render_fps: fps,
            empty_fps,
            crops_per_s: cps,
            crop_views_s,
            frame_crops_per_s: frame_cps,
            width: self.camera.intrinsics.width_px,
            height: self.camera.intrinsics.height_px,
            items: self.scene.items.len(),
            triangles: self.triangles(),
            source_triangles,
            shadow_triangles,
            adapter: adapter_summary(self.renderer.adapter_info()),
            last_frame: last,
        })
    }
}
