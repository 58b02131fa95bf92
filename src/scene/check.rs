//! Semantic checks: the file-level ones run by `load_scene`, and the cross-file ones
//! (`check_scene`) that need facts from other files, passed in as a [`SceneContext`].

use std::collections::{BTreeMap, BTreeSet};

use super::error::Diagnostic;
use super::load::Diags;
use super::types::{CameraPose, Scene, look_at};

/// What the scene layer needs to know about one object class.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ClassInfo {
    /// Radius of the circle about the object origin that contains its footprint on the table
    /// (m), over every instance variation.
    pub footprint_radius_m: f64,
}

/// Facts from other files that the cross-file checks use; a higher layer fills it.
#[derive(Debug, Clone, Default)]
pub struct SceneContext {
    /// Known object classes by id. When empty, class names are not checked and objects are
    /// treated as points.
    pub classes: BTreeMap<String, ClassInfo>,
    /// The robot's movable arm joints in chain order: (name, lower, upper) limits in radians.
    /// `None`: home angles are not checked.
    pub arm_joint_limits_rad: Option<Vec<(String, f64, f64)>>,
}

impl SceneContext {
    /// Footprint radius of a class (0 when unknown).
    pub fn footprint_radius_m(&self, class: &str) -> f64 {
        self.classes
            .get(class)
            .map_or(0.0, |c| c.footprint_radius_m)
    }
}

/// Number of table-top sample points per side for the camera visibility check.
const TABLE_SAMPLES: usize = 5;

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// The file-level semantic checks (ranges, geometry, uniqueness).
pub(crate) fn file_checks(s: &Scene, d: &mut Diags<'_>) {
    if s.name.trim().is_empty() {
        d.push("name", "is empty: expected a short scene name");
    }
    let table_ok = table_checks(s, d);
    sim_checks(s, d);
    camera_checks(s, d, table_ok);
    // Robot: base and home angles need only be finite (checked generically); the home angles'
    // count and limits are checked in check_scene.
    placed_checks(s, d, table_ok);
    sample_checks(s, d, table_ok);
}

/// The table's sizes and friction; whether its top is well defined (for the checks that
/// place things on it).
fn table_checks(s: &Scene, d: &mut Diags<'_>) -> bool {
    let t = &s.table;
    for i in 0..2 {
        d.positive(
            &format!("table.size_xy_m[{i}]"),
            t.size_xy_m[i],
            "the table size (m)",
        );
    }
    d.positive(
        "table.top_height_m",
        t.top_height_m,
        "the table top height (m)",
    );
    d.positive(
        "table.thickness_m",
        t.thickness_m,
        "the table thickness (m)",
    );
    if t.thickness_m.is_finite()
        && t.top_height_m.is_finite()
        && t.thickness_m > t.top_height_m
        && t.top_height_m > 0.0
    {
        d.push(
            "table.thickness_m",
            format!(
                "{} is thicker than the top is high ({} m): expected thickness_m <= top_height_m",
                t.thickness_m, t.top_height_m
            ),
        );
    }
    d.range(
        "table.friction",
        t.friction,
        (0.0, 2.0),
        (false, false),
        "a friction coefficient",
    );
    finite(&t.center_xy_m)
        && finite(&t.size_xy_m)
        && t.top_height_m.is_finite()
        && t.size_xy_m.iter().all(|v| *v > 0.0)
}

/// The table top as a message fragment.
fn table_rect(s: &Scene) -> String {
    let (lo, hi) = s.table.top_rect();
    format!(
        "x in [{:.3}, {:.3}] and y in [{:.3}, {:.3}] (the table top)",
        lo[0], hi[0], lo[1], hi[1]
    )
}

fn sim_checks(s: &Scene, d: &mut Diags<'_>) {
    d.range(
        "sim.dt_s",
        s.sim.dt_s,
        (0.0, 0.05),
        (true, false),
        "the time step (s)",
    );
    if !(1..=64).contains(&s.sim.substeps) {
        d.push(
            "sim.substeps",
            format!(
                "{} is out of range: expected substeps in [1, 64]",
                s.sim.substeps
            ),
        );
    }
}

