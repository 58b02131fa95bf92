//! The validated scene: plain values in SI units (degrees only where the file uses them).

use std::path::PathBuf;

use nalgebra::{
    Isometry3, Matrix3, Matrix4, Point3, Rotation3, Translation3, UnitQuaternion, Vector3,
};
use serde::Deserialize;

use super::spans::{FieldSpans, Location};

/// A scene: table, robot, cameras, objects, episode settings and simulation settings.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The scene file (absolute where it could be made so).
    pub source: PathBuf,
    /// Short name, e.g. `kitchen_counter`.
    pub name: String,
    /// Free text (empty when absent).
    pub description: String,
    /// The table.
    pub table: Table,
    /// The robot.
    pub robot: Robot,
    /// The robot URDF, resolved to an absolute path (exists when the scene loaded).
    pub robot_urdf: PathBuf,
    /// Cameras, at least one, names unique.
    pub cameras: Vec<Camera>,
    /// Objects: explicit placements and/or sampling.
    pub objects: Objects,
    /// Episode generation settings.
    pub episodes: Episodes,
    /// Simulation settings.
    pub sim: Sim,
    pub(crate) spans: FieldSpans,
}

impl Scene {
    /// Where a field (dotted path, e.g. `objects.placed[1].xy_m`) is in the source file;
    /// line 0 when unknown.
    pub fn location(&self, field: &str) -> Location {
        self.spans.location(field)
    }

    /// The camera with this name.
    pub fn camera(&self, name: &str) -> Option<&Camera> {
        self.cameras.iter().find(|c| c.name == name)
    }

    /// Every object class the scene can show (placed, or in the sample pool), sorted, once.
    pub fn class_ids(&self) -> Vec<&str> {
        let placed = self.objects.placed.iter().map(|p| p.class.as_str());
        let pool = self.objects.sample.iter().flat_map(|s| s.pool.iter());
        let mut ids: Vec<&str> = placed.chain(pool.map(String::as_str)).collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }
}

/// An sRGB colour, written `"#rrggbb"` in files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Color(pub [u8; 3]);

impl Color {
    /// The colour as sRGB components in 0..=1.
    pub fn srgb_f32(self) -> [f32; 3] {
        self.0.map(|c| f32::from(c) / 255.0)
    }

    /// The colour as linear-light components in 0..=1 (for shading).
    pub fn linear_f32(self) -> [f32; 3] {
        self.srgb_f32().map(|c| {
            if c <= 0.04045 {
                c / 12.92
            } else {
                ((c + 0.055) / 1.055).powf(2.4)
            }
        })
    }

    /// Parses `#rrggbb` (case-insensitive).
    pub fn parse(s: &str) -> Option<Color> {
        let h = s.strip_prefix('#')?;
        if h.len() != 6 || !h.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        let c = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).ok();
        Some(Color([c(0)?, c(2)?, c(4)?]))
    }
}

impl<'de> Deserialize<'de> for Color {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        Color::parse(&s).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "{s:?} is not a colour: expected an sRGB hex string like \"#b08d64\""
            ))
        })
    }
}

/// The table: an axis-aligned box whose top face is at `top_height_m`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table {
    /// Centre of the top face in world x, y (m).
    pub center_xy_m: [f64; 2],
    /// Extent of the top along world x, y (m).
    pub size_xy_m: [f64; 2],
    /// Height of the top face above the floor (m).
    pub top_height_m: f64,
    /// Slab thickness (m); default 0.04.
    #[serde(default = "default_thickness")]
    pub thickness_m: f64,
    /// Coulomb friction coefficient (0..=2); default 0.6.
    #[serde(default = "default_friction")]
    pub friction: f64,
    /// Colour; default `#b08d64`.
    #[serde(default = "default_color")]
    pub color: Color,
}

fn default_thickness() -> f64 {
    0.04
}
fn default_friction() -> f64 {
    0.6
}
fn default_color() -> Color {
    Color([0xb0, 0x8d, 0x64])
}

impl Table {
    /// Whether a world xy point lies on the table top (edges included).
    pub fn contains_xy(&self, xy: [f64; 2]) -> bool {
        let (lo, hi) = self.top_rect();
        (lo[0]..=hi[0]).contains(&xy[0]) && (lo[1]..=hi[1]).contains(&xy[1])
    }

    /// The table top rectangle as (min xy, max xy).
    pub fn top_rect(&self) -> ([f64; 2], [f64; 2]) {
        let c = self.center_xy_m;
        let h = [self.size_xy_m[0] / 2.0, self.size_xy_m[1] / 2.0];
        ([c[0] - h[0], c[1] - h[1]], [c[0] + h[0], c[1] + h[1]])
    }
}

/// The robot: its URDF and where and how it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Robot {
    /// The URDF as written in the file (relative path or `package://` URI).
    pub urdf: String,
    /// Extra `package://` search directories, resolved to absolute paths (the file's
    /// `package_path` entries, then `HANDME_PACKAGE_PATH`).
    pub package_path: Vec<PathBuf>,
    /// Position of the robot's base link in the world (m).
    pub base_xyz_m: [f64; 3],
    /// Rotation of the base about world z (degrees).
    pub base_yaw_deg: f64,
    /// Home angle of each movable arm joint, in chain order (rad).
    pub home_joints_rad: Vec<f64>,
}

