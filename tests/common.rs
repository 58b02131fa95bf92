//! Helpers shared by the integration tests.

use std::path::PathBuf;

/// The project root (where Cargo.toml is).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The bundled assets folder of the YCB scans: `objects/`, whose `ycb/<id>_<name>/` hold the
/// 23 scans shipped with handme.
pub fn ycb_assets() -> PathBuf {
    root().join("objects")
}

/// The bundled iiwa 14 folder: Drake's visual meshes (`meshes/visual/`) and its visual-only
/// URDF (`iiwa14_drake.urdf`), beside handme's own `iiwa14.urdf`.
pub fn iiwa_dir() -> PathBuf {
    root().join("robots/iiwa14")
}

/// Runs the `handme` binary in the project root: exit code, stdout parsed as JSON (`Null`
/// when it is not JSON) and stderr.
pub fn handme(args: &[&str]) -> (i32, serde_json::Value, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_handme"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("the handme binary runs");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let json = serde_json::from_str(stdout.trim()).unwrap_or(serde_json::Value::Null);
    (out.status.code().unwrap_or(-1), json, stderr)
}

/// Pose error `target` minus `cur`: translation (m) and rotation vector (rad).
pub fn pose_error(
    target: &nalgebra::Isometry3<f64>,
    cur: &nalgebra::Isometry3<f64>,
) -> nalgebra::Vector6<f64> {
    let dp = target.translation.vector - cur.translation.vector;
    let dr = (target.rotation * cur.rotation.inverse()).scaled_axis();
    nalgebra::Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Damped least squares IK from `q0` of the pose `fk` computes, to within `tolerance` of
/// `target` (asserted). A reference of the tests' own, independent of the library's IK.
pub fn dls_ik(
    fk: impl Fn(&[f64]) -> nalgebra::Isometry3<f64>,
    target: &nalgebra::Isometry3<f64>,
    q0: &[f64],
    tolerance: f64,
) -> Vec<f64> {
    let mut q = q0.to_vec();
    for _ in 0..300 {
        let cur = fk(&q);
        let e = pose_error(target, &cur);
        if e.norm() < tolerance / 100.0 {
            break;
        }
        let mut jac = nalgebra::Matrix6xX::<f64>::zeros(q.len());
        for i in 0..q.len() {
            let mut qp = q.clone();
            qp[i] += 1e-6;
            let d = pose_error(&fk(&qp), &cur);
            jac.set_column(i, &(d / 1e-6));
        }
        let jjt = &jac * jac.transpose() + nalgebra::Matrix6::identity() * 1e-4;
        let dq = jac.transpose() * jjt.try_inverse().expect("damped JJt is invertible") * e;
        for i in 0..q.len() {
            q[i] += dq[i];
        }
    }
    let err = pose_error(target, &fk(&q)).norm();
    assert!(err < tolerance, "IK did not converge: error {err}");
    q
}

/// Steps of `world` in `seconds` of simulated time.
pub fn steps(world: &handme::sim::World, seconds: f64) -> usize {
    (seconds / world.config().dt_s).round() as usize
}

/// Moves the arm from `q_from` to `q_to` along a smooth joint path (cosine blend, with the
/// matching joint velocities) over `seconds`, one step per target, then holds `q_to`.
pub fn move_smoothly(world: &mut handme::sim::World, q_from: &[f64], q_to: &[f64], seconds: f64) {
    use std::f64::consts::PI;
    let n = steps(world, seconds);
    let dt = world.config().dt_s;
    for k in 1..=n {
        let s = k as f64 / n as f64;
        let blend = (1.0 - (PI * s).cos()) / 2.0;
        let rate = PI * (PI * s).sin() / 2.0 / (n as f64 * dt);
        let q: Vec<f64> = q_from
            .iter()
            .zip(q_to)
            .map(|(a, b)| a + (b - a) * blend)
            .collect();
        let qd: Vec<f64> = q_from
            .iter()
            .zip(q_to)
            .map(|(a, b)| (b - a) * rate)
            .collect();
        world.set_joint_targets(&q, Some(&qd)).unwrap();
        world.step().unwrap();
    }
    world.set_joint_targets(q_to, None).unwrap();
}
