//! Robot files, the URDF loader and forward kinematics.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use handme::assets::{
    Chain, Geometry, JointKind, PackagePath, RobotModel, UrdfError, load_robot, parse_robot,
};
use nalgebra::{Isometry3, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::common::{iiwa_dir, root};

const POS_TOL_M: f64 = 1e-6;
const ROT_TOL_RAD: f64 = 1e-6;

fn fixture(name: &str) -> PathBuf {
    root().join("tests/fixtures/robot").join(name)
}

fn ours(name: &str) -> RobotModel {
    let path = root().join("robots").join(name);
    load_robot(&path, &PackagePath::new()).unwrap_or_else(|e| panic!("{e}"))
}

fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let dr = (a.rotation.inverse() * b.rotation).angle();
    (dp, dr)
}

/// Seeded random positions for every limited movable, non-mimic joint of `model`.
fn random_config(model: &RobotModel, rng: &mut ChaCha8Rng) -> BTreeMap<String, f64> {
    model
        .movable_joints()
        .into_iter()
        .filter(|j| j.mimic.is_none())
        .map(|j| {
            let l = j.limit.expect("our joints all have limits");
            (j.name.clone(), rng.random_range(l.lower..=l.upper))
        })
        .collect()
}

#[test]
fn fk_matches_reference_iiwa14() {
    let theirs = load_robot(&iiwa_dir().join("iiwa14_drake.urdf"), &PackagePath::new())
        .unwrap_or_else(|e| panic!("{e}"));
    let mine = ours("iiwa14/iiwa14.urdf");
    let mut rng = ChaCha8Rng::seed_from_u64(20261213);
    let mut pairs: Vec<(String, String)> = (1..=7)
        .map(|i| (format!("iiwa_link_{i}"), format!("iiwa_link_{i}")))
        .collect();
    pairs.push(("iiwa_flange".into(), "iiwa_link_ee_kuka".into()));
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..200 {
        let q = random_config(&mine, &mut rng);
        assert_eq!(q.len(), 7);
        let a = mine.link_poses(&q).unwrap();
        let b = theirs.link_poses(&q).unwrap();
        for (m, t) in &pairs {
            let (dp, dr) = pose_error(&a[m], &b[t]);
            worst = (worst.0.max(dp), worst.1.max(dr));
            assert!(
                dp < POS_TOL_M && dr < ROT_TOL_RAD,
                "{m} vs {t}: {dp} m, {dr} rad at {q:?}"
            );
        }
    }
    eprintln!("worst FK difference: {} m, {} rad", worst.0, worst.1);
}

#[test]
fn flange_is_1_306_m_above_base_at_zero() {
    let mine = ours("iiwa14/iiwa14.urdf");
    let poses = mine.link_poses(&BTreeMap::new()).unwrap();
    let flange = poses["iiwa_flange"];
    assert!((flange.translation.z - 1.306).abs() < 1e-6, "{flange}");
    assert!(flange.translation.x.abs() < 1e-9 && flange.translation.y.abs() < 1e-9);
    // At zero the flange z points straight up.
    assert!((flange.rotation * Vector3::z() - Vector3::z()).norm() < 1e-9);
    let chain = Chain::new(&mine, "base", "iiwa_flange").unwrap();
    let tip = chain.base_from_tip(&[0.0; 7]).unwrap();
    assert!((tip.translation.z - 1.306).abs() < 1e-6);
}

