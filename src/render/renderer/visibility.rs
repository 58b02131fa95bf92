//! Visibility: the pixel counts objects would have unoccluded, from one id-only pass per
//! object inside its projected bounds.

use std::collections::BTreeMap;

use nalgebra::Point3;

use super::object_ids;
use super::{Renderer, View};
use crate::render::camera::Camera;
use crate::render::error::RenderError;
use crate::render::scene::{DrawItem, RenderScene};

/// Pixels with `id` in the `rw x rh` rectangle packed at `offset` of a solo-id readback.
fn count_in_rect(data: &[u8], offset: u64, rw: u32, rh: u32, id: u32) -> u64 {
    let l = Renderer::rect_layout(rw, rh);
    let start = offset as usize;
    let region = &data[start..start + l.buffer_size() as usize];
    let want = id.to_ne_bytes();
    region
        .chunks_exact(l.padded_bytes_per_row() as usize)
        .flat_map(|row| row[..l.unpadded_bytes_per_row() as usize].chunks_exact(4))
        .filter(|px| *px == want)
        .count() as u64
}

impl Renderer {
    /// Pixel counts each object would have if nothing occluded it: one id-only pass per
    /// object id (`>= FIRST_OBJECT_ID`) present in `scene.items`, drawing only that object's
    /// items, all in one submission, resolved like [`Frame::ids`]. Pixels outside
    /// the image are not counted, so leaving the frame is not occlusion.
    ///
    /// [`Frame::ids`]: crate::render::Frame::ids
    pub fn unoccluded_pixel_counts(
        &mut self,
        scene: &RenderScene,
        camera: &Camera,
    ) -> Result<BTreeMap<u32, u64>, RenderError> {
        camera.intrinsics.validate()?;
        self.check_items(&scene.items)?;
        let ids = object_ids(&scene.items);
        if ids.is_empty() {
            return Ok(BTreeMap::new());
        }
        let (w, h) = (camera.intrinsics.width_px, camera.intrinsics.height_px);
        self.ensure_targets(w, h)?;
        let s = self.config.shadow_map_px;
        let view = View::whole(camera, scene, s);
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
                    Some([_, _, rw, rh]) => count_in_rect(data, offset, rw, rh, id),
                };
                out.insert(id, n);
            }
            out
        })
    }

    /// The pixel rectangle `x, y, w, h` that bounds the projection of the items with `id`
    /// (from their world AABB corners, one pixel of slack), the whole image when a corner is
    /// not in front of the near plane, `None` when it lies outside the image.
    pub(super) fn screen_rect(
        &self,
        camera: &Camera,
        items: &[DrawItem],
        id: u32,
    ) -> Option<[u32; 4]> {
        let i = &camera.intrinsics;
        let (w, h) = (i.width_px, i.height_px);
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for it in items.iter().filter(|it| it.instance_id == id) {
            let Some(b) = self.item_bounds_px(camera, it) else {
                return Some([0, 0, w, h]);
            };
            for a in 0..2 {
                lo[a] = lo[a].min(b[a]);
                hi[a] = hi[a].max(b[a + 2]);
            }
        }
        let x0 = (lo[0] - 1.0).floor().max(0.0);
        let y0 = (lo[1] - 1.0).floor().max(0.0);
        let x1 = (hi[0] + 2.0).ceil().min(f64::from(w));
        let y1 = (hi[1] + 2.0).ceil().min(f64::from(h));
        (x1 > x0 && y1 > y0).then_some([x0 as u32, y0 as u32, (x1 - x0) as u32, (y1 - y0) as u32])
    }

    /// The projection of an item's world AABB corners, `[u_min, v_min, u_max, v_max]` in
    /// pixels (OpenCV, not clipped to the image), `None` when a corner is not in front of the
    /// near plane.
    pub(super) fn item_bounds_px(&self, camera: &Camera, it: &DrawItem) -> Option<[f64; 4]> {
        let i = &camera.intrinsics;
        let camera_from_world = camera.world_from_camera.inverse();
        let (a, b) = self.meshes[it.mesh.0 as usize].aabb_m;
        let mut out = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for k in 0..8 {
            let c = Point3::new(
                f64::from(if k & 1 == 0 { a[0] } else { b[0] }),
                f64::from(if k & 2 == 0 { a[1] } else { b[1] }),
                f64::from(if k & 4 == 0 { a[2] } else { b[2] }),
            ) * it.scale;
            let p = camera_from_world * (it.world_from_mesh * c);
            if p.z <= self.config.near_m {
                return None;
            }
            let uv = [i.fx_px * p.x / p.z + i.cx_px, i.fy_px * p.y / p.z + i.cy_px];
            for a in 0..2 {
                out[a] = out[a].min(uv[a]);
                out[a + 2] = out[a + 2].max(uv[a]);
            }
        }
        Some(out)
    }
}
