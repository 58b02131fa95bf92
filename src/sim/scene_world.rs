//! A world from a validated scene: robot from its URDF, the table, and the scene's objects
//! built from the object library, laid out, dropped and settled.

use nalgebra::{Isometry3, UnitQuaternion};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::assets::{self, ObjectInstance, ObjectLibrary};
use crate::scene::{self, ClassInfo, Scene, SceneContext};
use crate::seed::derive_seed;

use super::config::WorldConfig;
use super::error::SimError;
use super::spec::{ArticulationSpec, ObjectSpec, TableSpec};
use super::world::World;

/// Candidate spots tried per re-sampled object and try.
const SPOT_SAMPLES: usize = 500;

/// One object of a scene world.
#[derive(Clone, Debug)]
pub struct PlacedObject {
    /// Index in the world ([`World::object_pose`] and friends).
    pub index: usize,
    /// Object class id.
    pub class_id: String,
    /// The object's name in the world (`<class>_<k>`, k its place in the layout).
    pub name: String,
    /// The seed its instance was built with.
    pub instance_seed: u64,
    /// The built instance (visual meshes for the renderer, collision, mass).
    pub instance: ObjectInstance,
    /// Whether it came from the scene's `[objects.sample]` (false: an explicit placement).
    pub sampled: bool,
    /// Placement tries it needed (1: it settled where the layout put it).
    pub tries: usize,
}

const STREAM_LAYOUT: u64 = 1;
const STREAM_INSTANCE: u64 = 2;
const STREAM_RESAMPLE: u64 = 3;

fn asset_err(file: impl std::fmt::Display, e: impl std::fmt::Display) -> SimError {
    SimError::Asset {
        file: file.to_string(),
        message: e.to_string(),
    }
}

/// Radius about `centre_xy_m` of the xy footprint of `pieces` (m).
fn footprint_radius(pieces: &[Vec<[f32; 3]>], centre_xy_m: [f64; 2]) -> f64 {
    pieces
        .iter()
        .flatten()
        .map(|p| (f64::from(p[0]) - centre_xy_m[0]).hypot(f64::from(p[1]) - centre_xy_m[1]))
        .fold(0.0, f64::max)
}

/// The centre of an object's footprint in its own frame, which the layout places: the origin
/// for a proxy (authored with its footprint centred there), the centre of the xy bounding box
/// of the collision pieces for a real scan (which lies wherever its scan frame put it, up to
/// 5 cm off the origin: a disc about the origin would claim room the object does not need).
fn footprint_centre(pieces: &[Vec<[f32; 3]>], is_scan: bool) -> [f64; 2] {
    if !is_scan {
        return [0.0, 0.0];
    }
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in pieces.iter().flatten() {
        for a in 0..2 {
            lo[a] = lo[a].min(f64::from(p[a]));
            hi[a] = hi[a].max(f64::from(p[a]));
        }
    }
    if lo[0] > hi[0] {
        return [0.0, 0.0];
    }
    [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0]
}

/// Where the object's origin goes so that its footprint centre `centre_xy_m` (object frame)
/// lands on `xy` with the object turned by `yaw`.
fn origin_xy(xy: [f64; 2], yaw: f64, centre_xy_m: [f64; 2]) -> [f64; 2] {
    if centre_xy_m == [0.0, 0.0] {
        return xy;
    }
    let (s, c) = yaw.sin_cos();
    let [cx, cy] = centre_xy_m;
    [xy[0] - (c * cx - s * cy), xy[1] - (s * cx + c * cy)]
}

/// Scene context with a footprint for every class the scene names: the nominal instance's
/// collision footprint times the class's largest scale variation (a class with a real scan:
/// the scan's footprint).
fn context(scene: &Scene, lib: &ObjectLibrary) -> Result<SceneContext, SimError> {
    let mut ctx = SceneContext::default();
    for id in scene.class_ids() {
        let class = lib
            .get(id)
            .map_err(|e| asset_err(scene.source.display(), e))?;
        let nominal = class
            .build_nominal()
            .map_err(|e| asset_err(class.source.display(), e))?;
        // A real scan has no instance variation: its footprint is the scan's own.
        let v = &class.variation;
        let scale = if class.scan.is_some() {
            1.0
        } else {
            v.scale[1].max(v.scale[0]) * v.scale_xyz[0][1].max(v.scale_xyz[1][1])
        };
        let pieces: Vec<Vec<[f32; 3]>> = nominal
            .collision
            .iter()
            .map(|p| p.points_m.clone())
            .collect();
        let centre = footprint_centre(&pieces, class.scan.is_some());
        ctx.classes.insert(
            id.to_string(),
            ClassInfo {
                footprint_radius_m: footprint_radius(&pieces, centre) * scale.max(1.0),
            },
        );
    }
    Ok(ctx)
}

