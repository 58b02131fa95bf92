//! urdf-rs types to [`super::RobotModel`]: links, geometry, joints, the kinematic tree and
//! mimic checks, and XML errors located by line.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3};

use super::super::package::PackagePath;
use super::{
    Geometry, Inertial, Joint, JointKind, JointLimit, Link, Mimic, RobotModel, Shape, UrdfError,
};

/// The file and its text, for messages with line numbers.
pub(super) struct Ctx<'a> {
    pub(super) file: &'a Path,
    pub(super) text: &'a str,
}

impl Ctx<'_> {
    /// The 1-based line of the first `<tag ... name="name"` in the text.
    fn line_of(&self, tag: &str, name: &str) -> Option<usize> {
        let open = format!("<{tag}");
        let attr1 = format!("name=\"{name}\"");
        let attr2 = format!("name='{name}'");
        let mut pos = 0;
        while let Some(i) = self.text[pos..].find(&open) {
            let start = pos + i;
            let end = self.text[start..]
                .find('>')
                .map_or(self.text.len(), |e| start + e);
            let tag_text = &self.text[start..end];
            if tag_text.contains(&attr1) || tag_text.contains(&attr2) {
                return Some(self.text[..start].matches('\n').count() + 1);
            }
            pos = start + open.len();
        }
        None
    }

    fn finite(
        &self,
        tag: &str,
        name: &str,
        element: &str,
        field: &str,
        value: f64,
    ) -> Result<f64, UrdfError> {
        if value.is_finite() {
            Ok(value)
        } else {
            Err(self.bad(tag, name, element, field, value, "a finite number"))
        }
    }

    fn bad(
        &self,
        tag: &str,
        name: &str,
        element: &str,
        field: &str,
        value: f64,
        expected: &'static str,
    ) -> UrdfError {
        UrdfError::BadNumber {
            file: self.file.to_path_buf(),
            line: self.line_of(tag, name),
            element: element.to_string(),
            field: field.to_string(),
            value,
            expected,
        }
    }

    fn pose(
        &self,
        tag: &str,
        name: &str,
        element: &str,
        pose: &urdf_rs::Pose,
    ) -> Result<Isometry3<f64>, UrdfError> {
        for (i, v) in pose.xyz.iter().enumerate() {
            self.finite(tag, name, element, &format!("xyz[{i}]"), *v)?;
        }
        for (i, v) in pose.rpy.iter().enumerate() {
            self.finite(tag, name, element, &format!("rpy[{i}]"), *v)?;
        }
        Ok(Isometry3::from_parts(
            Translation3::new(pose.xyz[0], pose.xyz[1], pose.xyz[2]),
            UnitQuaternion::from_euler_angles(pose.rpy[0], pose.rpy[1], pose.rpy[2]),
        ))
    }

    fn positive(
        &self,
        link: &str,
        element: &str,
        field: &str,
        value: f64,
    ) -> Result<f64, UrdfError> {
        if value.is_finite() && value > 0.0 {
            Ok(value)
        } else {
            Err(self.bad(
                "link",
                link,
                element,
                field,
                value,
                "a positive finite number",
            ))
        }
    }
}

pub(super) fn xml_error(file: &Path, text: &str, message: &str) -> UrdfError {
    // RustyXML reports "Parse error; Line: N, Column: M, Reason: ...".
    let number_after = |key: &str| -> Option<usize> {
        let i = message.find(key)? + key.len();
        let digits: String = message[i..]
            .chars()
            .take_while(char::is_ascii_digit)
            .collect();
        digits.parse().ok()
    };
    let (mut line, column) = (number_after("Line: "), number_after("Column: "));
    let mut message = message.to_string();
    if line.is_none()
        && let Some((l, detail)) = find_bad_nesting(text)
    {
        line = Some(l);
        message = format!("{message}: {detail}");
    }
    UrdfError::Xml {
        file: file.to_path_buf(),
        line,
        column,
        message,
    }
}

