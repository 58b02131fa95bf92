//! Scene files: parsing, located diagnostics for each kind of bad input, cross-file checks,
//! layouts and the bundled scenes.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use handme::scene::{
    CameraPose, Candidates, ClassInfo, Color, CommandStyle, Diagnostic, Projection, SceneContext,
    TemplateSet, check_scene, layout_objects, load_scene, parse_scene,
};

use crate::common::root;

fn fixtures() -> PathBuf {
    root().join("tests/fixtures/scene")
}

fn good_text() -> String {
    std::fs::read_to_string(fixtures().join("good.toml")).expect("fixture good.toml")
}

/// Parses `text` as if it were a file in the fixture folder; returns the diagnostics.
fn problems(text: &str) -> Vec<Diagnostic> {
    match parse_scene(text, &fixtures().join("edited.toml")) {
        Ok(_) => Vec::new(),
        Err(e) => e.diagnostics(),
    }
}

/// `good.toml` with one exact substring replaced (which must exist).
fn edit(from: &str, to: &str) -> String {
    let t = good_text();
    assert!(t.contains(from), "fixture lacks {from:?}");
    t.replacen(from, to, 1)
}

/// 1-based line of the first occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> usize {
    let at = text.find(needle).expect("needle in text");
    text[..at].matches('\n').count() + 1
}

/// The single diagnostic, checked to name `field`, the line of `needle` and every `words`.
fn one(text: &str, field: &str, needle: &str, words: &[&str]) -> Diagnostic {
    let p = problems(text);
    assert_eq!(p.len(), 1, "expected one problem, got {p:#?}");
    let d = p.into_iter().next().expect("one");
    assert_eq!(d.field, field, "{d}");
    assert_eq!(d.line, line_of(text, needle), "{d}");
    assert!(d.column >= 1, "{d}");
    for w in words {
        assert!(d.message.contains(w), "message lacks {w:?}: {d}");
    }
    let shown = d.to_string();
    assert!(
        shown.contains(&format!("edited.toml:{}:{}: {field}: ", d.line, d.column)),
        "{shown}"
    );
    d
}

fn ctx() -> SceneContext {
    let mut classes = BTreeMap::new();
    for (id, r) in [
        ("mug", 0.07),
        ("banana", 0.10),
        ("apple", 0.05),
        ("bowl", 0.09),
        ("hammer", 0.17),
        ("hatchet", 0.15),
    ] {
        classes.insert(
            id.to_string(),
            ClassInfo {
                footprint_radius_m: r,
            },
        );
    }
    let limits = (1..=7)
        .map(|i| (format!("joint_a{i}"), -2.0, 2.0))
        .collect();
    SceneContext {
        classes,
        arm_joint_limits_rad: Some(limits),
    }
}

