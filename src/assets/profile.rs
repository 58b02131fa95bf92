//! The robot profile: what the simulator, the grasp planner and the scene checks need to know
//! about a robot beyond its URDF (which links are the flange and the tool centre point, which
//! collision elements are finger pads, the gripper's geometry), read from a TOML file beside
//! the URDF: `robots/NAME.urdf` has `robots/NAME.profile.toml` (see `robots/README.md`).

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::urdf::{JointKind, RobotModel};

/// Geometry of a parallel gripper in its TCP frame (z along the approach, y along the finger
/// motion): the `[gripper]` table of a robot profile.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripperGeometry {
    /// Largest opening between the pads (m): the sum of the finger joints' upper limits.
    pub stroke_m: f64,
    /// Finger width along TCP x (m).
    pub finger_width_m: f64,
    /// Finger thickness along TCP y (m).
    pub finger_thickness_m: f64,
    /// Fingertip position along TCP z (m; positive = beyond the TCP).
    pub tip_z_m: f64,
    /// Pad extent along TCP z (m), centred on the TCP.
    pub pad_half_length_m: f64,
    /// Palm face position along TCP z (negative: behind the TCP).
    pub palm_z_m: f64,
    /// Palm half sizes along TCP x and y (m).
    pub palm_half_xy_m: [f64; 2],
}

impl Default for GripperGeometry {
    /// The bundled 2F-85-like gripper's (`robots/iiwa14_gripper.profile.toml`), for worlds
    /// and planners built without files.
    fn default() -> Self {
        Self {
            stroke_m: 0.085,
            finger_width_m: 0.022,
            finger_thickness_m: 0.012,
            tip_z_m: 0.02,
            pad_half_length_m: 0.02,
            palm_z_m: -0.03,
            palm_half_xy_m: [0.03, 0.045],
        }
    }
}

/// A robot profile (`NAME.profile.toml` beside `NAME.urdf`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotProfile {
    /// The arm's flange link: links from it on are the gripper's.
    pub flange_link: String,
    /// The tool-centre-point link: the tip of the arm chain that IK and planning use.
    pub tcp_link: String,
    /// The `name` of the collision elements that are finger pads (`<collision name="pad">`):
    /// they get the pad friction, and the links carrying them are the driven fingers.
    pub pad_collision: String,
    /// The links carrying the pads, sorted by name.
    pub finger_links: Vec<String>,
    /// The gripper's geometry in the TCP frame.
    pub gripper: GripperGeometry,
}

impl Default for RobotProfile {
    /// The bundled iiwa 14 with its 2F-85-like gripper (`robots/iiwa14_gripper.profile.toml`),
    /// for worlds and planners built without files.
    fn default() -> Self {
        Self {
            flange_link: "iiwa_flange".into(),
            tcp_link: "gripper_tcp".into(),
            pad_collision: "pad".into(),
            finger_links: vec!["gripper_finger_left".into(), "gripper_finger_right".into()],
            gripper: GripperGeometry::default(),
        }
    }
}