impl Robot {
    /// `world_from_base`: the base pose as an isometry.
    pub fn world_from_base(&self) -> Isometry3<f64> {
        let [x, y, z] = self.base_xyz_m;
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.base_yaw_deg.to_radians()),
        )
    }
}

/// How a camera's pose is given.
#[derive(Debug, Clone, PartialEq)]
pub enum CameraPose {
    /// From a position, a point to look at and an up direction (default +z).
    LookAt {
        /// Camera centre in the world (m).
        position_m: [f64; 3],
        /// The point the optical axis passes through (m).
        look_at_m: [f64; 3],
        /// World direction that appears up in the image.
        up: [f64; 3],
    },
    /// An explicit rigid `world_from_camera` transform.
    Matrix(Isometry3<f64>),
}

/// How a camera's intrinsics are given.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Projection {
    /// Vertical field of view (degrees); square pixels, principal point at the image centre.
    FovY {
        /// Full vertical field of view (degrees).
        fov_y_deg: f64,
    },
    /// Pinhole focal lengths and principal point in pixels.
    Pinhole {
        /// Focal length along x (px).
        fx_px: f64,
        /// Focal length along y (px).
        fy_px: f64,
        /// Principal point x (px).
        cx_px: f64,
        /// Principal point y (px).
        cy_px: f64,
    },
}

/// Pinhole camera intrinsics in pixels, the one type for them (scene cameras, the renderer's
/// [`crate::render::Camera`], `camera.json`), in OpenCV's pixel-centre convention: **pixel
/// (i, j)'s centre is at (i, j)**, so it covers [i - 0.5, i + 0.5) and the image's top-left
/// corner is (-0.5, -0.5); the centre of a W x H image is ((W - 1)/2, (H - 1)/2).
///
/// Scene files give `cx_px`/`cy_px` with the top-left corner at (0, 0) instead (pixel (i, j)
/// covers [i, i + 1), its centre at (i + 0.5, j + 0.5)); [`Camera::intrinsics`] moves them by
/// half a pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    /// Focal length along x (px).
    pub fx_px: f64,
    /// Focal length along y (px).
    pub fy_px: f64,
    /// Principal point x (px).
    pub cx_px: f64,
    /// Principal point y (px).
    pub cy_px: f64,
    /// Image width (px).
    pub width_px: u32,
    /// Image height (px).
    pub height_px: u32,
}

/// A camera. Camera frame: x right, y down, z forward (OpenCV); `world_from_camera` maps
/// camera-frame points to the world.
#[derive(Debug, Clone, PartialEq)]
pub struct Camera {
    /// Unique name within the scene.
    pub name: String,
    /// The pose as given.
    pub pose: CameraPose,
    /// The intrinsics as given.
    pub projection: Projection,
    /// Image width (px).
    pub width_px: u32,
    /// Image height (px).
    pub height_px: u32,
    /// Near clipping distance (m), default 0.05.
    pub near_m: f64,
    /// Far clipping distance (m), default 10.
    pub far_m: f64,
}

impl Camera {
    /// The camera pose: maps camera-frame points (x right, y down, z forward) to the world.
    /// A degenerate look-at (validated away at load) yields the identity rotation.
    pub fn world_from_camera(&self) -> Isometry3<f64> {
        match &self.pose {
            CameraPose::Matrix(m) => *m,
            CameraPose::LookAt {
                position_m,
                look_at_m,
                up,
            } => look_at(*position_m, *look_at_m, *up).unwrap_or_else(|| {
                Isometry3::translation(position_m[0], position_m[1], position_m[2])
            }),
        }
    }

    /// `world_from_camera` as a row-major 4x4 matrix.
    pub fn world_from_camera_rows(&self) -> [[f64; 4]; 4] {
        let m: Matrix4<f64> = self.world_from_camera().to_homogeneous();
        std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
    }

    /// Pinhole intrinsics (from the fov when given that way) in [`Intrinsics`]' pixel-centre
    /// convention: the scene file's principal point less half a pixel.
    pub fn intrinsics(&self) -> Intrinsics {
        let (fx_px, fy_px, cx_px, cy_px) = self.file_intrinsics();
        Intrinsics {
            fx_px,
            fy_px,
            cx_px: cx_px - 0.5,
            cy_px: cy_px - 0.5,
            width_px: self.width_px,
            height_px: self.height_px,
        }
    }

    /// `(fx, fy, cx, cy)` in pixels in the scene file's convention (the image's top-left
    /// corner at (0, 0), pixel centres at `i + 0.5`; the fov's principal point at
    /// `(W/2, H/2)`).
    fn file_intrinsics(&self) -> (f64, f64, f64, f64) {
        let (w, h) = (f64::from(self.width_px), f64::from(self.height_px));
        match self.projection {
            Projection::FovY { fov_y_deg } => {
                let f = (h / 2.0) / (fov_y_deg.to_radians() / 2.0).tan();
                (f, f, w / 2.0, h / 2.0)
            }
            Projection::Pinhole {
                fx_px,
                fy_px,
                cx_px,
                cy_px,
            } => (fx_px, fy_px, cx_px, cy_px),
        }
    }

