//! Object classes: the validated types a class file becomes ([`ObjectClass`]), and reading a
//! file (the raw format is in `raw.rs`, its validation in `validate.rs`).

use std::borrow::Cow;
use std::path::{Path, PathBuf};

use super::error::{FileIssue, ObjectError};
use super::family::ShapeFamily;
use super::raw::RawClass;
use super::span::Locator;
use super::validate::Validator;

/// Part shapes the builder knows, as spelled in class files.
pub const KNOWN_SHAPES: [&str; 9] = [
    "lathe",
    "box",
    "cylinder",
    "sphere",
    "ellipsoid",
    "capsule",
    "extrusion",
    "tube",
    "torus",
];

/// A part's shape kind (the closed set of `shape = ...` in class files).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShapeKind {
    /// `lathe`: a profile revolved about z.
    Lathe,
    /// `box`: a box, optionally with rounded corners.
    Box,
    /// `cylinder`.
    Cylinder,
    /// `sphere`.
    Sphere,
    /// `ellipsoid`.
    Ellipsoid,
    /// `capsule`.
    Capsule,
    /// `extrusion`: a polygon extruded along z.
    Extrusion,
    /// `tube`: a circle swept along a path.
    Tube,
    /// `torus`: a torus or torus arc.
    Torus,
}

impl ShapeKind {
    const ALL: [ShapeKind; 9] = [
        ShapeKind::Lathe,
        ShapeKind::Box,
        ShapeKind::Cylinder,
        ShapeKind::Sphere,
        ShapeKind::Ellipsoid,
        ShapeKind::Capsule,
        ShapeKind::Extrusion,
        ShapeKind::Tube,
        ShapeKind::Torus,
    ];

    /// The kind spelled `name` in class files.
    pub fn from_name(name: &str) -> Option<ShapeKind> {
        Self::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The name as spelled in class files.
    pub fn name(self) -> &'static str {
        KNOWN_SHAPES[self as usize]
    }

    /// The shape keys this kind takes (besides `shape`, `name`, `pose` and `material`).
    pub fn keys(self) -> &'static [&'static str] {
        match self {
            ShapeKind::Lathe => &["profile_m", "wall_m", "segments"],
            ShapeKind::Box => &["size_m", "corner_radius_m"],
            ShapeKind::Cylinder => &["radius_m", "height_m", "segments"],
            ShapeKind::Sphere => &["radius_m"],
            ShapeKind::Ellipsoid => &["radii_m"],
            ShapeKind::Capsule => &["radius_m", "length_m"],
            ShapeKind::Extrusion => &["outline_m", "thickness_m"],
            ShapeKind::Tube => &["path_m", "radius_m", "smooth", "segments"],
            ShapeKind::Torus => &["major_radius_m", "minor_radius_m", "arc_deg"],
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Validated types.

/// How the mass of an object is given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MassSpec {
    /// Total mass in kilograms (`mass_kg`).
    Mass {
        /// Kilograms.
        kg: f64,
    },
    /// Uniform density in kg/m³ (`density_kg_m3`), times the collision volume.
    Density {
        /// Kilograms per cubic metre.
        kg_m3: f64,
    },
}

/// Pose of a part in the object frame.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct PartPose {
    /// Translation in metres.
    pub xyz_m: [f64; 3],
    /// Roll, pitch, yaw in degrees (URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)).
    pub rpy_deg: [f64; 3],
}

/// Colour pattern of a part.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pattern {
    /// One colour.
    Plain,
    /// `color` below fraction `split` of the part height (part z), `color2` above.
    TwoTone,
    /// `stripes` bands of `color2` on `color` along part z.
    Stripes,
}

/// Appearance of a part (colours are sRGB bytes).
#[derive(Clone, Debug, PartialEq)]
pub struct PartMaterial {
    /// Base colour.
    pub color: [u8; 3],
    /// Pattern.
    pub pattern: Pattern,
    /// Second colour of `two_tone` and `stripes` (defaults to a darker `color`).
    pub color2: [u8; 3],
    /// Number of bands for `stripes`.
    pub stripes: u32,
    /// Height fraction of the `two_tone` split.
    pub split: f64,
    /// Whether `variation.palette` may replace `color`.
    pub palette: bool,
    /// Metallic look (a hint for the renderer).
    pub metallic: bool,
}

