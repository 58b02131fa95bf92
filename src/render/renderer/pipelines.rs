//! GPU state built once per renderer: bind group layouts, the render pipelines, the
//! uniform buffers, samplers, the white texel and the shadow atlas.

use wgpu::util::DeviceExt;

use super::meshes::Vertex;
use super::passes::{DrawUniform, FrameUniform};
use super::{
    COLOUR_FORMAT, DEPTH_FORMAT, ID_FORMAT, ID_MS_FORMAT, LINEAR_DEPTH_FORMAT, RenderConfig,
    Renderer,
};
use crate::render::device::Gpu;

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

/// A layout of a fragment-stage 2D texture (binding 0) and its sampler (binding 1).
fn texture_and_sampler_layout(
    dev: &wgpu::Device,
    label: &str,
    sample_type: wgpu::TextureSampleType,
    sampler: wgpu::SamplerBindingType,
) -> wgpu::BindGroupLayout {
    dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries: &[
            wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type,
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            },
            wgpu::BindGroupLayoutEntry {
                binding: 1,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Sampler(sampler),
                count: None,
            },
        ],
    })
}

/// The layout of the id/depth resolve: multisampled ids and depth, and the near/far planes.
fn resolve_layout(dev: &wgpu::Device) -> wgpu::BindGroupLayout {
    dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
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
    })
}

/// The bind group layouts of the passes.
pub(super) struct Layouts {
    pub(super) frame: wgpu::BindGroupLayout,
    pub(super) draw: wgpu::BindGroupLayout,
    pub(super) material: wgpu::BindGroupLayout,
    pub(super) shadow: wgpu::BindGroupLayout,
    pub(super) resolve: wgpu::BindGroupLayout,
}

impl Layouts {
    pub(super) fn new(dev: &wgpu::Device) -> Self {
        let vs_fs = wgpu::ShaderStages::VERTEX | wgpu::ShaderStages::FRAGMENT;
        let frame = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("frame"),
            entries: &[uniform_entry(
                std::mem::size_of::<FrameUniform>() as u64,
                vs_fs,
            )],
        });
        let draw = dev.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("draw"),
            entries: &[uniform_entry(
                std::mem::size_of::<DrawUniform>() as u64,
                vs_fs,
            )],
        });
        let material = texture_and_sampler_layout(
            dev,
            "material",
            wgpu::TextureSampleType::Float { filterable: true },
            wgpu::SamplerBindingType::Filtering,
        );
        let shadow = texture_and_sampler_layout(
            dev,
            "shadow",
            wgpu::TextureSampleType::Depth,
            wgpu::SamplerBindingType::Comparison,
        );
        Self {
            frame,
            draw,
            material,
            shadow,
            resolve: resolve_layout(dev),
        }
    }
}

/// The render pipelines.
pub(super) struct Pipelines {
    pub(super) main: wgpu::RenderPipeline,
    pub(super) untextured: wgpu::RenderPipeline,
    pub(super) id: wgpu::RenderPipeline,
    pub(super) shadow: wgpu::RenderPipeline,
    pub(super) resolve: Option<wgpu::RenderPipeline>,
}

fn depth_state(bias: wgpu::DepthBiasState) -> wgpu::DepthStencilState {
    wgpu::DepthStencilState {
        format: DEPTH_FORMAT,
        depth_write_enabled: Some(true),
        depth_compare: Some(wgpu::CompareFunction::Less),
        stencil: wgpu::StencilState::default(),
        bias,
    }
}

/// What the pipelines that draw meshes share: the shader module, vertex layout, rasteriser
/// state and samples.
struct MeshPipelines<'a> {
    dev: &'a wgpu::Device,
    module: &'a wgpu::ShaderModule,
    vertex_layout: wgpu::VertexBufferLayout<'a>,
    primitive: wgpu::PrimitiveState,
    msaa: wgpu::MultisampleState,
}

impl MeshPipelines<'_> {
    /// A pipeline that draws the scene from the camera with `vs_main`.
    fn scene(
        &self,
        label: &str,
        layout: &wgpu::PipelineLayout,
        entry: &str,
        constants: &[(&str, f64)],
        targets: &[Option<wgpu::ColorTargetState>],
    ) -> wgpu::RenderPipeline {
        self.dev
            .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(label),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module: self.module,
                    entry_point: Some("vs_main"),
                    compilation_options: Default::default(),
                    buffers: &[Some(self.vertex_layout.clone())],
                },
                primitive: self.primitive,
                depth_stencil: Some(depth_state(Default::default())),
                multisample: self.msaa,
                fragment: Some(wgpu::FragmentState {
                    module: self.module,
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
    }

    /// The depth-only shadow pipeline (`vs_shadow`, biased, one sample).
    fn shadow(&self, layout: &wgpu::PipelineLayout) -> wgpu::RenderPipeline {
        self.dev
            .create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some("shadow"),
                layout: Some(layout),
                vertex: wgpu::VertexState {
                    module: self.module,
                    entry_point: Some("vs_shadow"),
                    compilation_options: Default::default(),
                    buffers: &[Some(self.vertex_layout.clone())],
                },
                primitive: self.primitive,
                depth_stencil: Some(depth_state(wgpu::DepthBiasState {
                    constant: 2,
                    slope_scale: 2.0,
                    clamp: 0.0,
                })),
                multisample: wgpu::MultisampleState::default(),
                fragment: None,
                multiview_mask: None,
                cache: None,
            })
    }
}

