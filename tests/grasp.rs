//! Grasping: IK accuracy and failure, collision-free planning, time parameterisation, and
//! (with the physics world) scripted grasps of several classes.

use std::path::Path;
use std::time::Instant;

use handme::assets::{PackagePath, RobotModel, load_robot};
use handme::grasp::{
    Arm, CollisionModel, IK_POSITION_TOL_M, IK_ROTATION_TOL_RAD, IkFailure, IkOptions, ObstacleId,
    PlannerConfig, Trajectory, plan_path,
};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::common::root;

fn robot() -> RobotModel {
    let path = root().join("robots/iiwa14_gripper.urdf");
    load_robot(&path, &PackagePath::new()).unwrap_or_else(|e| panic!("{e}"))
}

fn table_base() -> Isometry3<f64> {
    Isometry3::translation(0.0, 0.0, 0.72)
}

const HOME: [f64; 7] = [0.0, 0.35, 0.0, -1.4, 0.0, 1.2, 0.0];

#[test]
fn ik_solves_reachable_poses_within_tolerance() {
    let model = robot();
    let arm = Arm::new(&model, table_base()).unwrap_or_else(|e| panic!("{e}"));
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n = 200;
    let mut solved = 0;
    let t = Instant::now();
    for i in 0..n {
        let truth = arm.random_configuration(&mut rng);
        let target = arm.world_from_tcp(&truth).unwrap_or_else(|e| panic!("{e}"));
        let opt = IkOptions {
            seed: i,
            ..IkOptions::default()
        };
        let q = arm
            .ik(&target, &HOME, &opt, |_| true)
            .unwrap_or_else(|e| panic!("{e}"));
        if let Ok(q) = q {
            let got = arm.world_from_tcp(&q).unwrap_or_else(|e| panic!("{e}"));
            let dp = (got.translation.vector - target.translation.vector).norm();
            let dr = got.rotation.angle_to(&target.rotation);
            assert!(
                dp < IK_POSITION_TOL_M && dr < IK_ROTATION_TOL_RAD,
                "{dp} {dr}"
            );
            for (v, (lo, hi)) in q.iter().zip(arm.limits()) {
                assert!(*v >= lo - 1e-12 && *v <= hi + 1e-12);
            }
            solved += 1;
        }
    }
    eprintln!("IK: {solved}/{n} solved in {:?}", t.elapsed());
    assert!(
        solved * 100 >= n as usize * 99,
        "only {solved} of {n} solved"
    );
}

#[test]
fn ik_prefers_the_current_configuration() {
    let model = robot();
    let arm = Arm::new(&model, table_base()).unwrap_or_else(|e| panic!("{e}"));
    let mut near = HOME;
    near[0] += 0.05;
    near[3] += 0.05;
    let target = arm.world_from_tcp(&near).unwrap_or_else(|e| panic!("{e}"));
    let q = arm
        .ik(&target, &HOME, &IkOptions::default(), |_| true)
        .unwrap_or_else(|e| panic!("{e}"))
        .unwrap_or_else(|e| panic!("{e:?}"));
    let d = q
        .iter()
        .zip(&near)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(d < 0.05, "solution {d} rad from the nearby one");
}

#[test]
fn ik_fails_fast_on_unreachable_poses() {
    let model = robot();
    let arm = Arm::new(&model, table_base()).unwrap_or_else(|e| panic!("{e}"));
    // 2 m in front of the robot: beyond reach.
    let far = Isometry3::from_parts(
        Translation3::new(2.0, 0.0, 0.9),
        UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
    );
    let t = Instant::now();
    let r = arm
        .ik(&far, &HOME, &IkOptions::default(), |_| true)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r, Err(IkFailure::OutOfReach));
    // Within the reach sphere but with an orientation the wrist cannot take while the
    // collision filter rejects everything: bounded restarts, then NotConverged.
    let near = Isometry3::from_parts(
        Translation3::new(0.5, 0.0, 1.0),
        UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0),
    );
    let r = arm
        .ik(&near, &HOME, &IkOptions::default(), |_| false)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(r, Err(IkFailure::NotConverged));
    let ms = t.elapsed().as_secs_f64() * 1e3;
    eprintln!("unreachable IK took {ms:.1} ms");
    assert!(ms < 2000.0, "{ms} ms");
}