/// One object to place: its spec, first pose (of its footprint centre) and footprint.
struct Item {
    spec: ObjectSpec,
    xy: [f64; 2],
    yaw: f64,
    /// The footprint's centre in the object frame ([`footprint_centre`]).
    centre_xy_m: [f64; 2],
    radius_m: f64,
    sampled: bool,
}

impl World {
    /// The world of `scene` for episode `seed`: the robot from the scene's URDF (found with
    /// the scene's package path and `HANDME_PACKAGE_PATH`), its base at the scene's pose and
    /// its arm at the scene's home angles, gripper open; the table; and the scene's objects.
    ///
    /// The scene's `[sim]` `dt_s` and `substeps` replace those of `config`.
    ///
    /// Objects: the layout is [`scene::layout_objects`] with the seed derived from the
    /// scene's `sample.seed` and `seed` (so the classes, positions and yaws are exactly the
    /// scene layer's rules: explicit placements, pool without replacement, spacing and
    /// footprints; the layout places each footprint's centre, which is the origin of a proxy
    /// and the middle of a real scan's collision pieces); object k is
    /// `ObjectClass::instance(s_k)` with `s_k` derived from `seed` and k. All are dropped
    /// from [`WorldConfig::drop_height_m`] and settled together; an object that falls off,
    /// tips, does not come to rest or interpenetrates is taken out and tried again: a sampled one at a new seeded spot in the sample region (clear of the
    /// others by the spacing and footprints), an explicit one at its own pose, up to
    /// [`WorldConfig::placement_tries`] tries. Then [`SimError::PlacementFailed`] names the
    /// objects that could not be placed. The same scene, library, seed and config give a
    /// bitwise-identical world.
    pub fn from_scene(
        scene: &Scene,
        lib: &ObjectLibrary,
        seed: u64,
        mut config: WorldConfig,
    ) -> Result<(World, Vec<PlacedObject>), SimError> {
        config.dt_s = scene.sim.dt_s;
        config.substeps = scene.sim.substeps as usize;
        let model = assets::load_robot(&scene.robot_urdf, &assets::scene_package_path(scene))
            .map_err(|e| asset_err(scene.robot_urdf.display(), e))?;
        let profile = assets::load_profile(&scene.robot_urdf)
            .and_then(|p| {
                p.check_against(&model, &assets::profile_path(&scene.robot_urdf))?;
                Ok(p)
            })
            .map_err(|e| asset_err(scene.robot_urdf.display(), e))?;
        config.flange_link = profile.flange_link.clone();
        let spec = ArticulationSpec::from_robot_with_pads(&model, &profile.pad_collision)?;
        let mut world = World::new(
            config,
            &TableSpec::from_scene(&scene.table),
            &spec,
            scene.robot.world_from_base(),
            &scene.robot.home_joints_rad,
        )?;
        world.profile = profile;

        let ctx = context(scene, lib)?;
        let layout_seed = derive_seed(
            scene.objects.sample.as_ref().map_or(0, |s| s.seed),
            STREAM_LAYOUT,
            seed,
        );
        let layout =
            scene::layout_objects(scene, &ctx, layout_seed).map_err(|e| SimError::Layout {
                scene: scene.source.display().to_string(),
                message: e.to_string(),
            })?;
        let mut items = Vec::with_capacity(layout.len());
        let mut placed = Vec::with_capacity(layout.len());
        for (k, pose) in layout.iter().enumerate() {
            let class = lib
                .get(&pose.class)
                .map_err(|e| asset_err(scene.source.display(), e))?;
            let instance_seed = derive_seed(seed, STREAM_INSTANCE, k as u64);
            let instance = class
                .instance(instance_seed)
                .map_err(|e| asset_err(class.source.display(), e))?;
            let mut spec = ObjectSpec::from_instance(&instance);
            spec.name = format!("{}_{k}", pose.class);
            let centre_xy_m = footprint_centre(&spec.pieces, class.scan.is_some());
            items.push(Item {
                radius_m: footprint_radius(&spec.pieces, centre_xy_m),
                centre_xy_m,
                xy: pose.xy_m,
                yaw: pose.yaw_rad,
                sampled: pose.sampled,
                spec: spec.clone(),
            });
            placed.push(PlacedObject {
                index: 0,
                class_id: pose.class.clone(),
                name: spec.name,
                instance_seed,
                instance,
                sampled: pose.sampled,
                tries: 0,
            });
        }
        let (indices, tries) =
            world.place_items(scene, &items, derive_seed(seed, STREAM_RESAMPLE, 0))?;
        for ((p, i), t) in placed.iter_mut().zip(indices).zip(tries) {
            p.index = i;
            p.tries = t;
        }
        Ok((world, placed))
    }