#[test]
fn drake_iiwa14_loads_with_drake_tags_and_all_meshes_exist() {
    let path = iiwa_dir().join("iiwa14_drake.urdf");
    let model = load_robot(&path, &PackagePath::new()).unwrap_or_else(|e| panic!("{e}"));
    let text = std::fs::read_to_string(&path).unwrap();
    let meshes: Vec<&PathBuf> = model
        .links
        .iter()
        .flat_map(|l| l.visuals.iter().chain(&l.collisions))
        .filter_map(|s| match &s.geometry {
            Geometry::Mesh { path, .. } => Some(path),
            _ => None,
        })
        .collect();
    assert_eq!(meshes.len(), text.matches("<mesh ").count());
    // Drake's 15 visual meshes of links 0-7 (its collision meshes are not shipped).
    assert_eq!(meshes.len(), 15);
    assert!(model.links.iter().all(|l| l.collisions.is_empty()));
    for m in meshes {
        assert!(m.is_file(), "{}", m.display());
    }
    // <limit drake:acceleration=...> still yields the limits; <frame> is ignored.
    let j1 = model.joint("iiwa_joint_1").unwrap();
    let l = j1.limit.unwrap();
    assert_eq!((l.lower, l.upper), (-2.96705972839, 2.96705972839));
    assert_eq!(l.effort, 320.0);
    assert!((l.velocity - 1.4835298641951802).abs() < 1e-12);
    assert_eq!(model.root_link().unwrap().name, "base");
    assert_eq!(model.movable_joints().len(), 7);
    // Named materials are resolved: link_2's first visual is "Orange".
    let c = model.link("iiwa_link_2").unwrap().visuals[0]
        .color_rgba
        .unwrap();
    assert!((c[0] - 1.0).abs() < 1e-6 && (c[1] - 0.4235).abs() < 1e-3);
}

#[test]
fn package_uris_resolve_through_search_dirs() {
    let pkgs = fixture("pkgs");
    let empty = fixture("no_such_dir");
    let packages = PackagePath::new().with_dir(empty).with_dir(pkgs.clone());
    let model =
        load_robot(&fixture("package_mesh.urdf"), &packages).unwrap_or_else(|e| panic!("{e}"));
    let body = model.link("body").unwrap();
    let Geometry::Mesh { path, scale } = &body.visuals[0].geometry else {
        panic!("expected a mesh")
    };
    assert_eq!(path, &pkgs.join("fixture_pkg/meshes/tetra.obj"));
    assert_eq!(*scale, Vector3::new(2.0, 2.0, 2.0));
    assert_eq!(body.visuals[0].color_rgba, Some([0.0, 0.5, 0.5, 1.0]));
    let Geometry::Mesh { path, scale } = &body.collisions[0].geometry else {
        panic!("expected a mesh")
    };
    assert!(path.is_file());
    assert_eq!(*scale, Vector3::new(1.0, 1.0, 1.0));

    // Without the directory the package is unknown, and the message says which.
    let err = load_robot(&fixture("package_mesh.urdf"), &PackagePath::new()).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("package_mesh.urdf") && msg.contains("fixture_pkg"),
        "{msg}"
    );
    assert!(msg.contains("body"), "{msg}");
}

#[test]
fn package_path_parsing_and_resolution() {
    let p = PackagePath::parse("/a/one::/b/two:");
    assert_eq!(
        p.dirs(),
        &[PathBuf::from("/a/one"), PathBuf::from("/b/two")]
    );
    assert!(PackagePath::parse("").dirs().is_empty());
    let base = Path::new("/urdf/dir");
    assert_eq!(
        p.candidates("package://pkg/m/x.obj", base),
        vec![
            PathBuf::from("/a/one/pkg/m/x.obj"),
            PathBuf::from("/b/two/pkg/m/x.obj")
        ]
    );
    assert_eq!(
        p.candidates("meshes/x.obj", base),
        vec![PathBuf::from("/urdf/dir/meshes/x.obj")]
    );
    assert_eq!(
        p.candidates("file:///abs/x.obj", base),
        vec![PathBuf::from("/abs/x.obj")]
    );
    // First directory holding the file wins.
    let pkgs = fixture("pkgs");
    let found = PackagePath::new()
        .with_dir(pkgs.clone())
        .with_dir(pkgs.join("fixture_pkg"))
        .resolve("package://fixture_pkg/meshes/tetra.obj", base)
        .unwrap();
    assert_eq!(found, pkgs.join("fixture_pkg/meshes/tetra.obj"));
    let missing = PackagePath::new()
        .with_dir(pkgs.clone())
        .resolve("package://fixture_pkg/meshes/none.obj", base)
        .unwrap_err();
    assert!(matches!(missing, UrdfError::FileNotFound { ref tried, .. } if tried.len() == 1));
}

