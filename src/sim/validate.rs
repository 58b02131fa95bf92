//! Checks of the plain settings and specs the world is built from ([`WorldConfig`],
//! [`TableSpec`], [`ObjectSpec`]); the robot spec checks itself (`ArticulationSpec::check`,
//! in `spec.rs`).

use super::config::WorldConfig;
use super::error::SimError;
use super::spec::{ObjectSpec, TableSpec};

fn setting(what: &str, field: &str, value: impl std::fmt::Debug, expected: &str) -> SimError {
    SimError::InvalidSetting {
        what: what.to_string(),
        field: field.to_string(),
        value: format!("{value:?}"),
        expected: expected.to_string(),
    }
}

/// Checks the world settings (positive steps and gains, finite values).
pub(super) fn validate_config(c: &WorldConfig) -> Result<(), SimError> {
    let w = "world config";
    let pos = |v: f64| v.is_finite() && v > 0.0;
    let nonneg = |v: f64| v.is_finite() && v >= 0.0;
    if !pos(c.dt_s) {
        return Err(setting(w, "dt_s", c.dt_s, "> 0"));
    }
    if c.substeps == 0 {
        return Err(setting(w, "substeps", c.substeps, ">= 1"));
    }
    if c.pgs_iterations == 0 {
        return Err(setting(w, "pgs_iterations", c.pgs_iterations, ">= 1"));
    }
    if c.gravity_m_s2.iter().any(|g| !g.is_finite()) {
        return Err(setting(w, "gravity_m_s2", c.gravity_m_s2, "finite"));
    }
    for (f, v) in [
        ("contact_damping_ratio", c.contact_damping_ratio),
        ("pad_friction", c.pad_friction),
        ("robot_friction", c.robot_friction),
        ("floor_friction", c.floor_friction),
        ("arm_stiffness", c.arm_stiffness),
        ("arm_damping", c.arm_damping),
        ("arm_integral_gain", c.arm_integral_gain),
        ("arm_integral_limit_rad", c.arm_integral_limit_rad),
        ("finger_stiffness", c.finger_stiffness),
        ("finger_damping", c.finger_damping),
        ("joint_damping", c.joint_damping),
        ("drop_height_m", c.drop_height_m),
        ("max_tilt_rad", c.max_tilt_rad),
        ("settle_min_s", c.settle_min_s),
        ("settle_rest_run_s", c.settle_rest_run_s),
    ] {
        if !nonneg(v) {
            return Err(setting(w, f, v, ">= 0"));
        }
    }
    for (f, v) in [
        ("contact_frequency_hz", c.contact_frequency_hz),
        ("max_linear_speed_m_s", c.max_linear_speed_m_s),
        ("max_angular_speed_rad_s", c.max_angular_speed_rad_s),
        ("penetration_tolerance_m", c.penetration_tolerance_m),
        ("rest_linear_speed_m_s", c.rest_linear_speed_m_s),
        ("rest_angular_speed_rad_s", c.rest_angular_speed_rad_s),
        ("settle_time_cap_s", c.settle_time_cap_s),
    ] {
        if !pos(v) {
            return Err(setting(w, f, v, "> 0"));
        }
    }
    Ok(())
}

/// Checks the table (positive finite sizes, friction in range).
pub(super) fn validate_table(t: &TableSpec) -> Result<(), SimError> {
    let pos = |v: f64| v.is_finite() && v > 0.0;
    if t.center_xy_m.iter().any(|v| !v.is_finite()) {
        return Err(setting("table", "center_xy_m", t.center_xy_m, "finite"));
    }
    if !t.size_xy_m.iter().all(|v| pos(*v)) {
        return Err(setting("table", "size_xy_m", t.size_xy_m, "> 0"));
    }
    if !pos(t.top_height_m) {
        return Err(setting("table", "top_height_m", t.top_height_m, "> 0"));
    }
    if !pos(t.thickness_m) || t.thickness_m > t.top_height_m {
        return Err(setting(
            "table",
            "thickness_m",
            t.thickness_m,
            "> 0 and <= top_height_m",
        ));
    }
    if !(t.friction.is_finite() && t.friction >= 0.0) {
        return Err(setting("table", "friction", t.friction, ">= 0"));
    }
    Ok(())
}

/// Checks an object before it is spawned (pieces, mass, inertia, friction, restitution).
pub(super) fn validate_object(s: &ObjectSpec) -> Result<(), SimError> {
    let bad = |field: &str, value: String, expected: &str| SimError::InvalidObject {
        object: s.name.clone(),
        field: field.to_string(),
        value,
        expected: expected.to_string(),
    };
    if s.pieces.is_empty() {
        return Err(bad("pieces", "[]".into(), "at least one convex piece"));
    }
    for (i, p) in s.pieces.iter().enumerate() {
        if p.len() < 4 || p.iter().flatten().any(|v| !v.is_finite()) {
            return Err(bad(
                &format!("pieces[{i}]"),
                format!("{} points", p.len()),
                ">= 4 finite points",
            ));
        }
    }
    if !(s.mass_kg.is_finite() && s.mass_kg > 0.0) {
        return Err(bad("mass_kg", s.mass_kg.to_string(), "> 0"));
    }
    if s.com_m.iter().any(|v| !v.is_finite()) {
        return Err(bad("com_m", format!("{:?}", s.com_m), "finite"));
    }
    let i = &s.inertia_kg_m2;
    if i.iter().any(|v| !v.is_finite()) || i[(0, 0)] <= 0.0 || i[(1, 1)] <= 0.0 || i[(2, 2)] <= 0.0
    {
        return Err(bad(
            "inertia_kg_m2",
            format!("{i:?}"),
            "finite with a positive diagonal",
        ));
    }
    if !(s.friction.is_finite() && s.friction >= 0.0) {
        return Err(bad("friction", s.friction.to_string(), ">= 0"));
    }
    if !(s.restitution.is_finite() && (0.0..=1.0).contains(&s.restitution)) {
        return Err(bad("restitution", s.restitution.to_string(), "in [0, 1]"));
    }
    Ok(())
}
