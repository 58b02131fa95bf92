//! Merging the convex pieces of a collision compound: two pieces become the hull of both
//! when that hull strays from the original pieces by no more than a tolerance. A scan's
//! V-HACD decomposition has 19-64 pieces, where a can is one convex shape and a mug a few;
//! every piece is a collider the physics tests against the table and the fingers each step,
//! so fewer pieces make a step cheaper at a bounded change of shape.
//!
//! The stray of a merge is measured on sample points of the merged hull's faces (centroids,
//! edge midpoints, points near the corners): each one's distance outside the union of all
//! the *original* pieces (running into another piece changes no shape), so merges never add
//! up their errors. A cavity (a mug's inside, a scissors' finger hole) deeper than the
//! tolerance is never filled. Distances are the largest signed face distance of a piece, a
//! lower bound of the true distance that equals it wherever a face is the nearest feature.

use std::collections::BTreeMap;

use super::collision::{ConvexPiece, cross, dot, sub};

/// How far [`merge_convex_pieces`] may go.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PieceMerge {
    /// The most a merged hull may stray outside the original pieces, metres (0: no merging).
    pub tolerance_m: f64,
    /// Objects thinner than this across their whole hull (a wrench, a knife, scissors) keep
    /// their pieces: on a flat tool the pads lie on faces that merging would bulge.
    pub min_width_m: f64,
    /// The most vertices a merged hull may have: a convex shape's support queries, which the
    /// contact tests make many of, are linear in it.
    pub max_vertices: usize,
}

impl PieceMerge {
    /// No merging: the pieces as decomposed.
    pub const NONE: PieceMerge = PieceMerge {
        tolerance_m: 0.0,
        min_width_m: 0.0,
        max_vertices: 0,
    };

    /// What real scans get ([`crate::assets::ScanObject::convex_pieces`]): 2 mm, objects at
    /// least 15 mm thick, hulls of at most 64 vertices. The 23 YCB scans' V-HACD pieces
    /// number 1,271 (19-64 a scan); merged, 444 (2-49), and grasp-bench's grasps of the scans
    /// simulate about twice as fast with the same outcomes (seeds 0 and 1, 6 trials: 239 of
    /// 240 either way). Merged without the floor, the wrench lost grasps (4-5 of 12 trials
    /// against 1); the floor keeps it, the fork, the knife and the scissors as decomposed.
    pub const SCANS: PieceMerge = PieceMerge {
        tolerance_m: 0.002,
        min_width_m: 0.015,
        max_vertices: 64,
    };
}

/// An outward face plane of a hull: `normal · p - offset` is the signed distance of `p`.
#[derive(Clone, Copy)]
struct Plane {
    normal: [f64; 3],
    offset: f64,
}

/// One original piece: its face planes and bounds.
struct Original {
    planes: Vec<Plane>,
    lo: [f64; 3],
    hi: [f64; 3],
}

/// A current piece: its points and the originals it stands for.
struct Current {
    points: Vec<[f32; 3]>,
    originals: Vec<usize>,
    lo: [f64; 3],
    hi: [f64; 3],
}

fn bounds(points: &[[f32; 3]]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for k in 0..3 {
            lo[k] = lo[k].min(f64::from(p[k]));
            hi[k] = hi[k].max(f64::from(p[k]));
        }
    }
    (lo, hi)
}

/// A hull's face planes, the sample points on its faces and its vertices.
struct Sampled {
    planes: Vec<Plane>,
    samples: Vec<[f64; 3]>,
    verts: Vec<[f64; 3]>,
}