#[test]
fn malformed_urdf_names_the_file_and_line() {
    let path = fixture("malformed.urdf");
    let err = load_robot(&path, &PackagePath::new()).unwrap_err();
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(msg.contains("malformed.urdf"), "{msg}");
    assert!(
        matches!(err, UrdfError::Xml { line: Some(9), .. }),
        "{err:?}"
    );
    assert!(msg.contains("line 5"), "{msg}");
}

#[test]
fn missing_mesh_names_file_link_and_mesh() {
    let path = fixture("missing_mesh.urdf");
    let err = load_robot(&path, &PackagePath::new()).unwrap_err();
    let msg = err.to_string();
    eprintln!("{msg}");
    assert!(msg.contains("missing_mesh.urdf"), "{msg}");
    assert!(msg.contains("`hand`"), "{msg}");
    assert!(msg.contains("meshes/no_such_hand.obj"), "{msg}");
    match err {
        UrdfError::MissingMesh {
            line, link, tried, ..
        } => {
            assert_eq!(link, "hand");
            assert_eq!(line, Some(9));
            assert_eq!(tried, vec![fixture("meshes/no_such_hand.obj")]);
        }
        other => panic!("expected MissingMesh, got {other:?}"),
    }
}

fn parse(text: &str) -> Result<RobotModel, UrdfError> {
    parse_robot(
        text,
        Path::new("inline.urdf"),
        Path::new("."),
        &PackagePath::new(),
    )
}

fn two_links(joint: &str) -> String {
    format!(
        r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
        <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
        {joint}</robot>"#
    )
}

#[test]
fn trees_are_checked() {
    let ok = parse(&two_links(
        r#"<joint name="bc" type="revolute"><parent link="b"/><child link="c"/>
           <axis xyz="0 0 2"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>"#,
    ))
    .unwrap();
    assert_eq!(ok.joint("bc").unwrap().axis.into_inner(), Vector3::z());

    let unknown = parse(&two_links(
        r#"<joint name="bc" type="fixed"><parent link="b"/><child link="zz"/></joint>"#,
    ))
    .unwrap_err();
    assert!(matches!(unknown, UrdfError::NotATree { .. }), "{unknown:?}");
    assert!(unknown.to_string().contains("zz"));

    let roots = parse(&two_links("")).unwrap_err();
    assert!(roots.to_string().contains("several root links"), "{roots}");

    let cycle = parse(
        r#"<robot name="r"><link name="a"/><link name="b"/><link name="c"/>
        <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="bc" type="fixed"><parent link="b"/><child link="c"/></joint>
        <joint name="ca" type="fixed"><parent link="c"/><child link="a"/></joint></robot>"#,
    )
    .unwrap_err();
    assert!(cycle.to_string().contains("cycle"), "{cycle}");

    let two_parents = parse(&two_links(
        r#"<joint name="cb" type="fixed"><parent link="c"/><child link="b"/></joint>"#,
    ))
    .unwrap_err();
    assert!(
        two_parents.to_string().contains("two parents"),
        "{two_parents}"
    );
}

#[test]
fn numbers_and_limits_are_checked() {
    let limit = parse(&two_links(
        r#"<joint name="bc" type="revolute"><parent link="b"/><child link="c"/>
           <limit lower="1" upper="-1" velocity="1" effort="1"/></joint>"#,
    ))
    .unwrap_err();
    assert!(matches!(limit, UrdfError::BadLimit { .. }), "{limit:?}");
    let msg = limit.to_string();
    assert!(
        msg.contains("inline.urdf:3") && msg.contains("`bc`"),
        "{msg}"
    );

    let nan = parse(&two_links(
        r#"<joint name="bc" type="fixed"><parent link="b"/><child link="c"/>
           <origin xyz="0 nan 0"/></joint>"#,
    ))
    .unwrap_err();
    assert!(matches!(nan, UrdfError::BadNumber { .. }), "{nan:?}");
    assert!(nan.to_string().contains("xyz[1]"), "{nan}");

    let inf_mass = parse(
        r#"<robot name="r"><link name="a"><inertial><mass value="inf"/>
           <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link></robot>"#,
    )
    .unwrap_err();
    assert!(inf_mass.to_string().contains("mass"), "{inf_mass}");

    let mimic = parse(&two_links(
        r#"<joint name="bc" type="prismatic"><parent link="b"/><child link="c"/>
           <limit lower="0" upper="1" velocity="1" effort="1"/><mimic joint="nope"/></joint>"#,
    ))
    .unwrap_err();
    assert!(matches!(mimic, UrdfError::BadMimic { .. }), "{mimic:?}");
}