#[test]
fn good_scene_round_trips() {
    let s = load_scene(&fixtures().join("good.toml")).expect("good.toml loads");
    assert_eq!(s.name, "good");
    assert_eq!(s.description, "test scene");
    assert!(s.source.is_absolute());
    assert_eq!(s.table.center_xy_m, [0.6, 0.0]);
    assert_eq!(s.table.size_xy_m, [0.8, 1.2]);
    assert_eq!(s.table.top_height_m, 0.7);
    assert_eq!(s.table.thickness_m, 0.05);
    assert_eq!(s.table.friction, 0.7);
    assert_eq!(s.table.color, Color([0xa0, 0xb0, 0xc0]));
    assert_eq!(s.robot.urdf, "stand_in.urdf");
    assert_eq!(
        s.robot_urdf,
        fixtures().join("stand_in.urdf").canonicalize().unwrap()
    );
    assert_eq!(
        s.robot.package_path[0],
        fixtures().join("pkgs").canonicalize().unwrap()
    );
    assert_eq!(s.robot.base_xyz_m, [0.0, 0.0, 0.7]);
    assert_eq!(s.robot.base_yaw_deg, 10.0);
    assert_eq!(
        s.robot.home_joints_rad,
        vec![0.0, 0.4, 0.0, -1.4, 0.0, 1.2, 0.0]
    );
    assert_eq!(s.cameras.len(), 2);
    let front = s.camera("front").expect("front");
    assert_eq!(
        front.pose,
        CameraPose::LookAt {
            position_m: [1.5, 0.0, 1.45],
            look_at_m: [0.6, 0.0, 0.7],
            up: [0.0, 0.0, 1.0]
        }
    );
    assert_eq!(front.projection, Projection::FovY { fov_y_deg: 55.0 });
    assert_eq!(
        (front.width_px, front.height_px, front.near_m, front.far_m),
        (640, 480, 0.05, 10.0)
    );
    let top = s.camera("top").expect("top");
    let rows = top.world_from_camera_rows();
    let want = [
        [0.0, -1.0, 0.0, 0.6],
        [-1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, -1.0, 2.2],
        [0.0, 0.0, 0.0, 1.0],
    ];
    for r in 0..4 {
        for c in 0..4 {
            assert!((rows[r][c] - want[r][c]).abs() < 1e-12, "{rows:?}");
        }
    }
    let k = top.intrinsics();
    assert_eq!(
        (k.fx_px, k.fy_px, k.cx_px, k.cy_px),
        // The file's principal point is corner-based; intrinsics put pixel centres at integers.
        (300.0, 310.0, 159.5, 119.5)
    );
    assert_eq!(
        (k.width_px, k.height_px, top.near_m, top.far_m),
        (320, 240, 0.1, 5.0)
    );
    assert_eq!(s.objects.placed.len(), 2);
    assert_eq!(s.objects.placed[0].class, "mug");
    assert_eq!(s.objects.placed[0].xy_m, [0.5, 0.1]);
    assert_eq!(s.objects.placed[0].yaw_deg, 30.0);
    assert_eq!(s.objects.placed[1].yaw_deg, 0.0);
    let sm = s.objects.sample.as_ref().expect("sample");
    assert_eq!(sm.count, 2);
    assert_eq!(sm.pool, vec!["apple", "bowl", "hammer"]);
    assert_eq!(
        (sm.region_min_xy_m, sm.region_max_xy_m),
        ([0.4, -0.4], [0.8, 0.4])
    );
    assert_eq!((sm.min_spacing_m, sm.seed), (0.12, 7));
    assert_eq!((s.episodes.count, s.episodes.seed), (5, 3));
    assert_eq!(s.episodes.command_style, CommandStyle::NounAndVerb);
    assert_eq!(s.episodes.templates, TemplateSet::All);
    assert_eq!(s.episodes.candidates, Candidates::OneOrMore);
    assert_eq!((s.sim.dt_s, s.sim.substeps), (0.002, 2));
    // Spans survive for the layers above.
    let text = good_text();
    assert_eq!(s.location("cameras[1].fx_px").line, line_of(&text, "fx_px"));
    assert!(
        check_scene(&s, &ctx()).is_empty(),
        "{:#?}",
        check_scene(&s, &ctx())
    );
}

#[test]
fn minimal_scene_takes_defaults_and_resolves_package_uri() {
    let s = load_scene(&fixtures().join("minimal.toml")).expect("minimal.toml loads");
    assert_eq!(s.description, "");
    assert_eq!((s.table.thickness_m, s.table.friction), (0.04, 0.6));
    assert_eq!(s.table.color, Color([0xb0, 0x8d, 0x64]));
    assert_eq!((s.robot.base_xyz_m, s.robot.base_yaw_deg), ([0.0; 3], 0.0));
    assert_eq!(
        s.robot_urdf,
        fixtures()
            .join("pkgs/standin_robots/arm.urdf")
            .canonicalize()
            .unwrap()
    );
    assert!(s.objects.placed.is_empty() && s.objects.sample.is_none());
    assert_eq!((s.episodes.count, s.episodes.seed), (20, 0));
    assert_eq!(s.episodes.command_style, CommandStyle::VerbOnly);
    assert_eq!(s.episodes.templates, TemplateSet::Eval);
    assert_eq!(s.episodes.candidates, Candidates::ExactlyOne);
    assert!((s.sim.dt_s - 1.0 / 240.0).abs() < 1e-15);
    assert_eq!(s.sim.substeps, 1);
}

