//! `handme objects [--check]`: the object classes, with nouns, verbs, source and size.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde_json::{Value, json};

use handme::assets::{self, ScanSource};

use super::{CliError, Outcome};

/// Triangles, extents (m) and mass of what a class is drawn and simulated from.
#[derive(Clone, Copy)]
struct Shape {
    triangles: usize,
    extents_m: [f64; 3],
    mass_kg: f64,
}

/// The shape of a scan: its visual mesh and the mass of its URDF (what the simulation uses
/// with `--assets`).
fn scan_shape(source: &ScanSource, entry: &assets::ScanEntry) -> Result<Shape, CliError> {
    let object = source.load(entry).map_err(CliError::user)?;
    let (lo, hi) = assets::Mesh::union_aabb_m(&object.visual).unwrap_or_default();
    Ok(Shape {
        triangles: object.visual.iter().map(|m| m.triangle_count()).sum(),
        extents_m: [0, 1, 2].map(|k| (hi[k] - lo[k]).max(0.0)),
        mass_kg: object.mass_kg.unwrap_or(f64::NAN),
    })
}

/// Runs `objects`. With `check`, every class is built and checked; classes whose YCB scan is
/// in `scan_dirs` (the bundled scans unless `--proxies`, see [`super::ScanChoice`]) are listed
/// with source `ycb` and the scan's triangles, size and mass (the proxy's are under `proxy`
/// in the JSON), and scans without a class too.
pub fn run(check: bool, scan_dirs: &[PathBuf]) -> Result<Outcome, CliError> {
    let lib = super::library()?;
    let scan_source = ScanSource::ycb(scan_dirs);
    let scans: BTreeMap<String, assets::ScanEntry> = scan_source
        .discover()
        .map_err(CliError::user)?
        .into_iter()
        .map(|e| (e.id.clone(), e))
        .collect();
    let reports: BTreeMap<String, assets::ClassReport> =
        lib.check().into_iter().map(|r| (r.id.clone(), r)).collect();

    let mut classes = Vec::new();
    let mut text = String::new();
    text.push_str(&format!(
        "{:<22} {:<6} {:>6} {:>20} {:>7}  verbs\n",
        "id", "source", "tris", "size (mm)", "kg"
    ));
    for class in lib.classes() {
        let report = reports.get(&class.id);
        let scan = scan_source.class_scan_id(class).and_then(|y| scans.get(y));
        let (entry, line) = class_row(class, report, scan, &scan_source, check)?;
        classes.push(entry);
        text.push_str(&line);
    }
    // Scans that no class claims are listed too, so users see what their assets hold.
    let claimed: Vec<&str> = lib
        .classes()
        .iter()
        .filter_map(|c| scan_source.class_scan_id(c))
        .collect();
    let unclaimed: Vec<&assets::ScanEntry> = scans
        .values()
        .filter(|e| !claimed.contains(&e.id.as_str()))
        .collect();
    for e in &unclaimed {
        text.push_str(&format!(
            "{:<22} {:<6} (scan without a class file: no verbs)\n",
            e.id,
            scan_source.name()
        ));
    }

    let failures: Vec<&assets::ClassReport> = reports.values().filter(|r| !r.ok()).collect();
    text.push_str(&footer(check, &reports, &failures, lib.classes().len()));
    let json = json!({
        "classes": classes,
        "unclaimed_scans": unclaimed.iter().map(|e| e.id.clone()).collect::<Vec<_>>(),
        "failed": failures.iter().map(|r| json!({"id": r.id, "problems": r.problems})).collect::<Vec<_>>(),
    });
    Ok(Outcome {
        json,
        text,
        user_failure: check && !failures.is_empty(),
        below_floor: false,
    })
}

/// One class's JSON entry and text line: its scan's shape when it has one in the source, else
/// its proxy's (with `check`, the check's findings in the JSON too).
fn class_row(
    class: &assets::ObjectClass,
    report: Option<&assets::ClassReport>,
    scan: Option<&assets::ScanEntry>,
    scan_source: &ScanSource,
    check: bool,
) -> Result<(Value, String), CliError> {
    let source = if scan.is_some() {
        scan_source.name()
    } else {
        "proxy"
    };
    let proxy = Shape {
        triangles: report.map_or(0, |r| r.triangles),
        extents_m: report.map(|r| r.extents_m).unwrap_or([f64::NAN; 3]),
        mass_kg: report.map_or(f64::NAN, |r| r.mass_kg),
    };
    let shown = match scan {
        Some(s) => scan_shape(scan_source, s)?,
        None => proxy,
    };
    let extents_m = shown.extents_m;
    let mut entry = json!({
        "id": class.id,
        "nouns": class.nouns,
        "verbs": class.verbs,
        "source": source,
        "ycb": class.ycb,
        "graspable": class.graspable,
        "triangles": shown.triangles,
        "size_m": extents_m,
        "mass_kg": shown.mass_kg,
        "file": class.source.display().to_string(),
    });
    if let Some(s) = scan {
        entry["scan_dir"] = Value::from(s.dir.display().to_string());
        entry["proxy"] = json!({
            "triangles": proxy.triangles,
            "size_m": proxy.extents_m,
            "mass_kg": proxy.mass_kg,
        });
    }
    if check && let Some(r) = report {
        entry["convex_pieces"] = Value::from(r.convex_pieces);
        entry["closed"] = Value::from(r.closed);
        entry["problems"] = json!(r.problems);
    }
    let line = format!(
        "{:<22} {:<6} {:>6} {:>20} {:>7.3}  {}\n",
        class.id,
        source,
        shown.triangles,
        format!(
            "{:.0} x {:.0} x {:.0}",
            extents_m[0] * 1e3,
            extents_m[1] * 1e3,
            extents_m[2] * 1e3
        ),
        shown.mass_kg,
        class.verbs.join(" ")
    );
    Ok((entry, line))
}

/// The closing lines: with `check`, each failed class and the count; else the class count.
fn footer(
    check: bool,
    reports: &BTreeMap<String, assets::ClassReport>,
    failures: &[&assets::ClassReport],
    n_classes: usize,
) -> String {
    let mut text = String::new();
    if check {
        for r in failures {
            text.push_str(&format!(
                "FAILED {} ({}): {}\n",
                r.id,
                r.source.display(),
                r.problems.join("; ")
            ));
        }
        text.push_str(&format!(
            "{} classes checked, {} failed\n",
            reports.len(),
            failures.len()
        ));
    } else {
        text.push_str(&format!("{n_classes} classes\n"));
    }
    text
}
