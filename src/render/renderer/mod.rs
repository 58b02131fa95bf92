//! The renderer: GPU pipelines, mesh upload, and frame rendering with readback. The
//! [`Renderer`] and its settings live here; its work is split by stage into the submodules.

use std::collections::HashMap;
use std::sync::Arc;

use super::camera::Camera;
use super::device::{
    self, AdapterChoice, COLOUR_FORMAT, DEPTH_FORMAT, Gpu, ID_FORMAT, ID_MS_FORMAT,
    LINEAR_DEPTH_FORMAT,
};
use super::error::RenderError;
use super::frame::Frame;
use super::scene::{DrawItem, Lighting, MeshId, RenderScene};
use crate::assets::Texture;

mod crop_views;
mod meshes;
mod passes;
mod pipelines;
mod submit;
mod targets;
mod visibility;

use meshes::{GpuMesh, LodIndices};

/// A robot mesh file as uploaded: its path, its URDF scale and colour (as bits).
pub(crate) type FileMeshKey = (std::path::PathBuf, [u64; 3], Option<[u32; 4]>);
use passes::{DrawUniform, FrameUniform};
use pipelines::{Layouts, Pipelines};
use targets::Targets;

/// Renderer settings.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderConfig {
    /// Which adapter to use.
    pub adapter: AdapterChoice,
    /// Near clipping plane in metres.
    pub near_m: f64,
    /// Far clipping plane in metres (nothing beyond it is drawn; depth there is 0).
    pub far_m: f64,
    /// Background colour, linear RGB.
    pub background_linear: [f32; 3],
    /// Side of the square shadow map (the shadow atlas in batch rendering) in texels.
    pub shadow_map_px: u32,
    /// Longest wait for the GPU to finish one submission, in seconds.
    pub poll_timeout_s: f64,
    /// Whether textures get a mipmap chain (box-filtered in linear light on upload).
    pub mipmaps: bool,
    /// Samples per pixel of the main pass: 4 (antialiased, the default) or 1 (faster on
    /// CPU adapters; ids and depth then come from the single sample).
    pub msaa_samples: u32,
    /// Skip triangles facing away from the camera (and from the light in the shadow pass).
    /// Right for closed meshes wound counter-clockwise outward (the [`Mesh`] contract) and
    /// about twice as fast on CPU adapters; turn off for meshes with unreliable winding.
    ///
    /// [`Mesh`]: crate::assets::Mesh
    pub cull_back_faces: bool,
    /// Level of detail for the camera passes: each mesh is drawn simplified (edge collapses
    /// by meshoptimizer, UV seams and borders kept) to at most this deviation from its
    /// surface, in the mesh's own units (metres for scans and URDF meshes, which are drawn at
    /// scale 1). 0 draws every mesh as uploaded. The default, [`DEFAULT_LOD_ERROR_MM`], is
    /// a tenth of a pixel at the reference camera's table (about 2 mm a pixel there).
    pub lod_error_m: f32,
    /// The same for the shadow pass's casters; the default, four times the camera's
    /// (0.8 mm), is about a third of a texel of the default 1024 px shadow map over the
    /// reference scene.
    pub shadow_lod_error_m: f32,
}

/// The default level of detail of [`RenderConfig`], in millimetres (`--lod-error-mm`).
pub const DEFAULT_LOD_ERROR_MM: f64 = 0.2;

impl RenderConfig {
    /// The config with meshes drawn at the level of detail `error_m` (metres; 0: as
    /// uploaded), their shadow casters at four times that.
    pub fn with_lod_error_m(self, error_m: f32) -> Self {
        Self {
            lod_error_m: error_m,
            shadow_lod_error_m: 4.0 * error_m,
            ..self
        }
    }
}

impl Default for RenderConfig {
    fn default() -> Self {
        Self {
            adapter: AdapterChoice::FromEnv,
            near_m: 0.05,
            far_m: 20.0,
            background_linear: [0.30, 0.32, 0.35],
            shadow_map_px: 1024,
            poll_timeout_s: 30.0,
            mipmaps: true,
            msaa_samples: 4,
            cull_back_faces: true,
            lod_error_m: 0.0,
            shadow_lod_error_m: 0.0,
        }
        .with_lod_error_m((DEFAULT_LOD_ERROR_MM * 1e-3) as f32)
    }
}