/// Face planes and sample points of the hull of `piece`'s points; `None` when degenerate.
fn hull_planes_and_samples(piece: &ConvexPiece) -> Option<Sampled> {
    let hull = piece.hull()?;
    let mut planes = Vec::with_capacity(hull.tris.len());
    let mut samples = Vec::with_capacity(hull.tris.len() * 7);
    for t in &hull.tris {
        let [a, b, c] = t.map(|i| hull.verts[i as usize]);
        let n = cross(sub(b, a), sub(c, a));
        let len = dot(n, n).sqrt();
        if len > 0.0 {
            let normal = n.map(|x| x / len);
            planes.push(Plane {
                normal,
                offset: dot(normal, a),
            });
        }
        let mix = |wa: f64, wb: f64, wc: f64| -> [f64; 3] {
            [0, 1, 2].map(|k| wa * a[k] + wb * b[k] + wc * c[k])
        };
        let third = 1.0 / 3.0;
        samples.push(mix(third, third, third));
        samples.push(mix(0.5, 0.5, 0.0));
        samples.push(mix(0.0, 0.5, 0.5));
        samples.push(mix(0.5, 0.0, 0.5));
        samples.push(mix(4.0 / 6.0, 1.0 / 6.0, 1.0 / 6.0));
        samples.push(mix(1.0 / 6.0, 4.0 / 6.0, 1.0 / 6.0));
        samples.push(mix(1.0 / 6.0, 1.0 / 6.0, 4.0 / 6.0));
    }
    Some(Sampled {
        planes,
        samples,
        verts: hull.verts,
    })
}

/// Whether the hull of all `pieces` is thinner than `width_m` across one of its faces.
fn thinner_than(pieces: &[ConvexPiece], width_m: f64) -> bool {
    let all = ConvexPiece {
        points_m: pieces
            .iter()
            .flat_map(|p| p.points_m.iter().copied())
            .collect(),
    };
    hull_planes_and_samples(&all).is_some_and(|h| thinnest_width_m(&h.planes, &h.verts) < width_m)
}

/// The hull's width across its thinnest face normal (an upper bound of its least width).
fn thinnest_width_m(planes: &[Plane], verts: &[[f64; 3]]) -> f64 {
    planes
        .iter()
        .map(|pl| {
            let low = verts
                .iter()
                .map(|v| dot(pl.normal, *v))
                .fold(f64::INFINITY, f64::min);
            pl.offset - low
        })
        .fold(f64::INFINITY, f64::min)
}

/// How far `p` lies outside a convex piece (0 inside): the largest signed face distance,
/// a lower bound of the Euclidean distance that equals it wherever a face is nearest.
fn outside_m(o: &Original, p: [f64; 3]) -> f64 {
    o.planes
        .iter()
        .map(|pl| dot(pl.normal, p) - pl.offset)
        .fold(0.0, f64::max)
}

/// Merges two pieces at a time, the pair whose merged hull strays least first, while that
/// hull strays at most `merge.tolerance_m` outside the union of all the original pieces
/// and has at most `merge.max_vertices` vertices. Degenerate pieces are kept as they are.
/// Deterministic: ties go to the lower piece indices. [`PieceMerge::NONE`] (or one piece)
/// returns the pieces unchanged.
pub fn merge_convex_pieces(pieces: &[ConvexPiece], merge: PieceMerge) -> Vec<ConvexPiece> {
    let tolerance_m = merge.tolerance_m;
    if tolerance_m <= 0.0 || pieces.len() < 2 || thinner_than(pieces, merge.min_width_m) {
        return pieces.to_vec();
    }
    let mut originals = Vec::with_capacity(pieces.len());
    let mut current: Vec<Option<Current>> = Vec::with_capacity(pieces.len());
    let mut kept = Vec::new();
    for piece in pieces {
        let Some(Sampled { planes, .. }) = hull_planes_and_samples(piece) else {
            kept.push(piece.clone());
            continue;
        };
        let (lo, hi) = bounds(&piece.points_m);
        current.push(Some(Current {
            points: piece.points_m.clone(),
            originals: vec![originals.len()],
            lo,
            hi,
        }));
        originals.push(Original { planes, lo, hi });
    }
    let mut pairs: BTreeMap<(usize, usize), f64> = BTreeMap::new();
    for i in 0..current.len() {
        for j in i + 1..current.len() {
            consider(&current, &originals, (i, j), merge, &mut pairs);
        }
    }
    loop {
        let best = pairs
            .iter()
            .min_by(|a, b| a.1.total_cmp(b.1).then(a.0.cmp(b.0)))
            .map(|(&pair, _)| pair);
        let Some((i, j)) = best else { break };
        let (Some(a), Some(b)) = (current[i].take(), current[j].take()) else {
            unreachable!("pairs name live pieces only");
        };
        pairs.retain(|&(x, y), _| x != i && y != i && x != j && y != j);
        current[i] = Some(union(a, b));
        for k in 0..current.len() {
            if k != i && current[k].is_some() {
                consider(
                    &current,
                    &originals,
                    (i.min(k), i.max(k)),
                    merge,
                    &mut pairs,
                );
            }
        }
    }
    current
        .into_iter()
        .flatten()
        .map(|c| ConvexPiece { points_m: c.points })
        .chain(kept)
        .collect()
}

