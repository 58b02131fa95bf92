//! Physics world: drop, reach/hold, finger convention, friction grasps, placement,
//! determinism, faults. The robot is built here from the iiwa 14 kinematics table plus a
//! parallel gripper, so these tests depend on no other module.

use std::f64::consts::PI;

use handme::sim::{
    ArticulationSpec, BodyRef, ColliderSpec, JointKind, JointSpec, LinkSpec, ObjectSpec, ShapeSpec,
    SimError, TableSpec, Velocity, World, WorldConfig,
};
use nalgebra::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};

use crate::common::{self, steps};

const HOME: [f64; 7] = [0.0, 0.35, 0.0, -1.4, 0.0, 1.2, 0.0];
/// Pad centre below the flange along flange z (m): pads span 0.08..0.13.
const PAD_CENTRE_M: f64 = 0.105;

fn iso(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xyz[0], xyz[1], xyz[2]),
        UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
    )
}

fn cylinder_inertia(m: f64, r: f64, h: f64) -> Matrix3<f64> {
    let perp = m * (3.0 * r * r + h * h) / 12.0;
    Matrix3::from_diagonal(&Vector3::new(perp, perp, m * r * r / 2.0))
}

fn box_inertia(m: f64, h: Vector3<f64>) -> Matrix3<f64> {
    let (x, y, z) = (4.0 * h.x * h.x, 4.0 * h.y * h.y, 4.0 * h.z * h.z);
    Matrix3::from_diagonal(&(Vector3::new(m * (y + z), m * (x + z), m * (x + y)) / 12.0))
}

/// A link whose mass and collision cylinder span from its origin to `next` (the next joint).
fn cylinder_link(name: &str, mass: f64, next: Vector3<f64>, radius: f64, trim: f64) -> LinkSpec {
    let len = next.norm();
    let along = UnitQuaternion::rotation_between(&Vector3::z(), &next)
        .unwrap_or_else(UnitQuaternion::identity);
    let centre = Isometry3::from_parts(Translation3::from(next / 2.0), along);
    LinkSpec {
        name: name.into(),
        mass_kg: mass,
        link_from_com: centre,
        inertia_kg_m2: cylinder_inertia(mass, radius, len),
        colliders: vec![ColliderSpec {
            link_from_shape: centre,
            shape: ShapeSpec::Cylinder {
                radius_m: radius,
                half_height_m: (len / 2.0 - trim).max(0.01),
            },
            is_pad: false,
        }],
    }
}

fn revolute(
    name: &str,
    parent: usize,
    xyz: [f64; 3],
    rpy: [f64; 3],
    limit: f64,
    vel: f64,
    effort: f64,
) -> JointSpec {
    JointSpec {
        name: name.into(),
        parent_link: parent,
        child_link: parent + 1,
        kind: JointKind::Revolute,
        parent_from_joint: iso(xyz, rpy),
        axis: Vector3::z(),
        lower: -limit,
        upper: limit,
        velocity_limit: vel,
        effort_limit: effort,
    }
}