/// One view drawn into a region of a target (the whole target for a frame, one tile in
/// batch rendering).
pub(crate) struct View<'a> {
    pub camera: &'a Camera,
    pub items: &'a [DrawItem],
    pub lighting: &'a Lighting,
    /// `x, y, w, h` in target pixels.
    pub viewport: [u32; 4],
    /// `x, y, w, h` in shadow-atlas texels.
    pub shadow_tile: [u32; 4],
    /// Which of `items` the camera passes draw (`None`: all); the shadow pass and its fit
    /// always take all of them, so views that differ only here share one shadow map.
    pub mask: Option<&'a [bool]>,
}

impl<'a> View<'a> {
    /// The whole `camera` image of `scene`, every item drawn, one shadow map of `shadow_px`.
    pub(crate) fn whole(camera: &'a Camera, scene: &'a RenderScene, shadow_px: u32) -> Self {
        let (w, h) = (camera.intrinsics.width_px, camera.intrinsics.height_px);
        View {
            camera,
            items: &scene.items,
            lighting: &scene.lighting,
            viewport: [0, 0, w, h],
            shadow_tile: [0, 0, shadow_px, shadow_px],
            mask: None,
        }
    }
}

/// The object ids (`>= FIRST_OBJECT_ID`) among `items`, sorted, each once.
pub(crate) fn object_ids(items: &[DrawItem]) -> Vec<u32> {
    let mut ids: Vec<u32> = items
        .iter()
        .map(|it| it.instance_id)
        .filter(|&id| id >= crate::render::FIRST_OBJECT_ID)
        .collect();
    ids.sort_unstable();
    ids.dedup();
    ids
}

/// An offscreen renderer on one device. Upload meshes once, then render many frames.
pub struct Renderer {
    gpu: Gpu,
    config: RenderConfig,
    /// The main pass of meshes with a texture.
    main_pipeline: wgpu::RenderPipeline,
    /// The main pass of meshes without one (no albedo sample).
    untextured_pipeline: wgpu::RenderPipeline,
    id_pipeline: wgpu::RenderPipeline,
    shadow_pipeline: wgpu::RenderPipeline,
    /// The id/depth resolve (4x only).
    resolve_pipeline: Option<wgpu::RenderPipeline>,
    frame_bgl: wgpu::BindGroupLayout,
    draw_bgl: wgpu::BindGroupLayout,
    material_bgl: wgpu::BindGroupLayout,
    resolve_bgl: wgpu::BindGroupLayout,
    uniform_stride: u64,
    frame_ubo: wgpu::Buffer,
    frame_bg: wgpu::BindGroup,
    frame_capacity: u64,
    draw_ubo: wgpu::Buffer,
    draw_bg: wgpu::BindGroup,
    draw_capacity: u64,
    resolve_ubo: wgpu::Buffer,
    albedo_sampler: wgpu::Sampler,
    white_view: wgpu::TextureView,
    shadow_view: wgpu::TextureView,
    shadow_bg: wgpu::BindGroup,
    meshes: Vec<GpuMesh>,
    textures: Vec<(Arc<Texture>, wgpu::TextureView)>,
    /// The camera and shadow index lists of the meshes simplified so far, by content (see
    /// `meshes::lod_key`): the benchmark uploads each episode's objects again, and simplifying a
    /// 16,384-triangle scan takes about 10 ms.
    lod_cache: HashMap<u64, LodIndices>,
    /// The meshes of robot mesh files uploaded so far, by file, scale and URDF colour
    /// (`world::upload_robot`): every episode draws the same robot, and parsing its OBJ files
    /// again took a fifth of a benchmark episode's time.
    file_meshes: HashMap<FileMeshKey, Vec<MeshId>>,
    targets: HashMap<(u32, u32), Targets>,
    /// Readback of the per-object id rectangles of [`Self::unoccluded_pixel_counts`], kept
    /// across calls (grown as needed).
    solo_rb: Option<wgpu::Buffer>,
    last_timings: RenderTimings,
}

/// Wall time of the stages of one render call, in seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RenderTimings {
    /// Uniforms and command encoding on the CPU.
    pub encode_s: f64,
    /// Submission until the readback buffers are mapped (all GPU work, and the driver's on a
    /// CPU adapter).
    pub gpu_and_map_s: f64,
    /// Unpadding and converting the readback into the [`Frame`].
    pub unpack_s: f64,
}

