//! Object instances: a class built with seeded variation (scale, palette, colour jitter)
//! into visual meshes, a convex collision compound and mass properties.

use std::path::PathBuf;
use std::sync::Arc;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::class::{MassSpec, ObjectClass, Part, Pattern};
use super::collision::{self, ConvexPiece};
use super::error::ObjectError;
use super::geometry::{self, MeshBuf};
use crate::assets::{Material, Mesh, Texture};

/// Most triangles one object may have (all parts together).
pub const TRIANGLE_BUDGET: usize = 20_000;

/// One built object: geometry and physics in the object frame (z up, resting on z = 0).
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectInstance {
    /// The class it was built from.
    pub class_id: String,
    /// The seed that chose its variation (0 for the nominal build).
    pub seed: u64,
    /// Visual meshes, one per part, in the object frame.
    pub visual: Vec<Mesh>,
    /// Convex collision pieces in the object frame.
    pub collision: Vec<ConvexPiece>,
    /// Mass in kilograms.
    pub mass_kg: f64,
    /// Centre of mass in the object frame, metres.
    pub com_m: [f64; 3],
    /// Inertia tensor about the centre of mass, axes of the object frame, kg m².
    pub inertia_kg_m2: [[f64; 3]; 3],
    /// Size of the axis-aligned bounds of the visual meshes, metres.
    pub extents_m: [f64; 3],
    /// Volume of the collision compound (sum of the pieces), m³.
    pub collision_volume_m3: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Restitution.
    pub restitution: f64,
    /// Whether the collision pieces are a convex decomposition of a scanned mesh (a YCB
    /// scan's V-HACD pieces), which fill the scan's concavities and round off its thin
    /// detail, rather than built from the same parts as the visual meshes (a proxy).
    pub collision_decomposed: bool,
}

impl ObjectInstance {
    /// Total triangles of the visual meshes.
    pub fn triangle_count(&self) -> usize {
        self.visual.iter().map(Mesh::triangle_count).sum()
    }

    /// Axis-aligned bounds `(min, max)` of the visual meshes in the object frame.
    pub fn aabb_m(&self) -> ([f64; 3], [f64; 3]) {
        Mesh::union_aabb_m(&self.visual).unwrap_or(([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]))
    }
}

/// The choices of one instance.
struct Choice {
    scale_xyz: [f64; 3],
    palette: Option<[u8; 3]>,
    hsv_jitter: [f64; 3],
}