/// iiwa 14 (kinematics table of the brief) with a parallel gripper: palm box 0.08 m tall,
/// two prismatic fingers along ±y of the palm, each 0..0.0425 m, 100 N.
fn iiwa_spec() -> ArticulationSpec {
    let h = PI / 2.0;
    // (xyz, rpy, limit, velocity, effort) of joints 1..7, and the flange offset.
    let joints = [
        ([0.0, 0.0, 0.1575], [0.0, 0.0, 0.0], 2.96706, 1.48353, 320.0),
        ([0.0, 0.0, 0.2025], [h, 0.0, PI], 2.09440, 1.48353, 320.0),
        ([0.0, 0.2045, 0.0], [h, 0.0, PI], 2.96706, 1.74533, 176.0),
        ([0.0, 0.0, 0.2155], [h, 0.0, 0.0], 2.09440, 1.30900, 176.0),
        ([0.0, 0.1845, 0.0], [-h, PI, 0.0], 2.96706, 2.26893, 110.0),
        ([0.0, 0.0, 0.2155], [h, 0.0, 0.0], 2.09440, 2.35619, 40.0),
        ([0.0, 0.081, 0.0], [-h, PI, 0.0], 3.05433, 2.35619, 40.0),
    ];
    let masses = [5.0, 5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2];
    let radii = [0.07, 0.065, 0.065, 0.06, 0.06, 0.055, 0.05, 0.045];
    let mut links = Vec::new();
    for i in 0..8 {
        let next = if i < 7 {
            Vector3::from(joints[i].0)
        } else {
            Vector3::new(0.0, 0.0, 0.045)
        };
        let trim = if i == 7 { 0.0075 } else { 0.02 };
        links.push(cylinder_link(
            &format!("iiwa_link_{i}"),
            masses[i],
            next,
            radii[i],
            trim,
        ));
    }
    let mut js: Vec<JointSpec> = joints
        .iter()
        .enumerate()
        .map(|(i, j)| revolute(&format!("iiwa_joint_{}", i + 1), i, j.0, j.1, j.2, j.3, j.4))
        .collect();
    let fixed = |name: &str, parent: usize, child: usize, xyz: [f64; 3]| JointSpec {
        name: name.into(),
        parent_link: parent,
        child_link: child,
        kind: JointKind::Fixed,
        parent_from_joint: iso(xyz, [0.0; 3]),
        axis: Vector3::z(),
        lower: 0.0,
        upper: 0.0,
        velocity_limit: 1.0,
        effort_limit: 1.0,
    };
    // 8: flange, 9: palm, 10/11: fingers.
    links.push(LinkSpec {
        name: "iiwa_flange".into(),
        mass_kg: 0.0,
        link_from_com: Isometry3::identity(),
        inertia_kg_m2: Matrix3::zeros(),
        colliders: vec![],
    });
    js.push(fixed("iiwa_joint_ee", 7, 8, [0.0, 0.0, 0.045]));
    let palm_half = Vector3::new(0.03, 0.055, 0.04);
    let palm_centre = iso([0.0, 0.0, 0.04], [0.0; 3]);
    links.push(LinkSpec {
        name: "gripper_palm".into(),
        mass_kg: 0.5,
        link_from_com: palm_centre,
        inertia_kg_m2: box_inertia(0.5, palm_half),
        colliders: vec![ColliderSpec {
            link_from_shape: palm_centre,
            shape: ShapeSpec::Box {
                half_extents_m: palm_half,
            },
            is_pad: false,
        }],
    });
    js.push(fixed("gripper_mount", 8, 9, [0.0; 3]));
    let pad_half = Vector3::new(0.01, 0.005, 0.025);
    for (k, side) in [("left", 1.0), ("right", -1.0)] {
        let pad = iso([0.0, side * pad_half.y, 0.025], [0.0; 3]);
        links.push(LinkSpec {
            name: format!("gripper_finger_{k}"),
            mass_kg: 0.05,
            link_from_com: pad,
            inertia_kg_m2: box_inertia(0.05, pad_half),
            colliders: vec![ColliderSpec {
                link_from_shape: pad,
                shape: ShapeSpec::Box {
                    half_extents_m: pad_half,
                },
                is_pad: true,
            }],
        });
        js.push(JointSpec {
            name: format!("gripper_finger_{k}_joint"),
            parent_link: 9,
            child_link: links.len() - 1,
            kind: JointKind::Prismatic,
            parent_from_joint: iso([0.0, 0.0, 0.08], [0.0; 3]),
            axis: Vector3::new(0.0, side, 0.0),
            lower: 0.0,
            upper: 0.0425,
            velocity_limit: 0.1,
            effort_limit: 100.0,
        });
    }
    ArticulationSpec {
        name: "iiwa14_gripper".into(),
        links,
        joints: js,
    }
}

