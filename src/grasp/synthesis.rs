//! Grasp synthesis from the object's surface at its settled pose.
//!
//! Input: world-frame surface points with outward normals, sampled (seeded, area-weighted)
//! from the object's surface placed at the pose the physics world settled it in: a scan's
//! collision pieces (`surface.rs`: the shapes the pads will touch, which its textured mesh
//! does not follow), a proxy's visual mesh ([`sample_surface`]; its pieces are built from
//! the same parts). A depth-image point cloud from the chosen crop is the
//! alternative; the object's own shape is used because it also covers the far side (a single
//! view sees about half of it, so antipodal checks and finger-clearance checks on the hidden
//! side would be guesses) and because this stage must not depend on the renderer; the pose is
//! the simulator's settled pose, the same information a pose estimator would give.
//!
//! Candidates: top-down grasps (approach straight down) at yaws every 15°, and side grasps
//! (approach horizontal) from the robot's side and along the principal axes, each at several
//! positions along the finger-width axis (the object's principal axes decide the spread) and
//! several depths. Along the closing axis the points in the finger slab are split into
//! clusters separated by gaps a finger fits in; any run of clusters narrower than the stroke
//! is a candidate (so a mug is taken across its body or by one wall of its rim). Candidates
//! whose open fingers or palm would sweep through the object, or whose fingertips would go
//! below the table top, are rejected; the rest are scored by antipodal quality (outward
//! normals at the two finger contacts against the closing direction), clearance and
//! distance from the object's centre, best first. Reachability is judged afterwards by IK.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// The gripper's geometry, as a robot profile gives it (`[gripper]`).
pub use crate::assets::GripperGeometry;
use crate::assets::Mesh;

/// A surface sample of an object in the world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// Position (m).
    pub p: Point3<f64>,
    /// Outward unit normal.
    pub n: Vector3<f64>,
}

/// How a candidate approaches.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ApproachKind {
    /// Straight down.
    TopDown,
    /// Horizontally.
    Side,
}

/// A grasp candidate.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspCandidate {
    /// Where the TCP goes (z along the approach, y along the closing direction).
    pub world_from_tcp: Isometry3<f64>,
    /// Top-down or side.
    pub kind: ApproachKind,
    /// Object width between the contacts (m).
    pub width_m: f64,
    /// Width between the pads the gripper opens to before it approaches (m): the width
    /// plus [`SynthesisConfig::preshape_margin_m`] on each side, at most the stroke.
    pub opening_m: f64,
    /// Antipodal quality in [0, 1]: 1 when both contact normals are along the closing axis.
    pub antipodal: f64,
    /// Overall score (higher is better).
    pub score: f64,
}

/// Samples `count` surface points (area-weighted, seeded) from `meshes` (object frame) placed
/// at `world_from_object`; normals from the triangles' winding (counter-clockwise outward).
pub fn sample_surface(
    meshes: &[Mesh],
    world_from_object: &Isometry3<f64>,
    count: usize,
    seed: u64,
) -> Vec<SurfacePoint> {
    let mut tris: Vec<([Point3<f64>; 3], Vector3<f64>, f64)> = Vec::new();
    for m in meshes {
        // Each vertex moved into the world once, not once per triangle that uses it.
        let world: Vec<Point3<f64>> = m
            .positions_m
            .iter()
            .map(|a| world_from_object * Point3::new(a[0] as f64, a[1] as f64, a[2] as f64))
            .collect();
        for t in m.indices.chunks_exact(3) {
            let (Some(&p0), Some(&p1), Some(&p2)) = (
                world.get(t[0] as usize),
                world.get(t[1] as usize),
                world.get(t[2] as usize),
            ) else {
                continue;
            };
            let c = (p1 - p0).cross(&(p2 - p0));
            let area = c.norm() / 2.0;
            if area > 1e-12 {
                tris.push(([p0, p1, p2], c / (2.0 * area), area));
            }
        }
    }
    let total: f64 = tris.iter().map(|t| t.2).sum();
    if tris.is_empty() || total <= 0.0 {
        return Vec::new();
    }
    let mut cum = Vec::with_capacity(tris.len());
    let mut acc = 0.0;
    for t in &tris {
        acc += t.2;
        cum.push(acc);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            let r = rng.random::<f64>() * total;
            let k = cum.partition_point(|&c| c < r).min(tris.len() - 1);
            let (p, n, _) = &tris[k];
            let (mut a, mut b): (f64, f64) = (rng.random(), rng.random());
            if a + b > 1.0 {
                a = 1.0 - a;
                b = 1.0 - b;
            }
            SurfacePoint {
                p: p[0] + (p[1] - p[0]) * a + (p[2] - p[0]) * b,
                n: *n,
            }
        })
        .collect()
}