/// Geometry of one part, in the part frame (metres).
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// Profile `(r, z)` revolved about part z; hollow (open top) when `wall_m` is given.
    Lathe {
        /// Profile points `(radius, z)`.
        profile_m: Vec<[f64; 2]>,
        /// Wall thickness of a hollow lathe.
        wall_m: Option<f64>,
        /// Segments around.
        segments: u32,
    },
    /// Box centred on the part origin.
    Box {
        /// Full size along x, y, z.
        size_m: [f64; 3],
        /// Edge rounding radius (0 = sharp).
        corner_radius_m: f64,
    },
    /// Cylinder along part z, centred.
    Cylinder {
        /// Radius.
        radius_m: f64,
        /// Height.
        height_m: f64,
        /// Segments around.
        segments: u32,
    },
    /// Sphere, centred.
    Sphere {
        /// Radius.
        radius_m: f64,
    },
    /// Ellipsoid, centred.
    Ellipsoid {
        /// Semi-axes along x, y, z.
        radii_m: [f64; 3],
    },
    /// Capsule along part z, centred.
    Capsule {
        /// Radius.
        radius_m: f64,
        /// Length of the cylindrical section.
        length_m: f64,
    },
    /// Simple polygon in part xy extruded along part z, centred.
    Extrusion {
        /// Outline, counter-clockwise after validation.
        outline_m: Vec<[f64; 2]>,
        /// Thickness along z.
        thickness_m: f64,
    },
    /// Circle swept along a path, capped.
    Tube {
        /// Path points.
        path_m: Vec<[f64; 3]>,
        /// Tube radius.
        radius_m: f64,
        /// Catmull-Rom through the points (else straight segments).
        smooth: bool,
        /// Segments around.
        segments: u32,
    },
    /// Torus or torus arc in the part xy plane.
    Torus {
        /// Ring radius.
        major_radius_m: f64,
        /// Tube radius.
        minor_radius_m: f64,
        /// Arc angle from +x counter-clockwise (360 = full ring).
        arc_deg: f64,
    },
}

impl Shape {
    /// The shape's name as spelled in class files.
    pub fn kind(&self) -> &'static str {
        let kind = match self {
            Shape::Lathe { .. } => ShapeKind::Lathe,
            Shape::Box { .. } => ShapeKind::Box,
            Shape::Cylinder { .. } => ShapeKind::Cylinder,
            Shape::Sphere { .. } => ShapeKind::Sphere,
            Shape::Ellipsoid { .. } => ShapeKind::Ellipsoid,
            Shape::Capsule { .. } => ShapeKind::Capsule,
            Shape::Extrusion { .. } => ShapeKind::Extrusion,
            Shape::Tube { .. } => ShapeKind::Tube,
            Shape::Torus { .. } => ShapeKind::Torus,
        };
        kind.name()
    }
}

/// One part of an object class.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    /// Optional name.
    pub name: Option<String>,
    /// Pose in the object frame.
    pub pose: PartPose,
    /// Appearance.
    pub material: PartMaterial,
    /// Geometry.
    pub shape: Shape,
}

/// Instance variation ranges.
#[derive(Clone, Debug, PartialEq)]
pub struct Variation {
    /// Uniform scale factor range `[lo, hi]`.
    pub scale: [f64; 2],
    /// Extra per-axis factor ranges, applied after `scale`.
    pub scale_xyz: [[f64; 2]; 3],
    /// Hue jitter (± degrees).
    pub hue_jitter_deg: f64,
    /// Saturation jitter (±, 0..1 scale).
    pub saturation_jitter: f64,
    /// Value jitter (±, 0..1 scale).
    pub value_jitter: f64,
    /// Colours one of which replaces `color` of parts with `palette = true`.
    pub palette: Vec<[u8; 3]>,
    /// Why the class has no shape family (a die is a cube), when it has none on purpose:
    /// the library's shape-variation promise (`shape_variation`) excuses it.
    pub fixed_shape_reason: Option<String>,
}

impl Default for Variation {
    fn default() -> Self {
        Self {
            scale: [1.0, 1.0],
            scale_xyz: [[1.0, 1.0]; 3],
            hue_jitter_deg: 0.0,
            saturation_jitter: 0.0,
            value_jitter: 0.0,
            palette: Vec::new(),
            fixed_shape_reason: None,
        }
    }
}