/// A wall between two arm configurations on either side of it.
fn wall_scene(model: &RobotModel, arm: &Arm) -> CollisionModel {
    let mut cm = CollisionModel::new(model, arm, 0.085, 0.01).unwrap_or_else(|e| panic!("{e}"));
    cm.add_table([0.65, 0.0], [0.9, 1.0], 0.72, 0.03);
    // A 0.3 m tall, 0.04 m thick wall along x at y = 0 in front of the robot.
    let half = 0.02f32;
    let pts: Vec<[f32; 3]> = [
        [0.35, -half, 0.0],
        [0.85, -half, 0.0],
        [0.35, half, 0.0],
        [0.85, half, 0.0],
        [0.35, -half, 0.3],
        [0.85, -half, 0.3],
        [0.35, half, 0.3],
        [0.85, half, 0.3],
    ]
    .to_vec();
    cm.add_object(0, &[pts], &Isometry3::translation(0.0, 0.0, 0.72));
    cm
}

/// A pre-shaped opening holds the fingers where a wide-open gripper would not fit.
#[test]
fn a_preshaped_opening_frees_the_fingers_beside_an_obstacle() {
    let model = robot();
    let arm = Arm::new(&model, table_base()).unwrap_or_else(|e| panic!("{e}"));
    let down = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    let tcp = Isometry3::from_parts(Translation3::new(0.6, 0.0, 0.9), down);
    let q = arm
        .ik(&tcp, &HOME, &IkOptions::default(), |_| true)
        .unwrap_or_else(|e| panic!("{e}"))
        .unwrap_or_else(|e| panic!("{e:?}"));
    // A 4 mm cube beside the TCP along the closing axis, where a pad of the 85 mm opening
    // stands (42.5 mm out), at the pads' height.
    let h = 0.002f32;
    let corners: Vec<[f32; 3]> = (0..8)
        .map(|k| {
            let s = |b: i32| if k & b != 0 { h } else { -h };
            [s(1), s(2), s(4)]
        })
        .collect();
    let mut wide = CollisionModel::new(&model, &arm, 0.085, 0.0).unwrap_or_else(|e| panic!("{e}"));
    for y in [-0.0445, 0.0445] {
        wide.add_object(
            0,
            std::slice::from_ref(&corners),
            &Isometry3::translation(0.6, y, 0.9),
        );
    }
    assert!(
        !wide.is_free(&arm, &q, &[]),
        "a wide-open finger overlaps the cube"
    );
    let narrow = wide
        .with_finger_opening(&model, &arm, 0.03)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(narrow.finger_opening_m(), 0.03);
    assert!(
        narrow.is_free(&arm, &q, &[]),
        "fingers 30 mm apart clear it"
    );
    // The obstacles came along: at the opening the cubes were placed for, they still collide.
    let back = narrow
        .with_finger_opening(&model, &arm, 0.085)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(!back.is_free(&arm, &q, &[]));
}

