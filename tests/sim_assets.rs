//! Physics on the real assets: the bundled iiwa 14 + gripper URDF converted to an
//! articulation, scene worlds from the bundled scenes and object library, YCB scans.

use std::f64::consts::PI;
use std::path::Path;

use handme::assets::{self, Chain, ObjectLibrary, PackagePath, RobotModel};
use handme::scene::load_scene;
use handme::sim::{ArticulationSpec, BodyRef, ObjectSpec, TableSpec, World, WorldConfig};
use nalgebra::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::common::{self, steps};

const HOME: [f64; 7] = [0.0, 0.4, 0.0, -1.4, 0.0, 1.2, 0.0];
/// Pad centres below the flange along flange z (m): the fingers' joint frames are 0.08 m out,
/// the pads span 0.0125..0.0475 m beyond that.
const PAD_CENTRE_M: f64 = 0.11;

fn robot() -> RobotModel {
    assets::load_robot(
        &common::root().join("robots/iiwa14_gripper.urdf"),
        &PackagePath::new(),
    )
    .expect("bundled robot loads")
}

fn lib() -> ObjectLibrary {
    ObjectLibrary::bundled().expect("bundled object library loads")
}

fn table() -> TableSpec {
    TableSpec {
        center_xy_m: [0.6, 0.0],
        size_xy_m: [0.8, 1.2],
        top_height_m: 0.6,
        thickness_m: 0.04,
        friction: 0.6,
    }
}

/// The robot on a pedestal at table height, like the reference scene.
fn base() -> Isometry3<f64> {
    Isometry3::translation(0.0, 0.0, 0.6)
}

#[test]
fn bundled_robot_converts() {
    let model = robot();
    let spec = ArticulationSpec::from_robot(&model).unwrap();
    assert_eq!(spec.links.len(), model.links.len());
    assert_eq!(spec.links[0].name, "base");
    // Topological order: every joint's parent comes before its child.
    for j in &spec.joints {
        assert!(j.parent_link < j.child_link, "{} out of order", j.name);
    }
    let pads: Vec<&str> = spec
        .links
        .iter()
        .filter(|l| l.colliders.iter().any(|c| c.is_pad))
        .map(|l| l.name.as_str())
        .collect();
    assert_eq!(pads, ["gripper_finger_left", "gripper_finger_right"]);
    let mass: f64 = spec.links.iter().map(|l| l.mass_kg).sum();
    assert!((mass - model.total_mass_kg()).abs() < 1e-12);
    let w = World::new(WorldConfig::default(), &table(), &spec, base(), &HOME).unwrap();
    assert_eq!(w.num_arm_joints(), 7);
    assert_eq!(w.finger_positions().len(), 2);
    // The flange is where the URDF's kinematics put it.
    let chain = Chain::new(&model, "base", "iiwa_flange").unwrap();
    let fk = base() * chain.base_from_tip(&HOME).unwrap();
    let d = (fk.translation.vector - w.flange_pose().translation.vector).norm();
    assert!(d < 1e-4, "flange {d} m from FK");
    let tcp = w.link_pose("gripper_tcp").unwrap();
    let off = (w.flange_pose().inverse() * tcp).translation.vector;
    assert!(
        (off - Vector3::new(0.0, 0.0, 0.11)).norm() < 1e-6,
        "tcp at {off:?}"
    );
}

#[test]
fn real_arm_reaches_and_holds_a_configuration() {
    let spec = ArticulationSpec::from_robot(&robot()).unwrap();
    let mut w = World::new(WorldConfig::default(), &table(), &spec, base(), &HOME).unwrap();
    let target = [0.4, 1.0, -0.3, -0.6, 0.5, 0.9, -0.8];
    w.set_joint_targets(&target, None).unwrap();
    let n = steps(&w, 2.0);
    w.step_n(n).unwrap();
    for (i, (a, b)) in w.joint_positions().iter().zip(&target).enumerate() {
        assert!(
            (a - b).abs() < 1e-3,
            "joint {} at {a}, commanded {b} after 2 s",
            i + 1
        );
    }
    let n = steps(&w, 0.5);
    let mut worst: f64 = 0.0;
    for _ in 0..n {
        w.step().unwrap();
        for (a, b) in w.joint_positions().iter().zip(&target) {
            worst = worst.max((a - b).abs());
        }
    }
    assert!(worst < 1e-3, "holding error up to {worst} rad");
}

