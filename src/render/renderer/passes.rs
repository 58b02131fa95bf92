//! Per-frame work on the CPU and the GPU passes: the frame and draw uniforms, the draw
//! lists, and the shadow, main, id-only and resolve passes.

use nalgebra::{Matrix4, Point3, Vector3};

use super::targets::Targets;
use super::{Renderer, View};
use crate::render::ID_FLOOR;
use crate::render::scene::DrawItem;

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct FrameUniform {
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
pub(super) struct DrawUniform {
    world_from_mesh: [[f32; 4]; 4],
    base_colour: [f32; 4],
    ids: [u32; 4],
}

/// Uniform offsets of one view and its draws.
pub(crate) struct ViewPlan {
    frame_offset: u32,
    /// `(draw uniform offset, mesh index, item index)`.
    draws: Vec<(u32, usize, usize)>,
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

fn mat4(m: &Matrix4<f64>) -> [[f32; 4]; 4] {
    let m: Matrix4<f32> = m.cast();
    m.into()
}

fn rgb4(c: [f32; 3], w: f32) -> [f32; 4] {
    [c[0], c[1], c[2], w]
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

impl Renderer {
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
        mask: Option<&[bool]>,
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
            if mask.is_some_and(|m| !m[item]) {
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
        // Views with the same items, light and shadow tile (crop views of one scene) have the
        // same shadow map: it is drawn once.
        let mut drawn: Option<&View<'_>> = None;
        for (v, plan) in views.iter().zip(plans) {
            if !v.lighting.shadows {
                continue;
            }
            if drawn.is_some_and(|d| {
                std::ptr::eq(d.items, v.items)
                    && d.lighting == v.lighting
                    && d.shadow_tile == v.shadow_tile
            }) {
                continue;
            }
            drawn = Some(v);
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
                None,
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
            self.draw_list(&mut pass, plan, DrawPass::Shaded, None, false, v.mask);
        }
    }

    /// An id-only render pass into the id target, cleared, with the id pipeline set.
    fn begin_id_pass<'e>(
        &self,
        encoder: &'e mut wgpu::CommandEncoder,
        t: &'e Targets,
        label: &'static str,
    ) -> wgpu::RenderPass<'e> {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some(label),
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
        pass
    }

    /// One id-only pass over several views (each in its viewport, drawing its masked items).
    pub(super) fn encode_id_views(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        t: &Targets,
        views: &[View<'_>],
        plans: &[ViewPlan],
    ) {
        let mut pass = self.begin_id_pass(encoder, t, "id views");
        for (v, plan) in views.iter().zip(plans) {
            let [x, y, w, h] = v.viewport;
            pass.set_viewport(x as f32, y as f32, w as f32, h as f32, 0.0, 1.0);
            pass.set_scissor_rect(x, y, w, h);
            self.draw_list(&mut pass, plan, DrawPass::Ids, None, false, v.mask);
        }
    }

    /// An id-only pass that draws only the items with `id` (for unoccluded pixel counts).
    pub(super) fn encode_id_only(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        t: &Targets,
        view: &View<'_>,
        plan: &ViewPlan,
        id: u32,
        scissor: [u32; 4],
    ) {
        let mut pass = self.begin_id_pass(encoder, t, "id only");
        let [x, y, w, h] = view.viewport;
        pass.set_viewport(x as f32, y as f32, w as f32, h as f32, 0.0, 1.0);
        pass.set_scissor_rect(scissor[0], scissor[1], scissor[2], scissor[3]);
        self.draw_list(
            &mut pass,
            plan,
            DrawPass::Ids,
            Some((id, view.items)),
            false,
            None,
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
}
