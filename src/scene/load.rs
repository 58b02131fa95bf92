//! Loading a scene file: TOML parsing with located errors, then the file-level checks.

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Deserialize;
use toml::de::DeTable;

use super::error::{Diagnostic, SceneError};
use super::spans::FieldSpans;
use super::types::{
    Camera, CameraPose, Episodes, Objects, Projection, Robot, Scene, Sim, Table, look_at,
};

/// Environment variable with extra `package://` search directories (OS path-list syntax).
pub const PACKAGE_PATH_ENV: &str = "HANDME_PACKAGE_PATH";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    name: String,
    #[serde(default)]
    description: String,
    table: Table,
    robot: RawRobot,
    cameras: Vec<RawCamera>,
    #[serde(default)]
    objects: Objects,
    #[serde(default)]
    episodes: Episodes,
    #[serde(default)]
    sim: Sim,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    urdf: String,
    #[serde(default)]
    package_path: Vec<String>,
    #[serde(default)]
    base_xyz_m: [f64; 3],
    #[serde(default)]
    base_yaw_deg: f64,
    home_joints_rad: Vec<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCamera {
    name: String,
    position_m: Option<[f64; 3]>,
    look_at_m: Option<[f64; 3]>,
    up: Option<[f64; 3]>,
    world_from_camera: Option<[[f64; 4]; 4]>,
    fov_y_deg: Option<f64>,
    fx_px: Option<f64>,
    fy_px: Option<f64>,
    cx_px: Option<f64>,
    cy_px: Option<f64>,
    width_px: u32,
    height_px: u32,
    near_m: Option<f64>,
    far_m: Option<f64>,
}

/// Collects located diagnostics for one file.
pub(crate) struct Diags<'a> {
    pub(crate) file: &'a Path,
    pub(crate) spans: &'a FieldSpans,
    pub(crate) list: Vec<Diagnostic>,
}

impl Diags<'_> {
    pub(crate) fn push(&mut self, field: &str, message: impl Into<String>) {
        let loc = self.spans.location(field);
        self.list.push(Diagnostic {
            file: self.file.to_path_buf(),
            line: loc.line,
            column: loc.column,
            field: field.to_string(),
            message: message.into(),
        });
    }

    /// Reports `value` unless `lo <= value <= hi` (or `lo < value` when `lo_open`). Non-finite
    /// values are skipped: they are reported once by the non-finite check.
    /// Reports `value` unless it lies in the interval (`open` = (lower open, upper open)).
    pub(crate) fn range(
        &mut self,
        field: &str,
        value: f64,
        (lo, hi): (f64, f64),
        open: (bool, bool),
        what: &str,
    ) {
        if !value.is_finite() {
            return;
        }
        let ok_lo = if open.0 { value > lo } else { value >= lo };
        let ok_hi = if open.1 { value < hi } else { value <= hi };
        if !ok_lo || !ok_hi {
            let lb = if open.0 { "(" } else { "[" };
            let rb = if open.1 { ")" } else { "]" };
            self.push(
                field,
                format!("{value} is out of range: expected {what} in {lb}{lo}, {hi}{rb}"),
            );
        }
    }

    pub(crate) fn positive(&mut self, field: &str, value: f64, what: &str) {
        if value.is_finite() && value <= 0.0 {
            self.push(
                field,
                format!("{value} is not positive: expected {what} > 0"),
            );
        }
    }
}

/// Loads a scene file and runs the file-level checks (syntax, keys, types, ranges, geometry,
/// referenced files). Every problem found is returned, each located by line, column and field.
pub fn load_scene(path: &Path) -> Result<Scene, SceneError> {
    let text = std::fs::read_to_string(path).map_err(|e| SceneError::Invalid {
        diagnostics: vec![Diagnostic {
            file: path.to_path_buf(),
            line: 0,
            column: 0,
            field: String::new(),
            message: format!("cannot read the scene file: {e}"),
        }],
    })?;
    parse_scene(&text, path)
}