/// Forward kinematics of link `target` for arm joint positions `q` (fingers at 0).
fn fk(spec: &ArticulationSpec, q: &[f64], target: usize) -> Isometry3<f64> {
    let mut poses = vec![Isometry3::identity(); spec.links.len()];
    let mut arm = 0;
    for j in &spec.joints {
        let motion = match j.kind {
            JointKind::Fixed => Isometry3::identity(),
            JointKind::Revolute => {
                let a = q[arm];
                arm += 1;
                Isometry3::from_parts(
                    Translation3::identity(),
                    UnitQuaternion::from_scaled_axis(j.axis.normalize() * a),
                )
            }
            JointKind::Prismatic => Isometry3::identity(),
        };
        poses[j.child_link] = poses[j.parent_link] * j.parent_from_joint * motion;
    }
    poses[target]
}

/// Damped least squares IK of the flange (link 8) from `q0`.
fn ik(spec: &ArticulationSpec, target: &Isometry3<f64>, q0: &[f64]) -> Vec<f64> {
    common::dls_ik(|q| fk(spec, q, 8), target, q0, 1e-5)
}

fn table() -> TableSpec {
    TableSpec {
        center_xy_m: [0.65, 0.0],
        size_xy_m: [0.7, 1.0],
        top_height_m: 0.3,
        thickness_m: 0.05,
        friction: 0.6,
    }
}

fn cylinder_object(name: &str, r: f64, h: f64, mass: f64, friction: f64) -> ObjectSpec {
    let mut pts = Vec::new();
    for k in 0..32 {
        let a = 2.0 * PI * k as f64 / 32.0;
        for z in [-h / 2.0, h / 2.0] {
            pts.push([(r * a.cos()) as f32, (r * a.sin()) as f32, z as f32]);
        }
    }
    ObjectSpec {
        name: name.into(),
        class_id: "can".into(),
        pieces: vec![pts],
        mass_kg: mass,
        com_m: Vector3::zeros(),
        inertia_kg_m2: cylinder_inertia(mass, r, h),
        friction,
        restitution: 0.0,
    }
}

fn box_object(name: &str, half: Vector3<f64>, mass: f64, friction: f64) -> ObjectSpec {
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
    ObjectSpec {
        name: name.into(),
        class_id: "box".into(),
        pieces: vec![pts],
        mass_kg: mass,
        com_m: Vector3::zeros(),
        inertia_kg_m2: box_inertia(mass, half),
        friction,
        restitution: 0.0,
    }
}

fn world_at(q: &[f64]) -> World {
    World::new(
        WorldConfig::default(),
        &table(),
        &iiwa_spec(),
        Isometry3::identity(),
        q,
    )
    .expect("world builds")
}

