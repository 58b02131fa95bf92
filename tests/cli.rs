//! The `handme` binary: validate, objects and robot, with exit codes and `--json`.

use std::path::Path;
use std::process::Command;

use crate::common::{handme, root};

#[test]
fn bundled_scenes_objects_and_robots_validate() {
    let (code, json, stderr) = handme(&["validate", "--json", "scenes", "objects", "robots"]);
    assert_eq!(code, 0, "errors: {json} {stderr}");
    let files = json["files"].as_array().unwrap();
    // 4+ scenes, 60+ classes, 3 robots.
    assert!(files.len() >= 67, "only {} files", files.len());
    assert_eq!(json["errors"].as_array().unwrap().len(), 0);
}

/// Each bad-input fixture: (file, line, field fragment, message fragment).
const BAD: &[(&str, usize, &str, &str)] = &[
    ("syntax_error", 10, "table.top_height_m", "syntax error"),
    (
        "unknown_key",
        10,
        "table.top_height",
        "unknown field `top_height`",
    ),
    ("wrong_type", 10, "table.top_height_m", "\"high\""),
    ("out_of_range", 25, "cameras[0].fov_y_deg", "250"),
    (
        "unknown_class",
        40,
        "objects.placed[2].class",
        "closest: mug",
    ),
    ("missing_file", 16, "robot.urdf", "no_such_robot.urdf"),
    ("nan_value", 10, "table.top_height_m", "nan"),
    (
        "joint_limit",
        19,
        "robot.home_joints_rad[3]",
        "iiwa_joint_4",
    ),
];

#[test]
fn each_kind_of_bad_scene_exits_1_naming_line_and_field() {
    for (name, line, field, message) in BAD {
        let path = format!("tests/fixtures/cli/{name}.toml");
        let (code, json, _) = handme(&["validate", "--json", &path]);
        assert_eq!(code, 1, "{name}: exit code");
        let errors = json["errors"]
            .as_array()
            .unwrap_or_else(|| panic!("{name}: {json}"));
        let hit = errors.iter().find(|e| {
            e["line"].as_u64() == Some(*line as u64)
                && e["field"].as_str().unwrap_or("").contains(field)
                && e["message"].as_str().unwrap_or("").contains(message)
                && e["file"]
                    .as_str()
                    .unwrap_or("")
                    .ends_with(&format!("{name}.toml"))
        });
        assert!(
            hit.is_some(),
            "{name}: no error at line {line} for {field}: {json}"
        );
    }
    // Control: the same scene without the fault is valid.
    let (code, json, _) = handme(&["validate", "--json", "tests/fixtures/cli/good.toml"]);
    assert_eq!(code, 0, "{json}");
}

#[test]
fn human_output_has_file_line_column() {
    let out = Command::new(env!("CARGO_BIN_EXE_handme"))
        .args(["validate", "tests/fixtures/cli/nan_value.toml"])
        .current_dir(root())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("nan_value.toml:10:16: table.top_height_m"),
        "{text}"
    );
}

#[test]
fn bad_flags_and_missing_paths_exit_1() {
    let (code, _, stderr) = handme(&["validate", "--no-such-flag"]);
    assert_eq!(code, 1, "{stderr}");
    let (code, json, _) = handme(&["validate", "--json", "no/such/scene.toml"]);
    assert_eq!(code, 1);
    assert!(
        json["errors"][0]["message"]
            .as_str()
            .unwrap()
            .contains("no such file")
    );
    let (code, _, _) = handme(&["no-such-command"]);
    assert_eq!(code, 1);
}

#[test]
fn malformed_urdf_is_a_user_error() {
    let (code, json, _) = handme(&["validate", "--json", "tests/fixtures/robot/malformed.urdf"]);
    assert_eq!(code, 1, "{json}");
    assert!(
        json["errors"][0]["file"]
            .as_str()
            .unwrap()
            .contains("malformed.urdf")
    );
}