#[test]
fn planner_goes_around_an_obstacle() {
    let model = robot();
    let arm = Arm::new(&model, table_base()).unwrap_or_else(|e| panic!("{e}"));
    let cm = wall_scene(&model, &arm);
    // Gripper low on either side of the wall.
    let down = UnitQuaternion::from_euler_angles(std::f64::consts::PI, 0.0, 0.0);
    let solve = |y: f64| {
        let target = Isometry3::from_parts(Translation3::new(0.6, y, 0.85), down);
        arm.ik(&target, &HOME, &IkOptions::default(), |q| {
            cm.is_free(&arm, q, &[])
        })
        .unwrap_or_else(|e| panic!("{e}"))
        .unwrap_or_else(|e| panic!("{e:?}"))
    };
    let (a, b) = (solve(-0.15), solve(0.15));
    let t = Instant::now();
    let cfg = PlannerConfig {
        seed: 3,
        ..PlannerConfig::default()
    };
    let path = plan_path(&a, &b, arm.limits(), &cfg, |q| cm.is_free(&arm, q, &[]))
        .unwrap_or_else(|e| panic!("{e:?}"));
    eprintln!(
        "planned {} waypoints in {:.1} ms",
        path.len(),
        t.elapsed().as_secs_f64() * 1e3
    );
    assert!(path.len() >= 3, "a straight line cannot cross the wall");
    assert_eq!(path.first().map(Vec::as_slice), Some(a.as_slice()));
    assert_eq!(path.last().map(Vec::as_slice), Some(b.as_slice()));
    // The straight edge really is blocked.
    let blocked = (0..=100).any(|k| {
        let q: Vec<f64> = a
            .iter()
            .zip(&b)
            .map(|(x, y)| x + (y - x) * k as f64 / 100.0)
            .collect();
        !cm.is_free(&arm, &q, &[])
    });
    assert!(blocked);
    // Every state along the path, at 0.005 rad, is free (margin 0: touching counts).
    let mut strict = cm.clone();
    strict.margin_m = 0.0;
    for w in path.windows(2) {
        let d = w[0]
            .iter()
            .zip(&w[1])
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        let n = (d / 0.005).ceil().max(1.0) as usize;
        for k in 0..=n {
            let q: Vec<f64> = w[0]
                .iter()
                .zip(&w[1])
                .map(|(x, y)| x + (y - x) * k as f64 / n as f64)
                .collect();
            assert!(
                strict.is_free(&arm, &q, &[]),
                "collision on the path at {q:?}"
            );
        }
    }
    // Ignoring the wall, the straight line is taken.
    let direct = plan_path(&a, &b, arm.limits(), &cfg, |q| {
        cm.is_free(&arm, q, &[ObstacleId::Object(0)])
    })
    .unwrap_or_else(|e| panic!("{e:?}"));
    assert_eq!(direct.len(), 2);
}

#[test]
fn trajectory_respects_limits_and_ends() {
    let path = vec![vec![0.0, 0.0], vec![1.0, -0.5], vec![1.2, 0.3]];
    let vel = [1.0, 0.5];
    let acc = [2.0, 2.0];
    let tr = Trajectory::stop_at_waypoints(&path, &vel, &acc);
    let d = tr.duration_s();
    assert!(d > 0.0);
    let (q0, v0) = tr.sample(0.0);
    let (q1, v1) = tr.sample(d);
    assert!(q0.iter().zip(&path[0]).all(|(a, b)| (a - b).abs() < 1e-9));
    assert!(q1.iter().zip(&path[2]).all(|(a, b)| (a - b).abs() < 1e-9));
    assert!(v0.iter().chain(&v1).all(|v| v.abs() < 1e-9));
    let mut prev = tr.sample(0.0).1;
    let dt = 1e-3;
    let mut t = dt;
    while t <= d {
        let (_, v) = tr.sample(t);
        for j in 0..2 {
            assert!(
                v[j].abs() <= vel[j] * (1.0 + 1e-6),
                "joint {j} at {t}: {}",
                v[j]
            );
            assert!((v[j] - prev[j]).abs() / dt <= acc[j] * 1.05 + 1e-6);
        }
        prev = v;
        t += dt;
    }
    // Waypoints are passed at rest: somewhere the trajectory is at path[1].
    let hit = (0..=(d / dt) as usize).any(|k| {
        let (q, _) = tr.sample(k as f64 * dt);
        q.iter().zip(&path[1]).all(|(a, b)| (a - b).abs() < 1e-3)
    });
    assert!(hit);
    let _ = Path::new("");
}

/// The gripper geometry grasp synthesis plans with (the robot profile's) is its URDF's: pads
/// flush with the fingertips (so thin objects on the table are pinched by the pads), stroke,
/// finger sizes and the palm face, all in the TCP frame with the fingers closed; for both
/// bundled robots, and the bundled one's is the defaults.
#[test]
fn synthesis_gripper_matches_the_urdf() {
    use handme::grasp::GripperGeometry;
    for name in ["iiwa14_gripper", "iiwa14_gripper140"] {
        let urdf = root().join(format!("robots/{name}.urdf"));
        let model = load_robot(&urdf, &PackagePath::new()).unwrap_or_else(|e| panic!("{e}"));
        let profile = handme::assets::load_profile(&urdf).unwrap_or_else(|e| panic!("{e}"));
        gripper_matches(&model, &profile.gripper);
    }
    let bundled = handme::assets::load_profile(&root().join("robots/iiwa14_gripper.urdf"));
    assert_eq!(bundled.unwrap().gripper, GripperGeometry::default());
}