impl ObjectClass {
    /// Builds an instance with the variation drawn from `seed` (ChaCha8). The same seed gives
    /// an identical instance.
    ///
    /// A class with a real scan ([`ObjectClass::scan`]) gives the scan, whatever the seed:
    /// a real object has no instance variation.
    pub fn instance(&self, seed: u64) -> Result<ObjectInstance, ObjectError> {
        if let Some(scan) = self.scan_copy(seed) {
            return Ok(scan);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let v = &self.variation;
        let mut draw = |r: [f64; 2]| -> f64 {
            let t: f64 = rng.random();
            r[0] + (r[1] - r[0]) * t
        };
        let s = draw(v.scale);
        let sx = [
            draw(v.scale_xyz[0]),
            draw(v.scale_xyz[1]),
            draw(v.scale_xyz[2]),
        ];
        let pal_t = draw([0.0, 1.0]);
        let jitter = [
            draw([-v.hue_jitter_deg, v.hue_jitter_deg]),
            draw([-v.saturation_jitter, v.saturation_jitter]),
            draw([-v.value_jitter, v.value_jitter]),
        ];
        let palette = if v.palette.is_empty() {
            None
        } else {
            let i = ((pal_t * v.palette.len() as f64) as usize).min(v.palette.len() - 1);
            Some(v.palette[i])
        };
        let parts = self.parts_for(seed)?;
        self.build(
            seed,
            &parts,
            &Choice {
                scale_xyz: sx.map(|x| x * s),
                palette,
                hsv_jitter: jitter,
            },
        )
    }

    /// Builds the class as authored: scale 1, authored colours, no jitter (seed 0).
    /// A class with a real scan gives the scan.
    pub fn build_nominal(&self) -> Result<ObjectInstance, ObjectError> {
        if let Some(scan) = self.scan_copy(0) {
            return Ok(scan);
        }
        self.build(
            0,
            &self.parts,
            &Choice {
                scale_xyz: [1.0; 3],
                palette: None,
                hsv_jitter: [0.0; 3],
            },
        )
    }

    fn build(
        &self,
        seed: u64,
        parts: &[Part],
        choice: &Choice,
    ) -> Result<ObjectInstance, ObjectError> {
        let geo_err = |part: usize, message: String| ObjectError::Geometry {
            class: self.id.clone(),
            part,
            message,
        };
        let mut visual = Vec::with_capacity(parts.len());
        let mut collision = Vec::new();
        for (i, part) in parts.iter().enumerate() {
            let mesh = geometry::build_shape(&part.shape).map_err(|m| geo_err(i, m))?;
            let xf = PartTransform::new(part, choice.scale_xyz);
            visual.push(self.part_mesh(i, part, mesh, &xf, choice));
            let pieces = collision::part_pieces(&part.shape).map_err(|m| geo_err(i, m))?;
            for pts in pieces {
                collision.push(ConvexPiece {
                    points_m: pts
                        .into_iter()
                        .map(|p| xf.point(p).map(|x| x as f32))
                        .collect(),
                });
            }
        }
        let triangles: usize = visual.iter().map(Mesh::triangle_count).sum();
        if triangles > TRIANGLE_BUDGET {
            return Err(ObjectError::TriangleBudget {
                class: self.id.clone(),
                triangles,
                budget: TRIANGLE_BUDGET,
            });
        }
        self.assemble(seed, visual, collision, None).ok_or_else(|| {
            geo_err(
                0,
                "the collision pieces have no volume (degenerate hull)".into(),
            )
        })
    }

    /// The class's scan (see [`ObjectClass::scan`]) as an instance with `seed`, if it has one.
    fn scan_copy(&self, seed: u64) -> Option<ObjectInstance> {
        self.scan.as_ref().map(|scan| ObjectInstance {
            seed,
            ..(**scan).clone()
        })
    }

    /// An instance of this class from its meshes and collision pieces: the mass properties
    /// (of `mass_kg`, else the class's mass or density), extents, friction and restitution.
    /// `None` when the pieces have no volume.
    fn assemble(
        &self,
        seed: u64,
        visual: Vec<Mesh>,
        collision: Vec<ConvexPiece>,
        mass_kg: Option<f64>,
    ) -> Option<ObjectInstance> {
        let (mass, density) = match (mass_kg, self.mass) {
            (Some(kg), _) | (None, MassSpec::Mass { kg }) => (Some(kg), 0.0),
            (None, MassSpec::Density { kg_m3 }) => (None, kg_m3),
        };
        let props = collision::mass_properties(&collision, mass, density)?;
        let mut inst = ObjectInstance {
            class_id: self.id.clone(),
            seed,
            visual,
            collision,
            mass_kg: props.mass_kg,
            com_m: props.com_m,
            inertia_kg_m2: props.inertia_kg_m2,
            extents_m: [0.0; 3],
            collision_volume_m3: props.volume_m3,
            friction: self.friction,
            restitution: self.restitution,
            collision_decomposed: false,
        };
        let (lo, hi) = inst.aabb_m();
        inst.extents_m = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
        Some(inst)
    }

    /// The instance of a real scan standing in for this class: the scan's textured meshes,
    /// its V-HACD pieces for collision, the mass from its URDF (else the class's mass or
    /// density), and the class's friction and restitution. The scan is used in its own frame,
    /// which the proxies are authored to match.
    pub fn scan_instance(
        &self,
        scan: &crate::assets::ScanObject,
    ) -> Result<ObjectInstance, ObjectError> {
        let err = |message: String| ObjectError::Scan {
            class: self.id.clone(),
            path: PathBuf::from(&scan.id),
            message,
        };
        let collision = scan.convex_pieces();
        if collision.is_empty() {
            return Err(err(format!(
                "none of its {} collision pieces has 4 or more vertices; expected a V-HACD \
                 decomposition (textured_vhacd.stl)",
                scan.collision_pieces.len()
            )));
        }
        if scan.visual.iter().all(|m| m.indices.is_empty()) {
            return Err(err("no visual triangles (textured.obj)".into()));
        }
        let mut inst = self
            .assemble(0, scan.visual.clone(), collision, scan.mass_kg)
            .ok_or_else(|| err("the collision pieces have no volume (degenerate hulls)".into()))?;
        inst.collision_decomposed = true;
        Ok(inst)
    }

    fn part_mesh(
        &self,
        index: usize,
        part: &Part,
        mut m: MeshBuf,
        xf: &PartTransform,
        choice: &Choice,
    ) -> Mesh {
        let mat = &part.material;
        let base = match (mat.palette, choice.palette) {
            (true, Some(p)) => p,
            _ => mat.color,
        };
        let c1 = jitter_srgb(base, choice.hsv_jitter);
        let c2 = jitter_srgb(mat.color2, choice.hsv_jitter);
        let name = match &part.name {
            Some(n) => format!("{}/{n}", self.id),
            None => format!("{}/part{index}", self.id),
        };
        let mut material = Material {
            name,
            base_color_linear: [
                srgb_to_linear(c1[0]),
                srgb_to_linear(c1[1]),
                srgb_to_linear(c1[2]),
                1.0,
            ],
            texture: None,
        };
        if mat.pattern != Pattern::Plain {
            // Bands along part z: v = height fraction, sampled from a small generated texture.
            let zlo = m.pos.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
            let zhi = m.pos.iter().map(|p| p[2]).fold(f64::NEG_INFINITY, f64::max);
            let span = (zhi - zlo).max(1e-12);
            for (uv, p) in m.uv.iter_mut().zip(&m.pos) {
                uv[1] = (p[2] - zlo) / span;
            }
            let rows = 128u32;
            let mut rgba = Vec::with_capacity((rows * 4 * 4) as usize);
            for row in 0..rows {
                // Row 0 is the top of the image = v close to 1.
                let v = 1.0 - (f64::from(row) + 0.5) / f64::from(rows);
                let second = match mat.pattern {
                    Pattern::TwoTone => v >= mat.split,
                    Pattern::Stripes => {
                        let bands = 2 * mat.stripes + 1;
                        let b = ((v * f64::from(bands)) as u32).min(bands - 1);
                        b % 2 == 1
                    }
                    Pattern::Plain => false,
                };
                let c = if second { c2 } else { c1 };
                for _ in 0..4 {
                    rgba.extend_from_slice(&[c[0], c[1], c[2], 255]);
                }
            }
            material.base_color_linear = [1.0, 1.0, 1.0, 1.0];
            material.texture = Some(Arc::new(Texture {
                width: 4,
                height: rows,
                rgba8: rgba,
                source: PathBuf::from(format!("generated:{}:{:?}", material.name, mat.pattern)),
            }));
        }
        Mesh {
            positions_m: m
                .pos
                .iter()
                .map(|p| xf.point(*p).map(|x| x as f32))
                .collect(),
            normals: m
                .nrm
                .iter()
                .map(|n| xf.normal(*n).map(|x| x as f32))
                .collect(),
            uvs: m.uv.iter().map(|uv| uv.map(|x| x as f32)).collect(),
            indices: m.idx,
            material,
        }
    }
}

/// Part frame to object frame, then the instance's per-axis scale.
struct PartTransform {
    rot: [[f64; 3]; 3],
    xyz: [f64; 3],
    scale: [f64; 3],
}

impl PartTransform {
    fn new(part: &Part, scale: [f64; 3]) -> Self {
        let [r, p, y] = part.pose.rpy_deg.map(f64::to_radians);
        let (sr, cr) = r.sin_cos();
        let (sp, cp) = p.sin_cos();
        let (sy, cy) = y.sin_cos();
        // R = Rz(yaw) * Ry(pitch) * Rx(roll)
        let rot = [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ];
        Self {
            rot,
            xyz: part.pose.xyz_m,
            scale,
        }
    }

    fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let r = &self.rot;
        [
            r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
            r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
            r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
        ]
    }

    fn point(&self, p: [f64; 3]) -> [f64; 3] {
        let q = self.rotate(p);
        [
            (q[0] + self.xyz[0]) * self.scale[0],
            (q[1] + self.xyz[1]) * self.scale[1],
            (q[2] + self.xyz[2]) * self.scale[2],
        ]
    }

    fn normal(&self, n: [f64; 3]) -> [f64; 3] {
        let q = self.rotate(n);
        geometry::normalize([
            q[0] / self.scale[0],
            q[1] / self.scale[1],
            q[2] / self.scale[2],
        ])
    }
}

fn srgb_to_linear(c: u8) -> f32 {
    let c = f32::from(c) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Shifts an sRGB colour in HSV: hue by `j[0]` degrees, saturation and value by `j[1]`, `j[2]`.
fn jitter_srgb(c: [u8; 3], j: [f64; 3]) -> [u8; 3] {
    if j == [0.0; 3] {
        return c;
    }
    let [r, g, b] = c.map(|x| f64::from(x) / 255.0);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    let d = max - min;
    let mut h = if d == 0.0 {
        0.0
    } else if max == r {
        60.0 * (((g - b) / d).rem_euclid(6.0))
    } else if max == g {
        60.0 * ((b - r) / d + 2.0)
    } else {
        60.0 * ((r - g) / d + 4.0)
    };
    let s = if max == 0.0 { 0.0 } else { d / max };
    let v = max;
    h = (h + j[0]).rem_euclid(360.0);
    let s = (s + j[1]).clamp(0.0, 1.0);
    let v = (v + j[2]).clamp(0.0, 1.0);
    let cc = v * s;
    let x = cc * (1.0 - ((h / 60.0).rem_euclid(2.0) - 1.0).abs());
    let m = v - cc;
    let (r1, g1, b1) = match (h / 60.0) as u32 {
        0 => (cc, x, 0.0),
        1 => (x, cc, 0.0),
        2 => (0.0, cc, x),
        3 => (0.0, x, cc),
        4 => (x, 0.0, cc),
        _ => (cc, 0.0, x),
    };
    [r1, g1, b1].map(|x| ((x + m) * 255.0).round().clamp(0.0, 255.0) as u8)
}