/// Why `config` cannot make a renderer, if it cannot (the planes, the shadow map, the samples).
fn check_config(config: &RenderConfig) -> Result<(), RenderError> {
    if !(config.near_m > 0.0 && config.far_m > config.near_m && config.far_m.is_finite()) {
        return Err(RenderError::InvalidInput {
            field: "RenderConfig.near_m/far_m".into(),
            value: format!("{} / {}", config.near_m, config.far_m),
            expected: "0 < near_m < far_m, finite".into(),
        });
    }
    if config.shadow_map_px == 0 {
        return Err(RenderError::InvalidInput {
            field: "RenderConfig.shadow_map_px".into(),
            value: "0".into(),
            expected: "at least 1".into(),
        });
    }
    let samples = config.msaa_samples;
    if samples != 1 && samples != 4 {
        return Err(RenderError::InvalidInput {
            field: "RenderConfig.msaa_samples".into(),
            value: samples.to_string(),
            expected: "1 or 4".into(),
        });
    }
    Ok(())
}

impl Renderer {
    /// Opens the adapter chosen by `config.adapter` and builds the pipelines.
    pub fn new(config: RenderConfig) -> Result<Self, RenderError> {
        check_config(&config)?;
        let gpu = device::open(&config.adapter, config.msaa_samples)?;
        let dev = &gpu.device;
        let uniform_stride = pipelines::uniform_stride(dev);
        let layouts = Layouts::new(dev);
        let pipelines = Pipelines::new(dev, &layouts, &config);
        let resolve_ubo = pipelines::resolve_ubo(dev, &config);
        let albedo_sampler = pipelines::albedo_sampler(dev);
        let white_view = pipelines::white_texel(&gpu);
        let (shadow_view, shadow_bg) =
            pipelines::shadow_atlas(dev, &layouts.shadow, config.shadow_map_px);
        let (frame_ubo, frame_bg) = Self::make_ubo(
            dev,
            &layouts.frame,
            64 * uniform_stride,
            std::mem::size_of::<FrameUniform>() as u64,
        );
        let (draw_ubo, draw_bg) = Self::make_ubo(
            dev,
            &layouts.draw,
            256 * uniform_stride,
            std::mem::size_of::<DrawUniform>() as u64,
        );
        gpu.check("building the render pipelines")?;
        Ok(Self {
            gpu,
            config,
            main_pipeline: pipelines.main,
            untextured_pipeline: pipelines.untextured,
            id_pipeline: pipelines.id,
            shadow_pipeline: pipelines.shadow,
            resolve_pipeline: pipelines.resolve,
            frame_bgl: layouts.frame,
            draw_bgl: layouts.draw,
            material_bgl: layouts.material,
            resolve_bgl: layouts.resolve,
            uniform_stride,
            frame_ubo,
            frame_bg,
            frame_capacity: 64,
            draw_ubo,
            draw_bg,
            draw_capacity: 256,
            resolve_ubo,
            albedo_sampler,
            white_view,
            shadow_view,
            shadow_bg,
            meshes: Vec::new(),
            textures: Vec::new(),
            lod_cache: HashMap::new(),
            file_meshes: HashMap::new(),
            targets: HashMap::new(),
            solo_rb: None,
            last_timings: RenderTimings::default(),
        })
    }

    /// The meshes uploaded before for a mesh file at a scale and colour
    /// ([`Self::keep_file_meshes`]).
    pub(crate) fn file_meshes(&self, key: &FileMeshKey) -> Option<Vec<MeshId>> {
        self.file_meshes.get(key).cloned()
    }

    /// Remembers the meshes uploaded for a mesh file (meshes stay uploaded for the
    /// renderer's life, so the ids stay valid).
    pub(crate) fn keep_file_meshes(&mut self, key: FileMeshKey, ids: Vec<MeshId>) {
        self.file_meshes.insert(key, ids);
    }