fn lowest_z(world: &World, i: usize) -> f64 {
    let pose = world.object_pose(i).unwrap();
    world.object_spec(i).unwrap().pieces[0]
        .iter()
        .map(|p| (pose * nalgebra::Point3::new(p[0] as f64, p[1] as f64, p[2] as f64)).z)
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn box_dropped_on_table_rests_on_its_top() {
    // Awake, so that the contact impulses are fresh (a sleeping pair keeps its last ones),
    // and 4 substeps: at 2, rapier's summed impulses read 1.25-1.5x the weight of a box at
    // rest (see the sim report).
    let cfg = WorldConfig {
        object_sleeping: false,
        substeps: 4,
        ..Default::default()
    };
    let mut w = World::new(cfg, &table(), &iiwa_spec(), Isometry3::identity(), &HOME).unwrap();
    let spec = box_object("box", Vector3::new(0.04, 0.03, 0.05), 0.4, 0.6);
    let top = table().top_height_m;
    let i = w
        .add_object(&spec, iso([0.75, 0.2, top + 0.05 + 0.02], [0.0, 0.0, 0.3]))
        .unwrap();
    let n = steps(&w, 1.0);
    w.step_n(n).unwrap();
    let gap = lowest_z(&w, i) - top;
    assert!(gap.abs() < 0.002, "box bottom {gap} m from the table top");
    let v = w.object_velocity(i).unwrap();
    assert!(v.linear_m_s.norm() < 0.005, "box still moving: {v:?}");
    // The table carries the box's weight (within 10 %, averaged over 0.25 s).
    let n = steps(&w, 0.25);
    let mut f = 0.0;
    for _ in 0..n {
        w.step().unwrap();
        f += w
            .contacts()
            .iter()
            .filter(|c| (c.a, c.b) == (BodyRef::Table, BodyRef::Object(i)))
            .map(|c| c.normal_force_n)
            .sum::<f64>()
            / n as f64;
    }
    assert!(
        (f - 0.4 * 9.81).abs() < 0.4,
        "table contact force {f} N for a 3.92 N box"
    );
}

#[test]
fn arm_reaches_and_holds_a_configuration() {
    let mut w = world_at(&HOME);
    // An extended pose: large gravity torques on joints 2 and 4.
    let target = [0.4, 1.0, -0.3, -0.6, 0.5, 0.9, -0.8];
    w.set_joint_targets(&target, None).unwrap();
    let n = steps(&w, 2.0);
    w.step_n(n).unwrap();
    let q = w.joint_positions();
    for (i, (a, b)) in q.iter().zip(&target).enumerate() {
        assert!(
            (a - b).abs() < 1e-3,
            "joint {} at {a}, commanded {b} after 2 s",
            i + 1
        );
    }
    // Steady state against gravity.
    let n = steps(&w, 0.5);
    let mut worst: f64 = 0.0;
    for _ in 0..n {
        w.step().unwrap();
        for (a, b) in w.joint_positions().iter().zip(&target) {
            worst = worst.max((a - b).abs());
        }
    }
    assert!(worst < 1e-3, "holding error up to {worst} rad");
    // The flange is where forward kinematics puts it.
    let fk_flange = fk(&iiwa_spec(), &w.joint_positions(), 8);
    let d = (fk_flange.translation.vector - w.flange_pose().translation.vector).norm();
    assert!(d < 1e-4, "flange {d} m from FK");
}

#[test]
fn fingers_move_symmetrically() {
    let mut w = world_at(&HOME);
    w.open(0.06).unwrap();
    let n = steps(&w, 0.6);
    w.step_n(n).unwrap();
    let f = w.finger_positions();
    assert!(
        (f[0] - 0.03).abs() < 5e-4 && (f[1] - 0.03).abs() < 5e-4,
        "fingers at {f:?} for width 0.06"
    );
    // Pads are mirror images about the palm centre line, along flange ±y.
    let flange = w.flange_pose();
    let local: Vec<Vector3<f64>> = w
        .finger_poses()
        .iter()
        .map(|p| (flange.inverse() * p).translation.vector)
        .collect();
    assert!(
        (local[0].y - 0.03).abs() < 5e-4 && (local[1].y + 0.03).abs() < 5e-4,
        "finger frames at {local:?}"
    );
    assert!((local[0].z - 0.08).abs() < 1e-3 && (local[1].z - 0.08).abs() < 1e-3);
    w.close(20.0).unwrap();
    w.step_n(n).unwrap();
    let width = w.gripper_width().unwrap();
    assert!(width < 0.002, "closed on nothing, width {width}");
    let f = w.finger_positions();
    assert!((f[0] - f[1]).abs() < 1e-3, "asymmetric close: {f:?}");
}

/// Grasp `spec` (standing on the table at x = 0.55) and raise the flange 0.15 m: returns
/// (object lift, slip relative to the flange during a 1 s hold, fingers touching it).
fn grasp_and_lift(spec: &ObjectSpec, height: f64) -> (f64, f64, bool) {
    let robot = iiwa_spec();
    let top = table().top_height_m;
    let (x, y) = (0.55, 0.0);
    // Flange pointing down, fingers opening along world y; palm bottom 1 cm above the object.
    let down = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), PI);
    let flange_z = top + height + 0.09;
    let grasp = Isometry3::from_parts(Translation3::new(x, y, flange_z), down);
    let q_grasp = ik(&robot, &grasp, &HOME);
    let lifted = Isometry3::from_parts(Translation3::new(x, y, flange_z + 0.15), down);
    let q_lift = ik(&robot, &lifted, &q_grasp);
    let pads_z = flange_z - PAD_CENTRE_M;
    assert!(pads_z < top + height, "pads {pads_z} above the object top");

    let mut w = World::new(
        WorldConfig::default(),
        &table(),
        &robot,
        Isometry3::identity(),
        &q_grasp,
    )
    .unwrap();
    let i = w
        .add_object(spec, iso([x, y, top + height / 2.0 + 0.001], [0.0; 3]))
        .unwrap();
    let z0 = w.object_pose(i).unwrap().translation.z;
    let settle = steps(&w, 0.2);
    w.step_n(settle).unwrap();
    w.close(20.0).unwrap();
    let squeeze = steps(&w, 0.4);
    w.step_n(squeeze).unwrap();
    // Raise along a smooth joint path over 1 s.
    common::move_smoothly(&mut w, &q_grasp, &q_lift, 1.0);
    let rel = |w: &World| {
        (w.flange_pose().inverse() * w.object_pose(i).unwrap())
            .translation
            .vector
    };
    let before = rel(&w);
    let hold = steps(&w, 1.0);
    w.step_n(hold).unwrap();
    let slip = (rel(&w) - before).norm();
    let lift = w.object_pose(i).unwrap().translation.z - z0;
    let c = w.contacts();
    let touching = [0, 1].iter().all(|f| {
        c.iter().any(|c| {
            c.a == BodyRef::Finger(*f) && c.b == BodyRef::Object(i) && c.normal_force_n > 1.0
        })
    });
    eprintln!(
        "{}: friction {}: lift {lift:.4} m, slip {slip:.5} m, width {:?}",
        spec.name,
        spec.friction,
        w.gripper_width()
    );
    (lift, slip, touching)
}

