//! The renderer: GPU pipelines, mesh upload, and frame rendering with readback.

use std::borrow::Cow;
use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use nalgebra::{Matrix4, Point3, Vector3};
use wgpu::util::DeviceExt;

use super::camera::Camera;
use super::device::{self, AdapterChoice, Gpu};
use super::error::RenderError;
use super::frame::Frame;
use super::readback::ReadbackLayout;
use super::scene::{DrawItem, Lighting, RenderScene};
use super::{FIRST_OBJECT_ID, ID_FLOOR, MAX_INSTANCE_ID};
use crate::assets::{Mesh, Texture};

const COLOUR_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// Ids travel through an `R32Float` attachment under MSAA: `R32Uint` is not multisampled on
/// every adapter, `R32Float` is, and integers below 2^24 are exact in it.
const ID_MS_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
const ID_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Uint;
const LINEAR_DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::R32Float;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Every attachment format the passes draw into, and whether it is multisampled when the
/// renderer is (adapter choice skips adapters that cannot render one of them).
pub(super) const ATTACHMENTS: [(wgpu::TextureFormat, bool); 5] = [
    (COLOUR_FORMAT, true),
    (ID_MS_FORMAT, true),
    (DEPTH_FORMAT, true),
    (ID_FORMAT, false),
    (LINEAR_DEPTH_FORMAT, false),
];

/// Handle of a mesh uploaded to one [`Renderer`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct MeshId(pub u32);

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

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct Vertex {
    pos: [f32; 3],
    normal: [f32; 3],
    uv: [f32; 2],
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct FrameUniform {
    clip_from_world: [[f32; 4]; 4],
    light_clip_from_world: [[f32; 4]; 4],
    camera_pos: [f32; 4],
    to_light: [f32; 4],
    key_colour: [f32; 4],
    sky: [f32; 4],
    ground: [f32; 4],
    shadow_rect: [f32; 4],
    material: [f32; 4],
    shadow: [f32; 4],
    camera_axis: [f32; 4],
}

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
struct DrawUniform {
    world_from_mesh: [[f32; 4]; 4],
    base_colour: [f32; 4],
    ids: [u32; 4],
}

struct GpuMesh {
    vertex: wgpu::Buffer,
    /// The camera passes' indices, then the shadow pass's unless they are the same (see
    /// [`RenderConfig::lod_error_m`]).
    index: wgpu::Buffer,
    index_count: u32,
    shadow_indices: std::ops::Range<u32>,
    source_triangles: u32,
    material: wgpu::BindGroup,
    /// Whether `material` holds the mesh's own texture (else a white texel).
    textured: bool,
    base_colour: [f32; 4],
    aabb_m: ([f32; 3], [f32; 3]),
}

/// The textures and readback buffers of one output size.
pub(crate) struct Targets {
    pub width: u32,
    pub height: u32,
    colour_ms: Option<wgpu::TextureView>,
    colour: wgpu::Texture,
    colour_view: wgpu::TextureView,
    /// Multisampled ids (4x only; one sample draws the ids straight into `id`).
    id_ms: Option<wgpu::TextureView>,
    /// The depth buffer (multisampled with 4x).
    depth_ms: wgpu::TextureView,
    id: wgpu::Texture,
    id_view: wgpu::TextureView,
    depth: wgpu::Texture,
    depth_view: wgpu::TextureView,
    /// Inputs of the id/depth resolve (4x only).
    resolve_bg: Option<wgpu::BindGroup>,
    colour_rb: wgpu::Buffer,
    id_rb: wgpu::Buffer,
    depth_rb: wgpu::Buffer,
}

impl Targets {
    pub fn layout(&self) -> ReadbackLayout {
        ReadbackLayout {
            width: self.width,
            height: self.height,
            bytes_per_pixel: 4,
        }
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
}

/// Uniform offsets of one view and its draws.
pub(crate) struct ViewPlan {
    frame_offset: u32,
    /// `(draw uniform offset, mesh index, item index)`.
    draws: Vec<(u32, usize, usize)>,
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
    /// [`lod_key`]): the benchmark uploads each episode's objects again, and simplifying a
    /// 16,384-triangle scan takes about 10 ms.
    lod_cache: HashMap<u64, LodIndices>,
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

/// What a [`Renderer::draw_list`] call draws for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum DrawPass {
    /// The shadow map: shadow casters' indices, no materials.
    Shadow,
    /// The id-only pass: camera indices, no materials.
    Ids,
    /// The main pass: camera indices with materials (the pipeline follows the texture).
    Shaded,
}

/// A mesh's index lists for the camera passes and for the shadow pass.
type LodIndices = (Arc<[u32]>, Arc<[u32]>);

/// Simplified meshes the renderer remembers ([`Renderer::lod_indices`]).
const LOD_CACHE_MESHES: usize = 512;

/// The level-of-detail cache's key: a hash of the mesh's positions and indices and the two
/// bounds (SipHash with fixed keys, so the same in every run).
fn lod_key(mesh: &Mesh, camera_m: f32, shadow_m: f32) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::hash::DefaultHasher::new();
    bytemuck::cast_slice::<[f32; 3], u8>(&mesh.positions_m).hash(&mut h);
    mesh.indices.hash(&mut h);
    (camera_m.to_bits(), shadow_m.to_bits()).hash(&mut h);
    h.finish()
}

/// `indices` simplified to at most `error_m` from the surface (meshoptimizer's edge collapses,
/// which keep UV seams and open borders), in vertex-cache order; as given when `error_m` is
/// 0 or nothing would remain.
fn level_of_detail(positions_m: &[[f32; 3]], indices: &[u32], error_m: f32) -> Vec<u32> {
    if error_m <= 0.0 {
        return indices.to_vec();
    }
    let simplified = meshopt::simplify_decoder(
        indices,
        positions_m,
        0,
        error_m,
        meshopt::SimplifyOptions::ErrorAbsolute,
        None,
    );
    if simplified.is_empty() {
        return indices.to_vec();
    }
    meshopt::optimize_vertex_cache(&simplified, positions_m.len())
}

fn mat4(m: &Matrix4<f64>) -> [[f32; 4]; 4] {
    let m: Matrix4<f32> = m.cast();
    m.into()
}

fn rgb4(c: [f32; 3], w: f32) -> [f32; 4] {
    [c[0], c[1], c[2], w]
}

fn uniform_entry(size: u64, visibility: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding: 0,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: true,
            min_binding_size: wgpu::BufferSize::new(size),
        },
        count: None,
    }
}

/// A colour attachment cleared to zero (id 0, depth 0: nothing drawn) and stored.
fn cleared(view: &wgpu::TextureView) -> Option<wgpu::RenderPassColorAttachment<'_>> {
    Some(wgpu::RenderPassColorAttachment {
        view,
        depth_slice: None,
        resolve_target: None,
        ops: wgpu::Operations {
            load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
            store: wgpu::StoreOp::Store,
        },
    })
}

