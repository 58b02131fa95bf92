//! Shape families: a class whose part numbers include ranges ([`super::raw::Num`]) is a family
//! of shapes. Its nominal shape takes every range's middle; each instance seed draws one value
//! in `[0, 1]` per draw (a named draw, else one per field) and takes `min + (max - min) * u`,
//! so the parts of one instance stay consistent (a profile moves as a whole, a named draw
//! moves a handle's length and the head's position together).

use std::collections::BTreeMap;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::raw::{Num, RawPart, map_part};
use super::span::FieldPath;

/// Where a family's ranges are resolved.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum End {
    /// Every range at its lower end.
    Min,
    /// Every range at its upper end.
    Max,
    /// Every range at its middle (the nominal shape).
    Mid,
}

impl End {
    /// The end's name in messages.
    pub(crate) fn name(self) -> &'static str {
        match self {
            End::Min => "min",
            End::Max => "max",
            End::Mid => "middle",
        }
    }
}

/// The ranged parts of a class and the names of the draws they share.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeFamily {
    parts: Vec<RawPart<Num>>,
    draws: Vec<String>,
}

/// The random stream of shape draws (instance variation of scale and colour uses stream 0, so
/// classes without ranges build as they did before families existed).
const SHAPE_STREAM: u64 = 1;

impl ShapeFamily {
    /// The family of `parts`, or `None` when no number is a range.
    pub(crate) fn of(parts: &[RawPart<Num>]) -> Option<ShapeFamily> {
        let mut draws = std::collections::BTreeSet::new();
        for (i, p) in parts.iter().enumerate() {
            map_part(p, &part_path(i), &mut |field, _, n: &Num| {
                if n.is_range() {
                    draws.insert(draw_name(field, n));
                }
            });
        }
        (!draws.is_empty()).then(|| ShapeFamily {
            parts: parts.to_vec(),
            draws: draws.into_iter().collect(),
        })
    }

    /// The names of the draws (sorted): named draws and the fields of unnamed ranges.
    pub fn draw_names(&self) -> &[String] {
        &self.draws
    }

    /// The parts with every range at `end`.
    pub(crate) fn at_end(parts: &[RawPart<Num>], end: End) -> Vec<RawPart<f64>> {
        resolve(parts, &mut |_, n| match (n, end) {
            (Num::Fixed(x), _) => *x,
            (Num::Range { min, .. }, End::Min) => *min,
            (Num::Range { max, .. }, End::Max) => *max,
            (Num::Range { min, max, .. }, End::Mid) => 0.5 * (min + max),
        })
    }

    /// The parts of the instance drawn from `seed`.
    pub(crate) fn sampled(&self, seed: u64) -> Vec<RawPart<f64>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(SHAPE_STREAM);
        let u: BTreeMap<&str, f64> = self
            .draws
            .iter()
            .map(|d| (d.as_str(), rng.random::<f64>()))
            .collect();
        resolve(&self.parts, &mut |field, n| match n {
            Num::Fixed(x) => *x,
            Num::Range { min, max, .. } => {
                let t = u.get(draw_name(field, n).as_str()).copied().unwrap_or(0.5);
                min + (max - min) * t
            }
        })
    }
}

fn part_path(i: usize) -> FieldPath {
    FieldPath::default().key("parts").index(i)
}

/// The draw a range takes: its named draw, else its field (`parts[2].profile_m`).
fn draw_name(field: &FieldPath, n: &Num) -> String {
    match n {
        Num::Range {
            draw: Some(name), ..
        } => format!("draw {name}"),
        _ => field.render(),
    }
}

fn resolve(
    parts: &[RawPart<Num>],
    f: &mut impl FnMut(&FieldPath, &Num) -> f64,
) -> Vec<RawPart<f64>> {
    parts
        .iter()
        .enumerate()
        .map(|(i, p)| map_part(p, &part_path(i), &mut |field, _, n| f(field, n)))
        .collect()
}
