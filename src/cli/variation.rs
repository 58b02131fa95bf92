//! `handme objects --variation`: how much each class's instances differ in shape (the
//! shape-family measure of `assets::shape_variation`, over instance seeds 0-7).

use serde_json::json;

use handme::assets;

use super::{CliError, Outcome};

/// The instance seeds measured; the library test uses the same eight.
const SEEDS: [u64; 8] = [0, 1, 2, 3, 4, 5, 6, 7];

/// Runs `objects --variation`: exit 1 when a class neither varies in two independent ratios
/// nor says why it cannot (`fixed_shape_reason`).
pub fn run() -> Result<Outcome, CliError> {
    let lib = super::library()?;
    let mut text = format!(
        "{:<24} {:>7}  independent pair (ratios varying by >= {:.0}%)\n",
        "id",
        "varying",
        (assets::VARIES_FACTOR - 1.0) * 100.0
    );
    let (mut rows, mut failed) = (Vec::new(), Vec::new());
    for class in lib.classes() {
        let v = assets::shape_variation(class, &SEEDS).map_err(CliError::user)?;
        let varying: Vec<String> = v
            .varying()
            .map(|r| format!("{} x{:.2}", r.name, r.spread))
            .collect();
        let fixed = class.variation.fixed_shape_reason.clone();
        let verdict = match (&v.independent_pair, &fixed) {
            (Some((a, b)), _) => format!("{a} & {b}"),
            (None, Some(reason)) => format!("fixed shape: {reason}"),
            (None, None) => {
                failed.push(class.id.clone());
                "FAILED: no two independent varying ratios".to_string()
            }
        };
        text.push_str(&format!(
            "{:<24} {:>7}  {verdict}\n",
            class.id,
            varying.len()
        ));
        rows.push(json!({
            "id": class.id,
            "varying": varying,
            "values": v.varying().map(|r| json!({"name": r.name, "values": r.values})).collect::<Vec<_>>(),
            "independent_pair": v.independent_pair,
            "fixed_shape_reason": fixed,
        }));
    }
    text.push_str(&format!(
        "{} classes, {} without shape variation\n",
        rows.len(),
        failed.len()
    ));
    Ok(Outcome {
        json: json!({ "classes": rows, "failed": failed }),
        text,
        user_failure: !failed.is_empty(),
        below_floor: false,
    })
}