#[test]
fn objects_lists_every_class_and_check_passes() {
    let (code, json, stderr) = handme(&["objects", "--check", "--json", "--proxies"]);
    assert_eq!(code, 0, "{stderr}");
    let classes = json["classes"].as_array().unwrap();
    assert!(classes.len() >= 60);
    for c in classes {
        for key in ["id", "nouns", "verbs", "source", "triangles", "size_m"] {
            assert!(!c[key].is_null(), "class {} lacks {key}", c["id"]);
        }
        assert_eq!(c["source"], "proxy");
    }
}

#[test]
fn objects_marks_the_bundled_ycb_sources() {
    let (code, json, stderr) = handme(&["objects", "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let classes = json["classes"].as_array().unwrap();
    let ycb = classes.iter().filter(|c| c["source"] == "ycb").count();
    assert_eq!(ycb, 23);
    // A scanned class lists the scan's triangles, size and mass, the proxy's beside them.
    let mug = classes.iter().find(|c| c["id"] == "mug").unwrap();
    assert_eq!(mug["source"], "ycb");
    let tris = mug["triangles"].as_u64().unwrap();
    let proxy_tris = mug["proxy"]["triangles"].as_u64().unwrap();
    assert!(
        tris > proxy_tris,
        "scan {tris} triangles, proxy {proxy_tris}"
    );
    let size: Vec<f64> = serde_json::from_value(mug["size_m"].clone()).unwrap();
    let proxy_size: Vec<f64> = serde_json::from_value(mug["proxy"]["size_m"].clone()).unwrap();
    assert_ne!(size, proxy_size);
    // The YCB mug is about 12 cm across the handle and 8 cm tall.
    assert!(size.iter().all(|&s| (0.05..0.16).contains(&s)), "{size:?}");
    // --assets adds to the bundled scans; a folder without ycb/ is refused, and so is asking
    // for proxies only and for more scans at once.
    let (code, json, stderr) = handme(&["objects", "--json", "--assets", "objects"]);
    assert_eq!(code, 0, "{stderr}");
    let again = json["classes"].as_array().unwrap();
    assert_eq!(again.len(), classes.len());
    for (a, b) in classes.iter().zip(again) {
        let strip = |c: &serde_json::Value| {
            let mut c = c.clone();
            c.as_object_mut().unwrap().remove("scan_dir");
            c
        };
        assert_eq!(strip(a), strip(b));
    }
    let mug = again.iter().find(|c| c["id"] == "mug").unwrap();
    assert_eq!(
        mug["scan_dir"], "objects/ycb/025_mug",
        "the --assets scan wins"
    );
    let (code, _, stderr) = handme(&["objects", "--assets", "scenes"]);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("--assets scenes") && stderr.contains("ycb/"),
        "{stderr}"
    );
    let (code, _, stderr) = handme(&["objects", "--proxies", "--assets", "objects"]);
    assert_eq!(code, 1, "{stderr}");
}

#[test]
fn robot_reports_flange_at_1_306_m() {
    let (code, json, stderr) = handme(&["robot", "--json"]);
    assert_eq!(code, 0, "{stderr}");
    let z = json["poses_at_home"]["iiwa_flange"]["xyz_m"][2]
        .as_f64()
        .unwrap();
    assert!((z - 1.306).abs() < 1e-9, "flange at {z}");
    assert_eq!(json["arm"]["joints"].as_array().unwrap().len(), 7);
    let urdf = Path::new("robots/iiwa14/iiwa14.urdf");
    let (code, json, _) = handme(&["robot", "--json", urdf.to_str().unwrap()]);
    assert_eq!(code, 0);
    assert_eq!(json["arm"]["tip"], "iiwa_flange");
}

#[test]
fn perf_reports_each_stage_with_its_sample_count_and_scans() {
    let quick = [
        "perf",
        "--json",
        "--steps",
        "20",
        "--frames",
        "1",
        "--repeats",
        "1",
        "--episodes",
        "0",
    ];
    let mut args = quick.to_vec();
    args.extend(["--msaa", "1", "--proxies"]);
    let (code, json, stderr) = handme(&args);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(json["render_msaa_samples"], 1);
    assert_eq!(json["render_width"], 640);
    assert_eq!(json["scans"].as_array().map(Vec::len), Some(0));
    for field in [
        "physics_steps_per_s",
        "render_fps",
        "render_empty_fps",
        "crops_per_s",
    ] {
        let v = json[field].as_f64().unwrap_or(-1.0);
        assert!(v > 0.0 && v.is_finite(), "{field}: {v} in {json}");
    }

    let mut args = quick.to_vec();
    args.extend(["--msaa", "3"]);
    let (code, _, stderr) = handme(&args);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("--msaa 3") && stderr.contains("1 or 4"),
        "{stderr}"
    );

    // By default the reference scene's objects are the bundled YCB scans.
    let mut args = quick.to_vec();
    let (code, json, stderr) = handme(&args);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(json["render_msaa_samples"], 4);
    let scans = json["scans"].as_array().unwrap();
    assert!(
        scans.iter().any(|c| c == "tomato_soup_can") && scans.len() >= 20,
        "{scans:?}"
    );
    // The scans (16,384 triangles each) are drawn at their level of detail, which
    // `--lod-error-mm 0` turns off.
    let tris = |j: &serde_json::Value, k: &str| j[k].as_u64().unwrap_or(0);
    assert_eq!(json["render_lod_error_m"].as_f64(), Some(0.0002));
    let source = tris(&json, "render_source_triangles");
    assert!(source > 5 * 16_384, "{json}");
    assert!(tris(&json, "render_triangles") < source / 2, "{json}");
    assert!(tris(&json, "render_shadow_triangles") < tris(&json, "render_triangles"));
    args.extend(["--lod-error-mm", "0"]);
    let (code, exact, stderr) = handme(&args);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(tris(&exact, "render_triangles"), source, "{exact}");
    assert_eq!(tris(&exact, "render_shadow_triangles"), source, "{exact}");
}

