//! Cross-file facts a scene is checked against (object class footprints, the arm's joint
//! limits), and which part of a robot is "the arm": the serial chain from the root to the tool.

use crate::scene::{ClassInfo, Scene, SceneContext};

use super::objects::{ObjectError, ObjectLibrary};

use super::kinematics::Chain;
use super::package::PackagePath;
use super::profile::RobotProfile;
use super::urdf::{JointKind, RobotModel, UrdfError};

/// The arm chain of `model`: root → the profile's TCP link when the robot has that link,
/// else root → its flange link (an arm without its gripper), else root → the end of the
/// longest run of non-mimic movable joints.
pub fn arm_chain(model: &RobotModel, profile: &RobotProfile) -> Result<Chain, UrdfError> {
    let root = model
        .root_link()
        .map(|l| l.name.clone())
        .unwrap_or_default();
    for tip in [&profile.tcp_link, &profile.flange_link] {
        if model.link(tip).is_some() {
            return Chain::new(model, &root, tip);
        }
    }
    // Deepest link (by movable, non-mimic joints) below the root; ties by name for determinism.
    let mut best: Option<(usize, String)> = None;
    for link in &model.links {
        let mut depth = 0usize;
        let mut cur = link.name.as_str();
        let mut ok = true;
        let mut guard = 0usize;
        while let Some(j) = model.parent_joint(cur) {
            guard += 1;
            if guard > model.joints.len() {
                ok = false;
                break;
            }
            if j.mimic.is_some() {
                ok = false;
                break;
            }
            if j.kind != JointKind::Fixed {
                depth += 1;
            }
            cur = &j.parent;
        }
        if ok
            && best
                .as_ref()
                .is_none_or(|(d, n)| depth > *d || (depth == *d && link.name < *n))
        {
            best = Some((depth, link.name.clone()));
        }
    }
    let tip = best.map(|(_, n)| n).unwrap_or_else(|| root.clone());
    Chain::new(model, &root, &tip)
}

/// Fills the robot part of a [`SceneContext`]: the arm's joint limits in chain order (the
/// arm as `profile` names it).
pub fn add_robot_to_context(
    ctx: &mut SceneContext,
    model: &RobotModel,
    profile: &RobotProfile,
) -> Result<(), UrdfError> {
    let chain = arm_chain(model, profile)?;
    let limits = chain.limits();
    ctx.arm_joint_limits_rad = Some(
        chain
            .joint_names()
            .iter()
            .zip(limits)
            .map(|(n, (lo, hi))| (n.clone(), lo, hi))
            .collect(),
    );
    Ok(())
}

/// Fills the object part of a [`SceneContext`]: every class of `library` with its footprint
/// radius: the largest xy distance of its nominal instance's bounding-box corners from the
/// object origin, times the largest scale its variation allows (so it holds for any yaw and
/// any instance).
pub fn add_library_to_context(
    ctx: &mut SceneContext,
    library: &ObjectLibrary,
) -> Result<(), ObjectError> {
    for class in library.classes() {
        let nominal = class.build_nominal()?;
        let (lo, hi) = nominal.aabb_m();
        let mut r_m: f64 = 0.0;
        for x in [lo[0], hi[0]] {
            for y in [lo[1], hi[1]] {
                r_m = r_m.max(x.hypot(y));
            }
        }
        let v = &class.variation;
        let xy_scale = v.scale[1] * v.scale_xyz[0][1].max(v.scale_xyz[1][1]);
        ctx.classes.insert(
            class.id.clone(),
            ClassInfo {
                footprint_radius_m: r_m * xy_scale,
            },
        );
    }
    Ok(())
}

/// The package search path of a scene's robot: the scene's `robot.package_path` directories
/// (which already end with `HANDME_PACKAGE_PATH`'s), then any of the environment's not yet
/// listed.
pub fn scene_package_path(scene: &Scene) -> PackagePath {
    let mut p = PackagePath::new();
    for d in &scene.robot.package_path {
        p = p.with_dir(d.clone());
    }
    for d in PackagePath::from_env().dirs() {
        if !scene.robot.package_path.contains(d) {
            p = p.with_dir(d.clone());
        }
    }
    p
}
