//! How much a class's instances differ in shape: the measure behind the library's promise
//! that a class is a shape family, not one shape at several scales.
//!
//! Each instance is described by scale-free ratios: its sorted bounding-box extents over the
//! largest (`small/large`, `mid/large`) and its axis extents over each other (`x/y`, `z/x`,
//! `z/y`: the object rests in its natural pose, z up); the widths of its horizontal cross-sections at 25, 50
//! and 75 % of its height (the wider of the section's x and y spans) over the largest extent
//! and over each other (`section25/section75`: the taper); every part's sorted extents over
//! the largest extent (`part<i>.small`...) and over the part's own largest (its aspect); and
//! every pair of parts' largest extents (`part<i>.large/part<j>.large`). A ratio *varies* when
//! its largest value over the seeds is at least [`VARIES_FACTOR`] times its smallest. A class
//! has shape variation when two varying ratios are not tied together: their Pearson
//! correlation over the seeds is below [`INDEPENDENT_CORRELATION`] in magnitude.

use super::{ObjectClass, ObjectError, ObjectInstance};
use crate::assets::Mesh;

/// Largest over smallest value of a ratio, over the seeds, from which it counts as varying.
pub const VARIES_FACTOR: f64 = 1.10;

/// Two varying ratios count as independent below this absolute Pearson correlation.
pub const INDEPENDENT_CORRELATION: f64 = 0.9;

/// Heights, as fractions of the instance's height, of the cross-sections measured.
const SECTION_FRACTIONS: [f64; 3] = [0.25, 0.5, 0.75];

/// One ratio's spread over the seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct RatioSpread {
    /// Its name (`mid/large`, `section50`, `part1.small`...).
    pub name: String,
    /// Largest over smallest value over the seeds (1 for a constant ratio).
    pub spread: f64,
    /// The value for each seed.
    pub values: Vec<f64>,
}

/// The shape variation of one class over a set of instance seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeVariation {
    /// The class.
    pub class_id: String,
    /// Every ratio, in a fixed order.
    pub ratios: Vec<RatioSpread>,
    /// Two varying, independent ratios, the least correlated pair, when there are any.
    pub independent_pair: Option<(String, String)>,
}

impl ShapeVariation {
    /// The ratios that vary ([`VARIES_FACTOR`]).
    pub fn varying(&self) -> impl Iterator<Item = &RatioSpread> {
        self.ratios.iter().filter(|r| r.spread >= VARIES_FACTOR)
    }

    /// Whether two varying ratios are independent.
    pub fn varies_in_shape(&self) -> bool {
        self.independent_pair.is_some()
    }
}

/// Measures `class` over the instances of `seeds` (at least three make a correlation
/// meaningful; the library's test uses eight).
pub fn shape_variation(class: &ObjectClass, seeds: &[u64]) -> Result<ShapeVariation, ObjectError> {
    let mut per_seed: Vec<Vec<(String, f64)>> = Vec::with_capacity(seeds.len());
    for &seed in seeds {
        per_seed.push(describe(&class.instance(seed)?));
    }
    let names: Vec<String> = per_seed
        .first()
        .map(|d| d.iter().map(|(n, _)| n.clone()).collect())
        .unwrap_or_default();
    let ratios: Vec<RatioSpread> = names
        .iter()
        .enumerate()
        .filter(|(k, _)| per_seed.iter().all(|d| d.len() > *k))
        .map(|(k, name)| spread(name, per_seed.iter().map(|d| d[k].1).collect()))
        .collect();
    let independent_pair = least_correlated_pair(&ratios);
    Ok(ShapeVariation {
        class_id: class.id.clone(),
        ratios,
        independent_pair,
    })
}

fn spread(name: &str, values: Vec<f64>) -> RatioSpread {
    let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let spread = if lo > 1e-9 && hi.is_finite() {
        hi / lo
    } else {
        1.0
    };
    RatioSpread {
        name: name.to_string(),
        spread,
        values,
    }
}