#[test]
fn a_bad_level_of_detail_is_a_user_error() {
    for bad in ["-1", "NaN", "11"] {
        let arg = format!("--lod-error-mm={bad}");
        let (code, _, stderr) = handme(&["perf", &arg, "--episodes", "0"]);
        assert_eq!(code, 1, "{bad}: {stderr}");
        assert!(
            stderr.contains(&format!("--lod-error-mm {}", bad.to_lowercase()))
                || stderr.contains(&format!("--lod-error-mm {bad}")),
            "{stderr}"
        );
        assert!(stderr.contains("from 0"), "{stderr}");
    }
}

/// `.ci/run` lints before it tests (`cargo fmt --check`, then clippy on every target with
/// warnings as errors) and then runs exactly the README's test command, as its last command;
/// that command (`tools/test-all.sh`) runs the Rust tests, then the Python package's tests.
#[test]
fn ci_lints_then_runs_the_readmes_test_command() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let test_cmd = readme
        .lines()
        .find(|l| l.contains("# the tests (what CI runs"))
        .and_then(|l| l.split('#').next())
        .map(str::trim)
        .expect("README's test command");
    assert_eq!(test_cmd, "tools/test-all.sh", "README's test command");
    let ci = std::fs::read_to_string(root().join(".ci/run")).unwrap();
    let commands: Vec<&str> = ci
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with("cargo "))
        .collect();
    assert_eq!(
        commands,
        [
            "cargo fmt --check",
            "cargo clippy --workspace --all-targets -- -D warnings",
        ],
        ".ci/run's cargo commands"
    );
    let script = std::fs::read_to_string(root().join(test_cmd)).unwrap();
    let steps: Vec<&str> = script
        .lines()
        .map(str::trim)
        .filter(|l| !l.starts_with('#'))
        .filter(|l| {
            l.starts_with("cargo ") || l.contains("maturin develop") || l.contains("-m pytest")
        })
        .collect();
    assert_eq!(steps.len(), 3, "{test_cmd}: {steps:?}");
    assert_eq!(
        steps[0], "cargo test --workspace",
        "{test_cmd} runs cargo test first"
    );
    assert!(steps[1].contains("maturin develop"), "{steps:?}");
    assert!(steps[2].ends_with("-m pytest -q python/tests"), "{steps:?}");
    assert_eq!(
        ci.lines()
            .map(str::trim)
            .rfind(|l| !l.is_empty() && !l.starts_with('#')),
        Some(test_cmd),
        "the test command is .ci/run's last"
    );
}

