//! Collision compounds: every part becomes one or more convex pieces (hull points), hollow
//! lathes a ring of wall wedges so that cavities stay empty; mass properties come from the
//! pieces.

use std::f64::consts::TAU;

use super::class::Shape;
use super::geometry::{
    self, capsule_chain, cylinder_chain, lathe_chain, revolve, sphere_chain, tube_centerline,
};
use super::polygon::{self, P2};

/// One convex collision piece in the object frame: the points whose convex hull it is
/// (rapier/parry builds `convex_hull` from them).
#[derive(Clone, Debug, PartialEq)]
pub struct ConvexPiece {
    /// Hull points in metres, object frame.
    pub points_m: Vec<[f32; 3]>,
}

/// Triangulated hull in f64 with outward-wound triangles.
pub(crate) struct Hull {
    pub(crate) verts: Vec<[f64; 3]>,
    pub(crate) tris: Vec<[u32; 3]>,
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

impl ConvexPiece {
    /// The convex hull of the points (parry's quickhull), triangles wound outward; `None`
    /// when the points are degenerate (flat or too few).
    pub(crate) fn hull(&self) -> Option<Hull> {
        let pts: Vec<parry3d::math::Vector> = self
            .points_m
            .iter()
            .map(|p| parry3d::math::Vector::new(p[0], p[1], p[2]))
            .collect();
        let (v, t) = parry3d::transformation::try_convex_hull(&pts).ok()?;
        if t.len() < 4 {
            return None;
        }
        let verts: Vec<[f64; 3]> = v
            .iter()
            .map(|p| [f64::from(p.x), f64::from(p.y), f64::from(p.z)])
            .collect();
        let n = verts.len() as f64;
        let mut c = [0.0; 3];
        for p in &verts {
            for k in 0..3 {
                c[k] += p[k] / n;
            }
        }
        let tris = t
            .into_iter()
            .map(|[a, b, cc]| {
                let (pa, pb, pc) = (verts[a as usize], verts[b as usize], verts[cc as usize]);
                let nrm = cross(sub(pb, pa), sub(pc, pa));
                if dot(nrm, sub(c, pa)) > 0.0 {
                    [a, cc, b]
                } else {
                    [a, b, cc]
                }
            })
            .collect();
        Some(Hull { verts, tris })
    }

    /// Whether a point (object frame, metres) lies inside the piece's convex hull, with a
    /// tolerance of `tol_m` outward.
    pub fn contains_point(&self, p: [f32; 3], tol_m: f32) -> bool {
        let Some(h) = self.hull() else {
            return false;
        };
        let p = p.map(f64::from);
        h.tris.iter().all(|t| {
            let a = h.verts[t[0] as usize];
            let b = h.verts[t[1] as usize];
            let c = h.verts[t[2] as usize];
            let n = cross(sub(b, a), sub(c, a));
            let l = dot(n, n).sqrt();
            l == 0.0 || dot(n, sub(p, a)) / l <= f64::from(tol_m)
        })
    }

    /// Volume of the hull in m³ (0 for degenerate pieces).
    pub fn volume_m3(&self) -> f64 {
        self.hull().map(|h| h.mass_moments().0).unwrap_or(0.0)
    }
}

impl Hull {
    /// (volume, first moment, second moment Σ x xᵀ dV) about the origin, unit density.
    pub(crate) fn mass_moments(&self) -> (f64, [f64; 3], [[f64; 3]; 3]) {
        let mut vol = 0.0;
        let mut first = [0.0; 3];
        let mut second = [[0.0; 3]; 3];
        for t in &self.tris {
            let a = self.verts[t[0] as usize];
            let b = self.verts[t[1] as usize];
            let c = self.verts[t[2] as usize];
            // Tetrahedron (0, a, b, c).
            let det = dot(a, cross(b, c));
            let v = det / 6.0;
            vol += v;
            for k in 0..3 {
                first[k] += v * (a[k] + b[k] + c[k]) / 4.0;
            }
            // ∫ x_i x_j dV over the tetrahedron = det/120 * (Σ_v v_i v_j + s_i s_j), s = a+b+c.
            let s = [a[0] + b[0] + c[0], a[1] + b[1] + c[1], a[2] + b[2] + c[2]];
            for i in 0..3 {
                for j in 0..3 {
                    second[i][j] +=
                        det / 120.0 * (a[i] * a[j] + b[i] * b[j] + c[i] * c[j] + s[i] * s[j]);
                }
            }
        }
        (vol, first, second)
    }
}

/// Mass, centre of mass and inertia about the COM of a compound at uniform density chosen so
/// that the total mass is `mass` (when `Some`) or `density * volume`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MassProps {
    /// Total volume of the pieces' hulls (overlaps counted twice), m³.
    pub volume_m3: f64,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Centre of mass in the pieces' frame, m.
    pub com_m: [f64; 3],
    /// Inertia tensor about the centre of mass, axes of the pieces' frame, kg m².
    pub inertia_kg_m2: [[f64; 3]; 3],
}