    /// The adapter in use (print it with [`super::adapter_summary`]).
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.gpu.info
    }

    /// The settings this renderer was made with.
    pub fn config(&self) -> &RenderConfig {
        &self.config
    }

    /// Where the time of the last [`Self::render`] (or one batch submission) went.
    pub fn last_timings(&self) -> RenderTimings {
        self.last_timings
    }

    /// Renders one frame of `scene` seen by `camera`: colour, ids and depth from one
    /// submission (shadow pass, main pass, resolve pass, copies).
    pub fn render(&mut self, scene: &RenderScene, camera: &Camera) -> Result<Frame, RenderError> {
        camera.intrinsics.validate()?;
        let (w, h) = (camera.intrinsics.width_px, camera.intrinsics.height_px);
        let s = self.config.shadow_map_px;
        let view = View::whole(camera, scene, s);
        self.render_views(w, h, &[view])
    }

    /// Renders a frame and cuts one crop per object id (`>= FIRST_OBJECT_ID`) in the scene,
    /// with visibility from [`Self::unoccluded_pixel_counts`].
    pub fn render_with_crops(
        &mut self,
        scene: &RenderScene,
        camera: &Camera,
        config: &super::CropConfig,
    ) -> Result<(Frame, Vec<super::Crop>), RenderError> {
        let frame = self.render(scene, camera)?;
        let unoccluded = self.unoccluded_pixel_counts(scene, camera)?;
        let crops = super::crops_from_frame(&frame, &unoccluded, config)?;
        Ok((frame, crops))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Vector3};

    use crate::render::FIRST_OBJECT_ID;

    /// A renderer with the default config, or `None` (said on stderr) without an adapter.
    fn renderer() -> Option<Renderer> {
        Renderer::new(RenderConfig::default())
            .map_err(|e| eprintln!("skipping: {e}"))
            .ok()
    }

    // Needs an adapter (lavapipe in CI); skips without one.
    #[test]
    fn a_device_error_is_an_error_and_the_renderer_goes_on() {
        let Some(mut r) = renderer() else { return };
        let buffer = r.gpu.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("test"),
            size: 16,
            usage: wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        // An offset that is not a multiple of 4 is a validation error (a panic by default).
        r.gpu.queue.write_buffer(&buffer, 3, &[0u8; 4]);
        let err = r.gpu.check("writing a test buffer").unwrap_err();
        let text = err.to_string();
        assert!(matches!(err, RenderError::Device { .. }), "{text}");
        assert!(text.contains("while writing a test buffer"), "{text}");
        assert!(r.gpu.check("nothing").is_ok(), "a check takes the errors");
        let cube = r
            .upload_mesh(&crate::render::box_mesh([0.1; 3], [0.8, 0.2, 0.2, 1.0]))
            .unwrap();
        let scene = RenderScene {
            items: vec![DrawItem::new(
                cube,
                nalgebra::Isometry3::identity(),
                FIRST_OBJECT_ID,
            )],
            lighting: Lighting::default(),
        };
        let camera = Camera::look_at(
            crate::render::Intrinsics::from_vertical_fov(1.0, 64, 48),
            Point3::new(0.5, 0.0, 0.3),
            Point3::origin(),
            Vector3::z(),
        )
        .unwrap();
        let frame = r.render(&scene, &camera).unwrap();
        assert!(frame.ids.contains(&FIRST_OBJECT_ID));
    }

    // Needs an adapter (lavapipe in CI); skips without one.
    #[test]
    fn a_mesh_uploaded_again_is_not_simplified_again() {
        let Some(mut r) = renderer() else { return };
        let ball = crate::render::sphere_mesh(0.05, 96, [0.2, 0.4, 0.8, 1.0]);
        let a = r.upload_mesh(&ball).unwrap();
        let b = r.upload_mesh(&ball).unwrap();
        assert_eq!(r.lod_cache.len(), 1, "one simplification for two uploads");
        assert_eq!(r.mesh_triangles(a), r.mesh_triangles(b));
        assert_eq!(
            r.mesh_source_and_shadow_triangles(a),
            r.mesh_source_and_shadow_triangles(b)
        );
        // Another mesh, or the same one at another bound, is simplified on its own.
        let mut moved = ball.clone();
        moved.positions_m[0][0] += 1e-4;
        r.upload_mesh(&moved).unwrap();
        assert_eq!(r.lod_cache.len(), 2);
        r.config.lod_error_m = 0.001;
        let c = r.upload_mesh(&ball).unwrap();
        assert_eq!(r.lod_cache.len(), 3);
        assert!(
            r.mesh_triangles(c) < r.mesh_triangles(a),
            "a coarser bound, fewer triangles"
        );
    }
}