#[test]
fn camera_convention_is_opencv() {
    let s = load_scene(&fixtures().join("good.toml")).expect("loads");
    let front = s.camera("front").expect("front");
    let k = front.intrinsics();
    // fov 55 deg over 480 px: fy = 240 / tan(27.5 deg).
    assert!((k.fy_px - 240.0 / 27.5f64.to_radians().tan()).abs() < 1e-9);
    // The image centre of 640 x 480, pixel (0, 0)'s centre at (0, 0).
    assert_eq!((k.cx_px, k.cy_px), (319.5, 239.5));
    // The look-at point lands on the principal point; a point above it lands higher in the
    // image (smaller v); a point to the camera's right (world -y when looking along -x) has
    // larger u.
    let [u, v] = front.project([0.6, 0.0, 0.7]).expect("in front");
    assert!(
        (u - 320.0).abs() < 1e-9 && (v - 240.0).abs() < 1e-9,
        "{u} {v}"
    );
    let [_, v_up] = front.project([0.6, 0.0, 0.8]).expect("in front");
    assert!(v_up < v);
    let [u_right, _] = front.project([0.6, 0.1, 0.7]).expect("in front");
    assert!(
        u_right > u,
        "world +y is to the right when looking along -x"
    );
    assert!(
        front.project([3.0, 0.0, 1.45]).is_none(),
        "behind the camera"
    );
    // The top camera's optical axis points down.
    let top = s.camera("top").expect("top");
    let z = top.world_from_camera() * nalgebra::Vector3::z();
    assert!((z - nalgebra::Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
}

#[test]
fn syntax_error_is_located() {
    let t = edit("top_height_m = 0.7", "top_height_m = = 0.7");
    let p = problems(&t);
    assert!(!p.is_empty());
    let d = &p[0];
    assert_eq!(d.line, line_of(&t, "top_height_m = ="), "{d}");
    assert!(d.message.contains("syntax error"), "{d}");
    assert_eq!(d.field, "table.top_height_m", "{d}");
}

#[test]
fn unknown_key_lists_the_allowed_keys() {
    let t = edit("friction = 0.7", "friction = 0.7\ncolour = \"#ffffff\"");
    one(
        &t,
        "table.colour",
        "colour",
        &["colour", "center_xy_m", "top_height_m", "color"],
    );
}

#[test]
fn wrong_type_names_the_value() {
    let t = edit("top_height_m = 0.7", "top_height_m = \"tall\"");
    one(&t, "table.top_height_m", "\"tall\"", &["tall", "f64"]);
}

#[test]
fn out_of_range_value() {
    let t = edit("fov_y_deg = 55.0", "fov_y_deg = 175.0");
    one(&t, "cameras[0].fov_y_deg", "175.0", &["175", "(1, 170)"]);
    let t = edit("substeps = 2", "substeps = 65");
    one(&t, "sim.substeps", "65", &["65", "[1, 64]"]);
    let t = edit("width_px = 640", "width_px = 8");
    one(
        &t,
        "cameras[0].width_px",
        "width_px = 8",
        &["8", "[16, 8192]"],
    );
}

#[test]
fn nan_and_inf_are_rejected_by_field() {
    let t = edit("xy_m = [0.6, -0.2]", "xy_m = [nan, -0.2]");
    one(&t, "objects.placed[1].xy_m[0]", "[nan", &["nan", "finite"]);
    let t = edit("friction = 0.7", "friction = inf");
    one(&t, "table.friction", "inf", &["inf", "finite"]);
}

#[test]
fn bad_colour() {
    let t = edit("\"#a0b0c0\"", "\"brown\"");
    one(&t, "table.color", "brown", &["brown", "#b08d64"]);
}

#[test]
fn missing_urdf_file() {
    let t = edit("urdf = \"stand_in.urdf\"", "urdf = \"robots/nope.urdf\"");
    one(
        &t,
        "robot.urdf",
        "nope",
        &["robots/nope.urdf", "does not exist"],
    );
    let t = edit(
        "urdf = \"stand_in.urdf\"",
        "urdf = \"package://standin_robots/none.urdf\"",
    );
    one(
        &t,
        "robot.urdf",
        "package://",
        &["package://standin_robots/none.urdf", "HANDME_PACKAGE_PATH"],
    );
}

#[test]
fn missing_scene_file() {
    let e = load_scene(Path::new("/nonexistent/scene.toml")).expect_err("no file");
    let d = e.diagnostics();
    assert_eq!(d.len(), 1);
    assert!(
        d[0].to_string()
            .starts_with("/nonexistent/scene.toml: cannot read"),
        "{}",
        d[0]
    );
}

#[test]
fn missing_required_field() {
    let t = edit("top_height_m = 0.7\n", "");
    let p = problems(&t);
    assert_eq!(p.len(), 1, "{p:#?}");
    assert!(p[0].field.starts_with("table"), "{}", p[0]);
    assert!(p[0].message.contains("top_height_m"), "{}", p[0]);
    assert!(p[0].line >= 1);
}

#[test]
fn placement_off_the_table() {
    let t = edit("xy_m = [0.5, 0.1]", "xy_m = [1.1, 0.1]");
    one(
        &t,
        "objects.placed[0].xy_m",
        "[1.1, 0.1]",
        &["1.1", "off the table", "[0.200, 1.000]"],
    );
}

#[test]
fn sample_region_outside_the_table() {
    let t = edit(
        "region_max_xy_m = [0.8, 0.4]",
        "region_max_xy_m = [0.8, 0.9]",
    );
    one(
        &t,
        "objects.sample.region_max_xy_m",
        "[0.8, 0.9]",
        &["not inside the table"],
    );
}

#[test]
fn count_larger_than_pool() {
    let t = edit("count = 2\n", "count = 4\n");
    one(
        &t,
        "objects.sample.count",
        "count = 4",
        &["4", "pool", "3 distinct"],
    );
}

#[test]
fn duplicate_camera_names() {
    let t = edit("name = \"top\"", "name = \"front\"");
    one(
        &t,
        "cameras[1].name",
        "name = \"front\"\nworld",
        &["\"front\"", "unique"],
    );
}

#[test]
fn camera_that_misses_the_table() {
    let t = edit(
        "look_at_m = [0.6, 0.0, 0.7]",
        "look_at_m = [2.5, 0.0, 1.45]",
    );
    one(
        &t,
        "cameras[0].look_at_m",
        "[2.5, 0.0, 1.45]",
        &["\"front\"", "0 of 25", "quarter"],
    );
}

#[test]
fn look_at_equal_to_position() {
    let t = edit(
        "look_at_m = [0.6, 0.0, 0.7]",
        "look_at_m = [1.5, 0.0, 1.45]",
    );
    one(
        &t,
        "cameras[0].look_at_m",
        "[1.5, 0.0, 1.45]\nfov",
        &["equals position_m"],
    );
}

#[test]
fn non_rigid_world_from_camera() {
    let t = edit("[0.0, 0.0, -1.0, 2.2]", "[0.0, 0.0, -2.0, 2.2]");
    one(
        &t,
        "cameras[1].world_from_camera",
        "world_from_camera",
        &["not rigid"],
    );
    let t = edit("[0.0, -1.0, 0.0, 0.6]", "[0.0, 1.0, 0.0, 0.6]");
    one(
        &t,
        "cameras[1].world_from_camera",
        "world_from_camera",
        &["reflection"],
    );
}

#[test]
fn several_problems_are_all_reported() {
    let path = fixtures().join("several_problems.toml");
    let text = std::fs::read_to_string(&path).expect("fixture");
    let e = load_scene(&path).expect_err("bad");
    let d = e.diagnostics();
    let fields: Vec<&str> = d.iter().map(|d| d.field.as_str()).collect();
    for (field, needle) in [
        ("table.size_xy_m[1]", "-1.2"),
        ("table.friction", "3.5"),
        ("robot.urdf", "no_such_robot"),
        ("cameras[0].fov_y_deg", "200.0"),
        ("sim.dt_s", "nan"),
    ] {
        let hit = d.iter().find(|x| x.field == field);
        let hit = hit.unwrap_or_else(|| panic!("{field} not reported in {fields:?}"));
        assert_eq!(hit.line, line_of(&text, needle), "{hit}");
    }
    assert_eq!(d.len(), 5, "{d:#?}");
    // In file order, and the error's Display lists them all.
    assert!(d.windows(2).all(|w| w[0].line <= w[1].line));
    assert_eq!(e.to_string().lines().count(), 5);
}

#[test]
fn unknown_class_suggests_closest_ids() {
    let t = edit("class = \"mug\"", "class = \"hamer\"");
    let s = parse_scene(&t, &fixtures().join("edited.toml")).expect("file-level fine");
    let d = check_scene(&s, &ctx());
    assert_eq!(d.len(), 1, "{d:#?}");
    assert_eq!(d[0].field, "objects.placed[0].class");
    assert_eq!(d[0].line, line_of(&t, "hamer"));
    assert!(d[0].message.contains("\"hamer\""), "{}", d[0]);
    let closest = d[0].message.split("closest: ").nth(1).expect("suggestions");
    assert!(closest.starts_with("hammer, "), "{}", d[0]);
    assert_eq!(closest.split(", ").count(), 3, "{}", d[0]);
}

#[test]
fn unknown_pool_class_and_short_supply() {
    let t = edit(
        "pool = [\"apple\", \"bowl\", \"hammer\"]",
        "pool = [\"apple\", \"bowel\", \"hamster\"]",
    );
    let s = parse_scene(&t, &fixtures().join("edited.toml")).expect("file-level fine");
    let d = check_scene(&s, &ctx());
    let fields: Vec<&str> = d.iter().map(|d| d.field.as_str()).collect();
    assert_eq!(
        fields,
        vec![
            "objects.sample.count",
            "objects.sample.pool[1]",
            "objects.sample.pool[2]"
        ],
        "{d:#?}"
    );
    assert!(
        d[0].message.contains("only 1 of its classes are known"),
        "{}",
        d[0]
    );
    assert!(d[1].message.contains("closest: bowl"), "{}", d[1]);
}

#[test]
fn overlapping_placements_use_footprints() {
    // 0.15 m apart: fine as points, but mug (0.07) + banana (0.10) need 0.17 m.
    let t = edit("xy_m = [0.6, -0.2]", "xy_m = [0.5, -0.05]");
    let s = parse_scene(&t, &fixtures().join("edited.toml")).expect("points do not overlap");
    let d = check_scene(&s, &ctx());
    assert_eq!(d.len(), 1, "{d:#?}");
    assert_eq!(d[0].field, "objects.placed[1].xy_m");
    assert_eq!(d[0].line, line_of(&t, "[0.5, -0.05]"));
    assert!(
        d[0].message.contains("0.150 m") && d[0].message.contains("0.170 m"),
        "{}",
        d[0]
    );
    // Identical positions are caught without any context.
    let t = edit("xy_m = [0.6, -0.2]", "xy_m = [0.5, 0.1]");
    assert_eq!(problems(&t).len(), 1);
}

#[test]
fn home_angles_outside_limits_or_miscounted() {
    let t = edit("-1.4, 0.0, 1.2", "-2.5, 0.0, 1.2");
    let s = parse_scene(&t, &fixtures().join("edited.toml")).expect("file-level fine");
    let d = check_scene(&s, &ctx());
    assert_eq!(d.len(), 1, "{d:#?}");
    assert_eq!(d[0].field, "robot.home_joints_rad[3]");
    assert_eq!(d[0].line, line_of(&t, "home_joints_rad"));
    for w in ["-2.5", "joint_a4", "[-2, 2]"] {
        assert!(d[0].message.contains(w), "{}", d[0]);
    }
    let t = edit("-1.4, 0.0, 1.2, 0.0]", "-1.4, 0.0, 1.2]");
    let s = parse_scene(&t, &fixtures().join("edited.toml")).expect("file-level fine");
    let d = check_scene(&s, &ctx());
    assert_eq!(d.len(), 1, "{d:#?}");
    assert!(
        d[0].message.contains("has 6 angles: expected 7"),
        "{}",
        d[0]
    );
    assert!(d[0].message.contains("joint_a1"), "{}", d[0]);
}

#[test]
fn layouts_are_seeded_spaced_and_inside_the_region() {
    let s = load_scene(&fixtures().join("good.toml")).expect("loads");
    let c = ctx();
    let a = layout_objects(&s, &c, 7).expect("fits");
    assert_eq!(a.len(), 4);
    assert_eq!(
        a,
        layout_objects(&s, &c, 7).expect("fits"),
        "same seed, same layout"
    );
    let sm = s.objects.sample.as_ref().expect("sample");
    let mut differs = false;
    for seed in 0..20 {
        let l = layout_objects(&s, &c, seed).expect("fits");
        differs |= l != a;
        assert!(!l[0].sampled && !l[1].sampled && l[2].sampled && l[3].sampled);
        assert_ne!(l[2].class, l[3].class, "drawn without replacement");
        for o in &l[2..] {
            assert!(sm.pool.contains(&o.class));
            for k in 0..2 {
                assert!(o.xy_m[k] >= sm.region_min_xy_m[k] && o.xy_m[k] <= sm.region_max_xy_m[k]);
            }
        }
        for i in 0..l.len() {
            for j in 0..i {
                let need = sm
                    .min_spacing_m
                    .max(c.footprint_radius_m(&l[i].class) + c.footprint_radius_m(&l[j].class));
                let dist = (l[i].xy_m[0] - l[j].xy_m[0]).hypot(l[i].xy_m[1] - l[j].xy_m[1]);
                assert!(dist >= need - 1e-12, "{:?} {:?}", l[i], l[j]);
            }
        }
    }
    assert!(differs, "different seeds give different layouts");
}

#[test]
fn layout_reports_no_room() {
    let t = edit("min_spacing_m = 0.12", "min_spacing_m = 2.0");
    let s = parse_scene(&t, &fixtures().join("edited.toml")).expect("file-level fine");
    let e = layout_objects(&s, &ctx(), 1).expect_err("no room");
    assert!(e.to_string().contains("objects.sample"), "{e}");
}

/// The bundled scenes, parsed with the robot URDF replaced by the fixture stand-in (so the
/// format itself is tested before `robots/` exists), checked for reach, then loaded for real
/// once `robots/iiwa14_gripper.urdf` is there.
#[test]
fn bundled_scenes_parse() {
    let dir = root().join("scenes");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("scenes/")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    names.sort();
    let stems: Vec<String> = names
        .iter()
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    for want in [
        "kitchen_counter",
        "mixed_table",
        "reference",
        "workshop_bench",
    ] {
        assert!(
            stems.iter().any(|s| s == want),
            "scenes/{want}.toml missing"
        );
    }
    let urdf_ready = root().join("robots/iiwa14_gripper.urdf").is_file();
    let stand_in = fixtures().join("stand_in.urdf");
    for p in &names {
        let text = std::fs::read_to_string(p).expect("read");
        assert!(
            text.contains("urdf = \"../robots/iiwa14_gripper.urdf\""),
            "{}",
            p.display()
        );
        let swapped = text.replace("../robots/iiwa14_gripper.urdf", &stand_in.to_string_lossy());
        let s = match parse_scene(&swapped, p) {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        };
        // iiwa 14 reach: wrist centre at most ~0.82 m from joint 2 (0.36 m above the base);
        // keep every object origin within 0.80 m horizontally of the base and on the near
        // side of the table.
        let base = s.robot.base_xyz_m;
        let mut pts: Vec<[f64; 2]> = s.objects.placed.iter().map(|o| o.xy_m).collect();
        if let Some(sm) = &s.objects.sample {
            let (a, b) = (sm.region_min_xy_m, sm.region_max_xy_m);
            pts.extend([a, b, [a[0], b[1]], [b[0], a[1]]]);
        }
        for q in pts {
            let r = (q[0] - base[0]).hypot(q[1] - base[1]);
            assert!(
                (0.35..=0.80).contains(&r),
                "{}: {q:?} is {r:.3} m from the base",
                p.display()
            );
        }
        assert!(
            s.cameras
                .iter()
                .all(|c| c.width_px == 640 && c.height_px == 480)
        );
        if urdf_ready {
            let real = load_scene(p).unwrap_or_else(|e| panic!("{e}"));
            assert!(real.robot_urdf.ends_with("robots/iiwa14_gripper.urdf"));
        } else {
            eprintln!(
                "note: robots/iiwa14_gripper.urdf absent: {} parsed with a stand-in",
                p.display()
            );
        }
    }
}