#[test]
fn friction_grasp_lifts_a_can() {
    let can = cylinder_object("soup_can", 0.034, 0.102, 0.35, 1.0);
    let (lift, slip, touching) = grasp_and_lift(&can, 0.102);
    assert!(lift >= 0.14, "can lifted {lift} m");
    assert!(slip < 0.01, "can slipped {slip} m during the hold");
    assert!(touching, "both fingers should touch the can");
}

#[test]
fn friction_grasp_lifts_a_box() {
    let bx = box_object("box", Vector3::new(0.03, 0.03, 0.06), 0.3, 0.8);
    let (lift, slip, touching) = grasp_and_lift(&bx, 0.12);
    assert!(lift >= 0.14, "box lifted {lift} m");
    assert!(slip < 0.01, "box slipped {slip} m during the hold");
    assert!(touching, "both fingers should touch the box");
}

#[test]
fn slippery_objects_slip_out_of_the_grasp() {
    let can = cylinder_object("soup_can", 0.034, 0.102, 0.35, 0.05);
    let (lift, _, _) = grasp_and_lift(&can, 0.102);
    assert!(lift < 0.05, "a 0.05-friction can was lifted {lift} m");
    let bx = box_object("box", Vector3::new(0.03, 0.03, 0.06), 0.3, 0.05);
    let (lift, _, _) = grasp_and_lift(&bx, 0.12);
    assert!(lift < 0.05, "a 0.05-friction box was lifted {lift} m");
}