/// Centroid and principal axes (columns, largest spread first) of the points.
pub fn principal_axes(points: &[SurfacePoint]) -> (Point3<f64>, Matrix3<f64>) {
    let n = points.len().max(1) as f64;
    let c = points.iter().fold(Vector3::zeros(), |a, s| a + s.p.coords) / n;
    let mut cov = Matrix3::zeros();
    for s in points {
        let d = s.p.coords - c;
        cov += d * d.transpose();
    }
    cov /= n;
    let eig = SymmetricEigen::new(cov);
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let axes = Matrix3::from_columns(&[
        eig.eigenvectors.column(idx[0]).into_owned(),
        eig.eigenvectors.column(idx[1]).into_owned(),
        eig.eigenvectors.column(idx[2]).into_owned(),
    ]);
    (Point3::from(c), axes)
}

/// A point in a candidate frame: (u along TCP x, v along closing y, w along approach z),
/// relative to the object's centroid, with its normal's v component.
#[derive(Clone, Copy)]
struct Local {
    u: f64,
    v: f64,
    w: f64,
    nv: f64,
}

/// Settings of [`synthesize`].
#[derive(Clone, Debug, PartialEq)]
pub struct SynthesisConfig {
    /// The gripper (default: the bundled 2F-85-like gripper's; [`super::grasp_object`]
    /// plans with the world's robot profile's, [`crate::sim::World::robot_profile`]).
    pub gripper: GripperGeometry,
    /// Clearance kept between open fingers / palm and the object while approaching (m).
    pub clearance_m: f64,
    /// Lowest allowed fingertip height above the table top (m).
    pub tip_above_table_m: f64,
    /// Lowest allowed TCP height above the table for side grasps (m): the palm and wrist
    /// must pass over the table.
    pub side_min_height_m: f64,
    /// Most candidates returned.
    pub max_candidates: usize,
    /// Depth of the contact zone on each side (m): the samples within this of the
    /// outermost one along the closing axis are the ones a pad touches, and their normals
    /// give the antipodal quality (at most a quarter of the width, so that on a thin rod the
    /// two sides stay apart). Deeper zones take in faces the pad never meets (the top face
    /// of a comb beside its edge) and blur the normals.
    pub contact_window_m: f64,
    /// Lowest antipodal quality (mean normal along the closing axis, the worse side) kept.
    pub min_antipodal: f64,
    /// Score lost per metre between the TCP and the object's centroid across the approach:
    /// grasps far from the middle turn in the pads or squeeze the object out sideways.
    pub off_centre_weight_per_m: f64,
    /// How far each open finger's pad stands outside its contact on the approach (m): the
    /// gripper opens to the planned width plus twice this, not to its whole stroke, so
    /// that a finger does not land on the far side of a ring, in a pot beside its handle,
    /// or on a neighbour.
    pub preshape_margin_m: f64,
}

impl Default for SynthesisConfig {
    fn default() -> Self {
        Self {
            gripper: GripperGeometry::default(),
            clearance_m: 0.004,
            tip_above_table_m: 0.001,
            side_min_height_m: 0.075,
            max_candidates: 40,
            contact_window_m: 0.001,
            min_antipodal: 0.35,
            off_centre_weight_per_m: 12.0,
            preshape_margin_m: 0.012,
        }
    }
}