fn gripper_matches(model: &RobotModel, g: &handme::grasp::GripperGeometry) {
    use handme::assets::Geometry;
    use std::collections::BTreeMap;
    let poses = model
        .link_poses(&BTreeMap::new())
        .unwrap_or_else(|e| panic!("{e}"));
    let tcp_from = |link: &str| poses["gripper_tcp"].inverse() * poses[link];
    // (collision name, box size, box centre in the TCP frame) of a link's boxes.
    let boxes = |link: &str| {
        let l = model.link(link).unwrap_or_else(|| panic!("no link {link}"));
        l.collisions
            .iter()
            .filter_map(|c| match &c.geometry {
                Geometry::Box { size_m } => Some((
                    c.name.clone(),
                    *size_m,
                    (tcp_from(link) * c.link_from_shape).translation.vector,
                )),
                _ => None,
            })
            .collect::<Vec<_>>()
    };
    let finger = boxes("gripper_finger_left");
    let (_, pad_size, pad_c) = finger
        .iter()
        .find(|b| b.0.as_deref() == Some("pad"))
        .cloned()
        .unwrap_or_else(|| panic!("no pad"));
    let tip_z = finger
        .iter()
        .map(|(_, size, c)| c.z + size.z / 2.0)
        .fold(f64::NEG_INFINITY, f64::max);
    let tol = 1e-9;
    assert!(pad_c.z.abs() < tol, "pad centred on the TCP: {}", pad_c.z);
    assert!((pad_size.z / 2.0 - g.pad_half_length_m).abs() < tol);
    assert!(
        (pad_c.z + pad_size.z / 2.0 - tip_z).abs() < tol,
        "pad flush with the tip"
    );
    assert!((tip_z - g.tip_z_m).abs() < tol, "tip {tip_z}");
    assert!((pad_size.x - g.finger_width_m).abs() < tol);
    let body = finger
        .iter()
        .find(|b| b.0.as_deref() != Some("pad"))
        .unwrap_or_else(|| panic!("no finger body"));
    assert!((body.1.y - g.finger_thickness_m).abs() < tol);
    let palm_face = boxes("gripper_base")
        .iter()
        .map(|(_, size, c)| c.z + size.z / 2.0)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        (palm_face - g.palm_z_m).abs() < tol,
        "palm face {palm_face}"
    );
    let palm_body = boxes("gripper_base").iter().map(|(_, size, _)| *size).fold(
        nalgebra::Vector3::zeros(),
        |a, b| if b.y > a.y { b } else { a },
    );
    assert!((palm_body.x / 2.0 - g.palm_half_xy_m[0]).abs() < tol);
    assert!((palm_body.y / 2.0 - g.palm_half_xy_m[1]).abs() < tol);
    let upper = model
        .joint("gripper_finger_left_joint")
        .and_then(|j| j.limit)
        .map(|l| l.upper)
        .unwrap_or_else(|| panic!("finger joint limit"));
    assert!((2.0 * upper - g.stroke_m).abs() < tol);
}

mod in_world {
    use handme::assets::{ObjectLibrary, ScanSource};
    use handme::grasp::{FailureReason, GraspConfig, GraspOutcome, grasp_in_scene};
    use handme::scene::{Placement, Scene, load_scene};

    use crate::common::root;

    /// The mixed-table scene with `target` at `xy` and two distractors beside it.
    fn scene_with(target: &str, xy: [f64; 2]) -> Scene {
        let mut scene =
            load_scene(&root().join("scenes/mixed_table.toml")).unwrap_or_else(|e| panic!("{e}"));
        scene.objects.sample = None;
        let place = |class: &str, xy_m: [f64; 2], yaw_deg: f64| Placement {
            class: class.into(),
            xy_m,
            yaw_deg,
        };
        scene.objects.placed = vec![
            place(target, xy, 20.0),
            place("tennis_ball", [0.50, 0.25], 0.0),
            place("apple", [0.45, -0.25], 0.0),
        ];
        scene
    }

