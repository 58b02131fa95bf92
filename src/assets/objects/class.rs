//! Object class files: the serde types of the TOML format and their validation into
//! [`ObjectClass`], with errors that name the file, line:column, field, value and expectation.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::error::{FileIssue, ObjectError};
use super::polygon;
use super::span::{FieldPath, Locator};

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

// ---------------------------------------------------------------------------------------------
// Raw file types (exactly the format; unknown keys rejected).

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawClass {
    id: String,
    nouns: Vec<String>,
    verbs: Vec<String>,
    ycb: Option<String>,
    mass_kg: Option<f64>,
    density_kg_m3: Option<f64>,
    friction: f64,
    restitution: f64,
    graspable: Option<bool>,
    ungraspable_reason: Option<String>,
    parts: Vec<RawPart>,
    variation: Option<RawVariation>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPart {
    shape: String,
    name: Option<String>,
    pose: Option<RawPose>,
    material: RawMaterial,
    profile_m: Option<Vec<[f64; 2]>>,
    wall_m: Option<f64>,
    segments: Option<u32>,
    size_m: Option<[f64; 3]>,
    corner_radius_m: Option<f64>,
    radius_m: Option<f64>,
    height_m: Option<f64>,
    radii_m: Option<[f64; 3]>,
    length_m: Option<f64>,
    outline_m: Option<Vec<[f64; 2]>>,
    thickness_m: Option<f64>,
    path_m: Option<Vec<[f64; 3]>>,
    smooth: Option<bool>,
    major_radius_m: Option<f64>,
    minor_radius_m: Option<f64>,
    arc_deg: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPose {
    xyz_m: Option<[f64; 3]>,
    rpy_deg: Option<[f64; 3]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMaterial {
    color: String,
    pattern: Option<String>,
    color2: Option<String>,
    stripes: Option<u32>,
    split: Option<f64>,
    palette: Option<bool>,
    metallic: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVariation {
    scale: Option<[f64; 2]>,
    scale_xyz: Option<[[f64; 2]; 3]>,
    hue_jitter_deg: Option<f64>,
    saturation_jitter: Option<f64>,
    value_jitter: Option<f64>,
    palette: Option<Vec<String>>,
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
        match self {
            Shape::Lathe { .. } => "lathe",
            Shape::Box { .. } => "box",
            Shape::Cylinder { .. } => "cylinder",
            Shape::Sphere { .. } => "sphere",
            Shape::Ellipsoid { .. } => "ellipsoid",
            Shape::Capsule { .. } => "capsule",
            Shape::Extrusion { .. } => "extrusion",
            Shape::Tube { .. } => "tube",
            Shape::Torus { .. } => "torus",
        }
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
    /// Geometry parts.
    pub parts: Vec<Part>,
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
        let mut v = Validator {
            loc: &loc,
            file: source,
            issues: Vec::new(),
        };
        let class = v.class(raw);
        if v.issues.is_empty()
            && let Some(class) = class
        {
            return Ok(class);
        }
        Err(ObjectError::Invalid { issues: v.issues })
    }
}

// ---------------------------------------------------------------------------------------------
// Validation.

struct Validator<'a> {
    loc: &'a Locator<'a>,
    file: &'a Path,
    issues: Vec<FileIssue>,
}

fn root() -> FieldPath {
    FieldPath::default()
}

impl Validator<'_> {
    fn issue(&mut self, path: &FieldPath, message: String) {
        let (line, column) = match self.loc.span_of(path) {
            Some(s) => {
                let (l, c) = self.loc.line_col(s.start);
                (Some(l), Some(c))
            }
            None => (None, None),
        };
        self.issues.push(FileIssue {
            file: self.file.to_path_buf(),
            line,
            column,
            field: path.render(),
            message,
        });
    }

    fn finite(&mut self, path: &FieldPath, x: f64) -> bool {
        if x.is_finite() {
            true
        } else {
            self.issue(path, format!("{x} is not a finite number"));
            false
        }
    }

    fn positive(&mut self, path: &FieldPath, x: f64) -> f64 {
        if self.finite(path, x) && x <= 0.0 {
            self.issue(path, format!("{x} must be > 0"));
        }
        x
    }

    fn non_negative(&mut self, path: &FieldPath, x: f64) -> f64 {
        if self.finite(path, x) && x < 0.0 {
            self.issue(path, format!("{x} must be >= 0"));
        }
        x
    }

    fn range(&mut self, path: &FieldPath, x: f64, lo: f64, hi: f64) -> f64 {
        if self.finite(path, x) && !(lo..=hi).contains(&x) {
            self.issue(path, format!("{x} is out of range; expected {lo}..={hi}"));
        }
        x
    }

    fn words(&mut self, path: &FieldPath, list: &[String], what: &str) {
        if list.is_empty() {
            self.issue(path, format!("is empty; expected at least one {what}"));
        }
        for (i, w) in list.iter().enumerate() {
            let ok = !w.is_empty()
                && w.split(' ').all(|part| {
                    !part.is_empty()
                        && part.chars().any(|c| c.is_ascii_lowercase())
                        && part.chars().all(|c| {
                            c.is_ascii_lowercase() || c.is_ascii_digit() || "-'".contains(c)
                        })
                });
            if !ok {
                self.issue(
                    &path.index(i),
                    format!(
                        "{w:?} is not a lowercase {what}; expected words of a-z (digits, '-' and \"'\" allowed) separated by single spaces"
                    ),
                );
            }
            if list[..i].contains(w) {
                self.issue(&path.index(i), format!("{w:?} is listed twice"));
            }
        }
    }

    fn color(&mut self, path: &FieldPath, s: &str) -> [u8; 3] {
        match parse_hex_color(s) {
            Some(c) => c,
            None => {
                self.issue(
                    path,
                    format!("{s:?} is not a colour; expected \"#rrggbb\" (sRGB hex)"),
                );
                [0, 0, 0]
            }
        }
    }

    fn class(&mut self, raw: RawClass) -> Option<ObjectClass> {
        let r = root();
        let stem = self
            .file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let id_ok = !raw.id.is_empty()
            && raw
                .id
                .chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_');
        if !id_ok {
            self.issue(
                &r.key("id"),
                format!("{:?} is not a valid id; expected [a-z0-9_]+", raw.id),
            );
        } else if raw.id != stem {
            self.issue(
                &r.key("id"),
                format!(
                    "{:?} differs from the file name; expected {stem:?} (the file stem)",
                    raw.id
                ),
            );
        }
        self.words(&r.key("nouns"), &raw.nouns, "noun");
        self.words(&r.key("verbs"), &raw.verbs, "verb");
        if let Some(y) = &raw.ycb
            && y.trim().is_empty()
        {
            self.issue(
                &r.key("ycb"),
                "is empty; expected a YCB id like \"025_mug\"".into(),
            );
        }
        let mass = match (raw.mass_kg, raw.density_kg_m3) {
            (Some(kg), None) => {
                self.positive(&r.key("mass_kg"), kg);
                MassSpec::Mass { kg }
            }
            (None, Some(d)) => {
                self.positive(&r.key("density_kg_m3"), d);
                MassSpec::Density { kg_m3: d }
            }
            (Some(_), Some(_)) => {
                self.issue(
                    &r.key("density_kg_m3"),
                    "both mass_kg and density_kg_m3 are given; expected exactly one".into(),
                );
                MassSpec::Mass { kg: 1.0 }
            }
            (None, None) => {
                self.issue(
                    &r,
                    "neither mass_kg nor density_kg_m3 is given; expected exactly one".into(),
                );
                MassSpec::Mass { kg: 1.0 }
            }
        };
        self.range(&r.key("friction"), raw.friction, 0.0, 2.0);
        self.range(&r.key("restitution"), raw.restitution, 0.0, 1.0);
        let graspable = raw.graspable.unwrap_or(true);
        match (&raw.ungraspable_reason, graspable) {
            (None, false) => self.issue(
                &r.key("graspable"),
                "is false but ungraspable_reason is missing; expected a reason".into(),
            ),
            (Some(s), false) if s.trim().is_empty() => self.issue(
                &r.key("ungraspable_reason"),
                "is empty; expected a reason".into(),
            ),
            (Some(_), true) => self.issue(
                &r.key("ungraspable_reason"),
                "is given but graspable is true; expected it only with graspable = false".into(),
            ),
            _ => {}
        }
        if raw.parts.is_empty() {
            self.issue(
                &r.key("parts"),
                "is empty; expected at least one part".into(),
            );
        }
        let mut parts = Vec::new();
        for (i, p) in raw.parts.into_iter().enumerate() {
            if let Some(part) = self.part(&r.key("parts").index(i), p) {
                parts.push(part);
            }
        }
        let variation = match raw.variation {
            Some(v) => self.variation(&r.key("variation"), v),
            None => Variation::default(),
        };
        Some(ObjectClass {
            id: raw.id,
            nouns: raw.nouns,
            verbs: raw.verbs,
            ycb: raw.ycb,
            mass,
            friction: raw.friction,
            restitution: raw.restitution,
            graspable,
            ungraspable_reason: raw.ungraspable_reason,
            parts,
            variation,
            source: self.file.to_path_buf(),
            scan: None,
            scan_dir: None,
        })
    }

    fn variation(&mut self, path: &FieldPath, v: RawVariation) -> Variation {
        let mut out = Variation::default();
        if let Some(s) = v.scale {
            self.scale_range(&path.key("scale"), s);
            out.scale = s;
        }
        if let Some(sx) = v.scale_xyz {
            for (k, s) in sx.iter().enumerate() {
                self.scale_range(&path.key("scale_xyz").index(k), *s);
            }
            out.scale_xyz = sx;
        }
        if let Some(h) = v.hue_jitter_deg {
            out.hue_jitter_deg = self.range(&path.key("hue_jitter_deg"), h, 0.0, 180.0);
        }
        if let Some(s) = v.saturation_jitter {
            out.saturation_jitter = self.range(&path.key("saturation_jitter"), s, 0.0, 1.0);
        }
        if let Some(s) = v.value_jitter {
            out.value_jitter = self.range(&path.key("value_jitter"), s, 0.0, 1.0);
        }
        if let Some(p) = v.palette {
            if p.is_empty() {
                self.issue(
                    &path.key("palette"),
                    "is empty; expected at least one colour".into(),
                );
            }
            for (i, c) in p.iter().enumerate() {
                let c = self.color(&path.key("palette").index(i), c);
                out.palette.push(c);
            }
        }
        out
    }

    fn scale_range(&mut self, path: &FieldPath, s: [f64; 2]) {
        if self.finite(path, s[0]) && self.finite(path, s[1]) {
            if s[0] <= 0.0 || s[1] <= 0.0 {
                self.issue(path, format!("{s:?} must be positive"));
            } else if s[0] > s[1] {
                self.issue(
                    path,
                    format!("{s:?} is not ordered; expected [lo, hi] with lo <= hi"),
                );
            }
        }
    }

    fn material(&mut self, path: &FieldPath, m: RawMaterial) -> PartMaterial {
        let color = self.color(&path.key("color"), &m.color);
        let pattern = match m.pattern.as_deref() {
            None | Some("plain") => Pattern::Plain,
            Some("two_tone") => Pattern::TwoTone,
            Some("stripes") => Pattern::Stripes,
            Some(other) => {
                self.issue(
                    &path.key("pattern"),
                    format!("{other:?} is not a pattern; expected one of plain, two_tone, stripes"),
                );
                Pattern::Plain
            }
        };
        let color2 = match &m.color2 {
            Some(c) => self.color(&path.key("color2"), c),
            None => color.map(|c| (f64::from(c) * 0.5) as u8),
        };
        let stripes = m.stripes.unwrap_or(4);
        if stripes == 0 || stripes > 64 {
            self.issue(
                &path.key("stripes"),
                format!("{stripes} is out of range; expected 1..=64"),
            );
        }
        let split = m.split.unwrap_or(0.5);
        if self.finite(&path.key("split"), split) && !(split > 0.0 && split < 1.0) {
            self.issue(
                &path.key("split"),
                format!("{split} is out of range; expected 0 < split < 1"),
            );
        }
        PartMaterial {
            color,
            pattern,
            color2,
            stripes,
            split,
            palette: m.palette.unwrap_or(false),
            metallic: m.metallic.unwrap_or(false),
        }
    }

    fn part(&mut self, path: &FieldPath, p: RawPart) -> Option<Part> {
        let pose = match &p.pose {
            Some(pose) => {
                let xyz = pose.xyz_m.unwrap_or([0.0; 3]);
                let rpy = pose.rpy_deg.unwrap_or([0.0; 3]);
                for (k, x) in xyz.iter().enumerate() {
                    self.finite(&path.key("pose").key("xyz_m").index(k), *x);
                }
                for (k, x) in rpy.iter().enumerate() {
                    self.finite(&path.key("pose").key("rpy_deg").index(k), *x);
                }
                PartPose {
                    xyz_m: xyz,
                    rpy_deg: rpy,
                }
            }
            None => PartPose::default(),
        };
        let material = self.material(&path.key("material"), p.material);
        // Which optional keys the shape uses; any other shape key given is an error.
        let all_keys: [(&str, bool); 17] = [
            ("profile_m", p.profile_m.is_some()),
            ("wall_m", p.wall_m.is_some()),
            ("segments", p.segments.is_some()),
            ("size_m", p.size_m.is_some()),
            ("corner_radius_m", p.corner_radius_m.is_some()),
            ("radius_m", p.radius_m.is_some()),
            ("height_m", p.height_m.is_some()),
            ("radii_m", p.radii_m.is_some()),
            ("length_m", p.length_m.is_some()),
            ("outline_m", p.outline_m.is_some()),
            ("thickness_m", p.thickness_m.is_some()),
            ("path_m", p.path_m.is_some()),
            ("smooth", p.smooth.is_some()),
            ("major_radius_m", p.major_radius_m.is_some()),
            ("minor_radius_m", p.minor_radius_m.is_some()),
            ("arc_deg", p.arc_deg.is_some()),
            ("name", false),
        ];
        let uses: &[&str] = match p.shape.as_str() {
            "lathe" => &["profile_m", "wall_m", "segments"],
            "box" => &["size_m", "corner_radius_m"],
            "cylinder" => &["radius_m", "height_m", "segments"],
            "sphere" => &["radius_m"],
            "ellipsoid" => &["radii_m"],
            "capsule" => &["radius_m", "length_m"],
            "extrusion" => &["outline_m", "thickness_m"],
            "tube" => &["path_m", "radius_m", "smooth", "segments"],
            "torus" => &["major_radius_m", "minor_radius_m", "arc_deg"],
            other => {
                self.issue(
                    &path.key("shape"),
                    format!(
                        "{other:?} is not a known part shape; expected one of {}",
                        KNOWN_SHAPES.join(", ")
                    ),
                );
                return None;
            }
        };
        for (k, given) in all_keys {
            if given && !uses.contains(&k) {
                self.issue(
                    &path.key(k),
                    format!(
                        "is not a field of shape {:?}; expected only {}",
                        p.shape,
                        uses.join(", ")
                    ),
                );
            }
        }
        let shape_name = p.shape.clone();
        let need = |v: &mut Self, key: &str, x: Option<f64>| -> f64 {
            match x {
                Some(x) => v.positive(&path.key(key), x),
                None => {
                    v.issue(
                        &path.key(key),
                        format!("is missing; shape {shape_name:?} needs it (a length > 0)"),
                    );
                    1.0
                }
            }
        };
        let segments = |v: &mut Self, default: u32| -> u32 {
            let s = p.segments.unwrap_or(default);
            if !(3..=256).contains(&s) {
                v.issue(
                    &path.key("segments"),
                    format!("{s} is out of range; expected 3..=256"),
                );
            }
            s
        };
        let shape = match p.shape.as_str() {
            "lathe" => {
                let profile = match &p.profile_m {
                    Some(pr) => pr.clone(),
                    None => {
                        self.issue(
                            &path.key("profile_m"),
                            "is missing; shape \"lathe\" needs [[r, z], ...]".into(),
                        );
                        Vec::new()
                    }
                };
                let wall = p.wall_m.map(|w| self.positive(&path.key("wall_m"), w));
                self.lathe_profile(&path.key("profile_m"), &profile, wall);
                Shape::Lathe {
                    profile_m: profile,
                    wall_m: wall,
                    segments: segments(self, 48),
                }
            }
            "box" => {
                let size = p.size_m.unwrap_or_else(|| {
                    self.issue(
                        &path.key("size_m"),
                        "is missing; shape \"box\" needs [x, y, z]".into(),
                    );
                    [1.0; 3]
                });
                for (k, s) in size.iter().enumerate() {
                    self.positive(&path.key("size_m").index(k), *s);
                }
                let cr = p.corner_radius_m.unwrap_or(0.0);
                self.non_negative(&path.key("corner_radius_m"), cr);
                let min_half = size.iter().fold(f64::INFINITY, |a, b| a.min(*b)) * 0.5;
                if cr >= min_half && min_half > 0.0 {
                    self.issue(
                        &path.key("corner_radius_m"),
                        format!(
                            "{cr} is too large; expected < half the smallest size ({min_half})"
                        ),
                    );
                }
                Shape::Box {
                    size_m: size,
                    corner_radius_m: cr,
                }
            }
            "cylinder" => Shape::Cylinder {
                radius_m: need(self, "radius_m", p.radius_m),
                height_m: need(self, "height_m", p.height_m),
                segments: segments(self, 48),
            },
            "sphere" => Shape::Sphere {
                radius_m: need(self, "radius_m", p.radius_m),
            },
            "ellipsoid" => {
                let radii = p.radii_m.unwrap_or_else(|| {
                    self.issue(
                        &path.key("radii_m"),
                        "is missing; shape \"ellipsoid\" needs [a, b, c]".into(),
                    );
                    [1.0; 3]
                });
                for (k, s) in radii.iter().enumerate() {
                    self.positive(&path.key("radii_m").index(k), *s);
                }
                Shape::Ellipsoid { radii_m: radii }
            }
            "capsule" => Shape::Capsule {
                radius_m: need(self, "radius_m", p.radius_m),
                length_m: need(self, "length_m", p.length_m),
            },
            "extrusion" => {
                let thickness = need(self, "thickness_m", p.thickness_m);
                let mut outline = match &p.outline_m {
                    Some(o) => o.clone(),
                    None => {
                        self.issue(
                            &path.key("outline_m"),
                            "is missing; shape \"extrusion\" needs [[x, y], ...]".into(),
                        );
                        Vec::new()
                    }
                };
                if self.outline(&path.key("outline_m"), &outline)
                    && polygon::signed_area(&outline) < 0.0
                {
                    outline.reverse();
                }
                Shape::Extrusion {
                    outline_m: outline,
                    thickness_m: thickness,
                }
            }
            "tube" => {
                let radius = need(self, "radius_m", p.radius_m);
                let pts = match &p.path_m {
                    Some(o) => o.clone(),
                    None => {
                        self.issue(
                            &path.key("path_m"),
                            "is missing; shape \"tube\" needs [[x, y, z], ...]".into(),
                        );
                        Vec::new()
                    }
                };
                let pp = path.key("path_m");
                if !pts.is_empty() && pts.len() < 2 {
                    self.issue(&pp, format!("has {} point; expected at least 2", pts.len()));
                }
                for (i, q) in pts.iter().enumerate() {
                    for (k, x) in q.iter().enumerate() {
                        self.finite(&pp.index(i).index(k), *x);
                    }
                    if i > 0 {
                        let d = dist3(pts[i - 1], *q);
                        if d < 1e-6 {
                            self.issue(
                                &pp.index(i),
                                format!(
                                    "{q:?} repeats the previous point; expected distinct points"
                                ),
                            );
                        }
                    }
                }
                Shape::Tube {
                    path_m: pts,
                    radius_m: radius,
                    smooth: p.smooth.unwrap_or(true),
                    segments: segments(self, 24),
                }
            }
            "torus" => {
                let major = need(self, "major_radius_m", p.major_radius_m);
                let minor = need(self, "minor_radius_m", p.minor_radius_m);
                if minor >= major {
                    self.issue(
                        &path.key("minor_radius_m"),
                        format!("{minor} must be smaller than major_radius_m ({major})"),
                    );
                }
                let arc = p.arc_deg.unwrap_or(360.0);
                if self.finite(&path.key("arc_deg"), arc) && !(arc > 0.0 && arc <= 360.0) {
                    self.issue(
                        &path.key("arc_deg"),
                        format!("{arc} is out of range; expected 0 < arc_deg <= 360"),
                    );
                }
                Shape::Torus {
                    major_radius_m: major,
                    minor_radius_m: minor,
                    arc_deg: arc,
                }
            }
            _ => return None,
        };
        Some(Part {
            name: p.name,
            pose,
            material,
            shape,
        })
    }

    fn lathe_profile(&mut self, path: &FieldPath, profile: &[[f64; 2]], wall: Option<f64>) {
        if profile.is_empty() {
            return;
        }
        if profile.len() < 2 {
            self.issue(
                path,
                format!("has {} point; expected at least 2", profile.len()),
            );
            return;
        }
        let mut ok = true;
        for (i, q) in profile.iter().enumerate() {
            for (k, x) in q.iter().enumerate() {
                ok &= self.finite(&path.index(i).index(k), *x);
            }
            if q[0] < 0.0 {
                self.issue(
                    &path.index(i),
                    format!("{q:?} has radius < 0; expected r >= 0"),
                );
                ok = false;
            }
            if i > 0 && dist2(profile[i - 1], *q) < 1e-7 {
                self.issue(&path.index(i), format!("{q:?} repeats the previous point"));
                ok = false;
            }
        }
        if !ok {
            return;
        }
        if profile.iter().all(|q| q[0] <= 0.0) {
            self.issue(
                path,
                "has no point with r > 0; expected a profile away from the axis".into(),
            );
            return;
        }
        if let Some((i, j)) = polygon::first_self_intersection(profile, false) {
            self.issue(
                &path.index(j),
                format!(
                    "the profile self-intersects: segment {i} ({:?} to {:?}) crosses segment {j} ({:?} to {:?}); expected a simple profile",
                    profile[i],
                    profile[i + 1],
                    profile[j],
                    profile[j + 1]
                ),
            );
            return;
        }
        let closed = super::geometry::lathe_closed_profile(profile);
        if polygon::first_self_intersection(&closed, true).is_some() {
            self.issue(
                path,
                "the profile crosses the axis closure (the profile closed along r = 0 is not simple); expected a profile that does not fold over itself".into(),
            );
            return;
        }
        if let Some(w) = wall {
            if profile.last().is_some_and(|q| q[0] <= 0.0) {
                self.issue(
                    path,
                    "a hollow lathe (wall_m) must end at r > 0 (the open rim)".into(),
                );
                return;
            }
            if let Err(msg) = super::geometry::hollow_wall_profile(profile, w) {
                self.issue(&path.parent_key("wall_m"), msg);
            }
        }
    }

    fn outline(&mut self, path: &FieldPath, outline: &[[f64; 2]]) -> bool {
        if outline.is_empty() {
            return false;
        }
        if outline.len() < 3 {
            self.issue(
                path,
                format!("has {} points; expected at least 3", outline.len()),
            );
            return false;
        }
        let mut ok = true;
        for (i, q) in outline.iter().enumerate() {
            for (k, x) in q.iter().enumerate() {
                ok &= self.finite(&path.index(i).index(k), *x);
            }
        }
        if !ok {
            return false;
        }
        if let Some((i, j)) = polygon::first_self_intersection(outline, true) {
            self.issue(
                &path.index(j),
                format!(
                    "the outline self-intersects: edge {i} crosses edge {j}; expected a simple polygon"
                ),
            );
            return false;
        }
        if polygon::signed_area(outline).abs() < 1e-9 {
            self.issue(path, "encloses no area; expected a simple polygon".into());
            return false;
        }
        true
    }
}

impl FieldPath {
    /// The sibling key `k` of this path's last key.
    fn parent_key(&self, k: &str) -> FieldPath {
        let mut v = self.0.clone();
        v.pop();
        FieldPath(v).key(k)
    }
}

fn dist2(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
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