#[test]
fn combined_robot_chain_and_gripper() {
    let model = ours("iiwa14_gripper.urdf");
    assert_eq!(model.root_link().unwrap().name, "base");
    let chain = Chain::new(&model, "base", "gripper_tcp").unwrap();
    assert_eq!(chain.dof(), 7);
    let names: Vec<String> = (1..=7).map(|i| format!("iiwa_joint_{i}")).collect();
    assert_eq!(chain.joint_names(), names.as_slice());
    for (lo, hi) in chain.limits() {
        assert!(lo < 0.0 && hi > 0.0 && lo == -hi);
    }
    assert!(matches!(
        chain.base_from_tip(&[0.0; 6]),
        Err(UrdfError::DofMismatch {
            expected: 7,
            got: 6,
            ..
        })
    ));

    let mut stroke_m = 0.0;
    for name in ["gripper_finger_left_joint", "gripper_finger_right_joint"] {
        let j = model.joint(name).unwrap();
        assert_eq!(j.kind, JointKind::Prismatic, "{name}");
        let l = j.limit.unwrap();
        assert_eq!(l.lower, 0.0);
        assert!(l.upper >= 0.0425);
        assert_eq!(l.effort, 100.0);
        assert!(l.velocity > 0.05 && l.velocity < 0.2);
        stroke_m += l.upper - l.lower;
    }
    assert!(stroke_m >= 0.085, "{stroke_m}");
    let right = model.joint("gripper_finger_right_joint").unwrap();
    assert_eq!(
        right.mimic.as_ref().map(|m| m.joint.as_str()),
        Some("gripper_finger_left_joint")
    );

    // The TCP sits midway between the pad centres at every opening; pads close on the centre
    // line at 0 and the fingers move apart along the palm y axis.
    for w in [0.0, 0.01, 0.0425] {
        let q = BTreeMap::from([("gripper_finger_left_joint".to_string(), w)]);
        let poses = model.link_poses(&q).unwrap();
        let pad_centre = |finger: &str| {
            let link = model.link(finger).unwrap();
            let pad = link
                .collisions
                .iter()
                .find(|s| s.name.as_deref() == Some("pad"))
                .unwrap_or_else(|| panic!("{finger} has no pad"));
            poses[finger] * pad.link_from_shape
        };
        let (l, r) = (
            pad_centre("gripper_finger_left"),
            pad_centre("gripper_finger_right"),
        );
        let tcp = poses["gripper_tcp"];
        let mid = (l.translation.vector + r.translation.vector) / 2.0;
        assert!((mid - tcp.translation.vector).norm() < 1e-9, "opening {w}");
        let palm = poses["gripper_base"];
        let gap_in_palm =
            palm.inverse_transform_vector(&(l.translation.vector - r.translation.vector));
        assert!(gap_in_palm.x.abs() < 1e-9 && gap_in_palm.z.abs() < 1e-9);
        assert!(gap_in_palm.y > 0.0 && (gap_in_palm.y - (2.0 * w + 0.004)).abs() < 1e-9);
    }

    // The TCP is on the flange z axis, its z along the flange z, in front of the flange.
    let poses = model.link_poses(&BTreeMap::new()).unwrap();
    let flange_from_tcp = poses["iiwa_flange"].inverse() * poses["gripper_tcp"];
    assert!(flange_from_tcp.rotation.angle() < 1e-12);
    let t = flange_from_tcp.translation.vector;
    assert!(
        t.x.abs() < 1e-12 && t.y.abs() < 1e-12 && t.z > 0.08 && t.z < 0.2,
        "{t}"
    );
    let tip = chain.base_from_tip(&[0.0; 7]).unwrap();
    assert!(pose_error(&tip, &poses["gripper_tcp"]).0 < 1e-12);
}

