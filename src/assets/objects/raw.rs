//! The raw serde types of the class-file format (exactly the format; unknown keys rejected),
//! and [`Num`], a length or angle given either as one number or as a range an instance draws
//! from (a shape family).

use std::fmt;

use serde::Deserialize;
use serde::de::{self, Deserializer, MapAccess, SeqAccess, Visitor};

use super::span::FieldPath;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawClass {
    pub(crate) id: String,
    pub(crate) nouns: Vec<String>,
    pub(crate) verbs: Vec<String>,
    pub(crate) ycb: Option<String>,
    pub(crate) mass_kg: Option<f64>,
    pub(crate) density_kg_m3: Option<f64>,
    pub(crate) friction: f64,
    pub(crate) restitution: f64,
    pub(crate) graspable: Option<bool>,
    pub(crate) ungraspable_reason: Option<String>,
    pub(crate) parts: Vec<RawPart<Num>>,
    pub(crate) variation: Option<RawVariation>,
}

/// One part as written; `N` is [`Num`] in the file and `f64` once every range is resolved
/// (to one end, the middle, or an instance's draw).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPart<N> {
    pub(crate) shape: String,
    pub(crate) name: Option<String>,
    pub(crate) pose: Option<RawPose<N>>,
    pub(crate) material: RawMaterial,
    pub(crate) profile_m: Option<Vec<[N; 2]>>,
    pub(crate) wall_m: Option<N>,
    pub(crate) segments: Option<u32>,
    pub(crate) size_m: Option<[N; 3]>,
    pub(crate) corner_radius_m: Option<N>,
    pub(crate) radius_m: Option<N>,
    pub(crate) height_m: Option<N>,
    pub(crate) radii_m: Option<[N; 3]>,
    pub(crate) length_m: Option<N>,
    pub(crate) outline_m: Option<Vec<[N; 2]>>,
    pub(crate) thickness_m: Option<N>,
    pub(crate) path_m: Option<Vec<[N; 3]>>,
    pub(crate) smooth: Option<bool>,
    pub(crate) major_radius_m: Option<N>,
    pub(crate) minor_radius_m: Option<N>,
    pub(crate) arc_deg: Option<N>,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPose<N> {
    pub(crate) xyz_m: Option<[N; 3]>,
    pub(crate) rpy_deg: Option<[N; 3]>,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawMaterial {
    pub(crate) color: String,
    pub(crate) pattern: Option<String>,
    pub(crate) color2: Option<String>,
    pub(crate) stripes: Option<u32>,
    pub(crate) split: Option<f64>,
    pub(crate) palette: Option<bool>,
    pub(crate) metallic: Option<bool>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawVariation {
    pub(crate) scale: Option<[f64; 2]>,
    pub(crate) scale_xyz: Option<[[f64; 2]; 3]>,
    pub(crate) hue_jitter_deg: Option<f64>,
    pub(crate) saturation_jitter: Option<f64>,
    pub(crate) value_jitter: Option<f64>,
    pub(crate) palette: Option<Vec<String>>,
    pub(crate) fixed_shape_reason: Option<String>,
}

/// A number of a part's geometry or pose: `0.03`, a range `[0.028, 0.034]` an instance draws
/// from uniformly, or `{ min = 0.028, max = 0.034, draw = "handle" }`, whose named draw is
/// shared with every other range naming it (so a longer handle can move the head with it).
/// Unnamed ranges share one draw per field: every ranged point of one `profile_m` moves
/// together between the profile at its `min` ends and the one at its `max` ends.
#[derive(Clone, Debug, PartialEq)]
pub(crate) enum Num {
    /// One value.
    Fixed(f64),
    /// A range.
    Range {
        /// Lower end.
        min: f64,
        /// Upper end.
        max: f64,
        /// The shared draw's name, if any.
        draw: Option<String>,
    },
}

impl Num {
    /// Whether this is a range.
    pub(crate) fn is_range(&self) -> bool {
        matches!(self, Num::Range { .. })
    }
}

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(NumVisitor)
    }
}

struct NumVisitor;

const NUM_EXPECTED: &str =
    "a number, a [min, max] range or { min = .., max = .., draw = \"name\" }";

