//! Speed of the physics world on a scene (what `handme perf` reports as
//! `physics_steps_per_s`).

use std::time::Instant;

use crate::assets::ObjectLibrary;
use crate::scene::Scene;

use super::config::WorldConfig;
use super::error::SimError;
use super::world::World;

/// Steps per second of `scene`'s world at rest: built with [`World::from_scene`] (episode
/// seed `scene.episodes.seed`, default config with the scene's `[sim]`), objects settled,
/// the arm holding its home pose and the gripper open; then `steps` steps are timed
/// (wall clock, this thread). Setup is not timed. For the reference scene,
/// `scenes/reference.toml`.
pub fn physics_steps_per_s(
    scene: &Scene,
    lib: &ObjectLibrary,
    steps: usize,
) -> Result<f64, SimError> {
    steps_per_s(scene, lib, steps, WorldConfig::default())
}

/// [`physics_steps_per_s`] with sleeping off ([`WorldConfig::object_sleeping`] false): the
/// objects at rest stay awake and their contacts are solved every step, as MuJoCo (which
/// never sleeps) and PyBullet with sleeping disabled solve them.
pub fn physics_steps_per_s_awake(
    scene: &Scene,
    lib: &ObjectLibrary,
    steps: usize,
) -> Result<f64, SimError> {
    let config = WorldConfig {
        object_sleeping: false,
        ..WorldConfig::default()
    };
    steps_per_s(scene, lib, steps, config)
}

fn steps_per_s(
    scene: &Scene,
    lib: &ObjectLibrary,
    steps: usize,
    config: WorldConfig,
) -> Result<f64, SimError> {
    let (mut world, _) = World::from_scene(scene, lib, scene.episodes.seed, config)?;
    let steps = steps.max(1);
    let t = Instant::now();
    world.step_n(steps)?;
    Ok(steps as f64 / t.elapsed().as_secs_f64().max(1e-9))
}