/// Parses scene text as if read from `source` (relative paths in it resolve against
/// `source`'s directory) and runs the same checks as [`load_scene`].
pub fn parse_scene(text: &str, source: &Path) -> Result<Scene, SceneError> {
    let file = source;
    let (doc, syntax) = DeTable::parse_recoverable(text);
    let spans = FieldSpans::build(text, doc.get_ref());
    if !syntax.is_empty() {
        let diagnostics = syntax
            .iter()
            .map(|e| toml_diag(file, &spans, e, "syntax error: "))
            .collect();
        return Err(SceneError::Invalid { diagnostics });
    }
    let mut d = Diags {
        file,
        spans: &spans,
        list: Vec::new(),
    };
    for (field, written) in spans.non_finite.clone() {
        d.push(
            &field,
            format!("{written} is not a finite number: expected a finite number"),
        );
    }
    let raw: RawScene = match toml::from_str(text) {
        Ok(r) => r,
        Err(e) => {
            d.list.push(toml_diag(file, &spans, &e, ""));
            return Err(finish(d.list));
        }
    };
    let source_abs = std::path::absolute(source).unwrap_or_else(|_| source.to_path_buf());
    let dir = source_abs
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_default();
    let scene = convert(raw, &mut d, &dir, source_abs.clone());
    super::check::file_checks(&scene, &mut d);
    if d.list.is_empty() {
        let mut s = scene;
        s.spans = spans;
        Ok(s)
    } else {
        Err(finish(d.list))
    }
}

fn finish(mut list: Vec<Diagnostic>) -> SceneError {
    list.sort_by_key(|d| (d.line, d.column));
    list.dedup();
    SceneError::Invalid { diagnostics: list }
}

fn toml_diag(file: &Path, spans: &FieldSpans, e: &toml::de::Error, prefix: &str) -> Diagnostic {
    let (loc, mut field) = match e.span() {
        Some(span) => (spans.offset_location(span.start), spans.field_at(&span)),
        None => (Default::default(), String::new()),
    };
    if field.is_empty() {
        field = e
            .span()
            .map(|s| spans.field_by_text(s.start))
            .unwrap_or_default();
    }
    Diagnostic {
        file: file.to_path_buf(),
        line: loc.line,
        column: loc.column,
        field: if field.is_empty() {
            "(top level)".into()
        } else {
            field
        },
        message: format!("{prefix}{}", e.message().trim()),
    }
}

fn convert(raw: RawScene, d: &mut Diags<'_>, dir: &Path, source: PathBuf) -> Scene {
    let (robot, robot_urdf) = convert_robot(raw.robot, d, dir);
    let cameras: Vec<Camera> = raw
        .cameras
        .into_iter()
        .enumerate()
        .filter_map(|(i, c)| convert_camera(c, i, d))
        .collect();
    Scene {
        source,
        name: raw.name,
        description: raw.description,
        table: raw.table,
        robot,
        robot_urdf,
        cameras,
        objects: raw.objects,
        episodes: raw.episodes,
        sim: raw.sim,
        spans: FieldSpans::default(),
    }
}

/// The robot and its resolved URDF (the unresolved path when it was not found, reported).
fn convert_robot(r: RawRobot, d: &mut Diags<'_>, dir: &Path) -> (Robot, PathBuf) {
    let mut package_path = Vec::new();
    for (i, p) in r.package_path.iter().enumerate() {
        let abs = normalize(&dir.join(p));
        if !abs.is_dir() {
            d.push(
                &format!("robot.package_path[{i}]"),
                format!(
                    "{p:?} is not a directory (looked at {}): expected an existing directory",
                    abs.display()
                ),
            );
        }
        package_path.push(abs);
    }
    if let Some(env) = std::env::var_os(PACKAGE_PATH_ENV) {
        package_path.extend(std::env::split_paths(&env).filter(|p| !p.as_os_str().is_empty()));
    }
    let urdf_path = if r.urdf.starts_with("package://") {
        let found = resolve_package_uri(&r.urdf, &package_path);
        if found.is_none() {
            let dirs: Vec<String> = package_path
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            d.push(
                "robot.urdf",
                format!(
                    "{:?} was not found in the package search path [{}] (robot.package_path, then {PACKAGE_PATH_ENV}): expected an existing URDF file",
                    r.urdf,
                    dirs.join(", ")
                ),
            );
        }
        found.unwrap_or_else(|| PathBuf::from(&r.urdf))
    } else {
        let p = normalize(&dir.join(&r.urdf));
        if !p.is_file() {
            d.push(
                "robot.urdf",
                format!(
                    "{:?} does not exist (looked for {}): expected a URDF file, relative to the scene file",
                    r.urdf,
                    p.display()
                ),
            );
        }
        p
    };
    let robot = Robot {
        urdf: r.urdf,
        package_path,
        base_xyz_m: r.base_xyz_m,
        base_yaw_deg: r.base_yaw_deg,
        home_joints_rad: r.home_joints_rad,
    };
    (robot, urdf_path)
}