/// Grasp candidates for the object whose surface is `points`, resting on a table whose top
/// is at `table_top_z_m`; the robot base at `robot_xy_m` decides which side grasps face it.
/// Best first; empty when nothing fits the gripper.
pub fn synthesize(
    points: &[SurfacePoint],
    table_top_z_m: f64,
    robot_xy_m: [f64; 2],
    cfg: &SynthesisConfig,
) -> Vec<GraspCandidate> {
    if points.len() < 10 {
        return Vec::new();
    }
    let (centroid, axes) = principal_axes(points);
    let mut frames = top_down_frames(&axes);
    frames.extend(side_frames(centroid, &axes, robot_xy_m));
    let mut out = Vec::new();
    for (kind, a, c) in frames {
        let frame = ApproachFrame {
            kind,
            a,
            c,
            x: c.cross(&a),
            centroid,
            // Table along the approach frame: world z = centroid.z - w * (a.z) ... for
            // top-down w grows downwards; for side grasps the table limits TCP height.
            centre_height: centroid.z - table_top_z_m,
        };
        let local = to_local(points, &frame);
        for u0 in finger_positions(&local) {
            if kind == ApproachKind::Side {
                // u is vertical (x = c × a points up or down); the TCP height is centroid.z +
                // u0 * x.z.
                let h = frame.centre_height + u0 * frame.x.z;
                if h < cfg.side_min_height_m {
                    continue;
                }
            }
            candidates_at(&local, &frame, u0, cfg, &mut out);
        }
    }
    out.sort_by(|p, q| q.score.total_cmp(&p.score));
    without_near_duplicates(out, cfg.max_candidates)
}

/// One approach being tried: its kind, approach `a` and closing `c` directions and the
/// finger-width axis `x = c × a` (world), about the points' centroid, `centre_height` (m)
/// above the table.
struct ApproachFrame {
    kind: ApproachKind,
    a: Vector3<f64>,
    c: Vector3<f64>,
    x: Vector3<f64>,
    centroid: Point3<f64>,
    centre_height: f64,
}

/// Top-down approaches: closing direction horizontal at yaws every 15 degrees over a half
/// turn, plus the horizontal principal directions.
fn top_down_frames(axes: &Matrix3<f64>) -> Vec<(ApproachKind, Vector3<f64>, Vector3<f64>)> {
    let down = -Vector3::z();
    let mut yaws: Vec<f64> = (0..12)
        .map(|k| k as f64 * std::f64::consts::PI / 12.0)
        .collect();
    for k in 0..2 {
        let a = axes.column(k);
        if a.x.hypot(a.y) > 0.3 {
            yaws.push(a.y.atan2(a.x) + std::f64::consts::FRAC_PI_2);
            yaws.push(a.y.atan2(a.x));
        }
    }
    yaws.iter()
        .map(|y| {
            (
                ApproachKind::TopDown,
                down,
                Vector3::new(y.cos(), y.sin(), 0.0),
            )
        })
        .collect()
}