/// Mass properties of a compound of convex pieces (each the hull of its points) at one
/// uniform density: the density that makes the total `mass_kg` when given, else
/// `density_kg_m3`. `None` when a piece is degenerate (flat, too few points) or the total
/// volume is not positive. Used for the object classes and for YCB scans.
pub fn compound_mass_properties(
    pieces: &[ConvexPiece],
    mass_kg: Option<f64>,
    density_kg_m3: f64,
) -> Option<MassProps> {
    mass_properties(pieces, mass_kg, density_kg_m3)
}

pub(crate) fn mass_properties(
    pieces: &[ConvexPiece],
    mass_kg: Option<f64>,
    density_kg_m3: f64,
) -> Option<MassProps> {
    let mut vol = 0.0;
    let mut first = [0.0; 3];
    let mut second = [[0.0; 3]; 3];
    for p in pieces {
        let h = p.hull()?;
        let (v, f, s) = h.mass_moments();
        vol += v;
        for i in 0..3 {
            first[i] += f[i];
            for j in 0..3 {
                second[i][j] += s[i][j];
            }
        }
    }
    if vol <= 0.0 {
        return None;
    }
    let density = match mass_kg {
        Some(m) => m / vol,
        None => density_kg_m3,
    };
    let com = first.map(|x| x / vol);
    // Second moment about the COM: S_c = S - V c cᵀ.
    let mut sc = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            sc[i][j] = (second[i][j] - vol * com[i] * com[j]) * density;
        }
    }
    let tr = sc[0][0] + sc[1][1] + sc[2][2];
    let mut inertia = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            inertia[i][j] = if i == j { tr - sc[i][j] } else { -sc[i][j] };
        }
    }
    Some(MassProps {
        volume_m3: vol,
        mass_kg: density * vol,
        com_m: com,
        inertia_kg_m2: inertia,
    })
}

/// Number of angular sectors used for hollow-lathe wall wedges and solid-lathe pieces.
const SECTORS: usize = 16;

/// Fewest wedges of a hollow-lathe wall ring.
const MIN_SECTORS: usize = 8;

fn dedup(points: Vec<[f64; 3]>) -> Vec<[f64; 3]> {
    let mut out: Vec<[f64; 3]> = Vec::with_capacity(points.len());
    let mut keys = std::collections::BTreeSet::new();
    for p in points {
        let key = p.map(|x| (x * 1e7).round() as i64);
        if keys.insert(key) {
            out.push(p);
        }
    }
    out
}

/// Radius factor that gives a regular `n`-gon the area of its circle.
fn equal_area_factor(n: usize) -> f64 {
    (TAU / (n as f64 * (TAU / n as f64).sin())).sqrt()
}

/// A revolved mesh's vertices widened so the inscribed polygons keep the circle's area.
fn revolved_points(chain: &[P2]) -> Vec<[f64; 3]> {
    let f = equal_area_factor(SECTORS);
    dedup(
        revolve(chain, SECTORS)
            .pos
            .into_iter()
            .map(|p| [p[0] * f, p[1] * f, p[2]])
            .collect(),
    )
}

fn ring_points(r: f64, z: f64, th0: f64, th1: f64, steps: usize, out: &mut Vec<[f64; 3]>) {
    let full = (th1 - th0 - TAU).abs() < 1e-9;
    let r = if full {
        r * equal_area_factor(steps)
    } else {
        r
    };
    if r <= 0.0 {
        out.push([0.0, 0.0, z]);
        return;
    }
    for k in 0..=steps {
        let th = th0 + (th1 - th0) * k as f64 / steps as f64;
        out.push([r * th.cos(), r * th.sin(), z]);
    }
}

fn polygon_area_ratio(poly: &[P2]) -> f64 {
    let a = polygon::signed_area(poly).abs();
    let h = polygon::signed_area(&polygon::convex_hull(poly)).abs();
    if a <= 0.0 { f64::INFINITY } else { h / a }
}

/// Average thickness (m) that taking the convex hull adds along a wall `path`.
fn hull_fill_m(poly: &[P2], path: &[P2]) -> f64 {
    let a = polygon::signed_area(poly).abs();
    let h = polygon::signed_area(&polygon::convex_hull(poly)).abs();
    let len: f64 = path
        .windows(2)
        .map(|w| ((w[1][0] - w[0][0]).powi(2) + (w[1][1] - w[0][1]).powi(2)).sqrt())
        .sum();
    (h - a) / len.max(1e-9)
}