/// Resolves `package://NAME/REST` against search directories: for each directory `D`, tries
/// `D/NAME/REST`, then `D/REST` when `D` itself is named `NAME`. Returns the first existing file.
pub fn resolve_package_uri(uri: &str, search: &[PathBuf]) -> Option<PathBuf> {
    let rest = uri.strip_prefix("package://")?;
    let (name, tail) = rest.split_once('/')?;
    for dir in search {
        let a = dir.join(name).join(tail);
        if a.is_file() {
            return Some(normalize(&a));
        }
        if dir.file_name().is_some_and(|n| n == name) {
            let b = dir.join(tail);
            if b.is_file() {
                return Some(normalize(&b));
            }
        }
    }
    None
}

/// Canonical path when it exists, the lexical path otherwise.
fn normalize(p: &Path) -> PathBuf {
    p.canonicalize().unwrap_or_else(|_| p.to_path_buf())
}

/// Converts camera `i` of the file, pushing every problem to `d` (pose, projection, image
/// size and clipping, in that order); `None` when it cannot be built.
fn convert_camera(c: RawCamera, i: usize, d: &mut Diags<'_>) -> Option<Camera> {
    let pose = camera_pose(&c, i, d);
    let projection = camera_projection(&c, i, d)?;
    let (near_m, far_m) = camera_image_and_clip(&c, i, d);
    Some(Camera {
        name: c.name,
        pose: pose?,
        projection,
        width_px: c.width_px,
        height_px: c.height_px,
        near_m,
        far_m,
    })
}

/// The camera's pose: `world_from_camera`, or `position_m` + `look_at_m` (+ `up`).
fn camera_pose(c: &RawCamera, i: usize, d: &mut Diags<'_>) -> Option<CameraPose> {
    let f = |k: &str| format!("cameras[{i}].{k}");
    match (c.world_from_camera, c.position_m, c.look_at_m) {
        (Some(m), pos, at) => {
            if pos.is_some() || at.is_some() || c.up.is_some() {
                d.push(
                    &f("world_from_camera"),
                    "given together with position_m/look_at_m/up: expected either world_from_camera or position_m + look_at_m (+ up)",
                );
            }
            rigid(m)
                .map_err(|msg| d.push(&f("world_from_camera"), msg))
                .ok()
                .map(CameraPose::Matrix)
        }
        (None, Some(position_m), Some(look_at_m)) => {
            let up = c.up.unwrap_or([0.0, 0.0, 1.0]);
            let all = position_m.iter().chain(&look_at_m).chain(&up);
            if all.clone().all(|v| v.is_finite()) && look_at(position_m, look_at_m, up).is_none() {
                if position_m == look_at_m {
                    d.push(
                        &f("look_at_m"),
                        format!(
                            "{look_at_m:?} equals position_m: expected a point away from the camera"
                        ),
                    );
                } else {
                    d.push(
                        &f(if c.up.is_some() { "up" } else { "look_at_m" }),
                        format!("view direction is parallel to up {up:?}: expected an up direction that is not along the optical axis"),
                    );
                }
            }
            Some(CameraPose::LookAt {
                position_m,
                look_at_m,
                up,
            })
        }
        (None, pos, _) => {
            let missing = if pos.is_some() {
                "look_at_m"
            } else {
                "position_m"
            };
            d.push(
                &format!("cameras[{i}]"),
                format!(
                    "missing {missing}: expected position_m and look_at_m, or world_from_camera"
                ),
            );
            None
        }
    }
}