    fn grasp(target: &str, xy: [f64; 2], seed: u64) -> GraspOutcome {
        let lib = ObjectLibrary::bundled().unwrap_or_else(|e| panic!("{e}"));
        let scene = scene_with(target, xy);
        let o = grasp_in_scene(&scene, &lib, target, seed, &GraspConfig::default())
            .unwrap_or_else(|e| panic!("{e}"));
        eprintln!(
            "{target}: success {} {:?} lift {:.3} plan {:.1} ms sim {:.2} s exec wall {:.2} s \
             rank {:?} {:?} width {:?} track max {:.4} rms {:.4} {}",
            o.success,
            o.failure,
            o.lift_m,
            o.plan_ms,
            o.sim_s,
            o.exec_wall_s,
            o.candidate_rank,
            o.approach,
            o.width_m,
            o.tracking_error_max_rad,
            o.tracking_error_rms_rad,
            o.detail
        );
        o
    }

    #[test]
    fn grasps_a_can() {
        let o = grasp("tomato_soup_can", [0.58, 0.02], 1);
        assert!(o.success, "{o:?}");
        assert!(o.lift_m > 0.10);
    }

    #[test]
    fn grasps_a_box() {
        let o = grasp("cracker_box", [0.58, 0.02], 2);
        assert!(o.success, "{o:?}");
    }

    #[test]
    fn grasps_a_mug() {
        let o = grasp("mug", [0.58, 0.02], 3);
        assert!(o.success, "{o:?}");
    }

    #[test]
    fn grasps_a_banana() {
        let o = grasp("banana", [0.58, 0.02], 4);
        assert!(o.success, "{o:?}");
    }

    /// The power drill's scan slipped in the mixed-table scene at seed 0 while grasps were
    /// planned on its textured mesh (it never left the table: planned 35.4 mm across, taken
    /// far from its centre of mass); the spoon's fingers closed 10-12 mm short of the width
    /// planned on its mesh (its V-HACD piece, which the pads touch, fills the space under the
    /// raised handle). Planned on the outer surface of their collision pieces, both are
    /// grasped and lifted.
    #[test]
    fn scans_that_slipped_are_grasped_on_their_collision_surface() {
        let mut lib = ObjectLibrary::bundled().unwrap_or_else(|e| panic!("{e}"));
        lib.use_scans(&crate::common::ycb_assets())
            .unwrap_or_else(|e| panic!("{e}"));
        let scene =
            load_scene(&root().join("scenes/mixed_table.toml")).unwrap_or_else(|e| panic!("{e}"));
        for class in ["power_drill", "spoon"] {
            // The scan's pieces are marked as a decomposition, so its grasps are planned on
            // them (a proxy's are not).
            assert!(
                lib.get(class)
                    .is_ok_and(|c| c.scan.as_ref().is_some_and(|s| s.collision_decomposed)),
                "{class} is not its scan"
            );
            let proxy = ObjectLibrary::bundled()
                .and_then(|l| l.get(class).and_then(|c| c.instance(0)))
                .unwrap_or_else(|e| panic!("{e}"));
            assert!(!proxy.collision_decomposed, "{class}'s proxy");
            let o = grasp_in_scene(&scene, &lib, class, 0, &GraspConfig::default())
                .unwrap_or_else(|e| panic!("{e}"));
            assert!(o.success, "{class}: {o:?}");
            assert!(o.lift_m > 0.10, "{class}: lifted {:.3} m", o.lift_m);
        }
    }

    #[test]
    fn out_of_reach_fails_cleanly() {
        let o = grasp("tomato_soup_can", [1.05, 0.45], 5);
        assert!(!o.success);
        assert!(
            matches!(
                o.failure,
                Some(FailureReason::IkFailed | FailureReason::PlanFailed)
            ),
            "{o:?}"
        );
    }

    #[test]
    fn same_seed_same_outcome() {
        let a = grasp("tomato_soup_can", [0.55, -0.05], 9);
        let b = grasp("tomato_soup_can", [0.55, -0.05], 9);
        let strip = |mut o: GraspOutcome| {
            o.plan_ms = 0.0;
            o.wall_s = 0.0;
            o.exec_wall_s = 0.0;
            o
        };
        assert_eq!(strip(a), strip(b));
    }