/// `handme` from `dir`, as the program at `exe`, with `HANDME_DATA` set to `data` (unset when
/// `None`) and no other data override: exit code and stderr.
fn installed(exe: &Path, dir: &Path, data: Option<&Path>, args: &[&str]) -> (i32, String) {
    let mut cmd = Command::new(exe);
    cmd.args(args).current_dir(dir);
    for var in [
        "HANDME_DATA",
        "HANDME_OBJECTS",
        "HANDME_MODEL",
        "HANDME_ASSETS",
    ] {
        cmd.env_remove(var);
    }
    if let Some(d) = data {
        cmd.env("HANDME_DATA", d);
    }
    let out = cmd.output().expect("the copied handme runs");
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    (out.status.code().unwrap_or(-1), stderr)
}

/// A binary outside the source tree finds its data through `HANDME_DATA` or beside itself
/// (`../share/handme`), and without either says which folders it tried.
#[cfg(unix)]
#[test]
fn a_binary_elsewhere_finds_its_data_through_handme_data() {
    let tmp = std::env::temp_dir().join(format!("handme-installed-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let (bin, work) = (tmp.join("bin"), tmp.join("work"));
    std::fs::create_dir_all(&bin).unwrap();
    std::fs::create_dir_all(&work).unwrap();
    let exe = bin.join("handme");
    if std::fs::hard_link(env!("CARGO_BIN_EXE_handme"), &exe).is_err() {
        std::fs::copy(env!("CARGO_BIN_EXE_handme"), &exe).unwrap();
    }
    // Nothing beside it and nothing in the current folder: the error names every folder.
    let (code, stderr) = installed(&exe, &work, None, &["robot"]);
    assert_eq!(code, 1, "{stderr}");
    for tried in [
        bin.clone(),
        tmp.clone(),
        tmp.join("share/handme"),
        work.clone(),
    ] {
        let shown = format!("{} (", tried.display());
        assert!(
            stderr.contains(&shown),
            "{} not named in: {stderr}",
            tried.display()
        );
    }
    assert!(
        stderr.contains("HANDME_DATA") && stderr.contains("models/default"),
        "{stderr}"
    );
    // The setting names the data: the robot and the objects (with their scans) load.
    let (code, stderr) = installed(&exe, &work, Some(&root()), &["robot"]);
    assert_eq!(code, 0, "{stderr}");
    let (code, stderr) = installed(&exe, &work, Some(&root()), &["objects", "--check"]);
    assert_eq!(code, 0, "{stderr}");
    // A setting naming the wrong folder is an error about that folder only.
    let (code, stderr) = installed(&exe, &work, Some(&work), &["robot"]);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains(&format!("{} ($HANDME_DATA", work.display())),
        "{stderr}"
    );
    assert!(
        !stderr.contains(&format!("{} (", bin.display())),
        "{stderr}"
    );
    // Installed beside the executable (a prefix's share/handme): found without the setting.
    let share = tmp.join("share/handme");
    std::fs::create_dir_all(share.join("models")).unwrap();
    for entry in ["models/default", "objects", "scenes", "robots"] {
        std::os::unix::fs::symlink(root().join(entry), share.join(entry)).unwrap();
    }
    let (code, stderr) = installed(&exe, &work, None, &["robot"]);
    assert_eq!(code, 0, "{stderr}");
    let _ = std::fs::remove_dir_all(&tmp);
}