/// The camera's projection: `fov_y_deg`, or the pinhole `fx_px` + `fy_px` (+ `cx_px`,
/// `cy_px`).
fn camera_projection(c: &RawCamera, i: usize, d: &mut Diags<'_>) -> Option<Projection> {
    let f = |k: &str| format!("cameras[{i}].{k}");
    let pinhole = [c.fx_px, c.fy_px, c.cx_px, c.cy_px];
    Some(match (c.fov_y_deg, c.fx_px, c.fy_px) {
        (Some(fov_y_deg), ..) => {
            if pinhole.iter().any(Option::is_some) {
                d.push(
                    &f("fov_y_deg"),
                    "given together with fx_px/fy_px/cx_px/cy_px: expected either fov_y_deg or fx_px + fy_px (+ cx_px, cy_px)",
                );
            }
            d.range(
                &f("fov_y_deg"),
                fov_y_deg,
                (1.0, 170.0),
                (true, true),
                "the vertical field of view (degrees)",
            );
            Projection::FovY { fov_y_deg }
        }
        (None, Some(fx_px), Some(fy_px)) => {
            d.positive(&f("fx_px"), fx_px, "the focal length in pixels");
            d.positive(&f("fy_px"), fy_px, "the focal length in pixels");
            let cx_px = c.cx_px.unwrap_or(f64::from(c.width_px) / 2.0);
            let cy_px = c.cy_px.unwrap_or(f64::from(c.height_px) / 2.0);
            d.range(
                &f("cx_px"),
                cx_px,
                (0.0, f64::from(c.width_px)),
                (false, false),
                "the principal point x (px)",
            );
            d.range(
                &f("cy_px"),
                cy_px,
                (0.0, f64::from(c.height_px)),
                (false, false),
                "the principal point y (px)",
            );
            Projection::Pinhole {
                fx_px,
                fy_px,
                cx_px,
                cy_px,
            }
        }
        (None, fx, _) => {
            let missing = if fx.is_some() { "fy_px" } else { "fov_y_deg" };
            d.push(
                &format!("cameras[{i}]"),
                format!("missing {missing}: expected fov_y_deg, or fx_px and fy_px (cx_px, cy_px optional)"),
            );
            return None;
        }
    })
}

/// Checks the image size and the clipping distances; gives `(near_m, far_m)` with their
/// defaults.
fn camera_image_and_clip(c: &RawCamera, i: usize, d: &mut Diags<'_>) -> (f64, f64) {
    let f = |k: &str| format!("cameras[{i}].{k}");
    for (k, v) in [("width_px", c.width_px), ("height_px", c.height_px)] {
        if !(16..=8192).contains(&v) {
            d.push(
                &f(k),
                format!("{v} is out of range: expected an image size in pixels in [16, 8192]"),
            );
        }
    }
    let near_m = c.near_m.unwrap_or(0.05);
    let far_m = c.far_m.unwrap_or(10.0);
    d.positive(&f("near_m"), near_m, "the near clipping distance (m)");
    if near_m.is_finite() && far_m.is_finite() && far_m <= near_m {
        d.push(
            &f("far_m"),
            format!("{far_m} is not beyond near_m = {near_m}: expected far_m > near_m"),
        );
    }
    (near_m, far_m)
}

/// Checks that a row-major 4x4 is a rigid transform (orthonormal rotation with det +1, last
/// row 0 0 0 1) and converts it.
fn rigid(m: [[f64; 4]; 4]) -> Result<Isometry3<f64>, String> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err("has a non-finite entry: expected a finite rigid transform".into());
    }
    let mat = Matrix4::from_fn(|r, c| m[r][c]);
    let last = [m[3][0], m[3][1], m[3][2], m[3][3]];
    if (last[0].abs() + last[1].abs() + last[2].abs() + (last[3] - 1.0).abs()) > 1e-6 {
        return Err(format!(
            "last row is {last:?}: expected [0, 0, 0, 1] (a rigid transform)"
        ));
    }
    let r: Matrix3<f64> = mat.fixed_view::<3, 3>(0, 0).into_owned();
    let err = (r.transpose() * r - Matrix3::identity()).abs().max();
    if err > 1e-4 {
        return Err(format!(
            "is not rigid: its rotation block has R^T R differing from the identity by {err:.3e}: expected an orthonormal rotation (tolerance 1e-4), no scale or shear"
        ));
    }
    let det = r.determinant();
    if det < 0.0 {
        return Err(format!(
            "is a reflection (rotation determinant {det:.3}): expected a proper rotation (determinant +1)"
        ));
    }
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
    let t = Vector3::new(m[0][3], m[1][3], m[2][3]);
    Ok(Isometry3::from_parts(Translation3::from(t), rot))
}
