//! Robot profiles (`NAME.profile.toml` beside a URDF): the bundled one matches its URDF and
//! the Rust defaults, a malformed or missing one is a located error, and the second bundled
//! robot (the iiwa 14 with a 2F-140-like gripper) runs bench episodes from its files alone.

use std::path::{Path, PathBuf};

use handme::assets::{
    self, GripperGeometry, ObjectLibrary, PackagePath, ProfileError, RobotProfile,
};
use handme::bench::{self, BenchConfig, EpisodeFailure, RetrieverSpec};
use handme::grasp::{SurfacePoint, SynthesisConfig, synthesize};
use handme::scene::load_scene;
use handme::sim::{World, WorldConfig};
use nalgebra::{Point3, Vector3};

use crate::common::{handme, root};

fn bundled_urdf() -> PathBuf {
    root().join("robots/iiwa14_gripper.urdf")
}

fn wide_urdf() -> PathBuf {
    root().join("robots/iiwa14_gripper140.urdf")
}

fn wide_scene() -> PathBuf {
    root().join("scenes/robots/reference_2f140.toml")
}

fn load(urdf: &Path) -> (assets::RobotModel, RobotProfile) {
    let model = assets::load_robot(urdf, &PackagePath::new()).unwrap_or_else(|e| panic!("{e}"));
    let profile = assets::load_profile(urdf).unwrap_or_else(|e| panic!("{e}"));
    profile
        .check_against(&model, &assets::profile_path(urdf))
        .unwrap_or_else(|e| panic!("{e}"));
    (model, profile)
}

#[test]
fn the_bundled_profile_is_the_defaults_and_fits_its_urdf() {
    assert_eq!(
        assets::profile_path(&bundled_urdf()),
        root().join("robots/iiwa14_gripper.profile.toml")
    );
    let (_, profile) = load(&bundled_urdf());
    assert_eq!(profile, RobotProfile::default());
    // The 2F-85: 85 mm stroke, two 0.0425 m finger travels (robots/README.md).
    assert_eq!(profile.gripper.stroke_m, 0.085);
    assert_eq!(profile.tcp_link, "gripper_tcp");
    assert_eq!(profile.flange_link, "iiwa_flange");
}

#[test]
fn the_second_robot_has_a_140_mm_stroke() {
    let (model, profile) = load(&wide_urdf());
    assert_eq!(profile.gripper.stroke_m, 0.14);
    assert_eq!(profile.gripper.palm_half_xy_m, [0.03, 0.08]);
    let travel = model
        .joint("gripper_finger_left_joint")
        .and_then(|j| j.limit.as_ref())
        .map(|l| l.upper);
    assert_eq!(travel, Some(0.07));
}

const GOOD: &str = r#"
flange_link = "iiwa_flange"
tcp_link = "gripper_tcp"
pad_collision = "pad"
finger_links = ["gripper_finger_left", "gripper_finger_right"]

[gripper]
stroke_m = 0.085
finger_width_m = 0.022
finger_thickness_m = 0.012
tip_z_m = 0.02
pad_half_length_m = 0.02
palm_z_m = -0.03
palm_half_xy_m = [0.03, 0.045]
"#;

fn parse(text: &str) -> Result<RobotProfile, ProfileError> {
    RobotProfile::from_toml_str(text, Path::new("robots/x.profile.toml"))
}

#[test]
fn a_malformed_profile_gives_a_located_error() {
    assert_eq!(
        parse(GOOD).unwrap_or_else(|e| panic!("{e}")),
        RobotProfile::default()
    );

    // An unknown key: the parser's error at its line.
    let text = GOOD.replace("tcp_link = ", "tcp_lnk = ");
    let e = parse(&text).unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, ProfileError::Parse { line: 3, .. }),
        "{msg}: expected a parse error on line 3"
    );
    assert!(msg.starts_with("robots/x.profile.toml:3:"), "{msg}");
    assert!(msg.contains("tcp_lnk"), "{msg}");

    // A wrong type.
    let e = parse(&GOOD.replace("stroke_m = 0.085", "stroke_m = \"wide\"")).unwrap_err();
    assert!(matches!(e, ProfileError::Parse { line: 8, .. }), "{e}");

    // A value out of range names the field, the value, what was expected, and its line.
    let e = parse(&GOOD.replace("stroke_m = 0.085", "stroke_m = -0.085")).unwrap_err();
    let msg = e.to_string();
    match &e {
        ProfileError::Invalid {
            line, field, value, ..
        } => {
            assert_eq!(
                (*line, field.as_str(), value.as_str()),
                (8, "gripper.stroke_m", "-0.085")
            );
        }
        other => panic!("expected Invalid, got {other}"),
    }
    assert!(msg.contains("expected a length in (0, 1) m"), "{msg}");

    // A profile that does not fit its URDF: the stroke is not the fingers' travel.
    let model = assets::load_robot(&bundled_urdf(), &PackagePath::new()).unwrap();
    let wide = parse(&GOOD.replace("stroke_m = 0.085", "stroke_m = 0.14")).unwrap();
    let e = wide
        .check_against(&model, Path::new("robots/x.profile.toml"))
        .unwrap_err();
    assert!(
        matches!(&e, ProfileError::Invalid { field, .. } if field == "gripper.stroke_m"),
        "{e}"
    );
    assert!(e.to_string().contains("0.085 m"), "{e}");
    // A TCP link the URDF lacks.
    let bad = parse(&GOOD.replace("\"gripper_tcp\"", "\"tool0\"")).unwrap();
    let e = bad
        .check_against(&model, Path::new("robots/x.profile.toml"))
        .unwrap_err();
    assert!(e.to_string().contains("`tcp_link` = \"tool0\""), "{e}");
}