/// The line and a description of the first tag-nesting error, for messages only: a simple
/// scan that skips comments, declarations and CDATA.
fn find_bad_nesting(text: &str) -> Option<(usize, String)> {
    let line_at = |i: usize| text[..i].matches('\n').count() + 1;
    let mut stack: Vec<(&str, usize)> = Vec::new();
    let mut pos = 0;
    while let Some(off) = text[pos..].find('<') {
        let start = pos + off;
        let rest = &text[start..];
        let skip_to = |end: &str| rest.find(end).map(|e| start + e + end.len());
        if rest.starts_with("<!--") {
            pos = skip_to("-->")?;
            continue;
        }
        if rest.starts_with("<![CDATA[") {
            pos = skip_to("]]>")?;
            continue;
        }
        if rest.starts_with("<?") || rest.starts_with("<!") {
            pos = skip_to(">")?;
            continue;
        }
        let end = start + rest.find('>')?;
        let inner = &text[start + 1..end];
        pos = end + 1;
        if let Some(name) = inner.strip_prefix('/') {
            let name = name.trim();
            match stack.pop() {
                Some((open, _)) if open == name => {}
                Some((open, opened)) => {
                    return Some((
                        line_at(start),
                        format!(
                            "closing tag </{name}> on line {} does not match <{open}> opened on line {opened}",
                            line_at(start)
                        ),
                    ));
                }
                None => {
                    return Some((
                        line_at(start),
                        format!("closing tag </{name}> has no opening tag"),
                    ));
                }
            }
        } else if !inner.ends_with('/') {
            let name = inner.split_whitespace().next().unwrap_or("");
            stack.push((name, line_at(start)));
        }
    }
    stack.last().map(|(open, opened)| {
        (
            *opened,
            format!("<{open}> opened on line {opened} is never closed"),
        )
    })
}

pub(super) fn rgba(v: &urdf_rs::Vec4) -> [f32; 4] {
    [v[0] as f32, v[1] as f32, v[2] as f32, v[3] as f32]
}

pub(super) fn convert_link(
    cx: &Ctx<'_>,
    l: &urdf_rs::Link,
    materials: &BTreeMap<&str, [f32; 4]>,
    base_dir: &Path,
    packages: &PackagePath,
) -> Result<Link, UrdfError> {
    let name = l.name.as_str();
    let inertial_el = format!("link `{name}` inertial");
    let i = &l.inertial;
    let mass_kg = i.mass.value;
    if !(mass_kg.is_finite() && mass_kg >= 0.0) {
        return Err(cx.bad(
            "link",
            name,
            &inertial_el,
            "mass",
            mass_kg,
            "a finite number >= 0",
        ));
    }
    let link_from_com = cx.pose("link", name, &inertial_el, &i.origin)?;
    let t = &i.inertia;
    for (field, v) in [
        ("ixx", t.ixx),
        ("ixy", t.ixy),
        ("ixz", t.ixz),
        ("iyy", t.iyy),
        ("iyz", t.iyz),
        ("izz", t.izz),
    ] {
        cx.finite("link", name, &inertial_el, field, v)?;
    }
    let inertia_kg_m2 = Matrix3::new(
        t.ixx, t.ixy, t.ixz, //
        t.ixy, t.iyy, t.iyz, //
        t.ixz, t.iyz, t.izz,
    );

    let mut visuals = Vec::with_capacity(l.visual.len());
    for (k, v) in l.visual.iter().enumerate() {
        let element = format!("link `{name}` visual {k}");
        let color_rgba = v.material.as_ref().and_then(|m| {
            m.color
                .as_ref()
                .map(|c| rgba(&c.rgba))
                .or_else(|| materials.get(m.name.as_str()).copied())
        });
        visuals.push(Shape {
            name: v.name.clone(),
            link_from_shape: cx.pose("link", name, &element, &v.origin)?,
            geometry: convert_geometry(cx, name, &element, &v.geometry, base_dir, packages)?,
            color_rgba,
        });
    }
    let mut collisions = Vec::with_capacity(l.collision.len());
    for (k, c) in l.collision.iter().enumerate() {
        let element = format!("link `{name}` collision {k}");
        collisions.push(Shape {
            name: c.name.clone(),
            link_from_shape: cx.pose("link", name, &element, &c.origin)?,
            geometry: convert_geometry(cx, name, &element, &c.geometry, base_dir, packages)?,
            color_rgba: None,
        });
    }
    Ok(Link {
        name: name.to_string(),
        inertial: Inertial {
            mass_kg,
            link_from_com,
            inertia_kg_m2,
        },
        visuals,
        collisions,
    })
}

