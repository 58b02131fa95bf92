//! The CI gate: `handme bench --fail-under` parses floors into [`Floors`], exits 3 naming
//! each rate below its floor, 0 when every rate reaches it, and 1 on a bad spec.

use handme::bench::{Floors, Rate};
use serde_json::Value;

use crate::common::{handme, root};

#[test]
fn fail_under_specs_parse_into_floors_and_bad_ones_say_what_was_expected() {
    let f = Floors::parse("e2e=0.45, top1=0.5").unwrap();
    assert_eq!(f.floors, vec![(Rate::Top1, 0.5), (Rate::E2e, 0.45)]);
    let f = Floors::parse("grasp=1,top2=0").unwrap();
    assert_eq!(f.floors, vec![(Rate::Top2, 0.0), (Rate::Grasp, 1.0)]);
    let cases = [
        ("top1", "has no `=`"),
        ("speed=0.5", "top1 (retrieval top-1), top2"),
        ("top1=half", "not a number"),
        ("top1=50", "50 is outside"),
        ("top1=-0.1", "outside"),
        ("top1=0.5,top1=0.6", "top1 is given twice"),
        ("", "has no `=`"),
    ];
    for (spec, needle) in cases {
        let e = Floors::parse(spec).expect_err(spec).to_string();
        assert!(
            e.contains("--fail-under") && e.contains(needle),
            "{spec:?}: {e}"
        );
    }
}

fn bench(out: &str, extra: &[&str]) -> (i32, Value, String) {
    let scene = root().join("tests/fixtures/bench/small.toml");
    let scene = scene.to_string_lossy().to_string();
    let mut args = vec![
        "bench",
        &scene,
        "--episodes",
        "2",
        "--seed",
        "7",
        "--retriever",
        "random",
        "--jobs",
        "1",
        "--out",
        out,
        "--json",
    ];
    args.extend_from_slice(extra);
    handme(&args)
}

#[test]
fn a_run_below_its_floor_exits_3_naming_the_rate() {
    let out = std::env::temp_dir().join(format!("handme-gate-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let out_s = out.to_string_lossy().to_string();

    // top1 of 1.0 cannot be reached by the random retriever on this run (checked from its
    // own summary); the e2e floor of 0 always is.
    let (code, json, stderr) = bench(&out_s, &["--fail-under", "top1=1,e2e=0"]);
    let top1 = json["retrieval_top1"]
        .as_f64()
        .expect("summary in the JSON");
    assert!(top1 < 1.0, "seed 7 should miss an episode: top-1 {top1}");
    assert_eq!(code, 3, "{stderr}");
    assert!(
        stderr.contains("fail-under: retrieval top-1") && stderr.contains("(top1=1)"),
        "{stderr}"
    );
    assert!(!stderr.contains("end-to-end success"), "{stderr}");
    assert_eq!(json["fail_under"]["passed"], Value::Bool(false));
    assert_eq!(json["fail_under"]["below"][0]["rate"], "top1");
    // The run is complete all the same.
    assert!(out.join("summary.md").is_file() && out.join("report.html").is_file());

    // At the floor passes: the rate equal to it (the finished run resumed: no episode runs).
    let floor = format!("top1={top1}");
    let (code, json, stderr) = bench(&out_s, &["--resume", "--fail-under", &floor]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(json["fail_under"]["passed"], Value::Bool(true));
    assert!(
        stderr.contains("every rate is at or above its floor"),
        "{stderr}"
    );

    // A bad spec is the user's error, before anything runs.
    let (code, _, stderr) = bench(&out_s, &["--resume", "--fail-under", "top1=2"]);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("--fail-under") && stderr.contains("outside"),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&out);
}