/// The fullscreen id/depth resolve pipeline (4x only).
fn resolve_pipeline(dev: &wgpu::Device, layout: &wgpu::PipelineLayout) -> wgpu::RenderPipeline {
    let resolve_module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("handme resolve"),
        source: wgpu::ShaderSource::Wgsl(include_str!("../resolve.wgsl").into()),
    });
    dev.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("resolve"),
        layout: Some(layout),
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
}

impl Pipelines {
    /// Compiles the shaders and builds every pipeline for `config`'s samples and culling.
    pub(super) fn new(dev: &wgpu::Device, layouts: &Layouts, config: &RenderConfig) -> Self {
        let samples = config.msaa_samples;
        let module = dev.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("handme shaders"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../shaders.wgsl").into()),
        });
        // One sample: the main and id-only passes write the final R32Uint ids and metric depth
        // themselves, so no resolve pass runs.
        let direct = samples == 1;

        let full_layout = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("main"),
            bind_group_layouts: &[
                Some(&layouts.frame),
                Some(&layouts.draw),
                Some(&layouts.material),
                Some(&layouts.shadow),
            ],
            immediate_size: 0,
        });
        let id_layout = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("id/shadow"),
            bind_group_layouts: &[Some(&layouts.frame), Some(&layouts.draw)],
            immediate_size: 0,
        });
        let resolve_layout = dev.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("resolve"),
            bind_group_layouts: &[Some(&layouts.resolve)],
            immediate_size: 0,
        });

        let vertex_attrs = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3, 2 => Float32x2];
        let meshes = MeshPipelines {
            dev,
            module: &module,
            vertex_layout: wgpu::VertexBufferLayout {
                array_stride: std::mem::size_of::<Vertex>() as u64,
                step_mode: wgpu::VertexStepMode::Vertex,
                attributes: &vertex_attrs,
            },
            primitive: wgpu::PrimitiveState {
                topology: wgpu::PrimitiveTopology::TriangleList,
                front_face: wgpu::FrontFace::Ccw,
                cull_mode: config.cull_back_faces.then_some(wgpu::Face::Back),
                ..Default::default()
            },
            msaa: wgpu::MultisampleState {
                count: samples,
                mask: !0,
                alpha_to_coverage_enabled: false,
            },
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
        // Two main pipelines: meshes with a texture, and without (no albedo sample).
        let main_entry = if direct { "fs_main_direct" } else { "fs_main" };
        let [main, untextured] = [1.0, 0.0].map(|textured| {
            meshes.scene(
                "main",
                &full_layout,
                main_entry,
                &[("TEXTURED", textured)],
                &main_targets,
            )
        });
        let id = meshes.scene(
            "id only",
            &id_layout,
            if direct { "fs_id_direct" } else { "fs_id" },
            &[],
            &[Some(if direct { ID_FORMAT } else { ID_MS_FORMAT }.into())],
        );
        let shadow = meshes.shadow(&id_layout);
        let resolve = (!direct).then(|| resolve_pipeline(dev, &resolve_layout));
        Self {
            main,
            untextured,
            id,
            shadow,
            resolve,
        }
    }
}

/// The byte stride of the frame and draw uniforms in their buffers (the larger of the two,
/// rounded up to the adapter's dynamic-offset alignment).
pub(super) fn uniform_stride(dev: &wgpu::Device) -> u64 {
    let align = u64::from(dev.limits().min_uniform_buffer_offset_alignment);
    (std::mem::size_of::<FrameUniform>() as u64)
        .max(std::mem::size_of::<DrawUniform>() as u64)
        .div_ceil(align)
        * align
}

/// The resolve's uniform: the near and far planes.
pub(super) fn resolve_ubo(dev: &wgpu::Device, config: &RenderConfig) -> wgpu::Buffer {
    dev.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some("resolve"),
        contents: bytemuck::cast_slice(&[
            config.near_m as f32,
            config.far_m as f32,
            0.0f32,
            0.0f32,
        ]),
        usage: wgpu::BufferUsages::UNIFORM,
    })
}

/// The trilinear, repeating sampler of albedo textures.
pub(super) fn albedo_sampler(dev: &wgpu::Device) -> wgpu::Sampler {
    dev.create_sampler(&wgpu::SamplerDescriptor {
        label: Some("albedo"),
        address_mode_u: wgpu::AddressMode::Repeat,
        address_mode_v: wgpu::AddressMode::Repeat,
        address_mode_w: wgpu::AddressMode::Repeat,
        mag_filter: wgpu::FilterMode::Linear,
        min_filter: wgpu::FilterMode::Linear,
        mipmap_filter: wgpu::MipmapFilterMode::Linear,
        ..Default::default()
    })
}

/// A white 1x1 texture, the albedo of meshes without their own.
pub(super) fn white_texel(gpu: &Gpu) -> wgpu::TextureView {
    let white = gpu.device.create_texture_with_data(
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
    white.create_view(&Default::default())
}

/// The square shadow atlas of `side_px` texels, and its bind group on `layout` (the atlas
/// with a comparison sampler).
pub(super) fn shadow_atlas(
    dev: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    side_px: u32,
) -> (wgpu::TextureView, wgpu::BindGroup) {
    let shadow_tex = dev.create_texture(&wgpu::TextureDescriptor {
        label: Some("shadow atlas"),
        size: wgpu::Extent3d {
            width: side_px,
            height: side_px,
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
        layout,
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
    (shadow_view, shadow_bg)
}

impl Renderer {
    /// A uniform buffer of `size` bytes and its bind group on `layout`, binding
    /// `binding_size` bytes at a dynamic offset.
    pub(super) fn make_ubo(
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
}