fn convert_geometry(
    cx: &Ctx<'_>,
    link: &str,
    element: &str,
    g: &urdf_rs::Geometry,
    base_dir: &Path,
    packages: &PackagePath,
) -> Result<Geometry, UrdfError> {
    Ok(match g {
        urdf_rs::Geometry::Box { size } => Geometry::Box {
            size_m: Vector3::new(
                cx.positive(link, element, "box size[0]", size[0])?,
                cx.positive(link, element, "box size[1]", size[1])?,
                cx.positive(link, element, "box size[2]", size[2])?,
            ),
        },
        urdf_rs::Geometry::Cylinder { radius, length } => Geometry::Cylinder {
            radius_m: cx.positive(link, element, "cylinder radius", *radius)?,
            length_m: cx.positive(link, element, "cylinder length", *length)?,
        },
        urdf_rs::Geometry::Capsule { radius, length } => Geometry::Capsule {
            radius_m: cx.positive(link, element, "capsule radius", *radius)?,
            length_m: cx.positive(link, element, "capsule length", *length)?,
        },
        urdf_rs::Geometry::Sphere { radius } => Geometry::Sphere {
            radius_m: cx.positive(link, element, "sphere radius", *radius)?,
        },
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let scale = match scale {
                Some(s) => Vector3::new(
                    cx.finite("link", link, element, "mesh scale[0]", s[0])?,
                    cx.finite("link", link, element, "mesh scale[1]", s[1])?,
                    cx.finite("link", link, element, "mesh scale[2]", s[2])?,
                ),
                None => Vector3::new(1.0, 1.0, 1.0),
            };
            let path = packages.resolve(filename, base_dir).map_err(|e| match e {
                UrdfError::FileNotFound { tried, .. } => UrdfError::MissingMesh {
                    file: cx.file.to_path_buf(),
                    line: cx.line_of("link", link),
                    link: link.to_string(),
                    filename: filename.clone(),
                    tried,
                },
                other => UrdfError::MeshPath {
                    file: cx.file.to_path_buf(),
                    line: cx.line_of("link", link),
                    link: link.to_string(),
                    source: Box::new(other),
                },
            })?;
            Geometry::Mesh { path, scale }
        }
    })
}

pub(super) fn convert_joint(cx: &Ctx<'_>, j: &urdf_rs::Joint) -> Result<Joint, UrdfError> {
    let name = j.name.as_str();
    let element = format!("joint `{name}`");
    let kind = match j.joint_type {
        urdf_rs::JointType::Fixed => JointKind::Fixed,
        urdf_rs::JointType::Revolute => JointKind::Revolute,
        urdf_rs::JointType::Continuous => JointKind::Continuous,
        urdf_rs::JointType::Prismatic => JointKind::Prismatic,
        ref other => {
            return Err(UrdfError::UnsupportedJoint {
                file: cx.file.to_path_buf(),
                line: cx.line_of("joint", name),
                joint: name.to_string(),
                kind: format!("{other:?}").to_lowercase(),
            });
        }
    };
    let parent_from_joint = cx.pose("joint", name, &format!("{element} origin"), &j.origin)?;
    let mut axis_v = Vector3::zeros();
    for i in 0..3 {
        axis_v[i] = cx.finite(
            "joint",
            name,
            &format!("{element} axis"),
            &format!("xyz[{i}]"),
            j.axis.xyz[i],
        )?;
    }
    let axis = match Unit::try_new(axis_v, 1e-9) {
        Some(a) => a,
        None if kind == JointKind::Fixed => Vector3::z_axis(),
        None => {
            return Err(cx.bad(
                "joint",
                name,
                &format!("{element} axis"),
                "length",
                0.0,
                "a non-zero vector",
            ));
        }
    };

    let l = &j.limit;
    // urdf-rs fills an absent <limit> with zeros (URDF < 1.2) or infinities (URDF >= 1.2).
    let absent = (l.lower == 0.0 && l.upper == 0.0 && l.velocity == 0.0 && l.effort == 0.0)
        || (l.lower == f64::NEG_INFINITY
            && l.upper == f64::INFINITY
            && l.velocity == f64::INFINITY
            && l.effort == f64::INFINITY);
    let limit = if kind == JointKind::Fixed || absent {
        None
    } else {
        let lim_el = format!("{element} limit");
        for (field, v) in [("lower", l.lower), ("upper", l.upper)] {
            if v.is_nan() || (kind != JointKind::Continuous && !v.is_finite()) {
                return Err(cx.bad("joint", name, &lim_el, field, v, "a finite number"));
            }
        }
        for (field, v) in [("velocity", l.velocity), ("effort", l.effort)] {
            if v.is_nan() || v < 0.0 {
                return Err(cx.bad("joint", name, &lim_el, field, v, "a number >= 0"));
            }
        }
        let (lower, upper) = if kind == JointKind::Continuous {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            (l.lower, l.upper)
        };
        if lower > upper {
            return Err(UrdfError::BadLimit {
                file: cx.file.to_path_buf(),
                line: cx.line_of("joint", name),
                joint: name.to_string(),
                lower,
                upper,
            });
        }
        Some(JointLimit {
            lower,
            upper,
            velocity: l.velocity,
            effort: l.effort,
        })
    };
    let mimic = match &j.mimic {
        Some(m) => Some(Mimic {
            joint: m.joint.clone(),
            multiplier: cx.finite(
                "joint",
                name,
                &format!("{element} mimic"),
                "multiplier",
                m.multiplier.unwrap_or(1.0),
            )?,
            offset: cx.finite(
                "joint",
                name,
                &format!("{element} mimic"),
                "offset",
                m.offset.unwrap_or(0.0),
            )?,
        }),
        None => None,
    };
    Ok(Joint {
        name: name.to_string(),
        kind,
        parent: j.parent.link.clone(),
        child: j.child.link.clone(),
        parent_from_joint,
        axis,
        limit,
        mimic,
    })
}