/// Damped least squares IK of the chain's tip in its base frame, from `q0`.
fn ik(chain: &Chain, base_from_target: &Isometry3<f64>, q0: &[f64]) -> Vec<f64> {
    common::dls_ik(
        |q| chain.base_from_tip(q).unwrap(),
        base_from_target,
        q0,
        1e-6,
    )
}

fn cylinder_object(r: f64, h: f64, mass: f64, friction: f64) -> ObjectSpec {
    let mut pts = Vec::new();
    for k in 0..32 {
        let a = 2.0 * PI * k as f64 / 32.0;
        for z in [-h / 2.0, h / 2.0] {
            pts.push([(r * a.cos()) as f32, (r * a.sin()) as f32, z as f32]);
        }
    }
    let perp = mass * (3.0 * r * r + h * h) / 12.0;
    ObjectSpec {
        name: "soup_can".into(),
        class_id: "can".into(),
        pieces: vec![pts],
        mass_kg: mass,
        com_m: Vector3::zeros(),
        inertia_kg_m2: Matrix3::from_diagonal(&Vector3::new(perp, perp, mass * r * r / 2.0)),
        friction,
        restitution: 0.0,
    }
}

fn box_object(half: Vector3<f64>, mass: f64, friction: f64) -> ObjectSpec {
    let mut pts = Vec::new();
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                pts.push([
                    (sx * half.x) as f32,
                    (sy * half.y) as f32,
                    (sz * half.z) as f32,
                ]);
            }
        }
    }
    let (x, y, z) = (
        4.0 * half.x * half.x,
        4.0 * half.y * half.y,
        4.0 * half.z * half.z,
    );
    ObjectSpec {
        name: "box".into(),
        class_id: "box".into(),
        pieces: vec![pts],
        mass_kg: mass,
        com_m: Vector3::zeros(),
        inertia_kg_m2: Matrix3::from_diagonal(
            &(Vector3::new(mass * (y + z), mass * (x + z), mass * (x + y)) / 12.0),
        ),
        friction,
        restitution: 0.0,
    }
}

/// With the real gripper placed around `spec` (standing at x = 0.55 on the table) by IK on
/// the URDF chain, close, raise the flange 0.15 m over 1 s and hold 1 s: (object lift, slip
/// relative to the flange during the hold, both fingers touching it), with `substeps` solver
/// substeps (2: the default; 1: the bundled scenes' `[sim]`).
fn grasp_and_lift(spec: &ObjectSpec, height: f64, substeps: usize) -> (f64, f64, bool) {
    let model = robot();
    let robot_spec = ArticulationSpec::from_robot(&model).unwrap();
    let chain = Chain::new(&model, "base", "iiwa_flange").unwrap();
    let top = table().top_height_m;
    let (x, y) = (0.55, 0.0);
    // Flange pointing down, fingers opening along world y, pad centres 2 cm below the top.
    let down = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), PI);
    let flange_z = top + height - 0.02 + PAD_CENTRE_M;
    let world_from_grasp = Isometry3::from_parts(Translation3::new(x, y, flange_z), down);
    let world_from_lift = Isometry3::from_parts(Translation3::new(x, y, flange_z + 0.15), down);
    let q_grasp = ik(&chain, &(base().inverse() * world_from_grasp), &HOME);
    let q_lift = ik(&chain, &(base().inverse() * world_from_lift), &q_grasp);

    let cfg = WorldConfig {
        substeps,
        ..Default::default()
    };
    let mut w = World::new(cfg, &table(), &robot_spec, base(), &q_grasp).unwrap();
    let i = w
        .add_object(
            spec,
            Isometry3::translation(x, y, top + height / 2.0 + 0.001),
        )
        .unwrap();
    let z0 = w.object_pose(i).unwrap().translation.z;
    w.step_n(steps(&w, 0.2)).unwrap();
    w.close(20.0).unwrap();
    w.step_n(steps(&w, 0.5)).unwrap();
    let squeezed_z = w.object_pose(i).unwrap().translation.z - z0;
    // Raise along a smooth joint path over 1 s.
    common::move_smoothly(&mut w, &q_grasp, &q_lift, 1.0);
    let rel = |w: &World| {
        (w.flange_pose().inverse() * w.object_pose(i).unwrap())
            .translation
            .vector
    };
    let before = rel(&w);
    w.step_n(steps(&w, 1.0)).unwrap();
    let slip = (rel(&w) - before).norm();
    let lift = w.object_pose(i).unwrap().translation.z - z0;
    let c = w.contacts();
    let touching = [0, 1].iter().all(|f| {
        c.iter().any(|c| {
            c.a == BodyRef::Finger(*f) && c.b == BodyRef::Object(i) && c.normal_force_n > 1.0
        })
    });
    let flange_rise = w.flange_pose().translation.z - flange_z;
    eprintln!(
        "{} ({substeps} substeps): friction {}: lift {lift:.4} m (flange {flange_rise:.4} m, \
         {squeezed_z:.4} m after the squeeze), slip {slip:.5} m, width {:?}",
        spec.name,
        spec.friction,
        w.gripper_width()
    );
    (lift, slip, touching)
}

