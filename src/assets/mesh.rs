//! Triangle meshes shared by every stage: loaders fill them, the object builder makes them,
//! physics derives collision from them and the renderer draws them.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Arc;

/// An RGBA8 image used as a texture map.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Row-major RGBA8 pixels, sRGB encoded, `width * height * 4` bytes, first row at the top.
    pub rgba8: Vec<u8>,
    /// The file it came from, or a description for generated textures.
    pub source: PathBuf,
}

/// Surface appearance of one mesh.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Name from the MTL file or the class file.
    pub name: String,
    /// Base colour in linear RGBA (0..1); multiplied with the texture when there is one.
    pub base_color_linear: [f32; 4],
    /// Optional texture map, sampled with the mesh's `uvs` (v = 0 at the bottom of the image,
    /// as in OBJ).
    pub texture: Option<Arc<Texture>>,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            name: "default".into(),
            base_color_linear: [0.8, 0.8, 0.8, 1.0],
            texture: None,
        }
    }
}

/// An indexed triangle mesh in metres, in the frame of whatever owns it (link, object, scan).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions in metres.
    pub positions_m: Vec<[f32; 3]>,
    /// Unit vertex normals, one per position.
    pub normals: Vec<[f32; 3]>,
    /// Texture coordinates, one per position, or empty when the mesh has none.
    pub uvs: Vec<[f32; 2]>,
    /// Triangles as counter-clockwise (outward-facing) index triples.
    pub indices: Vec<u32>,
    /// Appearance.
    pub material: Material,
}

