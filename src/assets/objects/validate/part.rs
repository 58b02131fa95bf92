//! Validation of one part of a class file: its material, pose and shape (each shape's
//! fields, lathe profiles and extrusion outlines).

use super::Validator;
use crate::assets::objects::class::{
    KNOWN_SHAPES, Part, PartMaterial, PartPose, Pattern, Shape, ShapeKind,
};
use crate::assets::objects::polygon;
use crate::assets::objects::raw::{RawMaterial, RawPart, RawPose};
use crate::assets::objects::span::FieldPath;

impl Validator<'_> {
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

    fn pose(&mut self, path: &FieldPath, pose: &Option<RawPose<f64>>) -> PartPose {
        let Some(pose) = pose else {
            return PartPose::default();
        };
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

    pub(super) fn part(&mut self, path: &FieldPath, p: RawPart<f64>) -> Option<Part> {
        let pose = self.pose(path, &p.pose);
        let material = self.material(&path.key("material"), p.material.clone());
        let Some(kind) = ShapeKind::from_name(&p.shape) else {
            self.issue(
                &path.key("shape"),
                format!(
                    "{:?} is not a known part shape; expected one of {}",
                    p.shape,
                    KNOWN_SHAPES.join(", ")
                ),
            );
            return None;
        };
        self.shape_keys(path, &p, kind);
        let shape = match kind {
            ShapeKind::Lathe => self.lathe(path, &p),
            ShapeKind::Box => self.box_shape(path, &p),
            ShapeKind::Cylinder => Shape::Cylinder {
                radius_m: self.need(path, &p, "radius_m", p.radius_m),
                height_m: self.need(path, &p, "height_m", p.height_m),
                segments: self.segments(path, &p, 48),
            },
            ShapeKind::Sphere => Shape::Sphere {
                radius_m: self.need(path, &p, "radius_m", p.radius_m),
            },
            ShapeKind::Ellipsoid => Shape::Ellipsoid {
                radii_m: self.positive3(
                    path,
                    "radii_m",
                    p.radii_m,
                    "shape \"ellipsoid\" needs [a, b, c]",
                ),
            },
            ShapeKind::Capsule => Shape::Capsule {
                radius_m: self.need(path, &p, "radius_m", p.radius_m),
                length_m: self.need(path, &p, "length_m", p.length_m),
            },
            ShapeKind::Extrusion => self.extrusion(path, &p),
            ShapeKind::Tube => self.tube(path, &p),
            ShapeKind::Torus => self.torus(path, &p),
        };
        Some(Part {
            name: p.name,
            pose,
            material,
            shape,
        })
    }

    /// Flags every shape key given that `kind` does not use.
    fn shape_keys(&mut self, path: &FieldPath, p: &RawPart<f64>, kind: ShapeKind) {
        let given: [(&str, bool); 16] = [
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
        ];
        let uses = kind.keys();
        for (k, is_given) in given {
            if is_given && !uses.contains(&k) {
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
    }

    /// A required length (> 0); a missing one is an issue.
    fn need(&mut self, path: &FieldPath, p: &RawPart<f64>, key: &str, x: Option<f64>) -> f64 {
        match x {
            Some(x) => self.positive(&path.key(key), x),
            None => {
                self.issue(
                    &path.key(key),
                    format!("is missing; shape {:?} needs it (a length > 0)", p.shape),
                );
                1.0
            }
        }
    }

    /// A required triple of lengths (each > 0); `missing` says what the shape needs.
    fn positive3(
        &mut self,
        path: &FieldPath,
        key: &str,
        x: Option<[f64; 3]>,
        missing: &str,
    ) -> [f64; 3] {
        let Some(x) = x else {
            self.issue(&path.key(key), format!("is missing; {missing}"));
            return [1.0; 3];
        };
        for (k, s) in x.iter().enumerate() {
            self.positive(&path.key(key).index(k), *s);
        }
        x
    }

    fn segments(&mut self, path: &FieldPath, p: &RawPart<f64>, default: u32) -> u32 {
        let s = p.segments.unwrap_or(default);
        if !(3..=256).contains(&s) {
            self.issue(
                &path.key("segments"),
                format!("{s} is out of range; expected 3..=256"),
            );
        }
        s
    }

    /// A required list of points; a missing one is an issue (`needs` says what is expected).
    fn points<const K: usize>(
        &mut self,
        path: &FieldPath,
        key: &str,
        pts: &Option<Vec<[f64; K]>>,
        needs: &str,
    ) -> Vec<[f64; K]> {
        match pts {
            Some(pts) => pts.clone(),
            None => {
                self.issue(&path.key(key), format!("is missing; {needs}"));
                Vec::new()
            }
        }
    }

    fn lathe(&mut self, path: &FieldPath, p: &RawPart<f64>) -> Shape {
        let profile = self.points(
            path,
            "profile_m",
            &p.profile_m,
            "shape \"lathe\" needs [[r, z], ...]",
        );
        let wall = p.wall_m.map(|w| self.positive(&path.key("wall_m"), w));
        self.lathe_profile(&path.key("profile_m"), &profile, wall);
        Shape::Lathe {
            profile_m: profile,
            wall_m: wall,
            segments: self.segments(path, p, 48),
        }
    }

    fn box_shape(&mut self, path: &FieldPath, p: &RawPart<f64>) -> Shape {
        let size = self.positive3(path, "size_m", p.size_m, "shape \"box\" needs [x, y, z]");
        let cr = p.corner_radius_m.unwrap_or(0.0);
        self.non_negative(&path.key("corner_radius_m"), cr);
        let min_half = size.iter().fold(f64::INFINITY, |a, b| a.min(*b)) * 0.5;
        if cr >= min_half && min_half > 0.0 {
            self.issue(
                &path.key("corner_radius_m"),
                format!("{cr} is too large; expected < half the smallest size ({min_half})"),
            );
        }
        Shape::Box {
            size_m: size,
            corner_radius_m: cr,
        }
    }

    fn extrusion(&mut self, path: &FieldPath, p: &RawPart<f64>) -> Shape {
        let thickness = self.need(path, p, "thickness_m", p.thickness_m);
        let mut outline = self.points(
            path,
            "outline_m",
            &p.outline_m,
            "shape \"extrusion\" needs [[x, y], ...]",
        );
        if self.outline(&path.key("outline_m"), &outline) && polygon::signed_area(&outline) < 0.0 {
            outline.reverse();
        }
        Shape::Extrusion {
            outline_m: outline,
            thickness_m: thickness,
        }
    }

    fn tube(&mut self, path: &FieldPath, p: &RawPart<f64>) -> Shape {
        let radius = self.need(path, p, "radius_m", p.radius_m);
        let pts = self.points(
            path,
            "path_m",
            &p.path_m,
            "shape \"tube\" needs [[x, y, z], ...]",
        );
        let pp = path.key("path_m");
        if !pts.is_empty() && pts.len() < 2 {
            self.issue(&pp, format!("has {} point; expected at least 2", pts.len()));
        }
        for (i, q) in pts.iter().enumerate() {
            for (k, x) in q.iter().enumerate() {
                self.finite(&pp.index(i).index(k), *x);
            }
            if i > 0 && dist3(pts[i - 1], *q) < 1e-6 {
                self.issue(
                    &pp.index(i),
                    format!("{q:?} repeats the previous point; expected distinct points"),
                );
            }
        }
        Shape::Tube {
            path_m: pts,
            radius_m: radius,
            smooth: p.smooth.unwrap_or(true),
            segments: self.segments(path, p, 24),
        }
    }

    fn torus(&mut self, path: &FieldPath, p: &RawPart<f64>) -> Shape {
        let major = self.need(path, p, "major_radius_m", p.major_radius_m);
        let minor = self.need(path, p, "minor_radius_m", p.minor_radius_m);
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
        let closed = crate::assets::objects::geometry::lathe_closed_profile(profile);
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
            if let Err(msg) = crate::assets::objects::geometry::hollow_wall_profile(profile, w) {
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