/// Mirror an (r, z) polygon about the axis: the cross-section of its full revolution.
fn mirrored(poly: &[P2]) -> Vec<P2> {
    let mut m: Vec<P2> = poly.to_vec();
    m.extend(poly.iter().rev().map(|p| [-p[0], p[1]]));
    m
}

/// Convex pieces of one part in its part frame, each as hull points.
pub(crate) fn part_pieces(shape: &Shape) -> Result<Vec<Vec<[f64; 3]>>, String> {
    Ok(match shape {
        Shape::Box {
            size_m,
            corner_radius_m,
        } => vec![box_piece(*size_m, *corner_radius_m)?],
        Shape::Cylinder {
            radius_m, height_m, ..
        } => vec![revolved_points(&cylinder_chain(*radius_m, *height_m))],
        Shape::Sphere { radius_m } => {
            vec![revolved_points(&sphere_chain(*radius_m, 8))]
        }
        Shape::Ellipsoid { radii_m } => {
            vec![dedup(
                revolved_points(&sphere_chain(1.0, 8))
                    .into_iter()
                    .map(|p| [p[0] * radii_m[0], p[1] * radii_m[1], p[2] * radii_m[2]])
                    .collect(),
            )]
        }
        Shape::Capsule { radius_m, length_m } => {
            vec![revolved_points(&capsule_chain(*radius_m, *length_m, 4))]
        }
        Shape::Lathe {
            profile_m, wall_m, ..
        } => match wall_m {
            None => solid_lathe_pieces(&lathe_chain(profile_m, None)?),
            Some(w) => hollow_lathe_pieces(profile_m, *w)?,
        },
        Shape::Extrusion {
            outline_m,
            thickness_m,
        } => extrusion_pieces(outline_m, *thickness_m),
        Shape::Tube {
            path_m,
            radius_m,
            smooth,
            ..
        } => tube_pieces(path_m, *radius_m, *smooth)?,
        Shape::Torus {
            major_radius_m,
            minor_radius_m,
            arc_deg,
        } => torus_pieces(*major_radius_m, *minor_radius_m, *arc_deg),
    })
}

/// A box's one piece: its eight corners, or the rounded box's mesh vertices.
fn box_piece(size_m: [f64; 3], corner_radius_m: f64) -> Result<Vec<[f64; 3]>, String> {
    let h = size_m.map(|s| s / 2.0);
    if corner_radius_m > 0.0 {
        let m = geometry::build_shape(&Shape::Box {
            size_m,
            corner_radius_m,
        })?;
        Ok(dedup(m.pos))
    } else {
        let mut p = Vec::new();
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                for sz in [-1.0, 1.0] {
                    p.push([sx * h[0], sy * h[1], sz * h[2]]);
                }
            }
        }
        Ok(p)
    }
}

/// An extrusion's pieces: the outline's convex parts (Hertel-Mehlhorn over its ear-clipped
/// triangles), each as a prism of `thickness_m` centred on z = 0.
fn extrusion_pieces(outline_m: &[P2], thickness_m: f64) -> Vec<Vec<[f64; 3]>> {
    let mut pts = outline_m.to_vec();
    if polygon::signed_area(&pts) < 0.0 {
        pts.reverse();
    }
    let tris = polygon::ear_clip(&pts);
    let z = thickness_m / 2.0;
    polygon::hertel_mehlhorn(&pts, &tris)
        .into_iter()
        .map(|poly| {
            poly.iter()
                .flat_map(|&i| [[pts[i][0], pts[i][1], -z], [pts[i][0], pts[i][1], z]])
                .collect()
        })
        .collect()
}

/// A tube's pieces: one per segment of its centreline, the hull of the equal-area octagons
/// at its two ends.
fn tube_pieces(
    path_m: &[[f64; 3]],
    radius_m: f64,
    smooth: bool,
) -> Result<Vec<Vec<[f64; 3]>>, String> {
    let c = tube_centerline(path_m, smooth, 3);
    if c.len() < 2 {
        return Err("a tube needs at least two path points".into());
    }
    let frames = geometry::transport_frames(&c);
    let ring = |i: usize| -> Vec<[f64; 3]> {
        let [_, n, b] = frames[i];
        (0..8)
            .map(|j| {
                let (s, co) = (TAU * j as f64 / 8.0).sin_cos();
                // An octagon with the circle's area.
                let r = radius_m * equal_area_factor(8);
                [
                    c[i][0] + r * (co * n[0] + s * b[0]),
                    c[i][1] + r * (co * n[1] + s * b[1]),
                    c[i][2] + r * (co * n[2] + s * b[2]),
                ]
            })
            .collect()
    };
    Ok((0..c.len() - 1)
        .map(|i| {
            let mut p = ring(i);
            p.extend(ring(i + 1));
            p
        })
        .collect())
}

