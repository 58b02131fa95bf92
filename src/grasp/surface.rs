//! The surface a scan's grasps are planned on: samples of the outer surface of its
//! collision pieces, the shapes the pads will actually touch in the physics world.
//!
//! A scan's visual mesh and its V-HACD pieces differ: the convex pieces fill the scan's
//! concavities (under a spoon's raised handle, between a drill's grip and its battery) and
//! round off its thin detail. Planned on the visual mesh, a grasp measures a width and
//! contact normals the pads never meet, and its open fingers can be sent into a piece
//! (which the solver then throws the object out of). The union of the pieces is sampled
//! instead: each piece's hull triangles, area-weighted, less the samples that lie inside or
//! against another piece (the faces where pieces overlap or touch are not on the surface).
//! A proxy's pieces are built from the same parts as its visual mesh, so a proxy is planned
//! on its visual mesh ([`super::GraspSurface`], chosen by [`super::GraspTarget`]).

use nalgebra::{Isometry3, Point3, Vector3};

use crate::assets::{ConvexPiece, Mesh};

use super::synthesis::{SurfacePoint, sample_surface};

/// A sample is on the outer surface when the point this far out along its normal lies in no
/// piece (m): a face shared by two pieces, or one buried in another, fails the test.
const OUTSIDE_STEP_M: f64 = 0.001;

/// One piece's hull as outward planes (`n · p <= d` inside) and its bounds.
struct Halfspaces {
    planes: Vec<(Vector3<f64>, f64)>,
    lo: Point3<f64>,
    hi: Point3<f64>,
}

impl Halfspaces {
    fn contains(&self, p: &Point3<f64>) -> bool {
        (0..3).all(|k| p[k] >= self.lo[k] && p[k] <= self.hi[k])
            && self.planes.iter().all(|(n, d)| n.dot(&p.coords) <= *d)
    }
}

/// The convex hull of one piece's points ([`ConvexPiece::hull`], wound outward) as a mesh
/// and its planes, less its degenerate triangles; `None` for degenerate pieces (flat, or
/// fewer than 4 points).
fn hull(points: &[[f32; 3]]) -> Option<(Mesh, Halfspaces)> {
    let hull = ConvexPiece {
        points_m: points.to_vec(),
    }
    .hull()?;
    let verts: Vec<Point3<f64>> = hull.verts.iter().map(|&p| Point3::from(p)).collect();
    let mut indices = Vec::with_capacity(hull.tris.len() * 3);
    let mut planes = Vec::with_capacity(hull.tris.len());
    for [a, b, c] in hull.tris {
        let (pa, pb, pc) = (verts[a as usize], verts[b as usize], verts[c as usize]);
        let n = (pb - pa).cross(&(pc - pa));
        let len = n.norm();
        if len < 1e-12 {
            continue;
        }
        let n = n / len;
        indices.extend([a, b, c]);
        planes.push((n, n.dot(&pa.coords)));
    }
    let lo = verts.iter().fold(Point3::from([f64::INFINITY; 3]), |a, p| {
        Point3::new(a.x.min(p.x), a.y.min(p.y), a.z.min(p.z))
    });
    let hi = verts
        .iter()
        .fold(Point3::from([f64::NEG_INFINITY; 3]), |a, p| {
            Point3::new(a.x.max(p.x), a.y.max(p.y), a.z.max(p.z))
        });
    let mesh = Mesh {
        positions_m: verts
            .iter()
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect(),
        indices,
        ..Mesh::default()
    };
    Some((mesh, Halfspaces { planes, lo, hi }))
}

/// About `count` samples (seeded, area-weighted) of the outer surface of the union of
/// `pieces` (convex point sets in the object frame) placed at `world_from_object`, with
/// outward normals; empty when no piece has volume. Samples on faces inside or against
/// another piece are dropped, so fewer than `count` may come back.
pub fn sample_collision_surface(
    pieces: &[Vec<[f32; 3]>],
    world_from_object: &Isometry3<f64>,
    count: usize,
    seed: u64,
) -> Vec<SurfacePoint> {
    let (meshes, spaces): (Vec<Mesh>, Vec<Halfspaces>) =
        pieces.iter().filter_map(|p| hull(p)).unzip();
    sample_surface(&meshes, &Isometry3::identity(), count, seed)
        .into_iter()
        .filter(|s| {
            let out = s.p + s.n * OUTSIDE_STEP_M;
            !spaces.iter().any(|h| h.contains(&out))
        })
        .map(|s| SurfacePoint {
            p: world_from_object * s.p,
            n: world_from_object.rotation * s.n,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(lo: [f32; 3], hi: [f32; 3]) -> Vec<[f32; 3]> {
        let mut v = Vec::new();
        for x in [lo[0], hi[0]] {
            for y in [lo[1], hi[1]] {
                for z in [lo[2], hi[2]] {
                    v.push([x, y, z]);
                }
            }
        }
        v
    }

    #[test]
    fn touching_pieces_keep_only_their_outer_faces() {
        // Two 20 mm cubes side by side along x make a 40 x 20 x 20 mm box: the face they
        // share (x = 0) is inside it, and no sample may lie there.
        let pieces = vec![
            cube([-0.02, -0.01, -0.01], [0.0, 0.01, 0.01]),
            cube([0.0, -0.01, -0.01], [0.02, 0.01, 0.01]),
        ];
        let pts = sample_collision_surface(&pieces, &Isometry3::identity(), 4000, 3);
        assert!(!pts.is_empty());
        assert!(
            pts.iter().all(|s| s.p.x.abs() > 1e-6 || s.n.x.abs() < 0.5),
            "a sample on the shared face"
        );
        // The outer surface is 2 (40 x 20) x 2 + 2 (20 x 20) = 4000 mm² of the pieces'
        // 4800 mm²: about 5/6 of the samples stay.
        let kept = pts.len() as f64 / 4000.0;
        assert!((kept - 5.0 / 6.0).abs() < 0.03, "kept {kept}");
        // Every normal points away from the box's middle.
        assert!(pts.iter().all(|s| s.n.dot(&s.p.coords) > 0.0));
    }

    #[test]
    fn samples_follow_the_pose() {
        let pieces = vec![cube([-0.01, -0.01, -0.01], [0.01, 0.01, 0.01])];
        let pose = Isometry3::translation(0.5, 0.0, 0.8);
        let pts = sample_collision_surface(&pieces, &pose, 500, 1);
        assert_eq!(pts.len(), 500);
        for s in &pts {
            let d = s.p - Point3::new(0.5, 0.0, 0.8);
            assert!(d.amax() < 0.01 + 1e-6 && d.amax() > 0.01 - 1e-6, "{d:?}");
        }
    }
}