fn five_objects() -> Vec<ObjectSpec> {
    vec![
        cylinder_object("can_a", 0.034, 0.102, 0.35, 0.8),
        box_object("box_a", Vector3::new(0.03, 0.04, 0.05), 0.3, 0.6),
        cylinder_object("can_b", 0.04, 0.08, 0.3, 0.8),
        box_object("box_b", Vector3::new(0.05, 0.025, 0.03), 0.2, 0.6),
        cylinder_object("mug", 0.045, 0.09, 0.3, 0.7),
    ]
}

fn placed_world(seed: u64) -> (World, Vec<usize>) {
    let mut w = world_at(&HOME);
    let ids = w
        .place_sampled(&five_objects(), [0.45, -0.35], [0.85, 0.35], 0.13, seed, 5)
        .unwrap();
    (w, ids)
}

#[test]
fn sampled_placement_settles_every_object_on_the_table() {
    let (w, ids) = placed_world(7);
    assert_eq!(ids, vec![0, 1, 2, 3, 4]);
    let top = table().top_height_m;
    for &i in &ids {
        let gap = lowest_z(&w, i) - top;
        assert!(
            gap.abs() < 0.002,
            "object {i} bottom {gap} m from the table top"
        );
        let v = w.object_velocity(i).unwrap();
        assert!(
            v.linear_m_s.norm() < 0.005 && v.angular_rad_s.norm() < 0.05,
            "object {i} moving: {v:?}"
        );
        for &j in &ids {
            if i < j {
                let a = w.object_pose(i).unwrap().translation.vector;
                let b = w.object_pose(j).unwrap().translation.vector;
                assert!(
                    (a.xy() - b.xy()).norm() >= 0.13 - 1e-3,
                    "objects {i} and {j} too close"
                );
            }
        }
    }
}

#[test]
fn placement_fails_with_the_names_when_nothing_fits() {
    let mut w = world_at(&HOME);
    // Two objects with 0.5 m spacing in a 0.1 m square cannot both be placed.
    let specs = five_objects();
    let err = w
        .place_sampled(&specs[..2], [0.6, 0.0], [0.7, 0.1], 0.5, 1, 2)
        .unwrap_err();
    match err {
        SimError::PlacementFailed { objects, tries, .. } => {
            assert_eq!(tries, 2);
            assert_eq!(objects.len(), 1, "{objects:?}");
        }
        e => panic!("unexpected error {e}"),
    }
    // Nothing half-placed is left, and the world still steps.
    assert_eq!(w.num_objects(), 0);
    w.step_n(10).unwrap();
}