    #[test]
    fn grasp_bench_on_a_seeded_subset() {
        use handme::grasp::grasp_bench;
        let lib = ObjectLibrary::bundled().unwrap_or_else(|e| panic!("{e}"));
        // Thin things lying flat (comb 4 mm, pencil 8 mm), a can, a mug, a banana, a box, and
        // one class marked ungraspable (excluded, with its reason).
        let classes: Vec<String> = [
            "comb",
            "pencil",
            "tomato_soup_can",
            "mug",
            "banana",
            "cracker_box",
            "plate",
        ]
        .map(String::from)
        .to_vec();
        let no_scans = ScanSource::ycb(&[]);
        let r = grasp_bench(&lib, 1, 0, &no_scans, &classes, &GraspConfig::default())
            .unwrap_or_else(|e| panic!("{e}"));
        eprintln!(
            "subset: {}/{} median plan {:.1} ms sim/real {:.1} failures {:?}",
            r.successes, r.trials, r.median_plan_ms, r.sim_to_real, r.failures
        );
        let ids: Vec<&str> = r.per_class.iter().map(|c| c.class_id.as_str()).collect();
        assert_eq!(
            ids,
            [
                "banana",
                "comb",
                "cracker_box",
                "mug",
                "pencil",
                "tomato_soup_can"
            ]
        );
        assert_eq!(r.trials, 6);
        assert_eq!(r.outcomes.len(), r.trials);
        assert_eq!(r.excluded.len(), 1);
        assert_eq!(r.excluded[0].0, "plate");
        assert!(!r.excluded[0].1.is_empty());
        for c in &r.per_class {
            assert_eq!(c.trials + c.setup_errors, 1, "{c:?}");
            let failed: usize = c.failures.values().sum();
            assert_eq!(c.successes + failed, c.trials, "{c:?}");
        }
        let failed: usize = r.failures.values().sum();
        assert_eq!(r.successes + failed, r.trials);
        assert!((r.success_rate - r.successes as f64 / r.trials as f64).abs() < 1e-12);
        assert!(r.median_plan_ms > 0.0 && r.sim_to_real > 0.0);
        for o in &r.outcomes {
            assert_eq!(o.success, o.failure.is_none(), "{o:?}");
            if o.success {
                assert!(o.lowest_above_table_m >= 0.10, "{o:?}");
                assert_eq!(o.finger_contacts, [true, true], "{o:?}");
            }
        }
        assert!(
            r.successes >= 5,
            "{}/{}: {:?}",
            r.successes,
            r.trials,
            r.failures
        );
        // A misspelt class is an error, not an empty report.
        let bad = grasp_bench(
            &lib,
            1,
            0,
            &no_scans,
            &["tomato_soup_cam".to_string()],
            &GraspConfig::default(),
        );
        assert!(bad.is_err(), "{:?}", bad.map(|r| r.trials));
    }

    /// A scan that is there but does not load is an error naming its folder and the file that
    /// failed, never a scan quietly left out of the report; a scan folder without its OBJ is
    /// an error naming that folder, not an unknown `ycb:<id>`.
    #[test]
    fn grasp_bench_fails_on_a_broken_scan() {
        use handme::grasp::grasp_bench;
        let lib = ObjectLibrary::bundled().unwrap_or_else(|e| panic!("{e}"));
        let assets =
            std::env::temp_dir().join(format!("handme-broken-scan-{}", std::process::id()));
        let scan = assets.join("ycb").join("025_mug");
        std::fs::create_dir_all(&scan).unwrap();
        std::fs::copy(
            root().join("tests/fixtures/mesh/bad_float.obj"),
            scan.join("textured.obj"),
        )
        .unwrap();
        let scans = ScanSource::ycb(std::slice::from_ref(&assets));
        let only_mug = ["ycb:025_mug".to_string()];
        let run = || grasp_bench(&lib, 1, 0, &scans, &only_mug, &GraspConfig::default());
        let broken = run().map(|r| r.trials);
        std::fs::remove_file(scan.join("textured.obj")).unwrap();
        let missing = run().map(|r| r.trials);
        let _ = std::fs::remove_dir_all(&assets);
        let Err(err) = broken else {
            panic!("a broken scan is an error, not a report");
        };
        let err = err.to_string();
        assert!(
            err.contains(&scan.display().to_string()) && err.contains("textured.obj"),
            "{err}"
        );
        let Err(err) = missing else {
            panic!("a scan folder without its OBJ is an error, not a report");
        };
        let err = err.to_string();
        assert!(
            err.contains(&scan.display().to_string()) && err.contains("no scan"),
            "{err}"
        );
    }
}
