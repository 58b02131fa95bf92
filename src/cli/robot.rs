//! `handme robot [URDF]`: links, joints, limits and the flange/tool pose at home.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use nalgebra::Isometry3;
use serde_json::{Value, json};

use handme::assets::{self, JointKind, PackagePath};
use handme::scene;

use super::{CliError, Outcome};

/// The bundled arm + gripper URDF.
pub fn bundled_robot() -> Result<PathBuf, CliError> {
    handme::data::data_path("robots/iiwa14_gripper.urdf").map_err(CliError::user)
}

fn pose_json(p: &Isometry3<f64>) -> Value {
    let (r, pi, y) = p.rotation.euler_angles();
    json!({
        "xyz_m": [p.translation.x, p.translation.y, p.translation.z],
        "rpy_rad": [r, pi, y],
    })
}

/// Runs `robot`. `home_from` optionally names a scene whose `home_joints_rad` define home.
pub fn run(urdf: Option<PathBuf>, home_from: Option<PathBuf>) -> Result<Outcome, CliError> {
    let (urdf, home) = robot_and_home(urdf, home_from.as_deref())?;
    let bundled = bundled_robot().is_ok_and(|b| b == urdf);
    let model = assets::load_robot(&urdf, &PackagePath::from_env()).map_err(|e| {
        // The bundled robot failing to load is handme's fault, not the user's.
        if bundled {
            CliError::internal(e)
        } else {
            CliError::user(e)
        }
    })?;
    // The profile beside the URDF names the flange and TCP; a URDF without one (an arm
    // alone, another robot being inspected) is shown with the bundled robot's link names.
    let profile = match assets::load_profile(&urdf) {
        Ok(p) => p,
        Err(assets::ProfileError::Missing { .. }) => assets::RobotProfile::default(),
        Err(e) => return Err(CliError::user(e)),
    };
    let chain = assets::arm_chain(&model, &profile).map_err(CliError::user)?;
    let q = home.unwrap_or_else(|| vec![0.0; chain.dof()]);
    if q.len() != chain.dof() {
        return Err(CliError::user(anyhow::anyhow!(
            "the scene gives {} home joint angles but the arm chain {} -> {} has {} joints",
            q.len(),
            chain.base_link(),
            chain.tip_link(),
            chain.dof()
        )));
    }
    let by_name: BTreeMap<String, f64> = chain
        .joint_names()
        .iter()
        .cloned()
        .zip(q.iter().copied())
        .collect();
    let poses = model.link_poses(&by_name).map_err(CliError::user)?;

    let links = links_json(&model);
    let joints = joints_json(&model);
    let mut frames = serde_json::Map::new();
    for name in [
        profile.flange_link.as_str(),
        profile.tcp_link.as_str(),
        chain.tip_link(),
    ] {
        if let Some(p) = poses.get(name) {
            frames.insert(name.to_string(), pose_json(p));
        }
    }
    let json = json!({
        "urdf": urdf.display().to_string(),
        "name": model.name,
        "links": links,
        "joints": joints,
        "arm": { "base": chain.base_link(), "tip": chain.tip_link(), "joints": chain.joint_names(), "home_rad": q },
        "total_mass_kg": model.total_mass_kg(),
        "poses_at_home": frames,
    });

    let text = robot_text(&model, &urdf, &profile, &poses);
    Ok(Outcome::ok(json, text))
}

/// The URDF (`urdf`, else the scene's robot when `home_from` names a scene, else the
/// bundled one) and the scene's home joint angles, if a scene is given.
fn robot_and_home(
    urdf: Option<PathBuf>,
    home_from: Option<&Path>,
) -> Result<(PathBuf, Option<Vec<f64>>), CliError> {
    Ok(match home_from {
        Some(scene_path) => {
            let s = scene::load_scene(scene_path).map_err(CliError::user)?;
            let urdf = urdf.unwrap_or_else(|| s.robot_urdf.clone());
            (urdf, Some(s.robot.home_joints_rad.clone()))
        }
        None => match urdf {
            Some(u) => (u, None),
            None => (bundled_robot()?, None),
        },
    })
}

/// One row per link: name, mass, visual and collision counts.
fn links_json(model: &assets::RobotModel) -> Vec<Value> {
    model
        .links
        .iter()
        .map(|l| {
            json!({
                "name": l.name,
                "mass_kg": l.inertial.mass_kg,
                "visuals": l.visuals.len(),
                "collisions": l.collisions.len(),
            })
        })
        .collect()
}

/// One row per joint: name, type, parent and child, limits, mimic.
fn joints_json(model: &assets::RobotModel) -> Vec<Value> {
    model
        .joints
        .iter()
        .map(|j| {
            let kind = match j.kind {
                JointKind::Fixed => "fixed",
                JointKind::Revolute => "revolute",
                JointKind::Continuous => "continuous",
                JointKind::Prismatic => "prismatic",
            };
            json!({
                "name": j.name,
                "type": kind,
                "parent": j.parent,
                "child": j.child,
                "lower": j.limit.as_ref().map(|l| l.lower),
                "upper": j.limit.as_ref().map(|l| l.upper),
                "velocity": j.limit.as_ref().map(|l| l.velocity),
                "effort": j.limit.as_ref().map(|l| l.effort),
                "mimic": j.mimic.as_ref().map(|m| m.joint.clone()),
            })
        })
        .collect()
}

/// The human output: the robot, its movable joints' limits and the flange and tool poses
/// at home.
fn robot_text(
    model: &assets::RobotModel,
    urdf: &Path,
    profile: &assets::RobotProfile,
    poses: &BTreeMap<String, Isometry3<f64>>,
) -> String {
    let mut text = format!(
        "{} ({}): {} links, {} joints, {:.2} kg\n",
        model.name,
        urdf.display(),
        model.links.len(),
        model.joints.len(),
        model.total_mass_kg()
    );
    text.push_str("joint                         type        lower      upper   vel    effort\n");
    for j in &model.joints {
        if j.kind == JointKind::Fixed {
            continue;
        }
        let l = j.limit.as_ref();
        text.push_str(&format!(
            "{:<29} {:<10} {:>9.4} {:>9.4} {:>6.3} {:>8.1}{}\n",
            j.name,
            format!("{:?}", j.kind).to_lowercase(),
            l.map_or(f64::NAN, |l| l.lower),
            l.map_or(f64::NAN, |l| l.upper),
            l.map_or(f64::NAN, |l| l.velocity),
            l.map_or(f64::NAN, |l| l.effort),
            j.mimic
                .as_ref()
                .map(|m| format!("  (mimics {})", m.joint))
                .unwrap_or_default()
        ));
    }
    for name in [profile.flange_link.as_str(), profile.tcp_link.as_str()] {
        if let Some(p) = poses.get(name) {
            let t = p.translation.vector;
            let (r, pi, y) = p.rotation.euler_angles();
            text.push_str(&format!(
                "{name} at home: xyz [{:.4}, {:.4}, {:.4}] m, rpy [{:.4}, {:.4}, {:.4}] rad\n",
                t.x + 0.0,
                t.y + 0.0,
                t.z + 0.0,
                r + 0.0,
                pi + 0.0,
                y + 0.0
            ));
        }
    }
    text
}