/// Why a robot profile could not be loaded or does not fit its URDF.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ProfileError {
    /// The URDF has no profile beside it.
    #[error(
        "{}: no robot profile: expected `{}` beside the URDF (the URDF's stem + `.profile.toml`; see robots/README.md)",
        urdf.display(), file.display()
    )]
    Missing {
        /// The URDF.
        urdf: PathBuf,
        /// The profile path looked for.
        file: PathBuf,
    },
    /// The file could not be read.
    #[error("{}: cannot read: {source}", file.display())]
    Io {
        /// The profile file.
        file: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The file is not a valid profile (syntax, unknown or missing keys, wrong types).
    #[error("{}:{line}:{column}: {message}", file.display())]
    Parse {
        /// The profile file.
        file: PathBuf,
        /// 1-based line (0: unknown).
        line: usize,
        /// 1-based column (0: unknown).
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// A value is out of range or does not match the URDF.
    #[error("{}:{line}: `{field}` = {value}: expected {expected}", file.display())]
    Invalid {
        /// The profile file.
        file: PathBuf,
        /// 1-based line of the field (0: unknown).
        line: usize,
        /// The field (`gripper.stroke_m`).
        field: String,
        /// The value found.
        value: String,
        /// What was expected.
        expected: String,
    },
}

impl ProfileError {
    /// The file, line and column the error points at (line and column 0 where unknown).
    pub fn location(&self) -> (&Path, usize, usize) {
        match self {
            Self::Missing { urdf, .. } => (urdf, 0, 0),
            Self::Io { file, .. } => (file, 0, 0),
            Self::Parse {
                file, line, column, ..
            } => (file, *line, *column),
            Self::Invalid { file, line, .. } => (file, *line, 0),
        }
    }
}

/// The profile path of a URDF: `NAME.urdf` → `NAME.profile.toml` in the same folder.
pub fn profile_path(urdf: &Path) -> PathBuf {
    let stem = urdf.file_stem().map(|s| s.to_string_lossy().into_owned());
    urdf.with_file_name(format!("{}.profile.toml", stem.unwrap_or_default()))
}

/// Loads the profile of the URDF at `urdf` ([`profile_path`]); a missing file is
/// [`ProfileError::Missing`].
pub fn load_profile(urdf: &Path) -> Result<RobotProfile, ProfileError> {
    let file = profile_path(urdf);
    if !file.is_file() {
        return Err(ProfileError::Missing {
            urdf: urdf.to_path_buf(),
            file,
        });
    }
    let text = std::fs::read_to_string(&file).map_err(|source| ProfileError::Io {
        file: file.clone(),
        source,
    })?;
    RobotProfile::from_toml_str(&text, &file)
}

/// Line and column (1-based) of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// 1-based line of the first line that sets key `key` (0 when none does).
fn key_line(text: &str, key: &str) -> usize {
    text.lines()
        .position(|l| {
            l.trim_start()
                .strip_prefix(key)
                .is_some_and(|r| r.trim_start().starts_with('='))
        })
        .map_or(0, |i| i + 1)
}

impl RobotProfile {
    /// Parses and range-checks profile text; `file` is where it came from (for messages).
    pub fn from_toml_str(text: &str, file: &Path) -> Result<RobotProfile, ProfileError> {
        let profile: RobotProfile = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map_or((0, 0), |s| line_column(text, s.start));
            ProfileError::Parse {
                file: file.to_path_buf(),
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })?;
        let invalid = |field: &str, value: String, expected: &str| ProfileError::Invalid {
            file: file.to_path_buf(),
            line: key_line(text, field.rsplit('.').next().unwrap_or(field)),
            field: field.to_string(),
            value,
            expected: expected.to_string(),
        };
        for (field, name) in [
            ("flange_link", &profile.flange_link),
            ("tcp_link", &profile.tcp_link),
            ("pad_collision", &profile.pad_collision),
        ] {
            if name.is_empty() {
                return Err(invalid(field, "\"\"".into(), "a non-empty name"));
            }
        }
        if profile.finger_links.len() != 2 {
            return Err(invalid(
                "finger_links",
                format!("{:?}", profile.finger_links),
                "two link names (a parallel gripper's fingers)",
            ));
        }
        let g = &profile.gripper;
        let positive = [
            ("gripper.stroke_m", g.stroke_m),
            ("gripper.finger_width_m", g.finger_width_m),
            ("gripper.finger_thickness_m", g.finger_thickness_m),
            ("gripper.pad_half_length_m", g.pad_half_length_m),
            ("gripper.palm_half_xy_m[0]", g.palm_half_xy_m[0]),
            ("gripper.palm_half_xy_m[1]", g.palm_half_xy_m[1]),
        ];
        for (field, v) in positive {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err(invalid(field, v.to_string(), "a length in (0, 1) m"));
            }
        }
        if !(g.tip_z_m.is_finite() && g.tip_z_m > -0.5 && g.tip_z_m < 0.5) {
            return Err(invalid(
                "gripper.tip_z_m",
                g.tip_z_m.to_string(),
                "a position in (-0.5, 0.5) m",
            ));
        }
        if !(g.palm_z_m.is_finite() && g.palm_z_m < g.tip_z_m && g.palm_z_m > -0.5) {
            return Err(invalid(
                "gripper.palm_z_m",
                g.palm_z_m.to_string(),
                &format!("a position in (-0.5, tip_z_m = {}) m", g.tip_z_m),
            ));
        }
        Ok(profile)
    }

    /// Checks the profile against its robot: the flange and TCP links exist, exactly the
    /// finger links carry pad collisions, and the stroke is the
    /// sum of the finger joints' upper limits (to 1e-9 m). `file` is the profile's path.
    pub fn check_against(&self, model: &RobotModel, file: &Path) -> Result<(), ProfileError> {
        let invalid = |field: &str, value: String, expected: String| ProfileError::Invalid {
            file: file.to_path_buf(),
            line: 0,
            field: field.to_string(),
            value,
            expected,
        };
        for (field, name) in [
            ("flange_link", &self.flange_link),
            ("tcp_link", &self.tcp_link),
        ] {
            if model.link(name).is_none() {
                return Err(invalid(
                    field,
                    format!("\"{name}\""),
                    format!("a link of the URDF robot `{}`", model.name),
                ));
            }
        }
        let mut pads: Vec<String> = model
            .links
            .iter()
            .filter(|l| {
                l.collisions
                    .iter()
                    .any(|c| c.name.as_deref() == Some(self.pad_collision.as_str()))
            })
            .map(|l| l.name.clone())
            .collect();
        pads.sort();
        let mut fingers = self.finger_links.clone();
        fingers.sort();
        if pads != fingers {
            return Err(invalid(
                "finger_links",
                format!("{:?}", self.finger_links),
                format!(
                    "the links with a `{}` collision in the URDF: {pads:?}",
                    self.pad_collision
                ),
            ));
        }
        let mut stroke_m = 0.0;
        for f in &fingers {
            let joint = model
                .parent_joint(f)
                .filter(|j| j.kind == JointKind::Prismatic);
            let Some(upper) = joint.and_then(|j| j.limit.as_ref()).map(|l| l.upper) else {
                return Err(invalid(
                    "finger_links",
                    format!("\"{f}\""),
                    "a link on a prismatic joint with limits".into(),
                ));
            };
            stroke_m += upper;
        }
        if (stroke_m - self.gripper.stroke_m).abs() > 1e-9 {
            return Err(invalid(
                "gripper.stroke_m",
                self.gripper.stroke_m.to_string(),
                format!("the fingers' summed upper limits in the URDF, {stroke_m} m"),
            ));
        }
        Ok(())
    }
}