#[test]
fn real_gripper_lifts_a_can_by_friction() {
    let can = cylinder_object(0.0335, 0.102, 0.35, 1.0);
    for substeps in [1, 2] {
        let (lift, slip, touching) = grasp_and_lift(&can, 0.102, substeps);
        assert!(lift >= 0.14, "{substeps} substeps: can lifted {lift} m");
        assert!(
            slip < 0.01,
            "{substeps} substeps: can slipped {slip} m in the hold"
        );
        assert!(
            touching,
            "{substeps} substeps: both fingers should touch the can"
        );
    }
}

#[test]
fn real_gripper_lifts_a_box_by_friction() {
    let bx = box_object(Vector3::new(0.03, 0.03, 0.06), 0.3, 0.8);
    for substeps in [1, 2] {
        let (lift, slip, touching) = grasp_and_lift(&bx, 0.12, substeps);
        assert!(lift >= 0.14, "{substeps} substeps: box lifted {lift} m");
        assert!(
            slip < 0.01,
            "{substeps} substeps: box slipped {slip} m in the hold"
        );
        assert!(
            touching,
            "{substeps} substeps: both fingers should touch the box"
        );
    }
}

#[test]
fn real_gripper_loses_slippery_objects() {
    for substeps in [1, 2] {
        let can = cylinder_object(0.0335, 0.102, 0.35, 0.05);
        let (lift, _, _) = grasp_and_lift(&can, 0.102, substeps);
        assert!(
            lift < 0.05,
            "{substeps} substeps: a 0.05-friction can was lifted {lift} m"
        );
        let bx = box_object(Vector3::new(0.03, 0.03, 0.06), 0.3, 0.05);
        let (lift, _, _) = grasp_and_lift(&bx, 0.12, substeps);
        assert!(
            lift < 0.05,
            "{substeps} substeps: a 0.05-friction box was lifted {lift} m"
        );
    }
}

/// Lowest point of object `i` (its pieces' points) in the world.
fn lowest_z(w: &World, i: usize) -> f64 {
    let pose = w.object_pose(i).unwrap();
    w.object_spec(i)
        .unwrap()
        .pieces
        .iter()
        .flatten()
        .map(|p| (pose * Point3::new(p[0] as f64, p[1] as f64, p[2] as f64)).z)
        .fold(f64::INFINITY, f64::min)
}