impl Mesh {
    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len() / 3
    }

    /// Axis-aligned bounds `(min, max)` in metres, or `None` for an empty mesh.
    pub fn aabb_m(&self) -> Option<([f32; 3], [f32; 3])> {
        let first = *self.positions_m.first()?;
        let mut lo = first;
        let mut hi = first;
        for p in &self.positions_m {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        Some((lo, hi))
    }

    /// Axis-aligned bounds `(min, max)` in metres of several meshes in one frame, or `None`
    /// when none has a vertex.
    pub fn union_aabb_m(meshes: &[Mesh]) -> Option<([f64; 3], [f64; 3])> {
        let mut bounds: Option<([f64; 3], [f64; 3])> = None;
        for (a, b) in meshes.iter().filter_map(Mesh::aabb_m) {
            let (lo, hi) = bounds.get_or_insert(([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]));
            for k in 0..3 {
                lo[k] = lo[k].min(f64::from(a[k]));
                hi[k] = hi[k].max(f64::from(b[k]));
            }
        }
        bounds
    }

    /// Signed volume in cubic metres (positive when the triangles wind outward). Meaningful
    /// for closed meshes only.
    pub fn signed_volume_m3(&self) -> f64 {
        let mut v = 0.0f64;
        for t in self.indices.chunks_exact(3) {
            let a = self.positions_m[t[0] as usize].map(f64::from);
            let b = self.positions_m[t[1] as usize].map(f64::from);
            let c = self.positions_m[t[2] as usize].map(f64::from);
            v += a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]);
        }
        v / 6.0
    }

    /// Replaces `normals` with area-weighted vertex normals computed from the triangles
    /// (used when a file has no normals).
    pub fn compute_vertex_normals(&mut self) {
        let mut acc = vec![[0.0f32; 3]; self.positions_m.len()];
        for t in self.indices.chunks_exact(3) {
            let [a, b, c] = [t[0], t[1], t[2]].map(|i| self.positions_m[i as usize]);
            let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            for &i in t {
                for k in 0..3 {
                    acc[i as usize][k] += n[k];
                }
            }
        }
        self.normals = acc
            .into_iter()
            .map(|n| {
                let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                if len > 0.0 {
                    [n[0] / len, n[1] / len, n[2] / len]
                } else {
                    [0.0, 0.0, 1.0]
                }
            })
            .collect();
    }

    /// Like [`Mesh::compute_vertex_normals`], but vertices at exactly the same position share
    /// one normal, so that vertices split only for texture seams do not show a shading seam.
    pub fn compute_vertex_normals_welded(&mut self) {
        let mut group_of = Vec::with_capacity(self.positions_m.len());
        let mut groups: HashMap<[u32; 3], usize> = HashMap::new();
        for p in &self.positions_m {
            let next = groups.len();
            group_of.push(*groups.entry(p.map(f32::to_bits)).or_insert(next));
        }
        let mut acc = vec![[0.0f64; 3]; groups.len()];
        for t in self.indices.chunks_exact(3) {
            let [a, b, c] = [t[0], t[1], t[2]].map(|i| self.positions_m[i as usize].map(f64::from));
            let e1 = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let e2 = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            for &i in t {
                let g = group_of[i as usize];
                for k in 0..3 {
                    acc[g][k] += n[k];
                }
            }
        }
        self.normals = group_of
            .iter()
            .map(|&g| {
                let n = acc[g];
                let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
                if len > 0.0 {
                    [
                        (n[0] / len) as f32,
                        (n[1] / len) as f32,
                        (n[2] / len) as f32,
                    ]
                } else {
                    [0.0, 0.0, 1.0]
                }
            })
            .collect();
    }

    /// Appends `other`'s vertices and triangles (indices offset); keeps `self`'s material.
    /// Normals and UVs stay one per position: when only one side has them, the other side's
    /// vertices get `[0, 0, 1]` normals / `[0, 0]` UVs.
    pub fn merge(&mut self, other: &Mesh) {
        let base = self.positions_m.len();
        let base_u32 = base as u32;
        let want_normals = !self.normals.is_empty() || !other.normals.is_empty();
        let want_uvs = !self.uvs.is_empty() || !other.uvs.is_empty();
        if want_normals {
            self.normals.resize(base, [0.0, 0.0, 1.0]);
            self.normals.extend_from_slice(&other.normals);
            self.normals
                .resize(base + other.positions_m.len(), [0.0, 0.0, 1.0]);
        }
        if want_uvs {
            self.uvs.resize(base, [0.0, 0.0]);
            self.uvs.extend_from_slice(&other.uvs);
            self.uvs.resize(base + other.positions_m.len(), [0.0, 0.0]);
        }
        self.positions_m.extend_from_slice(&other.positions_m);
        self.indices
            .extend(other.indices.iter().map(|&i| i + base_u32));
    }

    /// Applies an affine transform `new_from_old` (4x4, homogeneous, last row `0 0 0 1`) to
    /// positions, transforms normals by the inverse transpose (renormalised), and flips the
    /// triangle winding when the transform mirrors (negative determinant) so that triangles
    /// stay outward-facing.
    pub fn transform(&mut self, new_from_old: &nalgebra::Matrix4<f32>) {
        let linear = new_from_old.fixed_view::<3, 3>(0, 0).into_owned();
        for p in &mut self.positions_m {
            let q = new_from_old.transform_point(&nalgebra::Point3::from(*p));
            *p = [q.x, q.y, q.z];
        }
        let normal_matrix = linear
            .try_inverse()
            .map(|m| m.transpose())
            .unwrap_or(linear);
        for n in &mut self.normals {
            let v = normal_matrix * nalgebra::Vector3::from(*n);
            let len = v.norm();
            if len > 0.0 {
                *n = [v.x / len, v.y / len, v.z / len];
            }
        }
        if linear.determinant() < 0.0 {
            for t in self.indices.chunks_exact_mut(3) {
                t.swap(1, 2);
            }
        }
    }

    /// Splits the mesh into its connected components (triangles that share a vertex index
    /// are connected), in order of each component's first triangle. Each component keeps the
    /// material and the per-vertex normals/UVs of the vertices it uses; unused vertices are
    /// dropped. Loaders that should connect coincident vertices must merge them first (as
    /// [`crate::assets::load_stl`] does).
    pub fn split_connected_components(&self) -> Vec<Mesh> {
        let n = self.positions_m.len();
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn find(parent: &mut [u32], mut i: u32) -> u32 {
            while parent[i as usize] != i {
                let up = parent[parent[i as usize] as usize];
                parent[i as usize] = up;
                i = up;
            }
            i
        }
        let valid = |t: &[u32]| t.iter().all(|&i| (i as usize) < n);
        for t in self.indices.chunks_exact(3).filter(|t| valid(t)) {
            let a = find(&mut parent, t[0]);
            for &j in &t[1..] {
                let b = find(&mut parent, j);
                if a != b {
                    parent[b as usize] = a;
                }
            }
        }
        let mut component_of_root: HashMap<u32, usize> = HashMap::new();
        let mut parts: Vec<Mesh> = Vec::new();
        // A vertex belongs to exactly one component, so one table maps it to its new index.
        let mut local = vec![u32::MAX; n];
        for t in self.indices.chunks_exact(3).filter(|t| valid(t)) {
            let root = find(&mut parent, t[0]);
            let c = *component_of_root.entry(root).or_insert_with(|| {
                parts.push(Mesh {
                    material: self.material.clone(),
                    ..Mesh::default()
                });
                parts.len() - 1
            });
            let part = &mut parts[c];
            for &i in t {
                let iu = i as usize;
                if local[iu] == u32::MAX {
                    local[iu] = part.positions_m.len() as u32;
                    part.positions_m.push(self.positions_m[iu]);
                    if let Some(nrm) = self.normals.get(iu) {
                        part.normals.push(*nrm);
                    }
                    if let Some(uv) = self.uvs.get(iu) {
                        part.uvs.push(*uv);
                    }
                }
                part.indices.push(local[iu]);
            }
        }
        for part in &mut parts {
            if part.normals.len() != part.positions_m.len() {
                part.normals.clear();
            }
            if part.uvs.len() != part.positions_m.len() {
                part.uvs.clear();
            }
        }
        parts
    }

    /// Splits the triangle list, in file order, into closed shells: a shell ends at the first
    /// triangle after which every edge of the shell is matched by the opposite edge of another
    /// of its triangles. Triangles left over after the last closed shell form one last (open)
    /// piece. This is how V-HACD files are cut into their convex hulls: the hulls are written
    /// one after another, but neighbouring hulls share vertices and even edges, so
    /// [`Mesh::split_connected_components`] would merge them.
    pub fn split_closed_shells(&self) -> Vec<Mesh> {
        let n = self.positions_m.len();
        let mut shells: Vec<Vec<[u32; 3]>> = Vec::new();
        let mut current: Vec<[u32; 3]> = Vec::new();
        let mut open: HashMap<(u32, u32), u32> = HashMap::new();
        for t in self.indices.chunks_exact(3) {
            if t.iter().any(|&i| i as usize >= n) {
                continue;
            }
            let t = [t[0], t[1], t[2]];
            current.push(t);
            for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                match open.get_mut(&(b, a)) {
                    Some(count) => {
                        *count -= 1;
                        if *count == 0 {
                            open.remove(&(b, a));
                        }
                    }
                    None => *open.entry((a, b)).or_insert(0) += 1,
                }
            }
            if open.is_empty() {
                shells.push(std::mem::take(&mut current));
            }
        }
        if !current.is_empty() {
            shells.push(current);
        }
        shells.iter().map(|tris| self.sub_mesh(tris)).collect()
    }

    /// A mesh of the given triangles (valid indices) with only the vertices they use.
    fn sub_mesh(&self, triangles: &[[u32; 3]]) -> Mesh {
        let mut part = Mesh {
            material: self.material.clone(),
            ..Mesh::default()
        };
        let has_normals = self.normals.len() == self.positions_m.len();
        let has_uvs = self.uvs.len() == self.positions_m.len();
        let mut local: HashMap<u32, u32> = HashMap::new();
        for t in triangles {
            for &i in t {
                let next = part.positions_m.len() as u32;
                let j = *local.entry(i).or_insert_with(|| {
                    part.positions_m.push(self.positions_m[i as usize]);
                    if has_normals {
                        part.normals.push(self.normals[i as usize]);
                    }
                    if has_uvs {
                        part.uvs.push(self.uvs[i as usize]);
                    }
                    next
                });
                part.indices.push(j);
            }
        }
        part
    }
}