fn srgb_to_linear(c: u8) -> f32 {
    let c = f32::from(c) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn linear_to_srgb(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// Mip levels below level 0: 2x2 box filter in linear light (alpha averaged as is).
fn mip_chain(width: u32, height: u32, rgba: &[u8]) -> Vec<(u32, u32, Vec<u8>)> {
    let lut: Vec<f32> = (0..=255u8).map(srgb_to_linear).collect();
    let mut levels = Vec::new();
    let (mut w, mut h) = (width, height);
    let mut cur: Vec<f32> = rgba
        .chunks_exact(4)
        .flat_map(|p| {
            [
                lut[p[0] as usize],
                lut[p[1] as usize],
                lut[p[2] as usize],
                f32::from(p[3]) / 255.0,
            ]
        })
        .collect();
    while w > 1 || h > 1 {
        let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
        let mut next = vec![0.0f32; (nw * nh * 4) as usize];
        for y in 0..nh {
            for x in 0..nw {
                for c in 0..4 {
                    let mut s = 0.0;
                    for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                        let sx = (2 * x + dx).min(w - 1);
                        let sy = (2 * y + dy).min(h - 1);
                        s += cur[((sy * w + sx) * 4 + c) as usize];
                    }
                    next[((y * nw + x) * 4 + c) as usize] = s / 4.0;
                }
            }
        }
        let bytes = next
            .chunks_exact(4)
            .flat_map(|p| {
                [
                    linear_to_srgb(p[0]),
                    linear_to_srgb(p[1]),
                    linear_to_srgb(p[2]),
                    (p[3].clamp(0.0, 1.0) * 255.0 + 0.5) as u8,
                ]
            })
            .collect();
        levels.push((nw, nh, bytes));
        cur = next;
        w = nw;
        h = nh;
    }
    levels
}

impl Renderer {
    /// Opens the adapter chosen by `config.adapter` and builds the pipelines.
    pub fn new(config: RenderConfig) -> Result<Self, RenderError> {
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
        let gpu = device::open(&config.adapter, config.msaa_samples)?;
        let dev = &gpu.device;
        let align = u64::from(dev.limits().min_uniform_buffer_offset_alignment);
        let uniform_stride = (std::mem::size_of::<FrameUniform>() as u64)
            .max(std::mem::size_of::<DrawUniform>() as u64)
            .div_ceil(align)
            * align;

        let vs_fs = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        let frame_bgl = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame"),
            entries: &[uniform_entry(
                std::mem::size_of::<FrameUniform>() as u64,
                vs_fs,
            )],
        });
        let draw_bgl = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("draw"),
            entries: &[uniform_entry(
                std::mem::size_of::<DrawUniform>() as u64,
                vs_fs,
            )],
        });
        let material_bgl = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("material"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: true },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Filtering),
                    count: None,
                },
            ],
        });
        let shadow_bgl = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("shadow"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Depth,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                    count: None,
                },
            ],
        });
        let resolve_bgl = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("resolve"),
            entries: &[
                wgpu::BindGroupLayoutEntry {
                    binding: 0,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Float { filterable: false },
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: true,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Depth,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: true,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Buffer {
                        ty: wgpu::BufferBindingType::Uniform,
                        has_dynamic_offset: false,
                        min_binding_size: wgpu::BufferSize::new(16),
                    },
                    count: None,
                },
            ],
        });

        let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("handme shaders"),
            source: wgpu::ShaderSource::Wgsl(include_str!("shaders.wgsl").into()),
        });
        // One sample: the main and id-only passes write the final R32Uint ids and metric depth
        // themselves, so no resolve pass runs.
        let direct = samples == 1;

        let full_layout = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("main"),
            bind_group_layouts: &[
                Some(&frame_bgl),
                Some(&draw_bgl),
                Some(&material_bgl),
                Some(&shadow_bgl),
            ],
            immediate_size: 0,
        });
        let id_layout = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("id/shadow"),
            bind_group_layouts: &[Some(&frame_bgl), Some(&draw_bgl)],
            immediate_size: 0,
        });
        let resolve_layout = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("resolve"),
            bind_group_layouts: &[Some(&resolve_bgl)],
            immediate_size: 0,
        });

        let vertex_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x2];
        let vertex_layout = wgpu::VertexBufferLayout {
            array_stride: std::mem::size_of::<Vertex>() as u64,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &vertex_attrs,
        };
        let primitive = wgpu::PrimitiveState {
            topology: wgpu::PrimitiveTopology::TriangleList,
            front_face: wgpu::FrontFace::Ccw,
            cull_mode: config.cull_back_faces.then_some(wgpu::Face::Back),
            ..Default::default()
        };
        let depth_state = |bias: wgpu::DepthBiasState| wgpu::DepthStencilState {
            format: DEPTH_FORMAT,
            depth_write_enabled: Some(true),
            depth_compare: Some(wgpu::CompareFunction::Less),
            stencil: wgpu::StencilState::default(),
            bias,
        };
        let msaa = wgpu::MultisampleState {
            count: samples,
            mask: !0,
            alpha_to_coverage_enabled: false,
        };
        let main_targets: Vec<Option<wgpu::ColorTargetState>> = if direct {
            vec![
                Some(COLOUR_FORMAT.into()),
                Some(ID_FORMAT.into()),
                Some(LINEAR_DEPTH_FORMAT.into()),
            ]
        } else {
            vec![Some(COLOUR_FORMAT.into()), Some(ID_MS_FORMAT.into())]
        };
        // The pipelines that draw the scene from the camera with `vs_main`.
        let scene_pipeline =
            |label: &str,
             layout: &wgpu::PipelineLayout,
             entry: &str,
             constants: &[(&str, f64)],
             targets: &[Option<wgpu::ColorTargetState>]| {
                dev.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                    label: Some(label),
                    layout: Some(layout),
                    vertex: wgpu::VertexState {
                        module: &module,
                        entry_point: Some("vs_main"),
                        compilation_options: Default::default(),
                        buffers: &[Some(vertex_layout.clone())],
                    },
                    primitive,
                    depth_stencil: Some(depth_state(Default::default())),
                    multisample: msaa,
                    fragment: Some(wgpu::FragmentState {
                        module: &module,
                        entry_point: Some(entry),
                        compilation_options: wgpu::PipelineCompilationOptions {
                            constants,
                            ..Default::default()
                        },
                        targets,
                    }),
                    multiview_mask: None,
                    cache: None,
                })
            };
        // Two main pipelines: meshes with a texture, and without (no albedo sample).
        let main_entry = if direct { "fs_main_direct" } else { "fs_main" };
        let [main_pipeline, untextured_pipeline] = [1.0, 0.0].map(|textured| {
            scene_pipeline(
                "main",
                &full_layout,
                main_entry,
                &[("TEXTURED", textured)],
                &main_targets,
            )
        });
        let id_pipeline = scene_pipeline(
            "id only",
            &id_layout,
            if direct { "fs_id_direct" } else { "fs_id" },
            &[],
            &[Some(if direct { ID_FORMAT } else { ID_MS_FORMAT }.into())],
        );
        let shadow_pipeline = dev.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("shadow"),
            layout: Some(&id_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs_shadow"),
                compilation_options: Default::default(),
                buffers: &[Some(vertex_layout)],
            },
            primitive,
            depth_stencil: Some(depth_state(wgpu::DepthBiasState {
                constant: 2,
                slope_scale: 2.0,
                clamp: 0.0,
            })),
            multisample: wgpu::MultisampleState::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        });
        let resolve_pipeline = (!direct).then(|| {
            let resolve_module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("handme resolve"),
                source: wgpu::ShaderSource::Wgsl(include_str!("resolve.wgsl").into()),
            });
            dev.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("resolve"),
                layout: Some(&resolve_layout),
                vertex: wgpu::VertexState {
                    module: &resolve_module,
                    entry_point: Some("vs_fullscreen"),
                    compilation_options: Default::default(),
                    buffers: &[],
                },
                primitive: wgpu::PrimitiveState::default(),
                depth_stencil: None,
                multisample: wgpu::MultisampleState::default(),
                fragment: Some(wgpu::FragmentState {
                    module: &resolve_module,
                    entry_point: Some("fs_resolve"),
                    compilation_options: Default::default(),
                    targets: &[Some(ID_FORMAT.into()), Some(LINEAR_DEPTH_FORMAT.into())],
                }),
                multiview_mask: None,
                cache: None,
            })
        });

        let resolve_ubo = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("resolve"),
            contents: bytemuck::cast_slice(&[
                config.near_m as f32,
                config.far_m as f32,
                0.0f32,
                0.0f32,
            ]),
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let albedo_sampler = dev.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("albedo"),
            address_mode_u: wgpu::AddressMode::Repeat,
            address_mode_v: wgpu::AddressMode::Repeat,
            address_mode_w: wgpu::AddressMode::Repeat,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            mipmap_filter: wgpu::MipmapFilterMode::Linear,
            ..Default::default()
        });
        let white = dev.create_texture_with_data(
            &gpu.queue,
            &wgpu::TextureDescriptor {
                label: Some("white"),
                size: wgpu::Extent3d {
                    width: 1,
                    height: 1,
                    depth_or_array_layers: 1,
                },
                mip_level_count: 1,
                sample_count: 1,
                dimension: wgpu::TextureDimension::D2,
                format: COLOUR_FORMAT,
                usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
                view_formats: &[],
            },
            wgpu::util::TextureDataOrder::LayerMajor,
            &[255, 255, 255, 255],
        );
        let white_view = white.create_view(&Default::default());
        let shadow_tex = dev.create_texture(&wgpu::TextureDescriptor {
            label: Some("shadow atlas"),
            size: wgpu::Extent3d {
                width: config.shadow_map_px,
                height: config.shadow_map_px,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: DEPTH_FORMAT,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
            view_formats: &[],
        });
        let shadow_view = shadow_tex.create_view(&Default::default());
        let shadow_sampler = dev.create_sampler(&wgpu::SamplerDescriptor {
            label: Some("shadow"),
            address_mode_u: wgpu::AddressMode::ClampToEdge,
            address_mode_v: wgpu::AddressMode::ClampToEdge,
            mag_filter: wgpu::FilterMode::Linear,
            min_filter: wgpu::FilterMode::Linear,
            compare: Some(wgpu::CompareFunction::LessEqual),
            ..Default::default()
        });
        let shadow_bg = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("shadow"),
            layout: &shadow_bgl,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&shadow_view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&shadow_sampler),
                },
            ],
        });
        let (frame_ubo, frame_bg) = Self::make_ubo(
            dev,
            &frame_bgl,
            64 * uniform_stride,
            std::mem::size_of::<FrameUniform>() as u64,
        );
        let (draw_ubo, draw_bg) = Self::make_ubo(
            dev,
            &draw_bgl,
            256 * uniform_stride,
            std::mem::size_of::<DrawUniform>() as u64,
        );
        gpu.check("building the render pipelines")?;
        Ok(Self {
            gpu,
            config,
            main_pipeline,
            untextured_pipeline,
            id_pipeline,
            shadow_pipeline,
            resolve_pipeline,
            frame_bgl,
            draw_bgl,
            material_bgl,
            resolve_bgl,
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
            targets: HashMap::new(),
            solo_rb: None,
            last_timings: RenderTimings::default(),
        })
    }

    fn make_ubo(
        dev: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        size: u64,
        binding_size: u64,
    ) -> (wgpu::Buffer, wgpu::BindGroup) {
        let buffer = dev.create_buffer(&wgpu::BufferDescriptor {
            label: Some("uniforms"),
            size,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let bg = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("uniforms"),
            layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                    buffer: &buffer,
                    offset: 0,
                    size: wgpu::BufferSize::new(binding_size),
                }),
            }],
        });
        (buffer, bg)
    }

    /// The adapter in use (print it with [`super::adapter_summary`]).
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.gpu.info
    }

    /// The settings this renderer was made with.
    pub fn config(&self) -> &RenderConfig {
        &self.config
    }

    /// Axis-aligned bounds of an uploaded mesh in its own frame, metres.
    pub fn mesh_aabb_m(&self, mesh: MeshId) -> Option<([f32; 3], [f32; 3])> {
        self.meshes.get(mesh.0 as usize).map(|m| m.aabb_m)
    }

    /// Triangles of an uploaded mesh as the camera passes draw it (after the level of detail,
    /// [`RenderConfig::lod_error_m`]).
    pub fn mesh_triangles(&self, mesh: MeshId) -> Option<u64> {
        self.meshes
            .get(mesh.0 as usize)
            .map(|m| u64::from(m.index_count / 3))
    }

    /// Triangles of an uploaded mesh as uploaded, and as the shadow pass draws it.
    pub fn mesh_source_and_shadow_triangles(&self, mesh: MeshId) -> Option<(u64, u64)> {
        self.meshes.get(mesh.0 as usize).map(|m| {
            (
                u64::from(m.source_triangles),
                u64::from(m.shadow_indices.len() as u32 / 3),
            )
        })
    }

    /// Meshes uploaded so far (the id the next upload gets).
    pub fn mesh_count(&self) -> usize {
        self.meshes.len()
    }

    /// Frees every mesh uploaded after the first `count` (their [`MeshId`]s become invalid;
    /// drawing one is an error) and the cached textures no remaining mesh owner holds. A
    /// long run that uploads each episode's objects calls this between episodes.
    pub fn truncate_meshes(&mut self, count: usize) {
        self.meshes.truncate(count);
        // The cache holds one reference; a texture also held by a caller's mesh stays.
        self.textures.retain(|(t, _)| Arc::strong_count(t) > 1);
    }

    /// Uploads a mesh (vertices, indices, material, texture) once; draw it with
    /// [`DrawItem`]s that name the returned id. UVs follow OBJ (v = 0 at the image bottom)
    /// and are flipped on upload; a texture on a mesh without UVs is ignored. Missing
    /// normals are computed from the triangles.
    pub fn upload_mesh(&mut self, mesh: &Mesh) -> Result<MeshId, RenderError> {
        let name = mesh.material.name.clone();
        let bad = |reason: String| RenderError::InvalidMesh {
            name: name.clone(),
            reason,
        };
        let n = mesh.positions_m.len();
        if mesh.indices.is_empty() || n == 0 {
            return Err(bad(format!(
                "has {} positions and {} indices; expected at least one triangle",
                n,
                mesh.indices.len()
            )));
        }
        if !mesh.indices.len().is_multiple_of(3) {
            return Err(bad(format!(
                "index count {} is not a multiple of 3",
                mesh.indices.len()
            )));
        }
        if let Some(&i) = mesh.indices.iter().find(|&&i| i as usize >= n) {
            return Err(bad(format!(
                "index {i} is out of range (the mesh has {n} positions)"
            )));
        }
        if let Some(p) = mesh
            .positions_m
            .iter()
            .find(|p| p.iter().any(|c| !c.is_finite()))
        {
            return Err(bad(format!("position {p:?} is not finite")));
        }
        if !mesh.uvs.is_empty() && mesh.uvs.len() != n {
            return Err(bad(format!(
                "has {} uvs for {} positions; expected one per position or none",
                mesh.uvs.len(),
                n
            )));
        }
        let computed;
        let normals = if mesh.normals.len() == n {
            &mesh.normals
        } else {
            let mut m = mesh.clone();
            m.compute_vertex_normals();
            computed = m.normals;
            &computed
        };
        let vertices: Vec<Vertex> = (0..n)
            .map(|i| Vertex {
                pos: mesh.positions_m[i],
                normal: normals[i],
                uv: mesh
                    .uvs
                    .get(i)
                    .map(|uv| [uv[0], 1.0 - uv[1]])
                    .unwrap_or([0.0, 0.0]),
            })
            .collect();
        let (camera_indices, shadow_indices) = self.lod_indices(mesh);
        let texture_view = match (&mesh.material.texture, mesh.uvs.is_empty()) {
            (Some(tex), false) => Some(self.texture_view(tex).map_err(bad)?),
            _ => None,
        };
        let dev = &self.gpu.device;
        let vertex = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("vertices"),
            contents: bytemuck::cast_slice(&vertices),
            usage: wgpu::BufferUsages::VERTEX,
        });
        let index_count = camera_indices.len() as u32;
        // The shadow list after the camera list, or the camera list itself when they agree
        // (exact meshes, or one bound for both).
        let same =
            Arc::ptr_eq(&camera_indices, &shadow_indices) || camera_indices == shadow_indices;
        let (shadow_range, all_indices) = if same {
            (0..index_count, Cow::Borrowed(&camera_indices[..]))
        } else {
            (
                index_count..index_count + shadow_indices.len() as u32,
                Cow::Owned([&camera_indices[..], &shadow_indices[..]].concat()),
            )
        };
        let index = dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("indices"),
            contents: bytemuck::cast_slice(&all_indices),
            usage: wgpu::BufferUsages::INDEX,
        });
        let view = texture_view.as_ref().unwrap_or(&self.white_view);
        let material = dev.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("material"),
            layout: &self.material_bgl,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(view),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::Sampler(&self.albedo_sampler),
                },
            ],
        });
        let aabb_m = mesh.aabb_m().unwrap_or(([0.0; 3], [0.0; 3]));
        self.meshes.push(GpuMesh {
            vertex,
            index,
            index_count,
            shadow_indices: shadow_range,
            source_triangles: (mesh.indices.len() / 3) as u32,
            material,
            textured: texture_view.is_some(),
            base_colour: mesh.material.base_color_linear,
            aabb_m,
        });
        if let Err(e) = self.gpu.check(&format!("uploading mesh {name:?}")) {
            self.meshes.pop();
            return Err(e);
        }
        Ok(MeshId(self.meshes.len() as u32 - 1))
    }

    /// The camera and shadow index lists of `mesh` at the configured levels of detail, from
    /// the cache when the same mesh was simplified before.
    fn lod_indices(&mut self, mesh: &Mesh) -> LodIndices {
        let (camera_m, shadow_m) = (self.config.lod_error_m, self.config.shadow_lod_error_m);
        if camera_m <= 0.0 && shadow_m <= 0.0 {
            let all: Arc<[u32]> = mesh.indices.clone().into();
            return (all.clone(), all);
        }
        let key = lod_key(mesh, camera_m, shadow_m);
        if let Some(hit) = self.lod_cache.get(&key) {
            return hit.clone();
        }
        let lists: LodIndices = (
            level_of_detail(&mesh.positions_m, &mesh.indices, camera_m).into(),
            level_of_detail(&mesh.positions_m, &mesh.indices, shadow_m).into(),
        );
        // A bound on memory for long runs over many distinct meshes.
        if self.lod_cache.len() >= LOD_CACHE_MESHES {
            self.lod_cache.clear();
        }
        self.lod_cache.insert(key, lists.clone());
        lists
    }

    /// The GPU view of a texture, uploaded once per `Arc` (shared textures are shared).
    fn texture_view(&mut self, tex: &Arc<Texture>) -> Result<wgpu::TextureView, String> {
        if let Some((_, v)) = self.textures.iter().find(|(t, _)| Arc::ptr_eq(t, tex)) {
            return Ok(v.clone());
        }
        let expected = tex.width as usize * tex.height as usize * 4;
        if tex.width == 0 || tex.height == 0 || tex.rgba8.len() != expected {
            return Err(format!(
                "texture {} is {}x{} with {} bytes; expected {} bytes (RGBA8) and a size of at least 1x1",
                tex.source.display(),
                tex.width,
                tex.height,
                tex.rgba8.len(),
                expected
            ));
        }
        let max = self.gpu.device.limits().max_texture_dimension_2d;
        if tex.width > max || tex.height > max {
            return Err(format!(
                "texture {} is {}x{}; this adapter allows at most {max} per side",
                tex.source.display(),
                tex.width,
                tex.height
            ));
        }
        let mips = if self.config.mipmaps {
            mip_chain(tex.width, tex.height, &tex.rgba8)
        } else {
            Vec::new()
        };
        let texture = self.gpu.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("albedo"),
            size: wgpu::Extent3d {
                width: tex.width,
                height: tex.height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1 + mips.len() as u32,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: COLOUR_FORMAT,
            usage: wgpu::TextureUsages::TEXTURE_BINDING | wgpu::TextureUsages::COPY_DST,
            view_formats: &[],
        });
        let levels = std::iter::once((tex.width, tex.height, tex.rgba8.as_slice()))
            .chain(mips.iter().map(|(w, h, d)| (*w, *h, d.as_slice())));
        for (level, (w, h, data)) in levels.enumerate() {
            self.gpu.queue.write_texture(
                wgpu::TexelCopyTextureInfo {
                    texture: &texture,
                    mip_level: level as u32,
                    origin: wgpu::Origin3d::ZERO,
                    aspect: wgpu::TextureAspect::All,
                },
                data,
                wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(4 * w),
                    rows_per_image: Some(h),
                },
                wgpu::Extent3d {
                    width: w,
                    height: h,
                    depth_or_array_layers: 1,
                },
            );
        }
        let view = texture.create_view(&Default::default());
        self.textures.push((tex.clone(), view.clone()));
        Ok(view)
    }

    pub(crate) fn check_items(&self, items: &[DrawItem]) -> Result<(), RenderError> {
        for (index, it) in items.iter().enumerate() {
            if it.mesh.0 as usize >= self.meshes.len() {
                return Err(RenderError::UnknownMesh {
                    index,
                    mesh: it.mesh.0,
                    count: self.meshes.len(),
                });
            }
            if it.instance_id >= MAX_INSTANCE_ID {
                return Err(RenderError::InvalidInput {
                    field: format!("items[{index}].instance_id"),
                    value: it.instance_id.to_string(),
                    expected: format!("below {MAX_INSTANCE_ID}"),
                });
            }
            if !(it.scale.is_finite() && it.scale > 0.0) {
                return Err(RenderError::InvalidInput {
                    field: format!("items[{index}].scale"),
                    value: it.scale.to_string(),
                    expected: "finite and positive".into(),
                });
            }
        }
        Ok(())
    }

    pub(crate) fn ensure_targets(&mut self, width: u32, height: u32) -> Result<(), RenderError> {
        let max = self.gpu.device.limits().max_texture_dimension_2d;
        if width == 0 || height == 0 || width > max || height > max {
            return Err(RenderError::InvalidInput {
                field: "image size".into(),
                value: format!("{width}x{height}"),
                expected: format!("1..={max} per side on this adapter"),
            });
        }
        if self.targets.contains_key(&(width, height)) {
            return Ok(());
        }
        if self.targets.len() >= 4 {
            self.targets.clear();
        }
        let dev = &self.gpu.device;
        let size = wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        };
        let tex = |label, format, samples, usage| {
            dev.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size,
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats: &[],
            })
        };
        use wgpu::TextureUsages as U;
        let samples = self.config.msaa_samples;
        // With one sample the main pass draws straight into the copied colour texture.
        let colour_ms =
            (samples > 1).then(|| tex("colour ms", COLOUR_FORMAT, samples, U::RENDER_ATTACHMENT));
        let colour = tex(
            "colour",
            COLOUR_FORMAT,
            1,
            U::RENDER_ATTACHMENT | U::COPY_SRC,
        );
        let id_ms = (samples > 1).then(|| {
            tex(
                "id ms",
                ID_MS_FORMAT,
                samples,
                U::RENDER_ATTACHMENT | U::TEXTURE_BINDING,
            )
        });
        let depth_ms = tex(
            "depth ms",
            DEPTH_FORMAT,
            samples,
            U::RENDER_ATTACHMENT | U::TEXTURE_BINDING,
        );
        let id = tex("id", ID_FORMAT, 1, U::RENDER_ATTACHMENT | U::COPY_SRC);
        let depth = tex(
            "depth m",
            LINEAR_DEPTH_FORMAT,
            1,
            U::RENDER_ATTACHMENT | U::COPY_SRC,
        );
        let id_ms_view = id_ms.map(|t| t.create_view(&Default::default()));
        let depth_ms_view = depth_ms.create_view(&Default::default());
        let resolve_bg = id_ms_view.as_ref().map(|id_ms_view| {
            dev.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("resolve"),
                layout: &self.resolve_bgl,
                entries: &[
                    wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::TextureView(id_ms_view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 1,
                        resource: wgpu::BindingResource::TextureView(&depth_ms_view),
                    },
                    wgpu::BindGroupEntry {
                        binding: 2,
                        resource: self.resolve_ubo.as_entire_binding(),
                    },
                ],
            })
        });
        let layout = ReadbackLayout {
            width,
            height,
            bytes_per_pixel: 4,
        };
        let rb = |label| {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: layout.buffer_size(),
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            })
        };
        let t = Targets {
            width,
            height,
            colour_ms: colour_ms.map(|c| c.create_view(&Default::default())),
            colour_view: colour.create_view(&Default::default()),
            colour,
            id_ms: id_ms_view,
            depth_ms: depth_ms_view,
            id_view: id.create_view(&Default::default()),
            id,
            depth_view: depth.create_view(&Default::default()),
            depth,
            resolve_bg,
            colour_rb: rb("colour readback"),
            id_rb: rb("id readback"),
            depth_rb: rb("depth readback"),
        };
        self.gpu
            .check(&format!("creating the {width}x{height} render targets"))?;
        self.targets.insert((width, height), t);
        Ok(())
    }

    /// Frame uniform of one view: camera, lights, and the shadow projection fitted to the
    /// view's items (the floor excluded from the fit).
    fn frame_uniform(&self, view: &View<'_>) -> FrameUniform {
        let cam = view.camera;
        let clip = cam.clip_from_world(self.config.near_m, self.config.far_m);
        let eye = cam.world_from_camera.translation.vector;
        let axis = cam.world_from_camera.rotation * Vector3::z();
        let axis = [axis.x, axis.y, axis.z];
        let l = view.lighting;
        let dir = l
            .to_key_light_world
            .try_normalize(1e-12)
            .unwrap_or_else(Vector3::z);
        // Bounds of what casts shadows.
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for it in view.items.iter().filter(|it| it.instance_id != ID_FLOOR) {
            let (a, b) = self.meshes[it.mesh.0 as usize].aabb_m;
            for k in 0..8 {
                let c = Point3::new(
                    f64::from(if k & 1 == 0 { a[0] } else { b[0] }),
                    f64::from(if k & 2 == 0 { a[1] } else { b[1] }),
                    f64::from(if k & 4 == 0 { a[2] } else { b[2] }),
                ) * it.scale;
                let w = it.world_from_mesh * c;
                lo = lo.inf(&w.coords);
                hi = hi.sup(&w.coords);
            }
        }
        let has_bounds = lo.x.is_finite();
        let shadows_on = l.shadows && has_bounds;
        let (light_clip, texel_world) = if has_bounds {
            let centre = (lo + hi) * 0.5;
            let r = ((hi - lo).norm() * 0.5).max(1e-3);
            let helper = if dir.z.abs() < 0.9 {
                Vector3::z()
            } else {
                Vector3::x()
            };
            let x = helper.cross(&dir).normalize();
            let y = dir.cross(&x);
            let mut m = Matrix4::zeros();
            for c in 0..3 {
                m[(0, c)] = x[c] / r;
                m[(1, c)] = y[c] / r;
                m[(2, c)] = -dir[c] / (4.0 * r);
            }
            m[(0, 3)] = -x.dot(&centre) / r;
            m[(1, 3)] = -y.dot(&centre) / r;
            m[(2, 3)] = (dir.dot(&centre) + 2.0 * r) / (4.0 * r);
            m[(3, 3)] = 1.0;
            let tile = f64::from(view.shadow_tile[2].min(view.shadow_tile[3]).max(1));
            (m, 2.0 * r / tile)
        } else {
            (Matrix4::identity(), 0.0)
        };
        let atlas = f64::from(self.config.shadow_map_px);
        let st = view.shadow_tile.map(|v| (f64::from(v) / atlas) as f32);
        let kc = l.key_color_linear;
        FrameUniform {
            clip_from_world: mat4(&clip),
            light_clip_from_world: mat4(&light_clip),
            camera_pos: [eye.x as f32, eye.y as f32, eye.z as f32, 1.0],
            to_light: [dir.x as f32, dir.y as f32, dir.z as f32, 0.0],
            key_colour: rgb4(kc, 1.0),
            sky: rgb4(l.sky_color_linear, 1.0),
            ground: rgb4(l.ground_color_linear, 1.0),
            shadow_rect: st,
            material: [l.specular_strength, l.shininess.max(1.0), 0.0, 0.0],
            shadow: [
                (1.0 / atlas) as f32,
                (1.5 * texel_world) as f32,
                if shadows_on { 1.0 } else { 0.0 },
                0.0,
            ],
            camera_axis: rgb4(axis.map(|c| c as f32), 0.0),
        }
    }

    /// Writes the uniforms of all views and their draws; grows the buffers as needed.
    pub(crate) fn prepare(&mut self, views: &[View<'_>]) -> Vec<ViewPlan> {
        let stride = self.uniform_stride;
        let n_frames = views.len() as u64;
        let n_draws: u64 = views.iter().map(|v| v.items.len() as u64).sum();
        if n_frames > self.frame_capacity {
            let cap = n_frames.next_power_of_two();
            (self.frame_ubo, self.frame_bg) = Self::make_ubo(
                &self.gpu.device,
                &self.frame_bgl,
                cap * stride,
                std::mem::size_of::<FrameUniform>() as u64,
            );
            self.frame_capacity = cap;
        }
        if n_draws > self.draw_capacity {
            let cap = n_draws.next_power_of_two();
            (self.draw_ubo, self.draw_bg) = Self::make_ubo(
                &self.gpu.device,
                &self.draw_bgl,
                cap * stride,
                std::mem::size_of::<DrawUniform>() as u64,
            );
            self.draw_capacity = cap;
        }
        let mut frame_bytes = vec![0u8; (n_frames * stride) as usize];
        let mut draw_bytes = vec![0u8; (n_draws.max(1) * stride) as usize];
        let mut plans = Vec::with_capacity(views.len());
        let mut d = 0u64;
        for (k, v) in views.iter().enumerate() {
            let fu = self.frame_uniform(v);
            let off = k as u64 * stride;
            frame_bytes[off as usize..off as usize + std::mem::size_of::<FrameUniform>()]
                .copy_from_slice(bytemuck::bytes_of(&fu));
            let mut draws = Vec::with_capacity(v.items.len());
            for (i, it) in v.items.iter().enumerate() {
                let mesh = &self.meshes[it.mesh.0 as usize];
                let m = it.world_from_mesh.to_homogeneous() * Matrix4::new_scaling(it.scale);
                let du = DrawUniform {
                    world_from_mesh: mat4(&m),
                    base_colour: it.color_override_linear.unwrap_or(mesh.base_colour),
                    ids: [it.instance_id, 0, 0, 0],
                };
                let off = d * stride;
                draw_bytes[off as usize..off as usize + std::mem::size_of::<DrawUniform>()]
                    .copy_from_slice(bytemuck::bytes_of(&du));
                draws.push((off as u32, it.mesh.0 as usize, i));
                d += 1;
            }
            // Front to back (the floor last) so that early depth tests skip hidden fragments.
            let eye = Point3::from(v.camera.world_from_camera.translation.vector);
            let key = |i: usize| {
                let it = &v.items[i];
                let (a, b) = self.meshes[it.mesh.0 as usize].aabb_m;
                let c = Point3::new(
                    f64::from(a[0] + b[0]) * 0.5,
                    f64::from(a[1] + b[1]) * 0.5,
                    f64::from(a[2] + b[2]) * 0.5,
                ) * it.scale;
                (
                    it.instance_id == ID_FLOOR,
                    (it.world_from_mesh * c - eye).norm(),
                )
            };
            draws.sort_by(|x, y| {
                let (kx, ky) = (key(x.2), key(y.2));
                kx.0.cmp(&ky.0).then(kx.1.total_cmp(&ky.1))
            });
            plans.push(ViewPlan {
                frame_offset: off as u32,
                draws,
            });
        }
        self.gpu
            .queue
            .write_buffer(&self.frame_ubo, 0, &frame_bytes);
        self.gpu.queue.write_buffer(&self.draw_ubo, 0, &draw_bytes);
        plans
    }

    fn draw_list(
        &self,
        pass: &mut wgpu::RenderPass<'_>,
        plan: &ViewPlan,
        kind: DrawPass,
        filter_id: Option<(u32, &[DrawItem])>,
        exclude: bool,
    ) {
        pass.set_bind_group(0, &self.frame_bg, &[plan.frame_offset]);
        // With materials, the main pipeline follows the mesh's texture (set when it changes).
        let mut textured = None;
        for &(off, mesh, item) in &plan.draws {
            // Draw only `id` (exclude = false) or everything but `id` (exclude = true).
            if let Some((id, items)) = filter_id
                && (items[item].instance_id == id) == exclude
            {
                continue;
            }
            let m = &self.meshes[mesh];
            pass.set_bind_group(1, &self.draw_bg, &[off]);
            if kind == DrawPass::Shaded {
                if textured != Some(m.textured) {
                    pass.set_pipeline(if m.textured {
                        &self.main_pipeline
                    } else {
                        &self.untextured_pipeline
                    });
                    textured = Some(m.textured);
                }
                pass.set_bind_group(2, &m.material, &[]);
            }
            pass.set_vertex_buffer(0, m.vertex.slice(..));
            pass.set_index_buffer(m.index.slice(..), wgpu::IndexFormat::Uint32);
            let range = match kind {
                DrawPass::Shadow => m.shadow_indices.clone(),
                DrawPass::Shaded | DrawPass::Ids => 0..m.index_count,
            };
            pass.draw_indexed(range, 0, 0..1);
        }
    }

    pub(crate) fn encode_shadow(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        views: &[View<'_>],
        plans: &[ViewPlan],
    ) {
        if !views
            .iter()
            .any(|v| v.lighting.shadows && !v.items.is_empty())
        {
            return;
        }
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("shadow"),
            color_attachments: &[],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.shadow_view,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            ..Default::default()
        });
        pass.set_pipeline(&self.shadow_pipeline);
        for (v, plan) in views.iter().zip(plans) {
            if !v.lighting.shadows {
                continue;
            }
            let [x, y, w, h] = v.shadow_tile;
            pass.set_viewport(x as f32, y as f32, w as f32, h as f32, 0.0, 1.0);
            pass.set_scissor_rect(x, y, w, h);
            // The floor receives shadows but casts none worth its fill cost.
            self.draw_list(
                &mut pass,
                plan,
                DrawPass::Shadow,
                Some((ID_FLOOR, v.items)),
                true,
            );
        }
    }

    pub(crate) fn encode_main(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        t: &Targets,
        views: &[View<'_>],
        plans: &[ViewPlan],
    ) {
        let bg = self.config.background_linear;
        let mut attachments = vec![
            Some(wgpu::RenderPassColorAttachment {
                view: t.colour_ms.as_ref().unwrap_or(&t.colour_view),
                depth_slice: None,
                resolve_target: t.colour_ms.as_ref().map(|_| &t.colour_view),
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color {
                        r: f64::from(bg[0]),
                        g: f64::from(bg[1]),
                        b: f64::from(bg[2]),
                        a: 1.0,
                    }),
                    store: if t.colour_ms.is_some() {
                        wgpu::StoreOp::Discard
                    } else {
                        wgpu::StoreOp::Store
                    },
                },
            }),
            cleared(t.id_ms.as_ref().unwrap_or(&t.id_view)),
            // One sample: metric depth straight from the main pass (4x resolves it instead).
            cleared(&t.depth_view),
        ];
        if t.id_ms.is_some() {
            attachments.pop();
        }
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("main"),
            color_attachments: &attachments,
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &t.depth_ms,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    // The multisampled depth feeds the resolve; one sample's is not read.
                    store: if t.id_ms.is_some() {
                        wgpu::StoreOp::Store
                    } else {
                        wgpu::StoreOp::Discard
                    },
                }),
                stencil_ops: None,
            }),
            ..Default::default()
        });
        pass.set_pipeline(&self.main_pipeline);
        pass.set_bind_group(3, &self.shadow_bg, &[]);
        for (v, plan) in views.iter().zip(plans) {
            let [x, y, w, h] = v.viewport;
            pass.set_viewport(x as f32, y as f32, w as f32, h as f32, 0.0, 1.0);
            pass.set_scissor_rect(x, y, w, h);
            self.draw_list(&mut pass, plan, DrawPass::Shaded, None, false);
        }
    }

    /// An id-only pass that draws only the items with `id` (for unoccluded pixel counts).
    fn encode_id_only(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        t: &Targets,
        view: &View<'_>,
        plan: &ViewPlan,
        id: u32,
        scissor: [u32; 4],
    ) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("id only"),
            color_attachments: &[cleared(t.id_ms.as_ref().unwrap_or(&t.id_view))],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &t.depth_ms,
                depth_ops: Some(wgpu::Operations {
                    load: wgpu::LoadOp::Clear(1.0),
                    store: wgpu::StoreOp::Store,
                }),
                stencil_ops: None,
            }),
            ..Default::default()
        });
        pass.set_pipeline(&self.id_pipeline);
        let [x, y, w, h] = view.viewport;
        pass.set_viewport(x as f32, y as f32, w as f32, h as f32, 0.0, 1.0);
        pass.set_scissor_rect(scissor[0], scissor[1], scissor[2], scissor[3]);
        self.draw_list(
            &mut pass,
            plan,
            DrawPass::Ids,
            Some((id, view.items)),
            false,
        );
    }

    /// Resolves the multisampled ids and depth of the whole target, or only inside `scissor`
    /// (`x, y, w, h`; the rest is cleared to 0). Nothing to do with one sample, whose passes
    /// write the final ids and depth.
    pub(crate) fn encode_resolve(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        t: &Targets,
        scissor: Option<[u32; 4]>,
    ) {
        let (Some(pipeline), Some(bg)) = (&self.resolve_pipeline, &t.resolve_bg) else {
            return;
        };
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("resolve ids and depth"),
            color_attachments: &[cleared(&t.id_view), cleared(&t.depth_view)],
            ..Default::default()
        });
        pass.set_pipeline(pipeline);
        pass.set_bind_group(0, bg, &[]);
        if let Some([x, y, w, h]) = scissor {
            pass.set_scissor_rect(x, y, w, h);
        }
        pass.draw(0..3, 0..1);
    }

    fn copy(
        encoder: &mut wgpu::CommandEncoder,
        texture: &wgpu::Texture,
        buffer: &wgpu::Buffer,
        layout: &ReadbackLayout,
        offset: u64,
    ) {
        encoder.copy_texture_to_buffer(
            wgpu::TexelCopyTextureInfo {
                texture,
                mip_level: 0,
                origin: wgpu::Origin3d::ZERO,
                aspect: wgpu::TextureAspect::All,
            },
            wgpu::TexelCopyBufferInfo {
                buffer,
                layout: layout.buffer_layout(offset),
            },
            wgpu::Extent3d {
                width: layout.width,
                height: layout.height,
                depth_or_array_layers: 1,
            },
        );
    }

    /// Submits the encoder and maps the first `len` bytes of each buffer for reading (one
    /// wait for the GPU); the caller reads them with `get_mapped_range(..len)` and unmaps.
    fn submit_and_map(
        &self,
        encoder: wgpu::CommandEncoder,
        buffers: &[(&wgpu::Buffer, u64)],
    ) -> Result<(), RenderError> {
        let index = self.gpu.queue.submit([encoder.finish()]);
        // Encoding and submission errors are reported by now; nothing is mapped yet.
        self.gpu.check("rendering")?;
        let (tx, rx) = mpsc::channel();
        for (k, &(b, len)) in buffers.iter().enumerate() {
            let tx = tx.clone();
            b.map_async(wgpu::MapMode::Read, ..len, move |r| {
                let _ = tx.send((k, r));
            });
        }
        let timeout = Duration::from_secs_f64(self.config.poll_timeout_s.max(0.001));
        self.gpu
            .device
            .poll(wgpu::PollType::Wait {
                submission_index: Some(index),
                timeout: Some(timeout),
            })
            .map_err(|e| RenderError::Readback {
                message: format!("waiting for the GPU (timeout {timeout:?}): {e}"),
            })?;
        for _ in buffers {
            match rx.recv_timeout(timeout) {
                Ok((_, Ok(()))) => {}
                Ok((k, Err(e))) => {
                    return Err(RenderError::Readback {
                        message: format!("mapping readback buffer {k}: {e}"),
                    });
                }
                Err(e) => {
                    return Err(RenderError::Readback {
                        message: format!("no mapping callback within {timeout:?}: {e}"),
                    });
                }
            }
        }
        Ok(())
    }

    /// Runs `read` on the first `len` mapped bytes of `buffer`, then unmaps it (also when the
    /// range cannot be read).
    fn read_mapped<T>(
        buffer: &wgpu::Buffer,
        len: u64,
        read: impl FnOnce(&[u8]) -> T,
    ) -> Result<T, RenderError> {
        let out = match buffer.get_mapped_range(..len) {
            Ok(view) => Ok(read(&view)),
            Err(e) => Err(RenderError::Readback {
                message: format!("reading mapped buffer: {e}"),
            }),
        };
        buffer.unmap();
        out
    }

    /// Layout of a `w x h` rectangle of a 4-byte-per-pixel texture in a readback buffer.
    fn rect_layout(width: u32, height: u32) -> ReadbackLayout {
        ReadbackLayout {
            width,
            height,
            bytes_per_pixel: 4,
        }
    }

    /// Renders views into the target of the given size and reads back colour (RGB), ids and
    /// metric depth of the whole target, unpadded.
    pub(crate) fn render_views(
        &mut self,
        width: u32,
        height: u32,
        views: &[View<'_>],
    ) -> Result<Frame, RenderError> {
        for v in views {
            self.check_items(v.items)?;
        }
        let t0 = Instant::now();
        self.ensure_targets(width, height)?;
        let plans = self.prepare(views);
        let t = &self.targets[&(width, height)];
        let mut encoder = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("frame"),
            });
        self.encode_shadow(&mut encoder, views, &plans);
        self.encode_main(&mut encoder, t, views, &plans);
        self.encode_resolve(&mut encoder, t, None);
        let layout = t.layout();
        Self::copy(&mut encoder, &t.colour, &t.colour_rb, &layout, 0);
        Self::copy(&mut encoder, &t.id, &t.id_rb, &layout, 0);
        Self::copy(&mut encoder, &t.depth, &t.depth_rb, &layout, 0);
        let t1 = Instant::now();
        let len = layout.buffer_size();
        self.submit_and_map(
            encoder,
            &[(&t.colour_rb, len), (&t.id_rb, len), (&t.depth_rb, len)],
        )?;
        let t2 = Instant::now();
        // Straight from the mapped rows (no copy of the padded buffers); the RGBA to RGB
        // conversion goes through an optimised dependency (this crate may be built without
        // optimisation in tests).
        let rgba = Self::read_mapped(&t.colour_rb, len, |b| layout.unpad(b))?;
        let rgba = image::RgbaImage::from_raw(width, height, rgba).ok_or_else(|| {
            RenderError::Readback {
                message: format!("colour readback does not match {width}x{height}"),
            }
        })?;
        let rgb = image::DynamicImage::ImageRgba8(rgba).to_rgb8().into_raw();
        let ids: Vec<u32> = Self::read_mapped(&t.id_rb, len, |b| layout.unpad_words(b))?;
        let depth_m: Vec<f32> = Self::read_mapped(&t.depth_rb, len, |b| layout.unpad_words(b))?;
        let frame = Frame::from_parts(width, height, rgb, depth_m, ids);
        self.last_timings = RenderTimings {
            encode_s: (t1 - t0).as_secs_f64(),
            gpu_and_map_s: (t2 - t1).as_secs_f64(),
            unpack_s: t2.elapsed().as_secs_f64(),
        };
        frame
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
        let view = View {
            camera,
            items: &scene.items,
            lighting: &scene.lighting,
            viewport: [0, 0, w, h],
            shadow_tile: [0, 0, s, s],
        };
        self.render_views(w, h, &[view])
    }

    /// Pixel counts each object would have if nothing occluded it: one id-only pass per
    /// object id (`>= FIRST_OBJECT_ID`) present in `scene.items`, drawing only that object's
    /// items, all in one submission, resolved like [`Frame::ids`]. Pixels outside
    /// the image are not counted, so leaving the frame is not occlusion.
    pub fn unoccluded_pixel_counts(
        &mut self,
        scene: &RenderScene,
        camera: &Camera,
    ) -> Result<BTreeMap<u32, u64>, RenderError> {
        camera.intrinsics.validate()?;
        self.check_items(&scene.items)?;
        let mut ids: Vec<u32> = scene
            .items
            .iter()
            .map(|it| it.instance_id)
            .filter(|&id| id >= FIRST_OBJECT_ID)
            .collect();
        ids.sort_unstable();
        ids.dedup();
        if ids.is_empty() {
            return Ok(BTreeMap::new());
        }
        let (w, h) = (camera.intrinsics.width_px, camera.intrinsics.height_px);
        self.ensure_targets(w, h)?;
        let s = self.config.shadow_map_px;
        let view = View {
            camera,
            items: &scene.items,
            lighting: &scene.lighting,
            viewport: [0, 0, w, h],
            shadow_tile: [0, 0, s, s],
        };
        let plans = self.prepare(std::slice::from_ref(&view));
        // Only each object's projected bounds are drawn, resolved, copied and counted; the
        // rectangles are packed into one readback buffer kept across calls.
        let rects: Vec<Option<[u32; 4]>> = ids
            .iter()
            .map(|&id| self.screen_rect(camera, &scene.items, id))
            .collect();
        let mut offsets = Vec::with_capacity(ids.len());
        let mut size = 0u64;
        for rect in &rects {
            offsets.push(size);
            if let Some([_, _, rw, rh]) = *rect {
                size += Self::rect_layout(rw, rh).buffer_size();
            }
        }
        if size == 0 {
            return Ok(ids.into_iter().map(|id| (id, 0)).collect());
        }
        if self.solo_rb.as_ref().is_none_or(|b| b.size() < size) {
            self.solo_rb = Some(self.gpu.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("solo ids"),
                size: size.next_power_of_two(),
                usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::MAP_READ,
                mapped_at_creation: false,
            }));
        }
        let t = &self.targets[&(w, h)];
        let Some(buffer) = self.solo_rb.as_ref() else {
            return Err(RenderError::Readback {
                message: "the solo-id readback buffer is missing".into(),
            });
        };
        let mut encoder = self
            .gpu
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("unoccluded"),
            });
        for ((&id, rect), &offset) in ids.iter().zip(&rects).zip(&offsets) {
            let Some(rect) = *rect else { continue };
            self.encode_id_only(&mut encoder, t, &view, &plans[0], id, rect);
            self.encode_resolve(&mut encoder, t, Some(rect));
            let [x, y, rw, rh] = rect;
            encoder.copy_texture_to_buffer(
                wgpu::TexelCopyTextureInfo {
                    texture: &t.id,
                    mip_level: 0,
                    origin: wgpu::Origin3d { x, y, z: 0 },
                    aspect: wgpu::TextureAspect::All,
                },
                wgpu::TexelCopyBufferInfo {
                    buffer,
                    layout: Self::rect_layout(rw, rh).buffer_layout(offset),
                },
                wgpu::Extent3d {
                    width: rw,
                    height: rh,
                    depth_or_array_layers: 1,
                },
            );
        }
        self.submit_and_map(encoder, &[(buffer, size)])?;
        Self::read_mapped(buffer, size, |data| {
            let mut out = BTreeMap::new();
            for ((&id, rect), &offset) in ids.iter().zip(&rects).zip(&offsets) {
                let n = match *rect {
                    None => 0,
                    Some([_, _, rw, rh]) => {
                        let l = Self::rect_layout(rw, rh);
                        let start = offset as usize;
                        let region = &data[start..start + l.buffer_size() as usize];
                        let want = id.to_ne_bytes();
                        region
                            .chunks_exact(l.padded_bytes_per_row() as usize)
                            .flat_map(|row| {
                                row[..l.unpadded_bytes_per_row() as usize].chunks_exact(4)
                            })
                            .filter(|px| *px == want)
                            .count() as u64
                    }
                };
                out.insert(id, n);
            }
            out
        })
    }

    /// The pixel rectangle `x, y, w, h` that bounds the projection of the items with `id`
    /// (from their world AABB corners, one pixel of slack), the whole image when a corner is
    /// not in front of the near plane, `None` when it lies outside the image.
    fn screen_rect(&self, camera: &Camera, items: &[DrawItem], id: u32) -> Option<[u32; 4]> {
        let i = &camera.intrinsics;
        let (w, h) = (i.width_px, i.height_px);
        let camera_from_world = camera.world_from_camera.inverse();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for it in items.iter().filter(|it| it.instance_id == id) {
            let (a, b) = self.meshes[it.mesh.0 as usize].aabb_m;
            for k in 0..8 {
                let c = Point3::new(
                    f64::from(if k & 1 == 0 { a[0] } else { b[0] }),
                    f64::from(if k & 2 == 0 { a[1] } else { b[1] }),
                    f64::from(if k & 4 == 0 { a[2] } else { b[2] }),
                ) * it.scale;
                let p = camera_from_world * (it.world_from_mesh * c);
                if p.z <= self.config.near_m {
                    return Some([0, 0, w, h]);
                }
                let uv = [i.fx_px * p.x / p.z + i.cx_px, i.fy_px * p.y / p.z + i.cy_px];
                for a in 0..2 {
                    lo[a] = lo[a].min(uv[a]);
                    hi[a] = hi[a].max(uv[a]);
                }
            }
        }
        let x0 = (lo[0] - 1.0).floor().max(0.0);
        let y0 = (lo[1] - 1.0).floor().max(0.0);
        let x1 = (hi[0] + 2.0).ceil().min(f64::from(w));
        let y1 = (hi[1] + 2.0).ceil().min(f64::from(h));
        (x1 > x0 && y1 > y0).then_some([x0 as u32, y0 as u32, (x1 - x0) as u32, (y1 - y0) as u32])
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
