//! Validation of class files into [`ObjectClass`]: every issue names the file, line:column,
//! field, value and what was expected. A shape family (a class with ranges) is checked at both
//! ends of its ranges as well as at their middle, its nominal shape.

use std::path::Path;

use super::class::{MassSpec, ObjectClass, Part, Variation, parse_hex_color};
use super::error::FileIssue;
use super::family::{End, ShapeFamily};
use super::raw::{Num, RawClass, RawPart, RawVariation, map_part};
use super::span::{FieldPath, Locator};

mod part;

pub(crate) struct Validator<'a> {
    loc: &'a Locator<'a>,
    file: &'a Path,
    issues: Vec<FileIssue>,
}

fn root() -> FieldPath {
    FieldPath::default()
}

impl<'a> Validator<'a> {
    /// A validator of the file `file`, locating fields with `loc`.
    pub(crate) fn new(loc: &'a Locator<'a>, file: &'a Path) -> Self {
        Self {
            loc,
            file,
            issues: Vec::new(),
        }
    }

    /// The issues found so far.
    pub(crate) fn into_issues(self) -> Vec<FileIssue> {
        self.issues
    }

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

    /// Validates a whole class file; `None` only when nothing can be built.
    pub(crate) fn class(&mut self, raw: RawClass) -> Option<ObjectClass> {
        let r = root();
        self.identity(&raw);
        let mass = self.mass(&raw);
        self.range(&r.key("friction"), raw.friction, 0.0, 2.0);
        self.range(&r.key("restitution"), raw.restitution, 0.0, 1.0);
        let graspable = self.graspable(&raw);
        if raw.parts.is_empty() {
            self.issue(
                &r.key("parts"),
                "is empty; expected at least one part".into(),
            );
        }
        self.ranges(&raw.parts);
        let parts = self.parts(ShapeFamily::at_end(&raw.parts, End::Mid));
        let family = ShapeFamily::of(&raw.parts);
        if family.is_some() {
            for end in [End::Min, End::Max] {
                self.family_end(&raw.parts, end);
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
            family,
            variation,
            source: self.file.to_path_buf(),
            scan: None,
            scan_dir: None,
        })
    }

    /// Validates resolved parts (all of them, keeping the ones that build).
    pub(crate) fn parts(&mut self, parts: Vec<RawPart<f64>>) -> Vec<Part> {
        let r = root();
        let mut out = Vec::new();
        for (i, p) in parts.into_iter().enumerate() {
            if let Some(part) = self.part(&r.key("parts").index(i), p) {
                out.push(part);
            }
        }
        out
    }

    /// Every range is finite and ordered (`min <= max`).
    fn ranges(&mut self, parts: &[RawPart<Num>]) {
        let mut bad = Vec::new();
        for (i, p) in parts.iter().enumerate() {
            map_part(p, &root().key("parts").index(i), &mut |_, at, n: &Num| {
                if let Num::Range { min, max, .. } = n
                    && !(min.is_finite() && max.is_finite() && min <= max)
                {
                    bad.push((at.clone(), *min, *max));
                }
            });
        }
        for (at, min, max) in bad {
            self.issue(
                &at,
                format!("the range [{min}, {max}] is not ordered; expected finite min <= max"),
            );
        }
    }

    /// Checks the parts with every range at `end`; what fails only there is reported with the
    /// end named (what fails at the middle too is reported once, above).
    fn family_end(&mut self, parts: &[RawPart<Num>], end: End) {
        let mut at_end = Validator::new(self.loc, self.file);
        at_end.parts(ShapeFamily::at_end(parts, end));
        for mut issue in at_end.issues {
            let known = self
                .issues
                .iter()
                .any(|i| i.field == issue.field && i.message == issue.message);
            if !known {
                issue.message =
                    format!("at the {} end of its ranges: {}", end.name(), issue.message);
                self.issues.push(issue);
            }
        }
    }

    /// The id (the file stem), nouns, verbs and YCB id.
    fn identity(&mut self, raw: &RawClass) {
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
    }

    /// Exactly one of `mass_kg` and `density_kg_m3`.
    fn mass(&mut self, raw: &RawClass) -> MassSpec {
        let r = root();
        match (raw.mass_kg, raw.density_kg_m3) {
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
        }
    }

    /// `graspable` (default true) and its reason when false.
    fn graspable(&mut self, raw: &RawClass) -> bool {
        let r = root();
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
        graspable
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
        if let Some(reason) = v.fixed_shape_reason {
            if reason.trim().is_empty() {
                self.issue(
                    &path.key("fixed_shape_reason"),
                    "is empty; expected why the class cannot vary in shape".into(),
                );
            }
            out.fixed_shape_reason = Some(reason);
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
}
