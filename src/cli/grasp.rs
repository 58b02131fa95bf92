//! `handme grasp SCENE --object ID` (one scripted grasp) and `handme grasp-bench` (every
//! graspable class in seeded scenes with distractors).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::json;

use handme::grasp::{self, GraspConfig, GraspError};
use handme::scene;

use super::{CliError, Outcome, library};

fn classify(e: GraspError) -> CliError {
    match e {
        GraspError::Scene(_)
        | GraspError::UnknownObject { .. }
        | GraspError::Scan(_)
        | GraspError::InvalidArgument { .. }
        | GraspError::DataFolder(_) => CliError::user(e),
        _ => CliError::internal(e),
    }
}

/// Runs `grasp`.
pub fn run_grasp(
    scene_path: &Path,
    object: &str,
    seed: u64,
    scan_dirs: &[PathBuf],
) -> Result<Outcome, CliError> {
    let scene = scene::load_scene(scene_path).map_err(CliError::user)?;
    let lib = super::library_with_scans(scan_dirs, Some(&scene))?;
    let o = grasp::grasp_in_scene(&scene, &lib, object, seed, &GraspConfig::default())
        .map_err(classify)?;
    let failure = o.failure.map(|f| f.as_str());
    let mut value = serde_json::to_value(&o).map_err(CliError::internal)?;
    if let Some(m) = value.as_object_mut() {
        m.insert("failure".into(), json!(failure));
    }
    let text = format!(
        "{} ({}): {}{}\nlift {:.3} m, plan {:.1} ms, simulated {:.2} s in {:.2} s wall, \
         tracking error max {:.4} rad rms {:.4} rad\n",
        o.object,
        o.class_id,
        if o.success { "success" } else { "failure: " },
        failure
            .map(|f| format!("{f} ({})", o.detail))
            .unwrap_or_default(),
        o.lift_m,
        o.plan_ms,
        o.sim_s,
        o.exec_wall_s,
        o.tracking_error_max_rad,
        o.tracking_error_rms_rad,
    );
    Ok(Outcome::ok(value, text))
}

/// Runs `grasp-bench`.
pub fn run_bench(
    trials: usize,
    seed: u64,
    scan_dirs: &[PathBuf],
    classes: &[String],
) -> Result<Outcome, CliError> {
    let lib = library()?;
    let cfg = GraspConfig::default();
    let scans = handme::assets::ScanSource::ycb(scan_dirs);
    let r = grasp::grasp_bench(&lib, trials, seed, &scans, classes, &cfg).map_err(classify)?;
    // Every failed trial with its note, so that a rate below target can be explained.
    let failed: Vec<serde_json::Value> = r
        .outcomes
        .iter()
        .filter(|o| !o.success)
        .map(|o| {
            json!({
                "class": o.class_id,
                "failure": o.failure.map(|f| f.as_str()),
                "detail": o.detail,
                "approach": o.approach,
                "width_m": o.width_m,
                "closed_width_m": o.closed_width_m,
                "lowest_above_table_m": o.lowest_above_table_m,
            })
        })
        .collect();
    let per_class: serde_json::Map<String, serde_json::Value> = r
        .per_class
        .iter()
        .map(|c| {
            (
                c.class_id.clone(),
                json!({
                    "trials": c.trials,
                    "successes": c.successes,
                    "success_rate": c.success_rate,
                    "failures": c.failures,
                    "setup_errors": c.setup_errors,
                }),
            )
        })
        .collect();
    let value = json!({
        "trials": r.trials,
        "successes": r.successes,
        "success_rate": r.success_rate,
        "per_class": per_class,
        "failures": r.failures,
        "excluded": r.excluded.iter().map(|(c, why)| json!({"class": c, "reason": why})).collect::<Vec<_>>(),
        "median_plan_ms": r.median_plan_ms,
        "sim_to_real": r.sim_to_real,
        "wall_s": r.wall_s,
        "failed": failed,
    });
    let mut text = String::new();
    let _ = writeln!(text, "| class | trials | success | failures |");
    let _ = writeln!(text, "|---|---|---|---|");
    for c in &r.per_class {
        let f: Vec<String> = c.failures.iter().map(|(k, v)| format!("{k} {v}")).collect();
        let _ = writeln!(
            text,
            "| {} | {} | {:.0}% | {} |",
            c.class_id,
            c.trials,
            c.success_rate * 100.0,
            f.join(", ")
        );
    }
    let _ = writeln!(
        text,
        "\n{} trials, success {:.1}%, median plan {:.1} ms, sim/real {:.1}x, {:.0} s wall",
        r.trials,
        r.success_rate * 100.0,
        r.median_plan_ms,
        r.sim_to_real,
        r.wall_s
    );
    for (c, why) in &r.excluded {
        let _ = writeln!(text, "excluded (ungraspable): {c}: {why}");
    }
    for o in r.outcomes.iter().filter(|o| !o.success) {
        let f = o.failure.map_or("unknown", |f| f.as_str());
        let _ = writeln!(
            text,
            "failed: {} ({}): {f}: {}",
            o.class_id, o.object, o.detail
        );
    }
    Ok(Outcome::ok(value, text))
}