    /// Projects a world point to pixel coordinates; `None` when it is not between the near
    /// and far planes. The result may lie outside the image.
    pub fn project(&self, world_m: [f64; 3]) -> Option<[f64; 2]> {
        let p = self
            .world_from_camera()
            .inverse_transform_point(&Point3::from(world_m));
        if !(p.z >= self.near_m && p.z <= self.far_m) {
            return None;
        }
        let (fx_px, fy_px, cx_px, cy_px) = self.file_intrinsics();
        Some([fx_px * p.x / p.z + cx_px, fy_px * p.y / p.z + cy_px])
    }

    /// Whether a world point projects inside the image (between near and far).
    pub fn sees(&self, world_m: [f64; 3]) -> bool {
        self.project(world_m).is_some_and(|[u, v]| {
            (0.0..=f64::from(self.width_px)).contains(&u)
                && (0.0..=f64::from(self.height_px)).contains(&v)
        })
    }
}

/// `world_from_camera` for a camera at `eye` looking at `target` with `up` appearing up;
/// `None` when eye == target or the view direction is parallel to `up`.
pub fn look_at(eye: [f64; 3], target: [f64; 3], up: [f64; 3]) -> Option<Isometry3<f64>> {
    let eye = Vector3::from(eye);
    let z = (Vector3::from(target) - eye).try_normalize(1e-9)?;
    let x = z.cross(&Vector3::from(up)).try_normalize(1e-9)?;
    let y = z.cross(&x);
    let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Some(Isometry3::from_parts(
        Translation3::from(eye),
        UnitQuaternion::from_rotation_matrix(&r),
    ))
}

/// One object placed explicitly on the table top.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Placement {
    /// Object class id (a file in `objects/`).
    pub class: String,
    /// Position of the object's origin on the table top, world x, y (m).
    pub xy_m: [f64; 2],
    /// Rotation about world z (degrees); default 0.
    #[serde(default)]
    pub yaw_deg: f64,
}

/// Random placement of objects drawn from a pool.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sample {
    /// How many objects to sample (distinct classes, drawn without replacement).
    pub count: usize,
    /// Class ids to draw from (no duplicates).
    pub pool: Vec<String>,
    /// Corner of the placement region with the smallest x, y (m).
    pub region_min_xy_m: [f64; 2],
    /// Corner of the placement region with the largest x, y (m).
    pub region_max_xy_m: [f64; 2],
    /// Minimum distance between object origins (m); footprints are kept apart as well.
    #[serde(default)]
    pub min_spacing_m: f64,
    /// Layout seed; default 0.
    #[serde(default)]
    pub seed: u64,
}

/// The objects on the table.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Objects {
    /// Explicit placements (placed first).
    #[serde(default)]
    pub placed: Vec<Placement>,
    /// Sampled objects (added after the explicit ones).
    #[serde(default)]
    pub sample: Option<Sample>,
}

/// How episode commands are phrased.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CommandStyle {
    /// Only the verb: "hand me something to cut".
    #[default]
    VerbOnly,
    /// Noun and verb: "hand me the knife to cut".
    NounAndVerb,
}

/// Which command templates episodes draw from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TemplateSet {
    /// Templates used for training.
    Train,
    /// Held-out templates.
    #[default]
    Eval,
    /// Both.
    All,
}

/// How many objects in an episode may afford the command's verb.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Candidates {
    /// Exactly one object on the table affords the verb.
    #[default]
    ExactlyOne,
    /// At least one does.
    OneOrMore,
}

/// Episode generation settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Episodes {
    /// Number of episodes; default 20.
    #[serde(default = "default_episodes")]
    pub count: usize,
    /// Seed for commands and layouts; default 0.
    #[serde(default)]
    pub seed: u64,
    /// Command phrasing; default verb-only.
    #[serde(default)]
    pub command_style: CommandStyle,
    /// Template set; default eval.
    #[serde(default)]
    pub templates: TemplateSet,
    /// Candidate rule; default exactly-one.
    #[serde(default)]
    pub candidates: Candidates,
}

fn default_episodes() -> usize {
    20
}

impl Default for Episodes {
    fn default() -> Self {
        Episodes {
            count: default_episodes(),
            seed: 0,
            command_style: CommandStyle::default(),
            templates: TemplateSet::default(),
            candidates: Candidates::default(),
        }
    }
}

/// Simulation settings.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sim {
    /// Physics time step (s), default 1/240.
    #[serde(default = "default_dt")]
    pub dt_s: f64,
    /// Solver substeps per step, default 1.
    #[serde(default = "default_substeps")]
    pub substeps: u32,
}

fn default_dt() -> f64 {
    1.0 / 240.0
}
fn default_substeps() -> u32 {
    1
}

impl Default for Sim {
    fn default() -> Self {
        Sim {
            dt_s: default_dt(),
            substeps: default_substeps(),
        }
    }
}