/// Side approaches: horizontal approaches facing away from the robot, closing horizontally,
/// each also pitched 30 degrees down.
fn side_frames(
    centroid: Point3<f64>,
    axes: &Matrix3<f64>,
    robot_xy_m: [f64; 2],
) -> Vec<(ApproachKind, Vector3<f64>, Vector3<f64>)> {
    let to_obj = Vector3::new(centroid.x - robot_xy_m[0], centroid.y - robot_xy_m[1], 0.0);
    let base_yaw = to_obj.y.atan2(to_obj.x);
    let mut side_yaws: Vec<f64> = [-0.9, -0.45, 0.0, 0.45, 0.9]
        .iter()
        .map(|d| base_yaw + d)
        .collect();
    for k in 0..2 {
        let a = axes.column(k);
        if a.x.hypot(a.y) > 0.3 {
            for s in [1.0, -1.0] {
                let y = (s * a.y).atan2(s * a.x);
                let mut d = y - base_yaw;
                d = (d + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
                    - std::f64::consts::PI;
                if d.abs() < 1.2 {
                    side_yaws.push(y);
                }
            }
        }
    }
    let mut frames = Vec::new();
    for y in &side_yaws {
        // Horizontal, and pitched 30 degrees down (easier for the wrist to reach).
        for pitch in [0.0f64, std::f64::consts::FRAC_PI_6] {
            let a = Vector3::new(y.cos() * pitch.cos(), y.sin() * pitch.cos(), -pitch.sin());
            let c = Vector3::new(-y.sin(), y.cos(), 0.0);
            frames.push((ApproachKind::Side, a, c));
        }
    }
    frames
}

/// The points in the approach frame: `u` along `x`, `v` along the closing axis, `w` along
/// the approach, from the centroid.
fn to_local(points: &[SurfacePoint], frame: &ApproachFrame) -> Vec<Local> {
    let (x, c, a) = (frame.x, frame.c, frame.a);
    // Plain arithmetic: this runs for every point of every frame.
    let (xa, ca, aa) = ([x.x, x.y, x.z], [c.x, c.y, c.z], [a.x, a.y, a.z]);
    let o = [frame.centroid.x, frame.centroid.y, frame.centroid.z];
    let mut local: Vec<Local> = Vec::with_capacity(points.len());
    for s in points {
        let d = [s.p.x - o[0], s.p.y - o[1], s.p.z - o[2]];
        local.push(Local {
            u: d[0] * xa[0] + d[1] * xa[1] + d[2] * xa[2],
            v: d[0] * ca[0] + d[1] * ca[1] + d[2] * ca[2],
            w: d[0] * aa[0] + d[1] * aa[1] + d[2] * aa[2],
            nv: s.n.x * ca[0] + s.n.y * ca[1] + s.n.z * ca[2],
        });
    }
    local
}

/// Positions along the finger-width axis: the middle, and towards the ends of long objects.
fn finger_positions(local: &[Local]) -> Vec<f64> {
    let (umin, umax) = local
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), l| {
            (lo.min(l.u), hi.max(l.u))
        });
    let span_u = umax - umin;
    let mut u0s = vec![(umin + umax) / 2.0];
    let mut more = vec![0.0];
    if span_u > 0.06 {
        more.extend([0.3, 0.7].map(|f| umin + span_u * f));
    }
    // Positions closer than 5 mm to one already taken give the same grasps.
    for u in more {
        if u0s.iter().all(|t| (t - u).abs() > 0.005) {
            u0s.push(u);
        }
    }
    u0s
}