/// The varying pair with the smallest absolute correlation, if it is below the threshold.
fn least_correlated_pair(ratios: &[RatioSpread]) -> Option<(String, String)> {
    let varying: Vec<&RatioSpread> = ratios
        .iter()
        .filter(|r| r.spread >= VARIES_FACTOR)
        .collect();
    let mut best: Option<(f64, usize, usize)> = None;
    for i in 0..varying.len() {
        for j in i + 1..varying.len() {
            let r = pearson(&varying[i].values, &varying[j].values).abs();
            if r < INDEPENDENT_CORRELATION && best.is_none_or(|(b, _, _)| r < b) {
                best = Some((r, i, j));
            }
        }
    }
    best.map(|(_, i, j)| (varying[i].name.clone(), varying[j].name.clone()))
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa <= 0.0 || sbb <= 0.0 {
        1.0
    } else {
        sab / (saa * sbb).sqrt()
    }
}

fn sorted_extents(lo: [f64; 3], hi: [f64; 3]) -> [f64; 3] {
    let mut e = [0, 1, 2].map(|k| (hi[k] - lo[k]).max(0.0));
    e.sort_by(f64::total_cmp);
    e
}

/// The named ratios of one instance.
fn describe(inst: &ObjectInstance) -> Vec<(String, f64)> {
    let (lo, hi) = inst.aabb_m();
    let e = sorted_extents(lo, hi);
    let large = e[2].max(1e-9);
    let axis = [0, 1, 2].map(|k| (hi[k] - lo[k]).max(0.0));
    let mut out = vec![
        ("small/large".to_string(), e[0] / large),
        ("mid/large".to_string(), e[1] / large),
        ("x/y".to_string(), ratio(axis[0], axis[1])),
        ("z/x".to_string(), ratio(axis[2], axis[0])),
        ("z/y".to_string(), ratio(axis[2], axis[1])),
    ];
    let sections: Vec<f64> = SECTION_FRACTIONS
        .iter()
        .map(|f| section_width_m(inst, lo[2] + f * (hi[2] - lo[2])))
        .collect();
    for (f, w) in SECTION_FRACTIONS.iter().zip(&sections) {
        out.push((format!("section{}", (f * 100.0).round()), w / large));
    }
    out.push((
        "section25/section75".into(),
        ratio(sections[0], sections[2]),
    ));
    out.push((
        "section50/section75".into(),
        ratio(sections[1], sections[2]),
    ));
    let parts: Vec<[f64; 3]> = inst
        .visual
        .iter()
        .filter_map(|m| Mesh::union_aabb_m(std::slice::from_ref(m)))
        .map(|(plo, phi)| sorted_extents(plo, phi))
        .collect();
    for (i, pe) in parts.iter().enumerate() {
        for (k, which) in ["small", "mid", "large"].iter().enumerate() {
            out.push((format!("part{i}.{which}"), pe[k] / large));
        }
        out.push((format!("part{i}.small/part{i}.large"), ratio(pe[0], pe[2])));
        out.push((format!("part{i}.mid/part{i}.large"), ratio(pe[1], pe[2])));
        for (j, qe) in parts.iter().enumerate().skip(i + 1) {
            out.push((format!("part{i}.large/part{j}.large"), ratio(pe[2], qe[2])));
        }
    }
    out
}

/// `a / b`, 0 when `b` is (nearly) 0.
fn ratio(a: f64, b: f64) -> f64 {
    if b > 1e-9 { a / b } else { 0.0 }
}

/// The wider of the x and y spans of the points where the instance's triangle edges cross
/// the plane at height `z_m` (0 when nothing crosses it).
fn section_width_m(inst: &ObjectInstance, z_m: f64) -> f64 {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for mesh in &inst.visual {
        for tri in mesh.indices.chunks_exact(3) {
            for (a, b) in [(tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])] {
                let (p, q) = (mesh.positions_m[a as usize], mesh.positions_m[b as usize]);
                let (pz, qz) = (f64::from(p[2]), f64::from(q[2]));
                if (pz - z_m) * (qz - z_m) > 0.0 || pz == qz {
                    continue;
                }
                let t = (z_m - pz) / (qz - pz);
                for k in 0..2 {
                    let v = f64::from(p[k]) + t * (f64::from(q[k]) - f64::from(p[k]));
                    lo[k] = lo[k].min(v);
                    hi[k] = hi[k].max(v);
                }
            }
        }
    }
    if lo[0].is_finite() {
        (hi[0] - lo[0]).max(hi[1] - lo[1])
    } else {
        0.0
    }
}