impl<'de> Visitor<'de> for NumVisitor {
    type Value = Num;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(NUM_EXPECTED)
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Num, E> {
        Ok(Num::Fixed(v))
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Num, E> {
        Ok(Num::Fixed(v as f64))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Num, E> {
        Ok(Num::Fixed(v as f64))
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Num, A::Error> {
        let min: f64 = seq
            .next_element()?
            .ok_or_else(|| de::Error::invalid_length(0, &NUM_EXPECTED))?;
        let max: f64 = seq
            .next_element()?
            .ok_or_else(|| de::Error::invalid_length(1, &NUM_EXPECTED))?;
        if seq.next_element::<de::IgnoredAny>()?.is_some() {
            return Err(de::Error::invalid_length(3, &NUM_EXPECTED));
        }
        Ok(Num::Range {
            min,
            max,
            draw: None,
        })
    }

    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Num, A::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Table {
            min: f64,
            max: f64,
            draw: Option<String>,
        }
        let t = Table::deserialize(de::value::MapAccessDeserializer::new(map))?;
        Ok(Num::Range {
            min: t.min,
            max: t.max,
            draw: t.draw,
        })
    }
}

/// Maps every number of a part: `f(field, element, n)` gets the field's path (the default
/// draw of its unnamed ranges), the number's own path, and the number.
pub(crate) fn map_part<N, M>(
    p: &RawPart<N>,
    path: &FieldPath,
    f: &mut impl FnMut(&FieldPath, &FieldPath, &N) -> M,
) -> RawPart<M> {
    let mut one = |key: &str, n: &Option<N>| {
        let at = path.key(key);
        n.as_ref().map(|n| f(&at, &at, n))
    };
    let (wall_m, corner_radius_m, radius_m) = (
        one("wall_m", &p.wall_m),
        one("corner_radius_m", &p.corner_radius_m),
        one("radius_m", &p.radius_m),
    );
    let (height_m, length_m, thickness_m) = (
        one("height_m", &p.height_m),
        one("length_m", &p.length_m),
        one("thickness_m", &p.thickness_m),
    );
    let (major_radius_m, minor_radius_m, arc_deg) = (
        one("major_radius_m", &p.major_radius_m),
        one("minor_radius_m", &p.minor_radius_m),
        one("arc_deg", &p.arc_deg),
    );
    RawPart {
        shape: p.shape.clone(),
        name: p.name.clone(),
        pose: p.pose.as_ref().map(|pose| RawPose {
            xyz_m: map_array(&pose.xyz_m, &path.key("pose").key("xyz_m"), f),
            rpy_deg: map_array(&pose.rpy_deg, &path.key("pose").key("rpy_deg"), f),
        }),
        material: p.material.clone(),
        profile_m: map_points(&p.profile_m, &path.key("profile_m"), f),
        wall_m,
        segments: p.segments,
        size_m: map_array(&p.size_m, &path.key("size_m"), f),
        corner_radius_m,
        radius_m,
        height_m,
        radii_m: map_array(&p.radii_m, &path.key("radii_m"), f),
        length_m,
        outline_m: map_points(&p.outline_m, &path.key("outline_m"), f),
        thickness_m,
        path_m: map_points(&p.path_m, &path.key("path_m"), f),
        smooth: p.smooth,
        major_radius_m,
        minor_radius_m,
        arc_deg,
    }
}

fn map_array<N, M, const K: usize>(
    a: &Option<[N; K]>,
    field: &FieldPath,
    f: &mut impl FnMut(&FieldPath, &FieldPath, &N) -> M,
) -> Option<[M; K]> {
    let a = a.as_ref()?;
    Some(std::array::from_fn(|k| f(field, &field.index(k), &a[k])))
}

fn map_points<N, M, const K: usize>(
    pts: &Option<Vec<[N; K]>>,
    field: &FieldPath,
    f: &mut impl FnMut(&FieldPath, &FieldPath, &N) -> M,
) -> Option<Vec<[M; K]>> {
    let pts = pts.as_ref()?;
    let mut out = Vec::with_capacity(pts.len());
    for (i, q) in pts.iter().enumerate() {
        let at = field.index(i);
        out.push(std::array::from_fn(|k| f(field, &at.index(k), &q[k])));
    }
    Some(out)
}