/// A torus's pieces: one per sixteenth of a turn of its arc (at least one), the hull of the
/// equal-area octagon sections at its two ends.
fn torus_pieces(major_radius_m: f64, minor_radius_m: f64, arc_deg: f64) -> Vec<Vec<[f64; 3]>> {
    let arc = arc_deg.min(360.0).to_radians();
    let n = ((arc / (TAU / 16.0)).ceil() as usize).max(1);
    let section = |phi: f64| -> Vec<[f64; 3]> {
        let (sp, cp) = phi.sin_cos();
        (0..8)
            .map(|j| {
                let (sv, cv) = (TAU * j as f64 / 8.0).sin_cos();
                let r = minor_radius_m * equal_area_factor(8);
                let rr = major_radius_m + r * cv;
                [rr * cp, rr * sp, r * sv]
            })
            .collect()
    };
    (0..n)
        .map(|i| {
            let mut p = section(arc * i as f64 / n as f64);
            p.extend(section(arc * (i + 1) as f64 / n as f64));
            p
        })
        .collect()
}

/// Solid lathe: greedy runs of the chain whose revolution is (nearly) convex.
fn solid_lathe_pieces(chain: &[P2]) -> Vec<Vec<[f64; 3]>> {
    let mut pieces = Vec::new();
    let n = chain.len();
    let mut i = 0;
    while i + 1 < n {
        let mut j = i + 1;
        while j + 1 < n {
            let mut poly = vec![[0.0, chain[i][1]]];
            poly.extend_from_slice(&chain[i..=j + 1]);
            poly.push([0.0, chain[j + 1][1]]);
            if polygon_area_ratio(&mirrored(&poly)) > 1.03 {
                break;
            }
            j += 1;
        }
        let mut pts = Vec::new();
        for p in &chain[i..=j] {
            ring_points(p[0], p[1], 0.0, TAU, SECTORS, &mut pts);
        }
        let pts = dedup(pts);
        if pts.len() >= 4 {
            pieces.push(pts);
        }
        i = j;
    }
    pieces
}

/// Hollow lathe: wall quads merged into nearly convex runs; runs touching the axis become one
/// revolved piece when that is convex, every other run a ring of 8 to 16 wedges.
fn hollow_lathe_pieces(profile: &[P2], wall: f64) -> Result<Vec<Vec<[f64; 3]>>, String> {
    let chain = geometry::hollow_wall_profile(profile, wall)?;
    let n = chain.len() / 2; // outer = chain[..n], inner = chain[n..] reversed
    let outer = &chain[..n];
    let inner: Vec<P2> = chain[n..].iter().rev().copied().collect();
    let run_poly = |k: usize, l: usize| -> Vec<P2> {
        let mut p: Vec<P2> = outer[k..=l].to_vec();
        p.extend(inner[k..=l].iter().rev().copied());
        p
    };
    let mut pieces = Vec::new();
    let mut k = 0;
    while k + 1 < n {
        let mut l = k + 1;
        // Merge while the hull adds, on average, less than a third of the wall thickness to
        // the wall (the cavity loses at most that much).
        while l + 1 < n
            && (hull_fill_m(&run_poly(k, l + 1), &outer[k..=l + 1]) <= wall / 3.0
                || polygon_area_ratio(&run_poly(k, l + 1)) <= 1.08)
        {
            l += 1;
        }
        let poly = run_poly(k, l);
        let on_axis = poly.iter().any(|p| p[0] <= 0.0);
        if on_axis && polygon_area_ratio(&mirrored(&poly)) <= 1.08 {
            let mut pts = Vec::new();
            for p in &poly {
                ring_points(p[0], p[1], 0.0, TAU, SECTORS, &mut pts);
            }
            pieces.push(dedup(pts));
        } else {
            // Fewer, wider wedges where the wall is close to the axis (chords of about 2.5 cm).
            let r_max = poly.iter().map(|p| p[0]).fold(0.0, f64::max);
            let sectors = ((TAU * r_max / 0.025).ceil() as usize).clamp(MIN_SECTORS, SECTORS);
            let grow = equal_area_factor(sectors);
            for s in 0..sectors {
                let th0 = TAU * s as f64 / sectors as f64;
                let th1 = TAU * (s + 1) as f64 / sectors as f64;
                let mut pts = Vec::new();
                for p in &poly {
                    // Widen so the polygonal wall keeps the round wall's cross-section area.
                    let r = p[0] * grow;
                    ring_points(r, p[1], th0, th1, 1, &mut pts);
                }
                let pts = dedup(pts);
                if pts.len() >= 4 {
                    pieces.push(pts);
                }
            }
        }
        k = l;
    }
    Ok(pieces)
}