/// Camera names, poses and intrinsics, and that each sees enough of the table top.
fn camera_checks(s: &Scene, d: &mut Diags<'_>, table_ok: bool) {
    if s.cameras.is_empty() && d.list.iter().all(|x| !x.field.starts_with("cameras")) {
        d.push(
            "cameras",
            "no camera: expected at least one [[cameras]] table",
        );
    }
    let mut names = BTreeSet::new();
    for (i, c) in s.cameras.iter().enumerate() {
        if c.name.trim().is_empty() {
            d.push(
                &format!("cameras[{i}].name"),
                "is empty: expected a camera name",
            );
        } else if !names.insert(c.name.as_str()) {
            d.push(
                &format!("cameras[{i}].name"),
                format!(
                    "{:?} is already used by another camera: expected unique names",
                    c.name
                ),
            );
        }
        let pose_field = match c.pose {
            CameraPose::LookAt { .. } => "look_at_m",
            CameraPose::Matrix(_) => "world_from_camera",
        };
        let pose_ok = match &c.pose {
            CameraPose::LookAt {
                position_m,
                look_at_m,
                up,
            } => {
                finite(position_m)
                    && finite(look_at_m)
                    && finite(up)
                    && look_at(*position_m, *look_at_m, *up).is_some()
            }
            CameraPose::Matrix(_) => true,
        };
        let k = c.intrinsics();
        let intr_ok = finite(&[k.fx_px, k.fy_px, k.cx_px, k.cy_px, c.near_m, c.far_m])
            && k.fx_px > 0.0
            && k.fy_px > 0.0
            && c.near_m > 0.0
            && c.far_m > c.near_m
            && (16..=8192).contains(&c.width_px)
            && (16..=8192).contains(&c.height_px);
        if table_ok && pose_ok && intr_ok {
            camera_sees_table(s, d, i, pose_field);
        }
    }
}

/// Camera `i` sees at least a quarter of a grid of points on the table top.
fn camera_sees_table(s: &Scene, d: &mut Diags<'_>, i: usize, pose_field: &str) {
    let (c, t) = (&s.cameras[i], &s.table);
    let (lo, hi) = t.top_rect();
    let n = TABLE_SAMPLES;
    let mut seen = 0;
    for a in 0..n {
        for b in 0..n {
            let x = lo[0] + (hi[0] - lo[0]) * a as f64 / (n - 1) as f64;
            let y = lo[1] + (hi[1] - lo[1]) * b as f64 / (n - 1) as f64;
            seen += usize::from(c.sees([x, y, t.top_height_m]));
        }
    }
    if seen * 4 < n * n {
        let centre = [t.center_xy_m[0], t.center_xy_m[1], t.top_height_m];
        let where_centre = match c.project(centre) {
            Some([u, v]) => format!("the table centre projects to pixel ({u:.0}, {v:.0})"),
            None => "the table centre is behind the camera or beyond its clipping range".into(),
        };
        d.push(
            &format!("cameras[{i}].{pose_field}"),
            format!(
                "camera {:?} sees {seen} of {} sample points of the table top ({where_centre}, image {}x{}): expected at least a quarter of them inside the image",
                c.name,
                n * n,
                c.width_px,
                c.height_px
            ),
        );
    }
}

/// Explicit placements: a class, on the table top, at distinct positions.
fn placed_checks(s: &Scene, d: &mut Diags<'_>, table_ok: bool) {
    let (t, rect) = (&s.table, table_rect(s));
    for (i, p) in s.objects.placed.iter().enumerate() {
        if p.class.trim().is_empty() {
            d.push(
                &format!("objects.placed[{i}].class"),
                "is empty: expected an object class id",
            );
        }
        if table_ok && finite(&p.xy_m) && !t.contains_xy(p.xy_m) {
            d.push(
                &format!("objects.placed[{i}].xy_m"),
                format!("{:?} is off the table top: expected {rect}", p.xy_m),
            );
        }
        for (j, q) in s.objects.placed[..i].iter().enumerate() {
            if finite(&p.xy_m) && p.xy_m == q.xy_m {
                d.push(
                    &format!("objects.placed[{i}].xy_m"),
                    format!(
                        "{:?} is the position of objects.placed[{j}] ({:?}): expected distinct positions",
                        p.xy_m, q.class
                    ),
                );
            }
        }
    }
}

/// The sampled objects: spacing, a pool of distinct classes that can supply `count`, and a
/// region inside the table top.
fn sample_checks(s: &Scene, d: &mut Diags<'_>, table_ok: bool) {
    let (t, rect) = (&s.table, table_rect(s));
    if let Some(sm) = &s.objects.sample {
        let (rmin, rmax) = (sm.region_min_xy_m, sm.region_max_xy_m);
        d.range(
            "objects.sample.min_spacing_m",
            sm.min_spacing_m,
            (0.0, f64::INFINITY),
            (false, true),
            "a distance (m)",
        );
        let mut seen = BTreeSet::new();
        for (i, c) in sm.pool.iter().enumerate() {
            if !seen.insert(c.as_str()) {
                d.push(
                    &format!("objects.sample.pool[{i}]"),
                    format!("{c:?} appears more than once: expected each class once"),
                );
            }
        }
        if sm.count > seen.len() {
            d.push(
                "objects.sample.count",
                format!(
                    "{} is more than the pool can supply: objects are sampled without replacement and the pool has {} distinct classes",
                    sm.count,
                    seen.len()
                ),
            );
        }
        if finite(&rmin) && finite(&rmax) {
            if rmin[0] >= rmax[0] || rmin[1] >= rmax[1] {
                d.push(
                    "objects.sample.region_max_xy_m",
                    format!("{rmax:?} is not above region_min_xy_m {rmin:?} in both x and y: expected max > min"),
                );
            } else if table_ok && !(t.contains_xy(rmin) && t.contains_xy(rmax)) {
                let field = if t.contains_xy(rmin) {
                    "objects.sample.region_max_xy_m"
                } else {
                    "objects.sample.region_min_xy_m"
                };
                d.push(
                    field,
                    format!(
                        "region [{rmin:?}, {rmax:?}] is not inside the table top: expected both corners with {rect}"
                    ),
                );
            }
        }
    }
}