fn union(a: Current, b: Current) -> Current {
    let mut points = a.points;
    points.extend(b.points);
    let mut originals = a.originals;
    originals.extend(b.originals);
    let lo = [0, 1, 2].map(|k| a.lo[k].min(b.lo[k]));
    let hi = [0, 1, 2].map(|k| a.hi[k].max(b.hi[k]));
    // Only the merged hull's own vertices are kept: the inner points add nothing.
    let piece = ConvexPiece { points_m: points };
    let points = match piece.hull() {
        Some(h) => h
            .verts
            .iter()
            .map(|v| v.map(|x| x as f32))
            .collect::<Vec<_>>(),
        None => piece.points_m,
    };
    Current {
        points,
        originals,
        lo,
        hi,
    }
}

/// Records the pair `(i, j)` (i < j) with its stray when it is within tolerance.
fn consider(
    current: &[Option<Current>],
    originals: &[Original],
    (i, j): (usize, usize),
    merge: PieceMerge,
    pairs: &mut BTreeMap<(usize, usize), f64>,
) {
    let tolerance_m = merge.tolerance_m;
    let (Some(a), Some(b)) = (&current[i], &current[j]) else {
        return;
    };
    let apart = (0..3).any(|k| a.lo[k] > b.hi[k] + tolerance_m || b.lo[k] > a.hi[k] + tolerance_m);
    if apart {
        return;
    }
    if let Some(stray) = merged_stray_m(a, b, originals, merge) {
        pairs.insert((i, j), stray);
    }
}