/// The candidates of one approach frame at finger position `u0`, at three depths, each pair
/// of point clusters along the closing axis that fits the stroke, appended to `out`.
fn candidates_at(
    local: &[Local],
    frame: &ApproachFrame,
    u0: f64,
    cfg: &SynthesisConfig,
    out: &mut Vec<GraspCandidate>,
) {
    let g = &cfg.gripper;
    // Every test of a candidate at u0 (finger and palm sweeps, contacts) looks only at
    // points within the palm's or a finger's half width of u0: take those once.
    let reach = g.palm_half_xy_m[0].max(g.finger_width_m / 2.0) + cfg.clearance_m;
    let near: Vec<Local> = local
        .iter()
        .filter(|l| (l.u - u0).abs() < reach)
        .copied()
        .collect();
    // Sorted along the closing axis once; the slabs below keep that order.
    let mut column: Vec<&Local> = near
        .iter()
        .filter(|l| (l.u - u0).abs() < g.finger_width_m / 2.0 + cfg.clearance_m)
        .collect();
    column.sort_by(|p, q| p.v.total_cmp(&q.v));
    if column.len() < 6 {
        return;
    }
    let w_front = column.iter().map(|l| l.w).fold(f64::INFINITY, f64::min);
    let w_back = column.iter().map(|l| l.w).fold(f64::NEG_INFINITY, f64::max);
    let mut last_w0 = f64::NAN;
    for depth in [0.045, 0.03, 0.015] {
        let mut w0 = w_front + depth;
        if frame.kind == ApproachKind::TopDown {
            // Fingertip (w0 + tip) must stay above the table: world z of the tip =
            // centroid.z - (w0 + tip_z).
            let w_max = frame.centre_height - g.tip_z_m - cfg.tip_above_table_m;
            if w0 > w_max {
                w0 = w_max;
            }
        }
        // On low objects the table clamps several depths to the same one.
        if w0 < w_front - g.pad_half_length_m || (w0 - last_w0).abs() < 1e-4 {
            continue;
        }
        last_w0 = w0;
        // Points between the pads' reach: finger length from palm face to tip.
        let slab: Vec<&Local> = column
            .iter()
            .copied()
            .filter(|l| (l.u - u0).abs() < g.finger_width_m / 2.0)
            .filter(|l| l.w > w0 + g.palm_z_m && l.w < w0 + g.tip_z_m)
            .collect();
        if slab.len() < 4 {
            continue;
        }
        // Clusters along v separated by gaps a finger fits through.
        let gap = g.finger_thickness_m + 2.0 * cfg.clearance_m + 0.004;
        let mut clusters: Vec<(f64, f64)> = Vec::new();
        for l in &slab {
            match clusters.last_mut() {
                Some(cl) if l.v - cl.1 < gap => cl.1 = l.v,
                _ => clusters.push((l.v, l.v)),
            }
        }
        for i in 0..clusters.len() {
            for j in i..clusters.len() {
                let (vmin, vmax) = (clusters[i].0, clusters[j].1);
                let width = vmax - vmin;
                if width > g.stroke_m - 2.0 * cfg.clearance_m {
                    break;
                }
                let v0 = (vmin + vmax) / 2.0;
                let (kind, a, c, x) = (frame.kind, frame.a, frame.c, frame.x);
                if let Some(cand) = evaluate(
                    &near,
                    kind,
                    a,
                    c,
                    x,
                    frame.centroid,
                    u0,
                    v0,
                    w0,
                    width,
                    cfg,
                    w_back,
                ) {
                    out.push(cand);
                }
            }
        }
    }
}

/// The best `max` of `sorted` (best first) without near-duplicates: same kind, TCP within
/// 1 cm and closing within 10 degrees of one kept.
fn without_near_duplicates(sorted: Vec<GraspCandidate>, max: usize) -> Vec<GraspCandidate> {
    let mut kept: Vec<GraspCandidate> = Vec::new();
    for cand in sorted {
        let dup = kept.iter().any(|k| {
            k.kind == cand.kind
                && (k.world_from_tcp.translation.vector - cand.world_from_tcp.translation.vector)
                    .norm()
                    < 0.01
                && k.world_from_tcp
                    .rotation
                    .angle_to(&cand.world_from_tcp.rotation)
                    < 0.17
        });
        if !dup {
            kept.push(cand);
        }
        if kept.len() >= max {
            break;
        }
    }
    kept
}