/// Cross-file checks: object classes exist (suggesting the three closest ids), explicit
/// placements do not overlap given the classes' footprints, the pool can supply `count` known
/// classes, and the home angles match the robot's arm joints and lie within their limits.
pub fn check_scene(scene: &Scene, ctx: &SceneContext) -> Vec<Diagnostic> {
    let mut d = Diags {
        file: &scene.source,
        spans: &scene.spans,
        list: Vec::new(),
    };
    let known = !ctx.classes.is_empty();
    let check_class = |d: &mut Diags<'_>, field: &str, class: &str| {
        if known && !ctx.classes.contains_key(class) {
            d.push(
                field,
                format!(
                    "unknown object class {class:?}: expected one of the known classes; closest: {}",
                    closest(class, ctx.classes.keys()).join(", ")
                ),
            );
        }
    };
    let placed = &scene.objects.placed;
    for (i, p) in placed.iter().enumerate() {
        check_class(&mut d, &format!("objects.placed[{i}].class"), &p.class);
    }
    if let Some(sm) = &scene.objects.sample {
        for (i, c) in sm.pool.iter().enumerate() {
            check_class(&mut d, &format!("objects.sample.pool[{i}]"), c);
        }
        if known {
            let supply: BTreeSet<&str> = sm
                .pool
                .iter()
                .filter(|c| ctx.classes.contains_key(c.as_str()))
                .map(String::as_str)
                .collect();
            let distinct: BTreeSet<&str> = sm.pool.iter().map(String::as_str).collect();
            if sm.count > supply.len() && sm.count <= distinct.len() {
                d.push(
                    "objects.sample.count",
                    format!(
                        "{} is more than the pool can supply: only {} of its classes are known and objects are sampled without replacement",
                        sm.count,
                        supply.len()
                    ),
                );
            }
        }
    }
    if known {
        for (i, p) in placed.iter().enumerate() {
            for (j, q) in placed[..i].iter().enumerate() {
                let (rp, rq) = (
                    ctx.footprint_radius_m(&p.class),
                    ctx.footprint_radius_m(&q.class),
                );
                let dist =
                    ((p.xy_m[0] - q.xy_m[0]).powi(2) + (p.xy_m[1] - q.xy_m[1]).powi(2)).sqrt();
                if dist < rp + rq && dist > 0.0 {
                    d.push(
                        &format!("objects.placed[{i}].xy_m"),
                        format!(
                            "{:?} ({}) is {dist:.3} m from objects.placed[{j}] ({}): their footprints (radii {rp:.3} m and {rq:.3} m) overlap: expected at least {:.3} m apart",
                            p.xy_m,
                            p.class,
                            q.class,
                            rp + rq
                        ),
                    );
                }
            }
        }
    }
    if let Some(limits) = &ctx.arm_joint_limits_rad {
        let home = &scene.robot.home_joints_rad;
        if home.len() != limits.len() {
            let names: Vec<&str> = limits.iter().map(|l| l.0.as_str()).collect();
            d.push(
                "robot.home_joints_rad",
                format!(
                    "has {} angles: expected {} (one per movable arm joint, in chain order: {})",
                    home.len(),
                    limits.len(),
                    names.join(", ")
                ),
            );
        } else {
            for (i, (q, (name, lo, hi))) in home.iter().zip(limits).enumerate() {
                if q.is_finite() && (*q < lo - 1e-9 || *q > hi + 1e-9) {
                    d.push(
                        &format!("robot.home_joints_rad[{i}]"),
                        format!(
                            "{q} rad is outside the limits of joint {name:?}: expected a value in [{lo}, {hi}] rad"
                        ),
                    );
                }
            }
        }
    }
    let mut list = d.list;
    list.sort_by_key(|x| (x.line, x.column));
    list
}

/// The three known ids closest to `name` by edit distance (ties by id).
pub fn closest<'a>(name: &str, ids: impl Iterator<Item = &'a String>) -> Vec<&'a str> {
    let mut v: Vec<(usize, &str)> = ids
        .map(|id| (strsim::levenshtein(name, id), id.as_str()))
        .collect();
    v.sort();
    v.into_iter().take(3).map(|(_, id)| id).collect()
}