#[test]
fn same_inputs_give_bitwise_identical_states() {
    let run = || {
        let (mut w, ids) = placed_world(11);
        w.set_joint_targets(&[0.2, 0.5, 0.1, -1.2, 0.1, 1.0, 0.3], None)
            .unwrap();
        w.close(30.0).unwrap();
        w.step_n(120).unwrap();
        let mut bits: Vec<u32> = Vec::new();
        for i in ids {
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
    };
    let a = run();
    let b = run();
    assert_eq!(a.len(), 5 * 7 + 9);
    assert_eq!(a, b, "two identical runs differ");
}

#[test]
fn faults_give_errors_not_crashes() {
    let mut w = world_at(&HOME);
    let mut q = HOME;
    q[2] = f64::NAN;
    assert!(matches!(
        w.set_joint_targets(&q, None),
        Err(SimError::InvalidCommand { .. })
    ));
    assert!(matches!(
        w.set_joint_targets(&HOME[..3], None),
        Err(SimError::InvalidCommand { .. })
    ));
    let top = table().top_height_m;
    // Spawned halfway into the table: refused, nothing added.
    let spec = box_object("sunk", Vector3::new(0.03, 0.03, 0.05), 0.3, 0.6);
    match w.add_object(&spec, iso([0.7, 0.0, top], [0.0; 3])) {
        Err(SimError::Interpenetration {
            object,
            other,
            depth_m,
            ..
        }) => {
            assert_eq!((object.as_str(), other.as_str()), ("sunk", "table"));
            assert!(depth_m > 0.04, "depth {depth_m}");
        }
        r => panic!("expected an interpenetration error, got {r:?}"),
    }
    assert_eq!(w.num_objects(), 0);
    let i = w
        .add_object(&spec, iso([0.7, 0.0, top + 0.051], [0.0; 3]))
        .unwrap();
    let nan = Velocity {
        linear_m_s: Vector3::new(f64::NAN, 0.0, 0.0),
        angular_rad_s: Vector3::zeros(),
    };
    assert!(matches!(
        w.set_object_velocity(i, nan),
        Err(SimError::InvalidCommand { .. })
    ));
    w.step_n(10).unwrap();
    // A runaway velocity is caught by the step, and the world stays failed.
    let fast = Velocity {
        linear_m_s: Vector3::new(0.0, 0.0, 1e4),
        angular_rad_s: Vector3::zeros(),
    };
    w.set_object_velocity(i, fast).unwrap();
    match w.step() {
        Err(SimError::Unstable { body, step, .. }) => {
            assert_eq!(body, "sunk");
            assert_eq!(step, 11);
        }
        r => panic!("expected Unstable, got {r:?}"),
    }
    assert!(matches!(w.step(), Err(SimError::Unstable { .. })));
    assert!(
        w.object_pose(i)
            .unwrap()
            .translation
            .vector
            .iter()
            .all(|v| v.is_finite())
    );
    // Bad specs are refused by name.
    let mut bad = spec.clone();
    bad.mass_kg = f64::NAN;
    let mut w = world_at(&HOME);
    assert!(matches!(
        w.add_object(&bad, Isometry3::identity()),
        Err(SimError::InvalidObject { .. })
    ));
}

/// Steps per second of the reference scene (arm + gripper + table + 5 objects at rest, arm
/// holding home) for a few solver settings. Run with
/// `cargo test --test integration sim::physics_speed -- --ignored --nocapture`.
#[test]
#[ignore = "timing, not a check"]
fn physics_speed() {
    let configs = [
        ("default (2 substeps)", WorldConfig::default()),
        (
            "1 substep",
            WorldConfig {
                substeps: 1,
                ..Default::default()
            },
        ),
        (
            "4 substeps",
            WorldConfig {
                substeps: 4,
                ..Default::default()
            },
        ),
        (
            "no self-collision",
            WorldConfig {
                self_collision: false,
                ..Default::default()
            },
        ),
        (
            "skip hops 1",
            WorldConfig {
                self_collision_skip_hops: 1,
                ..Default::default()
            },
        ),
        (
            "sleeping off",
            WorldConfig {
                object_sleeping: false,
                ..Default::default()
            },
        ),
    ];
    let mut worlds: Vec<World> = configs
        .iter()
        .map(|(_, cfg)| {
            let mut w = World::new(
                cfg.clone(),
                &table(),
                &iiwa_spec(),
                Isometry3::identity(),
                &HOME,
            )
            .unwrap();
            w.place_sampled(&five_objects(), [0.45, -0.35], [0.85, 0.35], 0.13, 3, 5)
                .unwrap();
            w.step_n(240).unwrap();
            w
        })
        .collect();
    // Interleaved rounds, best of each: the machine is shared, so the best is the least disturbed.
    let n = 2000;
    let mut best = vec![0.0f64; configs.len()];
    for _ in 0..5 {
        for (k, w) in worlds.iter_mut().enumerate() {
            let t = std::time::Instant::now();
            w.step_n(n).unwrap();
            best[k] = best[k].max(n as f64 / t.elapsed().as_secs_f64());
        }
    }
    for ((name, _), b) in configs.iter().zip(best) {
        println!("{name}: physics_steps_per_s {b:.0} (best of 5 x {n} steps)");
    }
}