#[allow(clippy::too_many_arguments)]
fn evaluate(
    local: &[Local],
    kind: ApproachKind,
    a: Vector3<f64>,
    c: Vector3<f64>,
    x: Vector3<f64>,
    centroid: Point3<f64>,
    u0: f64,
    v0: f64,
    w0: f64,
    width: f64,
    cfg: &SynthesisConfig,
    w_back: f64,
) -> Option<GraspCandidate> {
    let g = &cfg.gripper;
    let half_open = (width / 2.0 + cfg.preshape_margin_m).min(g.stroke_m / 2.0);
    let fw = g.finger_width_m / 2.0 + cfg.clearance_m;
    let mut left: Vec<f64> = Vec::new();
    let mut right: Vec<f64> = Vec::new();
    let mut pad_hits = 0usize;
    let vmax = v0 + width / 2.0;
    let vmin = v0 - width / 2.0;
    // At most a quarter of the width: on a thin rod both sides' zones would otherwise see its
    // whole circumference, and the normals average out.
    let window = (0.25 * width).min(cfg.contact_window_m);
    for l in local {
        let du = (l.u - u0).abs();
        let dv = l.v - v0;
        // Open fingers sweep from far away down to their final depth.
        if du < fw
            && dv.abs() > half_open - cfg.clearance_m
            && dv.abs() < half_open + g.finger_thickness_m + cfg.clearance_m
            && l.w < w0 + g.tip_z_m
        {
            return None;
        }
        // Palm sweep.
        if du < g.palm_half_xy_m[0] + cfg.clearance_m
            && dv.abs() < g.palm_half_xy_m[1] + cfg.clearance_m
            && l.w < w0 + g.palm_z_m + cfg.clearance_m
        {
            return None;
        }
        // Contacts: the extreme points of the run along the finger (pad or finger body).
        if du < g.finger_width_m / 2.0 && l.w > w0 + g.palm_z_m && l.w < w0 + g.tip_z_m {
            let on_pad = (l.w - w0).abs() < g.pad_half_length_m;
            if l.v > vmax - window && l.v <= vmax + 1e-9 {
                left.push(l.nv);
                pad_hits += usize::from(on_pad);
            } else if l.v < vmin + window && l.v >= vmin - 1e-9 {
                right.push(-l.nv);
                pad_hits += usize::from(on_pad);
            }
        }
    }
    if left.is_empty() || right.is_empty() {
        return None;
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let antipodal = mean(&left).min(mean(&right)).clamp(0.0, 1.0);
    if antipodal < cfg.min_antipodal {
        return None;
    }
    let tcp = centroid + x * u0 + c * v0 + a * w0;
    let off_centre = ((u0).powi(2) + (v0).powi(2)).sqrt();
    let clearance = (g.stroke_m - width) / g.stroke_m;
    // How far the pads reach into the object along the approach (more is firmer).
    let _ = w_back;
    let pad_cover = (pad_hits as f64 / 20.0).min(1.0);
    let score = 1.5 * antipodal + 0.4 * clearance + 0.3 * pad_cover
        - cfg.off_centre_weight_per_m * off_centre
        + if kind == ApproachKind::TopDown {
            0.3
        } else {
            0.0
        };
    let rot = Rotation3::from_basis_unchecked(&[x, c, a]);
    Some(GraspCandidate {
        world_from_tcp: Isometry3::from_parts(
            tcp.coords.into(),
            UnitQuaternion::from_rotation_matrix(&rot),
        ),
        kind,
        width_m: width,
        opening_m: 2.0 * half_open,
        antipodal,
        score,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Area-uniform samples of a cylinder's side (radius `r`, height `h`) standing at `xy`
    /// on a table at `top` (no caps: the sides are what the fingers touch).
    fn cylinder(r: f64, h: f64, xy: [f64; 2], top: f64, n: usize) -> Vec<SurfacePoint> {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        (0..n)
            .map(|_| {
                let t = rng.random::<f64>() * std::f64::consts::TAU;
                let z = rng.random::<f64>() * h;
                SurfacePoint {
                    p: Point3::new(xy[0] + r * t.cos(), xy[1] + r * t.sin(), top + z),
                    n: Vector3::new(t.cos(), t.sin(), 0.0),
                }
            })
            .collect()
    }

    #[test]
    fn a_can_is_taken_across_its_body() {
        let pts = cylinder(0.033, 0.10, [0.5, 0.1], 0.72, 3000);
        let c = synthesize(&pts, 0.72, [0.0, 0.0], &SynthesisConfig::default());
        let best = c.first().expect("a 66 mm can fits the 85 mm stroke");
        assert!(
            (best.width_m - 0.066).abs() < 0.002,
            "width {}",
            best.width_m
        );
        assert!(best.antipodal > 0.8, "antipodal {}", best.antipodal);
    }

    #[test]
    fn a_thin_rod_keeps_its_contact_normals_apart() {
        // A 3.3 mm rod lying along x: the contact zones must not both cover its whole
        // circumference (then the normals average out and antipodal quality is ~0).
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let r = 0.00165;
        let pts: Vec<SurfacePoint> = (0..3000)
            .map(|_| {
                let t = rng.random::<f64>() * std::f64::consts::TAU;
                let x = rng.random::<f64>() * 0.07;
                SurfacePoint {
                    p: Point3::new(0.45 + x, 0.0 + r * t.cos(), 0.72 + r + r * t.sin()),
                    n: Vector3::new(0.0, t.cos(), t.sin()),
                }
            })
            .collect();
        let c = synthesize(&pts, 0.72, [0.0, 0.0], &SynthesisConfig::default());
        let best = c.first().expect("a 3.3 mm rod is graspable");
        assert!(best.antipodal > 0.6, "antipodal {}", best.antipodal);
        // Taken straight across (closing at an angle to the rod, the slab spans more of it).
        let across = c
            .iter()
            .find(|k| k.width_m < 0.005)
            .expect("a grasp across the rod");
        assert!(across.antipodal > 0.6, "antipodal {}", across.antipodal);
    }

    #[test]
    fn a_flat_bar_is_judged_by_its_edges_not_its_top_face() {
        // A comb-like bar (180 x 35 x 4 mm) lying flat: the pads touch its 4 mm side faces.
        // Its top face beside the edges faces up, away from the pads; a contact zone deep
        // enough to take it in would halve the antipodal quality of a good grasp.
        let (half, top) = (Vector3::new(0.09, 0.0175, 0.002), 0.72);
        let centre = Point3::new(0.5, 0.0, top + half.z);
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let area = [half.y * half.z, half.x * half.z, half.x * half.y];
        let total: f64 = area.iter().sum();
        let pts: Vec<SurfacePoint> = (0..3000)
            .map(|_| {
                let r = rng.random::<f64>() * total;
                let axis = if r < area[0] {
                    0
                } else if r < area[0] + area[1] {
                    1
                } else {
                    2
                };
                let sign = if rng.random::<bool>() { 1.0 } else { -1.0 };
                let mut d = Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                d[axis] = sign;
                let mut n = Vector3::zeros();
                n[axis] = sign;
                SurfacePoint {
                    p: centre + d.component_mul(&half),
                    n,
                }
            })
            .collect();
        let c = synthesize(&pts, top, [0.0, 0.0], &SynthesisConfig::default());
        let best = c.first().expect("a 35 mm wide bar fits the stroke");
        assert!(
            (best.width_m - 0.035).abs() < 0.002,
            "width {}",
            best.width_m
        );
        // A 4 mm contact zone measured 0.47 here: the top face's normals beside the edges.
        assert!(best.antipodal > 0.7, "antipodal {}", best.antipodal);
    }

    #[test]
    fn a_ring_is_taken_across_its_band_with_the_fingers_preshaped() {
        // A scrunchie-like ring lying flat (centre radius 31 mm, band radius 9 mm, 80 mm
        // across): wide open, a finger would land on the far side of the ring; opened to the
        // band's width plus the pre-shape margin, one finger goes down the hole.
        let (big, small, top) = (0.031, 0.009, 0.72);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let pts: Vec<SurfacePoint> = (0..4000)
            .map(|_| {
                let (a, b) = (
                    rng.random::<f64>() * std::f64::consts::TAU,
                    rng.random::<f64>() * std::f64::consts::TAU,
                );
                let n = Vector3::new(b.cos() * a.cos(), b.cos() * a.sin(), b.sin());
                let centre = Point3::new(0.5 + big * a.cos(), big * a.sin(), top + small);
                SurfacePoint {
                    p: centre + n * small,
                    n,
                }
            })
            .collect();
        let cfg = SynthesisConfig::default();
        let c = synthesize(&pts, top, [0.0, 0.0], &cfg);
        let best = c.first().expect("the band fits between the pads");
        assert!(
            (best.width_m - 2.0 * small).abs() < 0.003,
            "width {}",
            best.width_m
        );
        let opening = best.width_m + 2.0 * cfg.preshape_margin_m;
        assert!(
            (best.opening_m - opening).abs() < 1e-9,
            "opening {}",
            best.opening_m
        );
        assert!(best.opening_m < cfg.gripper.stroke_m);
        let wide_open = SynthesisConfig {
            preshape_margin_m: 1.0,
            ..SynthesisConfig::default()
        };
        assert!(synthesize(&pts, top, [0.0, 0.0], &wide_open).is_empty());
    }
}