/// Massless links are exactly the pure frames (no geometry); every other link has a positive
/// mass and a positive definite inertia that satisfies the triangle inequalities.
fn check_mass_properties(model: &RobotModel, frames: &[&str]) {
    for link in &model.links {
        let frame = link.visuals.is_empty() && link.collisions.is_empty();
        assert_eq!(frame, frames.contains(&link.name.as_str()), "{}", link.name);
        if frame {
            continue;
        }
        let i = &link.inertial;
        assert!(i.mass_kg > 0.0, "{}", link.name);
        assert!((i.inertia_kg_m2 - i.inertia_kg_m2.transpose()).norm() < 1e-15);
        let eig = i.inertia_kg_m2.symmetric_eigenvalues();
        assert!(eig.iter().all(|&e| e > 0.0), "{}: {eig}", link.name);
        let (a, b, c) = (eig[0], eig[1], eig[2]);
        assert!(
            a + b >= c && b + c >= a && a + c >= b,
            "{}: {eig}",
            link.name
        );
    }
}

#[test]
fn robot_files_have_physical_mass_properties() {
    let arm = ours("iiwa14/iiwa14.urdf");
    check_mass_properties(&arm, &["base"]);
    let expected = [5.0, 5.76, 6.35, 3.5, 3.5, 3.5, 1.8, 1.2];
    for (i, m) in expected.iter().enumerate() {
        assert_eq!(
            arm.link(&format!("iiwa_link_{i}"))
                .unwrap()
                .inertial
                .mass_kg,
            *m
        );
    }
    let gripper = ours("gripper/parallel_gripper.urdf");
    check_mass_properties(&gripper, &["gripper_tcp"]);
    let total = gripper.total_mass_kg();
    assert!((0.8..=1.2).contains(&total), "{total}");
    let both = ours("iiwa14_gripper.urdf");
    check_mass_properties(&both, &["base", "gripper_tcp"]);
    assert!((both.total_mass_kg() - arm.total_mass_kg() - total).abs() < 1e-9);
    // Every link of our files is coloured.
    for link in both.links.iter() {
        for v in &link.visuals {
            assert!(v.color_rgba.is_some(), "{}", link.name);
        }
    }
}

#[test]
fn chain_agrees_with_link_poses() {
    let model = ours("iiwa14_gripper.urdf");
    let chain = Chain::new(&model, "iiwa_link_0", "gripper_tcp").unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..50 {
        let q = random_config(&model, &mut rng);
        let q_chain: Vec<f64> = chain.joint_names().iter().map(|n| q[n]).collect();
        let poses = model.link_poses(&q).unwrap();
        let base = poses["iiwa_link_0"];
        let links = chain.base_from_links(&q_chain).unwrap();
        let names = chain.link_names();
        assert_eq!(links.len(), names.len());
        for (pose, name) in links.iter().zip(&names) {
            let (dp, dr) = pose_error(&(base * pose), &poses[*name]);
            assert!(dp < 1e-12 && dr < 1e-9, "{name}");
        }
        // Axes: joint i's axis in the base frame is link i's z axis.
        let axes = chain.joint_axes_in_base(&q_chain).unwrap();
        for (k, ax) in axes.iter().enumerate() {
            let link = base.inverse() * poses[&format!("iiwa_link_{}", k + 1)];
            assert!((ax.axis.into_inner() - link.rotation * Vector3::z()).norm() < 1e-9);
            assert!((ax.origin_m.coords - link.translation.vector).norm() < 1e-12);
        }
    }
    assert!(matches!(
        Chain::new(&model, "iiwa_link_7", "iiwa_link_3"),
        Err(UrdfError::NotAChain { .. })
    ));
    assert!(matches!(
        Chain::new(&model, "base", "gripper_finger_right"),
        Err(UrdfError::MimicInChain { .. })
    ));
    assert!(matches!(
        model.link_poses(&BTreeMap::from([("nope".to_string(), 0.0)])),
        Err(UrdfError::UnknownJoint { .. })
    ));
}