/// The largest distance of the merged hull's sample points outside the union of all the
/// originals; `None` once it passes the tolerance, or when the merged hull is degenerate or has
/// too many vertices.
fn merged_stray_m(
    a: &Current,
    b: &Current,
    originals: &[Original],
    merge: PieceMerge,
) -> Option<f64> {
    let tolerance_m = merge.tolerance_m;
    let mut points = a.points.clone();
    points.extend_from_slice(&b.points);
    let Sampled { samples, verts, .. } =
        hull_planes_and_samples(&ConvexPiece { points_m: points })?;
    if verts.len() > merge.max_vertices {
        return None;
    }
    // The pieces' own originals first: most samples lie on one of them (distance 0).
    let order: Vec<usize> = a
        .originals
        .iter()
        .chain(&b.originals)
        .copied()
        .chain(0..originals.len())
        .collect();
    let mut worst: f64 = 0.0;
    for p in samples {
        // Only whether this sample raises the worst matters: stop once it cannot.
        let mut d = f64::INFINITY;
        for &k in &order {
            let o = &originals[k];
            let reach = d.min(tolerance_m);
            if (0..3).any(|i| p[i] < o.lo[i] - reach || p[i] > o.hi[i] + reach) {
                continue;
            }
            d = d.min(outside_m(o, p));
            if d <= worst {
                break;
            }
        }
        worst = worst.max(d);
        if worst > tolerance_m {
            return None;
        }
    }
    Some(worst)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cuboid(lo: [f32; 3], hi: [f32; 3]) -> ConvexPiece {
        let mut points_m = Vec::new();
        for &x in &[lo[0], hi[0]] {
            for &y in &[lo[1], hi[1]] {
                for &z in &[lo[2], hi[2]] {
                    points_m.push([x, y, z]);
                }
            }
        }
        ConvexPiece { points_m }
    }

    /// A 100 x 40 mm box of height `z_m` cut in two halves across its length.
    fn box_halves(z_m: f32) -> [ConvexPiece; 2] {
        [
            cuboid([0.0, 0.0, 0.0], [0.05, 0.04, z_m]),
            cuboid([0.05, 0.0, 0.0], [0.1, 0.04, z_m]),
        ]
    }

    const MM: PieceMerge = PieceMerge {
        tolerance_m: 0.001,
        min_width_m: 0.0,
        max_vertices: 64,
    };

    fn inside_any(pieces: &[ConvexPiece], p: [f32; 3]) -> bool {
        pieces.iter().any(|c| c.contains_point(p, 1e-6))
    }

    #[test]
    fn two_halves_of_a_box_become_the_box() {
        let halves = box_halves(0.03);
        let merged = merge_convex_pieces(&halves, MM);
        assert_eq!(merged.len(), 1);
        assert_eq!(merged[0].points_m.len(), 8, "only the box's corners stay");
        assert!((merged[0].volume_m3() - 0.1 * 0.04 * 0.03).abs() < 1e-9);
    }

    #[test]
    fn an_l_is_not_filled_in() {
        // Two 10 mm bars meeting at a corner: their hull would fill a 40 mm triangle.
        let l = [
            cuboid([0.0, 0.0, 0.0], [0.05, 0.01, 0.01]),
            cuboid([0.0, 0.01, 0.0], [0.01, 0.05, 0.01]),
        ];
        assert_eq!(merge_convex_pieces(&l, MM), l.to_vec());
        // With a tolerance wider than the notch it is.
        let loose = PieceMerge {
            tolerance_m: 0.05,
            ..MM
        };
        assert_eq!(merge_convex_pieces(&l, loose).len(), 1);
    }

    #[test]
    fn a_ring_keeps_its_hole() {
        // A square ring of four bars around a 40 mm hole: the sides merge with nothing.
        let ring = [
            cuboid([0.0, 0.0, 0.0], [0.06, 0.01, 0.01]),
            cuboid([0.0, 0.05, 0.0], [0.06, 0.06, 0.01]),
            cuboid([0.0, 0.01, 0.0], [0.01, 0.05, 0.01]),
            cuboid([0.05, 0.01, 0.0], [0.06, 0.05, 0.01]),
        ];
        let merged = merge_convex_pieces(&ring, MM);
        assert!(
            !inside_any(&merged, [0.03, 0.03, 0.005]),
            "the hole stays empty"
        );
        assert!(inside_any(&merged, [0.005, 0.005, 0.005]));
    }

    #[test]
    fn a_split_bar_merges_back_whatever_the_order_and_none_changes_nothing() {
        // A bar cut into five: one piece again; the same pieces in another order give the
        // same shape; no merging gives the pieces back.
        let bar: Vec<ConvexPiece> = (0..5)
            .map(|k| {
                let x = k as f32 * 0.02;
                cuboid([x, 0.0, 0.0], [x + 0.02, 0.01, 0.01])
            })
            .collect();
        let merged = merge_convex_pieces(&bar, MM);
        assert_eq!(merged.len(), 1);
        let mut reversed = bar.clone();
        reversed.reverse();
        let again = merge_convex_pieces(&reversed, MM);
        assert!((again[0].volume_m3() - merged[0].volume_m3()).abs() < 1e-12);
        assert_eq!(merge_convex_pieces(&bar, MM), merge_convex_pieces(&bar, MM));
        assert_eq!(merge_convex_pieces(&bar, PieceMerge::NONE), bar);
    }

    #[test]
    fn the_vertex_cap_stops_a_merge() {
        let halves = box_halves(0.03);
        let capped = PieceMerge {
            max_vertices: 7,
            ..MM
        };
        assert_eq!(merge_convex_pieces(&halves, capped).len(), 2);
    }

    #[test]
    fn a_thin_object_keeps_its_pieces() {
        // A 5 mm plate cut in two merges when thin objects may, and not under a 15 mm floor.
        let halves = box_halves(0.005);
        assert_eq!(merge_convex_pieces(&halves, MM).len(), 1);
        let floor = PieceMerge {
            min_width_m: 0.015,
            ..MM
        };
        assert_eq!(merge_convex_pieces(&halves, floor).len(), 2);
    }
}
