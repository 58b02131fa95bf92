//! The CI gate: floors under a run's rates (`handme bench --fail-under top1=0.5,e2e=0.45`)
//! and which of them a summary falls below.

use std::fmt;

use serde::Serialize;

use super::error::BenchError;
use super::metrics::Summary;

/// A rate of the summary that can have a floor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rate {
    /// Retrieval top-1 (`top1`).
    Top1,
    /// Retrieval top-2 (`top2`).
    Top2,
    /// Grasp success given the choice (`grasp`).
    Grasp,
    /// End-to-end success (`e2e`).
    E2e,
}

impl Rate {
    /// Every rate, in the order floors are reported.
    pub const ALL: [Rate; 4] = [Rate::Top1, Rate::Top2, Rate::Grasp, Rate::E2e];

    /// The name in `--fail-under`.
    pub fn key(self) -> &'static str {
        match self {
            Rate::Top1 => "top1",
            Rate::Top2 => "top2",
            Rate::Grasp => "grasp",
            Rate::E2e => "e2e",
        }
    }

    /// What it measures, for people.
    pub fn label(self) -> &'static str {
        match self {
            Rate::Top1 => "retrieval top-1",
            Rate::Top2 => "retrieval top-2",
            Rate::Grasp => "grasp success",
            Rate::E2e => "end-to-end success",
        }
    }

    /// Its value in `summary`.
    pub fn of(self, summary: &Summary) -> f64 {
        match self {
            Rate::Top1 => summary.retrieval_top1,
            Rate::Top2 => summary.retrieval_top2,
            Rate::Grasp => summary.grasp_success,
            Rate::E2e => summary.end_to_end_success,
        }
    }

    fn from_key(key: &str) -> Option<Rate> {
        Rate::ALL.into_iter().find(|r| r.key() == key)
    }
}

/// The floors of a run, at most one per rate, in [`Rate::ALL`] order.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Floors {
    /// (rate, the least value that passes), a fraction in [0, 1].
    pub floors: Vec<(Rate, f64)>,
}

/// A rate below its floor.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Shortfall {
    /// The rate.
    pub rate: Rate,
    /// Its value in the run (a rate without a value, as with no episodes, is 0).
    pub value: f64,
    /// The floor it fell below.
    pub floor: f64,
}

impl fmt::Display for Shortfall {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} {:.1}% is below its floor {:.1}% ({}={})",
            self.rate.label(),
            100.0 * self.value,
            100.0 * self.floor,
            self.rate.key(),
            self.floor
        )
    }
}

impl Floors {
    /// Parses `name=value[,name=value...]`: names `top1`, `top2`, `grasp`, `e2e`, each at
    /// most once; values fractions in [0, 1] (`0.5`, not `50`).
    pub fn parse(text: &str) -> Result<Floors, BenchError> {
        let bad = |expected: String| BenchError::InvalidArgument {
            field: "--fail-under".into(),
            value: text.into(),
            expected,
        };
        let names = || {
            Rate::ALL
                .iter()
                .map(|r| format!("{} ({})", r.key(), r.label()))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut floors: Vec<(Rate, f64)> = Vec::new();
        for part in text.split(',').map(str::trim) {
            let Some((key, value)) = part.split_once('=') else {
                return Err(bad(format!(
                    "NAME=FRACTION pairs separated by commas, e.g. top1=0.5,e2e=0.45; {part:?} \
                     has no `=`"
                )));
            };
            let key = key.trim();
            let rate = Rate::from_key(key)
                .ok_or_else(|| bad(format!("a rate among {}; {key:?} is none", names())))?;
            let floor: f64 = value.trim().parse().map_err(|_| {
                bad(format!(
                    "a fraction in [0, 1] for {key}; {value:?} is not a number"
                ))
            })?;
            if !(0.0..=1.0).contains(&floor) {
                return Err(bad(format!(
                    "a fraction in [0, 1] for {key} (0.5 for 50%); {floor} is outside"
                )));
            }
            if floors.iter().any(|(r, _)| *r == rate) {
                return Err(bad(format!("each rate once; {key} is given twice")));
            }
            floors.push((rate, floor));
        }
        floors.sort_by_key(|(r, _)| *r);
        Ok(Floors { floors })
    }

    /// The rates of `summary` below their floors (a rate without a value, as with no
    /// episodes, counts as 0).
    pub fn check(&self, summary: &Summary) -> Vec<Shortfall> {
        self.floors
            .iter()
            .filter_map(|&(rate, floor)| {
                let v = rate.of(summary);
                let value = if v.is_finite() { v } else { 0.0 };
                (value < floor).then_some(Shortfall { rate, value, floor })
            })
            .collect()
    }
}