pub(super) fn check_tree(cx: &Ctx<'_>, model: &RobotModel) -> Result<(), UrdfError> {
    let tree_err = |tag: &str, name: &str, reason: String| UrdfError::NotATree {
        file: cx.file.to_path_buf(),
        line: cx.line_of(tag, name),
        reason,
    };
    let mut link_names = BTreeSet::new();
    for l in &model.links {
        if !link_names.insert(l.name.as_str()) {
            return Err(tree_err(
                "link",
                &l.name,
                format!("link `{}` is defined twice", l.name),
            ));
        }
    }
    if model.links.is_empty() {
        return Err(tree_err("robot", "", "the robot has no links".into()));
    }
    let mut joint_names = BTreeSet::new();
    let mut parent_of: BTreeMap<&str, &str> = BTreeMap::new();
    for j in &model.joints {
        if !joint_names.insert(j.name.as_str()) {
            return Err(tree_err(
                "joint",
                &j.name,
                format!("joint `{}` is defined twice", j.name),
            ));
        }
        for (role, link) in [("parent", &j.parent), ("child", &j.child)] {
            if !link_names.contains(link.as_str()) {
                return Err(tree_err(
                    "joint",
                    &j.name,
                    format!("joint `{}` names unknown {role} link `{link}`", j.name),
                ));
            }
        }
        if let Some(other) = parent_of.insert(j.child.as_str(), j.parent.as_str()) {
            return Err(tree_err(
                "joint",
                &j.name,
                format!(
                    "link `{}` has two parents (`{other}` and `{}`)",
                    j.child, j.parent
                ),
            ));
        }
    }
    let roots: Vec<&str> = model
        .links
        .iter()
        .map(|l| l.name.as_str())
        .filter(|n| !parent_of.contains_key(n))
        .collect();
    if roots.len() != 1 {
        let reason = if roots.is_empty() {
            "no root link (the joints form a cycle)".to_string()
        } else {
            format!("several root links: {}", roots.join(", "))
        };
        let line_link = roots.get(1).copied().unwrap_or("");
        return Err(tree_err("link", line_link, reason));
    }
    // Every link must reach the root; a cycle among non-root links never does.
    for l in &model.links {
        let mut cur = l.name.as_str();
        let mut steps = 0;
        while let Some(p) = parent_of.get(cur) {
            cur = p;
            steps += 1;
            if steps > model.links.len() {
                return Err(tree_err(
                    "link",
                    &l.name,
                    format!("link `{}` is on a cycle of joints", l.name),
                ));
            }
        }
    }
    Ok(())
}

pub(super) fn check_mimics(cx: &Ctx<'_>, model: &RobotModel) -> Result<(), UrdfError> {
    for j in &model.joints {
        let Some(m) = &j.mimic else { continue };
        let err = |problem| UrdfError::BadMimic {
            file: cx.file.to_path_buf(),
            joint: j.name.clone(),
            mimic: m.joint.clone(),
            problem,
        };
        let mut cur = match model.joint(&m.joint) {
            Some(t) => t,
            None => return Err(err("does not exist")),
        };
        let mut steps = 0;
        while let Some(next) = &cur.mimic {
            steps += 1;
            cur = match model.joint(&next.joint) {
                Some(t) => t,
                None => return Err(err("follows a joint that does not exist")),
            };
            if steps > model.joints.len() {
                return Err(err("is part of a loop of mimic joints"));
            }
        }
        if cur.kind == JointKind::Fixed {
            return Err(err("is a fixed joint"));
        }
    }
    Ok(())
}