impl Variation {
    /// Whether instances of the class can differ at all.
    pub fn is_varied(&self) -> bool {
        self.scale[0] != self.scale[1]
            || self.scale_xyz.iter().any(|r| r[0] != r[1])
            || self.hue_jitter_deg > 0.0
            || self.saturation_jitter > 0.0
            || self.value_jitter > 0.0
            || self.palette.len() > 1
    }
}

/// A validated object class.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectClass {
    /// Identifier, equal to the file stem.
    pub id: String,
    /// Nouns (synonyms) naming it.
    pub nouns: Vec<String>,
    /// Base-form verbs it affords.
    pub verbs: Vec<String>,
    /// YCB id whose scan replaces the proxy when real assets are given.
    pub ycb: Option<String>,
    /// Mass or density.
    pub mass: MassSpec,
    /// Coulomb friction coefficient.
    pub friction: f64,
    /// Restitution.
    pub restitution: f64,
    /// Whether the gripper can pick it up.
    pub graspable: bool,
    /// Why not, when `graspable` is false.
    pub ungraspable_reason: Option<String>,
    /// Geometry parts (of a shape family: its nominal shape, every range at its middle).
    pub parts: Vec<Part>,
    /// The shape family, when the class file gives ranges; each instance seed draws its own
    /// shape from it.
    pub family: Option<ShapeFamily>,
    /// Instance variation.
    pub variation: Variation,
    /// The class file.
    pub source: PathBuf,
    /// The real scan that replaces the proxy (every instance is the scan), when the library
    /// was given real assets ([`super::ObjectLibrary::use_scans`]); `None` for the proxy.
    pub scan: Option<std::sync::Arc<super::ObjectInstance>>,
    /// The folder of the scan in `scan` (`None` for the proxy).
    pub scan_dir: Option<PathBuf>,
}

impl ObjectClass {
    /// Reads and validates one class file.
    pub fn load(path: &Path) -> Result<ObjectClass, ObjectError> {
        let text = std::fs::read_to_string(path).map_err(|e| ObjectError::Invalid {
            issues: vec![FileIssue {
                file: path.to_path_buf(),
                line: None,
                column: None,
                field: String::new(),
                message: format!("cannot read: {e}"),
            }],
        })?;
        Self::from_toml_str(&text, path)
    }

    /// Validates class-file text; `source` is the file it came from (its stem must be the id).
    pub fn from_toml_str(text: &str, source: &Path) -> Result<ObjectClass, ObjectError> {
        let loc = Locator::new(text);
        let raw: RawClass = match toml::from_str(text) {
            Ok(r) => r,
            Err(e) => {
                let (line, column, field) = match e.span() {
                    Some(s) => {
                        let (l, c) = loc.line_col(s.start);
                        (Some(l), Some(c), loc.path_at(s.start))
                    }
                    None => (None, None, String::new()),
                };
                return Err(ObjectError::Invalid {
                    issues: vec![FileIssue {
                        file: source.to_path_buf(),
                        line,
                        column,
                        field,
                        message: e.message().trim().to_string(),
                    }],
                });
            }
        };
        let mut v = Validator::new(&loc, source);
        let class = v.class(raw);
        let issues = v.into_issues();
        match class {
            Some(class) if issues.is_empty() => Ok(class),
            _ => Err(ObjectError::Invalid { issues }),
        }
    }

    /// The parts of the instance drawn from `seed`: the class's own parts, or for a shape
    /// family the shape `seed` draws (validated; a draw that does not build is an error naming
    /// the seed).
    pub(crate) fn parts_for(&self, seed: u64) -> Result<Cow<'_, [Part]>, ObjectError> {
        let Some(family) = &self.family else {
            return Ok(Cow::Borrowed(&self.parts));
        };
        let loc = Locator::new("");
        let mut v = Validator::new(&loc, &self.source);
        let parts = v.parts(family.sampled(seed));
        let mut issues = v.into_issues();
        if issues.is_empty() {
            return Ok(Cow::Owned(parts));
        }
        for i in &mut issues {
            i.message = format!("instance seed {seed}: {}", i.message);
        }
        Err(ObjectError::Invalid { issues })
    }
}

/// Parses `#rrggbb`.
pub(crate) fn parse_hex_color(s: &str) -> Option<[u8; 3]> {
    let h = s.strip_prefix('#')?;
    if h.len() != 6 || !h.chars().all(|c| c.is_ascii_hexdigit()) {
        return None;
    }
    let b = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).ok();
    Some([b(0)?, b(2)?, b(4)?])
}