/// Axis-aligned bounds (min, max) of a link's collision primitives in the link frame.
fn primitive_bounds(link: &handme::assets::Link) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for s in &link.collisions {
        let half = match s.geometry {
            Geometry::Cylinder { radius_m, length_m } => {
                Vector3::new(radius_m, radius_m, length_m / 2.0)
            }
            Geometry::Box { size_m } => size_m / 2.0,
            Geometry::Sphere { radius_m } => Vector3::repeat(radius_m),
            ref other => panic!("{}: unexpected {other:?}", link.name),
        };
        let r = s
            .link_from_shape
            .rotation
            .to_rotation_matrix()
            .into_inner()
            .abs();
        let e = r * half;
        let c = s.link_from_shape.translation.vector;
        lo = lo.inf(&(c - e));
        hi = hi.sup(&(c + e));
    }
    (lo, hi)
}

#[test]
fn primitives_are_sized_to_the_real_link_meshes() {
    let dir = iiwa_dir().join("meshes/visual");
    let arm = ours("iiwa14/iiwa14.urdf");
    for i in 0..=7 {
        let mut lo = Vector3::repeat(f64::INFINITY);
        let mut hi = Vector3::repeat(f64::NEG_INFINITY);
        for suffix in ["", "_orange", "_grey"] {
            let Ok(text) = std::fs::read_to_string(dir.join(format!("link_{i}{suffix}.obj")))
            else {
                continue;
            };
            for l in text.lines().filter(|l| l.starts_with("v ")) {
                let v: Vec<f64> = l[2..]
                    .split_whitespace()
                    .map(|x| x.parse().unwrap())
                    .collect();
                let p = Vector3::new(v[0], v[1], v[2]);
                lo = lo.inf(&p);
                hi = hi.sup(&p);
            }
        }
        assert!(lo.x.is_finite(), "no mesh for link {i}");
        let (plo, phi) = primitive_bounds(arm.link(&format!("iiwa_link_{i}")).unwrap());
        // 12 mm: link 7's last 10 mm are the plate on iiwa_flange.
        let worst = (plo - lo).abs().max().max((phi - hi).abs().max());
        assert!(
            worst < 0.012,
            "link {i}: primitives {plo} {phi} vs mesh {lo} {hi}"
        );
    }
}

#[test]
fn inertias_match_the_collision_primitives() {
    use nalgebra::Matrix3;
    for file in ["iiwa14_gripper.urdf"] {
        let model = ours(file);
        for link in model.links.iter().filter(|l| !l.collisions.is_empty()) {
            let parts: Vec<(f64, Vector3<f64>, Matrix3<f64>)> = link
                .collisions
                .iter()
                .map(|s| {
                    let (vol, d) = match s.geometry {
                        Geometry::Cylinder {
                            radius_m: r,
                            length_m: h,
                        } => (
                            std::f64::consts::PI * r * r * h,
                            Vector3::new(
                                (3.0 * r * r + h * h) / 12.0,
                                (3.0 * r * r + h * h) / 12.0,
                                r * r / 2.0,
                            ),
                        ),
                        Geometry::Box { size_m: s } => (
                            s.x * s.y * s.z,
                            Vector3::new(
                                s.y * s.y + s.z * s.z,
                                s.x * s.x + s.z * s.z,
                                s.x * s.x + s.y * s.y,
                            ) / 12.0,
                        ),
                        ref other => panic!("{other:?}"),
                    };
                    let r = s.link_from_shape.rotation.to_rotation_matrix().into_inner();
                    (
                        vol,
                        s.link_from_shape.translation.vector,
                        r * Matrix3::from_diagonal(&d) * r.transpose(),
                    )
                })
                .collect();
            let total: f64 = parts.iter().map(|p| p.0).sum();
            let com = parts.iter().map(|p| p.1 * p.0).sum::<Vector3<f64>>() / total;
            let m = link.inertial.mass_kg;
            let mut inertia = Matrix3::zeros();
            for (vol, c, unit) in &parts {
                let mi = m * vol / total;
                let d = c - com;
                inertia +=
                    unit * mi + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * mi;
            }
            let i = &link.inertial;
            assert!(
                (i.link_from_com.translation.vector - com).norm() < 1e-9,
                "{}",
                link.name
            );
            let rel = (i.inertia_kg_m2 - inertia).norm() / inertia.norm();
            assert!(
                rel < 1e-4,
                "{}: {} vs {inertia}",
                link.name,
                i.inertia_kg_m2
            );
        }
    }
}