#[test]
fn a_urdf_without_a_profile_cannot_be_simulated() {
    let urdf = root().join("tests/fixtures/scene/stand_in.urdf");
    let e = assets::load_profile(&urdf).unwrap_err();
    assert!(matches!(e, ProfileError::Missing { .. }), "{e}");
    assert!(e.to_string().contains("stand_in.profile.toml"), "{e}");
    // A malformed profile file is reported by `handme validate` at its line.
    let dir = std::env::temp_dir().join(format!("handme-profile-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // The bundled URDF with its meshes named by absolute path, so that it loads from there.
    let urdf_text = std::fs::read_to_string(bundled_urdf()).unwrap();
    let meshes = root().join("robots/iiwa14/meshes");
    let urdf_text = urdf_text.replace("\"iiwa14/meshes", &format!("\"{}", meshes.display()));
    std::fs::write(dir.join("arm.urdf"), urdf_text).unwrap();
    let bad = GOOD.replace("palm_z_m = -0.03", "palm_z_m = 0.5");
    std::fs::write(dir.join("arm.profile.toml"), bad).unwrap();
    let path = dir.join("arm.profile.toml");
    let (code, json, _) = handme(&["validate", "--json", &path.to_string_lossy()]);
    assert_eq!(code, 1, "{json}");
    let row = &json["errors"][0];
    assert_eq!(row["field"], "gripper.palm_z_m", "{json}");
    assert_eq!(row["line"], 13, "{json}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Points on the faces of an axis-aligned box centred at `c` with half sizes `h`, outward
/// normals (a few hundred, on a regular grid).
fn box_surface(c: Point3<f64>, h: Vector3<f64>) -> Vec<SurfacePoint> {
    let mut out = Vec::new();
    for axis in 0..3 {
        let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
        for sign in [-1.0, 1.0] {
            for i in 0..=8 {
                for j in 0..=8 {
                    let mut p = Vector3::zeros();
                    p[axis] = sign * h[axis];
                    p[a] = h[a] * (i as f64 / 4.0 - 1.0);
                    p[b] = h[b] * (j as f64 / 4.0 - 1.0);
                    let mut n = Vector3::zeros();
                    n[axis] = sign;
                    out.push(SurfacePoint { p: c + p, n });
                }
            }
        }
    }
    out
}

#[test]
fn the_wider_gripper_plans_grasps_the_narrow_one_cannot() {
    // A 0.11 m cube on a table at 0.6 m: wider than the 2F-85's 85 mm stroke, narrower than
    // the 2F-140's 140 mm.
    let top = 0.6;
    let pts = box_surface(Point3::new(0.6, 0.0, top + 0.055), Vector3::repeat(0.055));
    let plan = |gripper: GripperGeometry| {
        let cfg = SynthesisConfig {
            gripper,
            ..SynthesisConfig::default()
        };
        synthesize(&pts, top, [0.0, 0.0], &cfg)
    };
    // The 2F-85 takes it by no more than its stroke less the clearances (one wall at a
    // time); the 2F-140 also across the whole cube.
    let narrow: Vec<f64> = plan(RobotProfile::default().gripper)
        .iter()
        .map(|c| c.width_m)
        .collect();
    assert!(narrow.iter().all(|w| *w <= 0.085), "{narrow:?}");
    let (_, wide) = load(&wide_urdf());
    let widths: Vec<f64> = plan(wide.gripper).iter().map(|c| c.width_m).collect();
    assert!(widths.iter().all(|w| *w <= 0.14), "{widths:?}");
    assert!(
        widths.iter().any(|w| (w - 0.11).abs() < 0.005),
        "{widths:?}"
    );
}

#[test]
fn the_second_robot_runs_bench_episodes_with_its_own_gripper() {
    let scene = load_scene(&wide_scene()).unwrap_or_else(|e| panic!("{e}"));
    let lib = ObjectLibrary::bundled().unwrap();
    let (mut world, _) = World::from_scene(&scene, &lib, 0, WorldConfig::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(world.robot_profile().gripper.stroke_m, 0.14);
    // The fingers open to the profile's stroke (the bundled robot's open to 85 mm).
    for _ in 0..240 {
        world.step().unwrap_or_else(|e| panic!("{e}"));
    }
    let width = world.gripper_width().unwrap();
    assert!((width - 0.14).abs() < 0.002, "open width {width} m");

    let out = std::env::temp_dir().join(format!("handme-bench-2f140-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let mut cfg = BenchConfig::defaults(out.clone()).unwrap();
    cfg.scenes = vec![wide_scene()];
    cfg.episodes_per_scene = Some(3);
    cfg.retriever = RetrieverSpec::Oracle;
    cfg.jobs = 1;
    let run = bench::run(&cfg, &lib, &|_, _, _| {}).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(run.records.len(), 3);
    for r in &run.records {
        assert_eq!(r.scene, "reference_2f140");
        assert!(
            !matches!(
                r.failure,
                Some(EpisodeFailure::SetupFailed | EpisodeFailure::GraspError)
            ),
            "{}: {:?} {}",
            r.episode_id,
            r.failure,
            r.failure_detail
        );
        assert!(r.grasp.is_some(), "{}: no grasp attempted", r.episode_id);
    }
    assert!(
        run.records.iter().any(|r| r.grasp_success),
        "no grasp held in {} episodes",
        run.records.len()
    );
    let _ = std::fs::remove_dir_all(&out);
}
