//! One submission and its readback: copies into mappable buffers, the wait for the GPU,
//! and the unpadded colour, ids and depth of a [`Frame`].

use std::sync::mpsc;
use std::time::{Duration, Instant};

use super::{RenderTimings, Renderer, View};
use crate::render::error::RenderError;
use crate::render::frame::Frame;
use crate::render::readback::ReadbackLayout;

impl Renderer {
    pub(super) fn copy(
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
    pub(super) fn submit_and_map(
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
    pub(super) fn read_mapped<T>(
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
    pub(super) fn rect_layout(width: u32, height: u32) -> ReadbackLayout {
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
}
