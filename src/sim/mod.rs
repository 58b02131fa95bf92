//! The physics world (rapier3d): floor, table, the robot as a multibody with position
//! drives and a two-finger friction gripper, free objects, seeded placement, fault
//! detection and contacts.
//!
//! Two ways in:
//! - [`World::from_scene`]: everything from a validated [`crate::scene::Scene`] and an
//!   [`crate::assets::ObjectLibrary`]: the robot URDF ([`ArticulationSpec::from_robot`]), the
//!   table ([`TableSpec::from_scene`]), the objects laid out by
//!   [`crate::scene::layout_objects`], built as seeded instances
//!   ([`ObjectSpec::from_instance`]), dropped and settled ([`PlacedObject`] says which world
//!   object is which instance).
//! - [`World::new`] + [`World::add_object`] / [`World::place_sampled`] over plain specs
//!   ([`ArticulationSpec`], [`ObjectSpec`], [`TableSpec`]), e.g. for tests or real scans
//!   ([`ObjectSpec::from_scan`]).
//!
//! Conventions: z up, SI units, poses `world_from_x`; the flange is
//! [`WorldConfig::flange_link`], which [`World::from_scene`] takes from the robot profile
//! beside the URDF ([`World::robot_profile`]; the bundled `iiwa_flange`, its TCP 0.110 m
//! beyond along flange z); the gripper's width is the sum of the two finger joint positions (0 =
//! pads touching). Grasps hold by friction only: nothing is ever welded or carried
//! kinematically. Stepping is deterministic: the same inputs give bitwise-identical states.
//! [`perf::physics_steps_per_s`] times the reference scene.

mod config;
mod convert;
mod error;
mod from_assets;
pub mod perf;
mod placement;
mod robot;
mod scene_world;
mod spec;
mod validate;
mod world;

/// Seed mixing lives in [`crate::seed`]; re-exported here for the stages that seed through
/// `sim`.
pub use crate::seed::derive_seed;
pub use config::{FrictionCombine, WorldConfig};
pub use error::SimError;
pub use scene_world::PlacedObject;
pub use spec::{
    ArticulationSpec, ColliderSpec, JointKind, JointSpec, LinkSpec, ObjectSpec, ShapeSpec,
    TableSpec,
};
pub use world::{BodyRef, Contact, Velocity, World};
