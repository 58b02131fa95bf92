//! Mesh upload: validation, vertices, levels of detail (cached by content), materials and
//! textures with their mip chains.

use std::borrow::Cow;
use std::sync::Arc;

use wgpu::util::DeviceExt;

use super::{COLOUR_FORMAT, Renderer};
use crate::assets::{Mesh, Texture};
use crate::render::error::RenderError;
use crate::render::scene::DrawItem;
use crate::render::{MAX_INSTANCE_ID, MeshId};

#[repr(C)]
#[derive(Clone, Copy, bytemuck::Pod, bytemuck::Zeroable)]
pub(super) struct Vertex {
    pos: [f32; 3],
    normal: [f32; 3],
    uv: [f32; 2],
}

pub(super) struct GpuMesh {
    pub(super) vertex: wgpu::Buffer,
    /// The camera passes' indices, then the shadow pass's unless they are the same (see
    /// [`RenderConfig::lod_error_m`](super::RenderConfig::lod_error_m)).
    pub(super) index: wgpu::Buffer,
    pub(super) index_count: u32,
    pub(super) shadow_indices: std::ops::Range<u32>,
    source_triangles: u32,
    pub(super) material: wgpu::BindGroup,
    /// Whether `material` holds the mesh's own texture (else a white texel).
    pub(super) textured: bool,
    pub(super) base_colour: [f32; 4],
    pub(super) aabb_m: ([f32; 3], [f32; 3]),
}

/// A mesh's index lists for the camera passes and for the shadow pass.
pub(super) type LodIndices = (Arc<[u32]>, Arc<[u32]>);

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

/// Why `mesh` cannot be uploaded (no triangle, bad indices, non-finite positions, a UV
/// count that does not match), if it cannot.
fn check_mesh(mesh: &Mesh) -> Result<(), String> {
    let n = mesh.positions_m.len();
    if mesh.indices.is_empty() || n == 0 {
        return Err(format!(
            "has {} positions and {} indices; expected at least one triangle",
            n,
            mesh.indices.len()
        ));
    }
    if !mesh.indices.len().is_multiple_of(3) {
        return Err(format!(
            "index count {} is not a multiple of 3",
            mesh.indices.len()
        ));
    }
    if let Some(&i) = mesh.indices.iter().find(|&&i| i as usize >= n) {
        return Err(format!(
            "index {i} is out of range (the mesh has {n} positions)"
        ));
    }
    if let Some(p) = mesh
        .positions_m
        .iter()
        .find(|p| p.iter().any(|c| !c.is_finite()))
    {
        return Err(format!("position {p:?} is not finite"));
    }
    if !mesh.uvs.is_empty() && mesh.uvs.len() != n {
        return Err(format!(
            "has {} uvs for {} positions; expected one per position or none",
            mesh.uvs.len(),
            n
        ));
    }
    Ok(())
}

/// The vertices of a checked mesh: normals computed from the triangles when missing, UVs
/// flipped from OBJ's (v = 0 at the image bottom), zero without UVs.
fn vertices(mesh: &Mesh) -> Vec<Vertex> {
    let n = mesh.positions_m.len();
    let computed;
    let normals = if mesh.normals.len() == n {
        &mesh.normals
    } else {
        let mut m = mesh.clone();
        m.compute_vertex_normals();
        computed = m.normals;
        &computed
    };
    (0..n)
        .map(|i| Vertex {
            pos: mesh.positions_m[i],
            normal: normals[i],
            uv: mesh
                .uvs
                .get(i)
                .map(|uv| [uv[0], 1.0 - uv[1]])
                .unwrap_or([0.0, 0.0]),
        })
        .collect()
}

impl Renderer {
    /// Axis-aligned bounds of an uploaded mesh in its own frame, metres.
    pub fn mesh_aabb_m(&self, mesh: MeshId) -> Option<([f32; 3], [f32; 3])> {
        self.meshes.get(mesh.0 as usize).map(|m| m.aabb_m)
    }

    /// Triangles of an uploaded mesh as the camera passes draw it (after the level of detail,
    /// [`RenderConfig::lod_error_m`](super::RenderConfig::lod_error_m)).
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
        self.file_meshes
            .retain(|_, ids| ids.iter().all(|id| (id.0 as usize) < count));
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
        check_mesh(mesh).map_err(bad)?;
        let vertices = vertices(mesh);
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
}