fn assert_on_table(w: &World, i: usize, what: &str) {
    let t = w.table();
    let p = w.object_pose(i).unwrap().translation.vector;
    assert!(
        (p.x - t.center_xy_m[0]).abs() <= t.size_xy_m[0] / 2.0
            && (p.y - t.center_xy_m[1]).abs() <= t.size_xy_m[1] / 2.0,
        "{what}: off the table at {p:?}"
    );
    let gap = lowest_z(w, i) - t.top_height_m;
    assert!(
        gap.abs() < 0.003,
        "{what}: lowest point {gap} m from the table top"
    );
    let v = w.object_velocity(i).unwrap();
    assert!(
        v.linear_m_s.norm() < 0.005 && v.angular_rad_s.norm() < 0.05,
        "{what}: still moving {v:?}"
    );
}

#[test]
fn every_bundled_scene_settles_on_the_table() {
    let lib = lib();
    let mut files: Vec<_> = std::fs::read_dir(common::root().join("scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 4, "{files:?}");
    for f in &files {
        let scene = load_scene(f).unwrap();
        let (w, placed) =
            World::from_scene(&scene, &lib, scene.episodes.seed, WorldConfig::default())
                .unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let expected =
            scene.objects.placed.len() + scene.objects.sample.as_ref().map_or(0, |s| s.count);
        assert_eq!(placed.len(), expected, "{}", f.display());
        assert_eq!(w.num_objects(), expected);
        for p in &placed {
            assert_on_table(&w, p.index, &format!("{}: {}", f.display(), p.name));
        }
        eprintln!(
            "{}: {} objects settled, tries {:?}, {:.2} s simulated",
            f.display(),
            placed.len(),
            placed.iter().map(|p| p.tries).collect::<Vec<_>>(),
            w.time_s()
        );
    }
}

/// The workshop scene and planning of the default suite of 2026-12-16 (its pool before the
/// test classes `pencil` and `knife` joined it; answers of any class), whose episodes the two
/// regressions below name.
fn workshop_as_of_2026_12_16(tag: &str) -> handme::bench::BenchConfig {
    let text = std::fs::read_to_string(common::root().join("scenes/workshop_bench.toml")).unwrap();
    let old = text.replace(", \"pencil\", \"knife\"]", "]");
    assert_ne!(
        old, text,
        "the pool's additions are where this expects them"
    );
    let dir = std::env::temp_dir().join(format!("handme-workshop-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("workshop_bench.toml");
    // Relative paths in the scene (the robot URDF) are resolved from the scene's folder.
    let old = old.replace(
        "\"../robots/",
        &format!("\"{}/robots/", common::root().display()),
    );
    std::fs::write(&path, old).unwrap();
    let mut cfg = handme::bench::BenchConfig::defaults(std::env::temp_dir()).unwrap();
    cfg.scenes = vec![path];
    cfg.answers = handme::bench::Answers::Any;
    cfg
}

/// Benchmark episode workshop_bench/0072 (run seed 0) failed at setup: the greedy layout put
/// the first objects so that the fifth had no room, though the five fit. The layout now starts
/// over before it gives up.
#[test]
fn a_crowded_layout_starts_over_instead_of_failing() {
    let lib = lib();
    let cfg = workshop_as_of_2026_12_16("crowded");
    let suite = handme::bench::load_suite(&cfg, &lib).unwrap();
    let spec = &suite.episodes[72];
    assert_eq!(spec.episode_id, "workshop_bench/0072");
    let scene = handme::bench::episode_scene(&suite.scenes[0], spec);
    let (_, placed) = World::from_scene(&scene, &lib, spec.seed, WorldConfig::default())
        .unwrap_or_else(|e| panic!("episode 72's world: {e}"));
    assert_eq!(placed.len(), 5);
}

/// A real scan does not vary in size, so its footprint is not widened by its proxy's scale
/// variation: with the proxies' widened footprints, workshop_bench/0087 with real scans had no
/// room for its fifth object.
#[test]
fn scan_footprints_are_the_scans_own() {
    let mut lib = lib();
    lib.use_scans(&crate::common::ycb_assets()).unwrap();
    let cfg = workshop_as_of_2026_12_16("footprints");
    let suite = handme::bench::load_suite(&cfg, &lib).unwrap();
    let spec = &suite.episodes[87];
    let scene = handme::bench::episode_scene(&suite.scenes[0], spec);
    let (_, placed) = World::from_scene(&scene, &lib, spec.seed, WorldConfig::default())
        .unwrap_or_else(|e| panic!("episode 87's world with scans: {e}"));
    assert_eq!(placed.len(), 5);
}

fn state_bits(w: &World) -> Vec<u32> {
    let mut bits = Vec::new();
    for i in 0..w.num_objects() {
        let p = w.object_pose(i).unwrap();
        bits.extend(
            p.translation
                .vector
                .iter()
                .chain(p.rotation.coords.iter())
                .map(|v| (*v as f32).to_bits()),
        );
    }
    bits.extend(
        w.joint_positions()
            .iter()
            .chain(&w.finger_positions())
            .map(|v| (*v as f32).to_bits()),
    );
    bits
}

#[test]
fn same_scene_and_seed_give_bitwise_identical_worlds() {
    let lib = lib();
    let scene = load_scene(&common::root().join("scenes/kitchen_counter.toml")).unwrap();
    let run = |seed: u64| {
        let (mut w, placed) =
            World::from_scene(&scene, &lib, seed, WorldConfig::default()).unwrap();
        w.set_joint_targets(&[0.2, 0.5, 0.1, -1.2, 0.1, 1.0, 0.3], None)
            .unwrap();
        w.close(30.0).unwrap();
        w.step_n(60).unwrap();
        let classes: Vec<String> = placed.iter().map(|p| p.class_id.clone()).collect();
        (state_bits(&w), classes)
    };
    let (a, ca) = run(4);
    let (b, cb) = run(4);
    assert_eq!(ca, cb);
    assert_eq!(a, b, "two identical runs differ");
    let (c, cc) = run(5);
    assert!(a != c || ca != cc, "another seed gave the same world");
}

#[test]
fn ycb_scan_settles_on_the_table() {
    let entries = assets::discover_ycb(&assets::ycb_root(&crate::common::ycb_assets())).unwrap();
    let entry = entries
        .iter()
        .find(|e| e.id == "005_tomato_soup_can")
        .expect("the bundled 005_tomato_soup_can scan");
    let scan = assets::load_ycb(entry).unwrap();
    let spec = ObjectSpec::from_scan(&scan, 0.8, 0.0).unwrap();
    assert!((spec.mass_kg - scan.mass_kg.unwrap()).abs() < 1e-9);
    let robot_spec = ArticulationSpec::from_robot(&robot()).unwrap();
    let mut w = World::new(WorldConfig::default(), &table(), &robot_spec, base(), &HOME).unwrap();
    let ids = w
        .place_sampled(&[spec], [0.5, -0.2], [0.7, 0.2], 0.1, 3, 5)
        .unwrap();
    assert_on_table(&w, ids[0], "005_tomato_soup_can");
}

/// The reference scene's steps per second in this (debug or release) build: a smoke check
/// that the function runs; the figures come from `cargo bench --bench physics`.
#[test]
fn physics_steps_per_s_runs_on_the_reference_scene() {
    let scene = load_scene(Path::new(&common::root().join("scenes/reference.toml"))).unwrap();
    let sps = handme::sim::perf::physics_steps_per_s(&scene, &lib(), 50).unwrap();
    assert!(sps.is_finite() && sps > 0.0, "{sps}");
}

/// Where the reference scene's step time goes: steps per second for solver and scene
/// variants, and the objects' collider counts. Run with
/// `cargo test --test integration sim_assets::reference_scene_profile -- --ignored --nocapture`.
#[test]
#[ignore = "timing, not a check"]
fn reference_scene_profile() {
    let lib = lib();
    let base_scene = load_scene(&common::root().join("scenes/reference.toml")).unwrap();
    let variants: Vec<(&str, WorldConfig, u32, bool)> = vec![
        (
            "scene settings (1 substep)",
            WorldConfig::default(),
            1,
            true,
        ),
        ("2 substeps", WorldConfig::default(), 2, true),
        ("4 substeps", WorldConfig::default(), 4, true),
        (
            "objects awake",
            WorldConfig {
                object_sleeping: false,
                ..Default::default()
            },
            1,
            true,
        ),
        (
            "no self-collision",
            WorldConfig {
                self_collision: false,
                ..Default::default()
            },
            1,
            true,
        ),
        ("no objects", WorldConfig::default(), 1, false),
    ];
    let mut worlds: Vec<World> = variants
        .iter()
        .map(|(_, cfg, substeps, objects)| {
            let mut scene = base_scene.clone();
            scene.sim.substeps = *substeps;
            if !objects {
                scene.objects.placed.clear();
                scene.objects.sample = None;
            }
            let (mut w, placed) = World::from_scene(&scene, &lib, 0, cfg.clone()).unwrap();
            if *objects && *substeps == 1 && cfg.object_sleeping && cfg.self_collision {
                for p in &placed {
                    println!("{}: {} convex pieces", p.name, p.instance.collision.len());
                }
            }
            w.step_n(240).unwrap();
            w
        })
        .collect();
    let n = 1000;
    let mut best = vec![0.0f64; variants.len()];
    for _ in 0..3 {
        for (k, w) in worlds.iter_mut().enumerate() {
            let t = std::time::Instant::now();
            w.step_n(n).unwrap();
            best[k] = best[k].max(n as f64 / t.elapsed().as_secs_f64());
        }
    }
    for ((name, ..), b) in variants.iter().zip(best) {
        println!("{name}: {b:.0} steps/s (best of 3 x {n})");
    }
}

/// With scans (the bundled ones by default): every class whose `ycb` id has a scan becomes the scan (textured visual,
/// V-HACD collision, the URDF's mass), whatever the instance seed; the others stay proxies;
/// a broken scan is an error naming the class and folder, not a quiet fallback.
#[test]
fn scans_replace_the_proxies_that_have_one() {
    let assets_dir = crate::common::ycb_assets();
    let mut lib = lib();
    let proxy_mug = lib.get("mug").unwrap().instance(3).unwrap();
    let used = lib.use_scans(&assets_dir).unwrap();
    assert!(used.contains(&"mug".to_string()), "{used:?}");
    assert_eq!(used, lib.scan_classes());
    for id in &used {
        assert!(lib.get(id).unwrap().ycb.is_some());
    }
    let mug = lib.get("mug").unwrap();
    let a = mug.instance(3).unwrap();
    let b = mug.instance(4).unwrap();
    assert_eq!((a.seed, b.seed), (3, 4));
    assert_eq!(
        a.visual, b.visual,
        "a real object has no instance variation"
    );
    assert_ne!(a.visual, proxy_mug.visual, "the mug is still the proxy");
    assert!(
        a.visual.iter().any(|m| m.material.texture.is_some()),
        "the scan lost its texture"
    );
    assert!(a.collision.len() > 1, "expected the V-HACD pieces");
    assert!(a.mass_kg > 0.0 && a.extents_m.iter().all(|&e| e > 0.02 && e < 0.3));
    assert_eq!(a.friction, mug.friction);
    // Classes without a scan keep their proxies.
    let proxy_only = lib
        .classes()
        .iter()
        .find(|c| c.ycb.is_none())
        .expect("some class has no scan");
    assert!(proxy_only.scan.is_none());

    // A scan folder whose collision file is missing is an error naming class and folder.
    let tmp = std::env::temp_dir().join(format!("handme-broken-scan-{}", std::process::id()));
    let broken = tmp.join("ycb").join("025_mug");
    std::fs::create_dir_all(&broken).unwrap();
    let src = assets::ycb_root(&assets_dir).join("025_mug");
    let obj_dir = if src.join("textured.obj").is_file() {
        src.clone()
    } else {
        src.join("google_16k")
    };
    for e in std::fs::read_dir(&obj_dir).unwrap().flatten() {
        let name = e.file_name();
        if name != "textured_vhacd.stl" && e.path().is_file() {
            std::fs::copy(e.path(), broken.join(&name)).unwrap();
        }
    }
    let mut fresh = self::lib();
    let err = fresh.use_scans(&tmp).unwrap_err().to_string();
    assert!(
        err.contains("mug") && err.contains("025_mug") && err.contains("textured_vhacd.stl"),
        "{err}"
    );
    // A later assets folder's scan replaces the bundled one of the same id, and the library
    // names which scan each class uses.
    std::fs::copy(
        obj_dir.join("textured_vhacd.stl"),
        broken.join("textured_vhacd.stl"),
    )
    .unwrap();
    let mut both = self::lib();
    let used = both
        .use_scans_from(&[assets_dir.clone(), tmp.clone()], None)
        .unwrap();
    assert_eq!(used, lib.scan_classes());
    let uses = both.scan_uses();
    assert_eq!(uses.len(), used.len());
    let mug_use = uses.iter().find(|u| u.class == "mug").unwrap();
    assert_eq!((mug_use.ycb.as_str(), &mug_use.dir), ("025_mug", &broken));
    let can = uses.iter().find(|u| u.class == "tomato_soup_can").unwrap();
    assert_eq!(can.dir, src.with_file_name("005_tomato_soup_can"));
    std::fs::remove_dir_all(&tmp).ok();
}

/// A scan lies wherever its scan frame put it (the power drill's footprint centre is 47 mm off
/// its origin), so its footprint is a disc about its own centre, not about the origin. With
/// discs about the origins, the bundled scans left workshop_bench no room for five objects
/// in episodes 0072 (run seed 0) and 0049, 0072 and 0076 (run seed 1).
#[test]
fn scan_footprints_are_centred_on_the_scans() {
    let mut lib = lib();
    lib.use_scans(&crate::common::ycb_assets()).unwrap();
    for (seed, ids) in [
        (0, &["workshop_bench/0072"][..]),
        (
            1,
            &[
                "workshop_bench/0049",
                "workshop_bench/0072",
                "workshop_bench/0076",
            ],
        ),
    ] {
        let mut cfg = handme::bench::BenchConfig::defaults(std::env::temp_dir()).unwrap();
        cfg.seed = seed;
        let suite = handme::bench::load_suite(&cfg, &lib).unwrap();
        for id in ids {
            let spec = suite.episodes.iter().find(|e| e.episode_id == *id).unwrap();
            let scene = handme::bench::episode_scene(&suite.scenes[spec.scene_index], spec);
            let (w, placed) = World::from_scene(&scene, &lib, spec.seed, WorldConfig::default())
                .unwrap_or_else(|e| panic!("{id} (seed {seed}) with scans: {e}"));
            assert_eq!(placed.len(), 5, "{id}");
            // Every object still rests inside the sample region's band of the bench.
            for p in &placed {
                let pose = w.object_pose(p.index).unwrap();
                let t = pose.translation.vector;
                assert!(
                    t.x.abs() < 0.7 && (0.32..0.92).contains(&t.y),
                    "{}: {t}",
                    p.name
                );
            }
        }
    }
}

/// Settling since 2026-12-18 (objects dropped touching the table, at rest after 0.05 s and a
/// 0.025 s run) against the settling before (a 3 mm drop, 0.1 s and 0.05 s): over every
/// default-suite episode at seeds 0-2, no layout fails to build that built before, and the
/// settling takes fewer steps. Prints both step counts.
#[test]
#[ignore = "slow: builds every default-suite episode's world twice at three seeds; run explicitly"]
fn faster_settling_fails_no_layout_that_built_before() {
    let mut lib = lib();
    lib.use_scans(&common::ycb_assets()).unwrap();
    let before = WorldConfig {
        drop_height_m: 0.003,
        settle_min_s: 0.1,
        settle_rest_run_s: 0.05,
        ..WorldConfig::default()
    };
    let (mut steps_now, mut steps_before, mut episodes) = (0u64, 0u64, 0usize);
    let mut newly_failed = Vec::new();
    for seed in 0..3 {
        let mut cfg = handme::bench::BenchConfig::defaults(std::env::temp_dir()).unwrap();
        cfg.seed = seed;
        let suite = handme::bench::load_suite(&cfg, &lib).unwrap();
        for spec in &suite.episodes {
            let scene = handme::bench::episode_scene(&suite.scenes[spec.scene_index], spec);
            let now = World::from_scene(&scene, &lib, spec.seed, WorldConfig::default());
            let old = World::from_scene(&scene, &lib, spec.seed, before.clone());
            match (&now, &old) {
                (Ok((w, _)), Ok((o, _))) => {
                    steps_now += w.steps();
                    steps_before += o.steps();
                    episodes += 1;
                }
                (Err(e), Ok(_)) => {
                    newly_failed.push(format!("seed {seed} {}: {e}", spec.episode_id))
                }
                _ => {}
            }
        }
    }
    println!(
        "{episodes} layouts built both ways: {:.1} settle steps now, {:.1} before (means)",
        steps_now as f64 / episodes as f64,
        steps_before as f64 / episodes as f64
    );
    assert!(newly_failed.is_empty(), "{newly_failed:#?}");
    assert!(
        steps_now < steps_before,
        "{steps_now} vs {steps_before} steps"
    );
}

/// A scan's merged collision pieces stay within the merge tolerance of its V-HACD pieces:
/// seeded points in the scan's box that a merged piece holds lie within 2 mm (plus the
/// distance bound's slack) of an original piece, a can becomes a few pieces, and the thin
/// wrench keeps all of its own.
#[test]
fn merged_scan_pieces_stay_within_two_millimetres_of_the_decomposition() {
    use handme::assets::{ConvexPiece, PieceMerge, ScanSource};
    use rand::{RngExt, SeedableRng};
    let dir = handme::data::bundled_assets_dir().unwrap();
    let source = ScanSource::ycb(std::slice::from_ref(&dir));
    let entries = source.discover().unwrap();
    let load = |id: &str| {
        source
            .load(entries.iter().find(|e| e.id == id).unwrap())
            .unwrap()
    };
    for (id, most_merged) in [
        ("005_tomato_soup_can", 16),
        ("025_mug", 50),
        ("011_banana", 20),
    ] {
        let scan = load(id);
        let original = scan.convex_pieces_with(PieceMerge::NONE);
        let merged = scan.convex_pieces();
        assert!(merged.len() <= most_merged, "{id}: {} pieces", merged.len());
        let hull = |p: &[ConvexPiece]| {
            let pts = p.iter().flat_map(|c| c.points_m.iter());
            let lo = pts
                .clone()
                .fold([f32::MAX; 3], |a, q| [0, 1, 2].map(|k| a[k].min(q[k])));
            let hi = pts.fold([f32::MIN; 3], |a, q| [0, 1, 2].map(|k| a[k].max(q[k])));
            (lo, hi)
        };
        let (lo, hi) = hull(&original);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut inside, mut checked) = (0, 0);
        while checked < 300 {
            let p: [f32; 3] = [0, 1, 2].map(|k| lo[k] + (hi[k] - lo[k]) * rng.random::<f32>());
            checked += 1;
            if !merged.iter().any(|c| c.contains_point(p, 0.0)) {
                continue;
            }
            inside += 1;
            assert!(
                original.iter().any(|c| c.contains_point(p, 0.0025)),
                "{id}: {p:?} is in a merged piece but over 2 mm from the scan's pieces"
            );
        }
        assert!(
            inside > 20,
            "{id}: only {inside} of {checked} points inside"
        );
    }
    let wrench = load("042_adjustable_wrench");
    assert_eq!(
        wrench.convex_pieces().len(),
        wrench.convex_pieces_with(PieceMerge::NONE).len(),
        "a flat tool keeps its pieces"
    );
}