    /// Places `items` (see [`World::from_scene`]); returns each item's object index and tries.
    fn place_items(
        &mut self,
        scene: &Scene,
        items: &[Item],
        seed: u64,
    ) -> Result<(Vec<usize>, Vec<usize>), SimError> {
        let max_tries = self.config.placement_tries.max(1);
        let sample = scene.objects.sample.as_ref();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let n = items.len();
        let mut slot: Vec<Option<usize>> = vec![None; n];
        let mut tries = vec![0usize; n];
        let mut spawn_rot: Vec<UnitQuaternion<f64>> = vec![UnitQuaternion::identity(); n];
        let mut xy: Vec<[f64; 2]> = items.iter().map(|it| it.xy).collect();
        let mut yaw: Vec<f64> = items.iter().map(|it| it.yaw).collect();
        let mut reasons = vec![String::new(); n];
        let mut pending: Vec<usize> = (0..n).collect();
        let mut round = 0;
        while !pending.is_empty() && round < max_tries {
            round += 1;
            // Re-sampled spots for the sampled objects that failed in the last round.
            if round > 1
                && let Some(s) = sample
            {
                let mut kept: Vec<(usize, [f64; 2])> = (0..n)
                    .filter(|k| !pending.contains(k))
                    .map(|k| (k, xy[k]))
                    .collect();
                for &k in &pending {
                    if !items[k].sampled {
                        kept.push((k, xy[k]));
                    }
                }
                for &k in pending.iter().filter(|k| items[**k].sampled) {
                    let (lo, hi) = (s.region_min_xy_m, s.region_max_xy_m);
                    let spot = (0..SPOT_SAMPLES).find_map(|_| {
                        let p = [
                            rng.random_range(lo[0]..=hi[0]),
                            rng.random_range(lo[1]..=hi[1]),
                        ];
                        let clear = kept.iter().all(|(j, q)| {
                            let need = s.min_spacing_m.max(items[k].radius_m + items[*j].radius_m);
                            (p[0] - q[0]).hypot(p[1] - q[1]) >= need
                        });
                        clear.then_some(p)
                    });
                    yaw[k] = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                    if let Some(p) = spot {
                        xy[k] = p;
                    }
                    kept.push((k, xy[k]));
                }
            }
            let mut spawned = Vec::new();
            for &k in &pending {
                tries[k] += 1;
                let at = origin_xy(xy[k], yaw[k], items[k].centre_xy_m);
                let pose: Isometry3<f64> = self.drop_pose(&items[k].spec, at, yaw[k]);
                match self.spawn(slot[k], &items[k].spec, &pose) {
                    Ok(()) => {
                        let i = slot[k].unwrap_or(self.objects.len() - 1);
                        slot[k] = Some(i);
                        spawn_rot[k] = pose.rotation;
                        spawned.push(k);
                    }
                    Err(e) => reasons[k] = e.to_string(),
                }
            }
            let new: Vec<usize> = spawned.iter().filter_map(|&k| slot[k]).collect();
            self.settle(&new)?;
            // Judge every object so far: a new one can knock an earlier one off.
            let mut failed = Vec::new();
            for k in 0..n {
                let Some(i) = slot[k] else { continue };
                if self.objects[i].colliders.is_empty() {
                    continue;
                }
                if let Some(why) = self.placement_fault(i, &spawn_rot[k]) {
                    reasons[k] = why;
                    failed.push(k);
                }
            }
            for &k in &failed {
                if let Some(i) = slot[k] {
                    self.despawn(i);
                }
            }
            pending = (0..n)
                .filter(|k| failed.contains(k) || !spawned.contains(k) && pending.contains(k))
                .collect();
        }
        if pending.is_empty() {
            let indices = slot.into_iter().map(|s| s.unwrap_or(0)).collect();
            return Ok((indices, tries));
        }
        Err(SimError::PlacementFailed {
            objects: pending
                .iter()
                .map(|&k| items[k].spec.name.clone())
                .collect(),
            tries: round,
            reasons: pending.iter().map(|&k| reasons[k].clone()).collect(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::derive_seed;

    #[test]
    fn derived_seeds_differ_by_stream_and_index() {
        let a = derive_seed(7, 1, 0);
        assert_ne!(a, derive_seed(7, 1, 1));
        assert_ne!(a, derive_seed(7, 2, 0));
        assert_ne!(a, derive_seed(8, 1, 0));
        assert_eq!(a, derive_seed(7, 1, 0));
    }
}
