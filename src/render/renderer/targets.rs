//! The render targets of one output size: multisampled and resolved attachments, the
//! id/depth resolve inputs and the readback buffers.

use super::{COLOUR_FORMAT, DEPTH_FORMAT, ID_FORMAT, ID_MS_FORMAT, LINEAR_DEPTH_FORMAT, Renderer};
use crate::render::error::RenderError;
use crate::render::readback::ReadbackLayout;

/// The textures and readback buffers of one output size.
pub(crate) struct Targets {
    pub width: u32,
    pub height: u32,
    pub(super) colour_ms: Option<wgpu::TextureView>,
    pub(super) colour: wgpu::Texture,
    pub(super) colour_view: wgpu::TextureView,
    /// Multisampled ids (4x only; one sample draws the ids straight into `id`).
    pub(super) id_ms: Option<wgpu::TextureView>,
    /// The depth buffer (multisampled with 4x).
    pub(super) depth_ms: wgpu::TextureView,
    pub(super) id: wgpu::Texture,
    pub(super) id_view: wgpu::TextureView,
    pub(super) depth: wgpu::Texture,
    pub(super) depth_view: wgpu::TextureView,
    /// Inputs of the id/depth resolve (4x only).
    pub(super) resolve_bg: Option<wgpu::BindGroup>,
    pub(super) colour_rb: wgpu::Buffer,
    pub(super) id_rb: wgpu::Buffer,
    pub(super) depth_rb: wgpu::Buffer,
}

impl Targets {
    /// The readback layout of the whole target.
    pub fn layout(&self) -> ReadbackLayout {
        ReadbackLayout {
            width: self.width,
            height: self.height,
            bytes_per_pixel: 4,
        }
    }

    /// Creates the attachments (multisampled ones with `samples` > 1, and the resolve's bind
    /// group on `resolve_bgl` and `resolve_ubo`) and readback buffers of a `width x height`
    /// target.
    fn new(
        dev: &wgpu::Device,
        samples: u32,
        resolve_bgl: &wgpu::BindGroupLayout,
        resolve_ubo: &wgpu::Buffer,
        width: u32,
        height: u32,
    ) -> Self {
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
                layout: resolve_bgl,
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
                        resource: resolve_ubo.as_entire_binding(),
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
        Targets {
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
        }
    }
}

impl Renderer {
    /// Makes the target of this size (at most eight sizes are kept: the frame, and the atlases of crop views), or says why not.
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
        if self.targets.len() >= 8 {
            self.targets.clear();
        }
        let t = Targets::new(
            &self.gpu.device,
            self.config.msaa_samples,
            &self.resolve_bgl,
            &self.resolve_ubo,
            width,
            height,
        );
        self.gpu
            .check(&format!("creating the {width}x{height} render targets"))?;
        self.targets.insert((width, height), t);
        Ok(())
    }
}
