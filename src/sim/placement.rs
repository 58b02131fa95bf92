//! Seeded random placement of objects on the table, settled until at rest.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::error::SimError;
use super::spec::ObjectSpec;
use super::world::World;

/// Candidate positions tried per object and try before giving up on a free spot.
const SPOT_SAMPLES: usize = 200;

impl World {
    /// Places `specs` at seeded random positions (uniform in the table-top region
    /// `region_min_xy_m`..`region_max_xy_m`, centres at least `min_spacing_m` apart from each
    /// other and from objects already in the world) and yaws, dropped from
    /// [`crate::sim::WorldConfig::drop_height_m`] above the table, and steps until every new
    /// object is at rest or [`crate::sim::WorldConfig::settle_time_cap_s`] passes. An object that
    /// falls off, tips over (tilt above `max_tilt_rad`), does not come to rest or
    /// interpenetrates is re-sampled, up to `max_tries` tries in all. Returns the objects'
    /// indices (in `specs` order); a failure names the objects that could not be placed and
    /// removes every object this call added (the simulated time spent settling stays).
    pub fn place_sampled(
        &mut self,
        specs: &[ObjectSpec],
        region_min_xy_m: [f64; 2],
        region_max_xy_m: [f64; 2],
        min_spacing_m: f64,
        seed: u64,
        max_tries: usize,
    ) -> Result<Vec<usize>, SimError> {
        let bad = |field: &str, value: String, expected: &str| SimError::InvalidCommand {
            command: "place_sampled".into(),
            field: field.into(),
            value,
            expected: expected.into(),
        };
        let finite = region_min_xy_m
            .iter()
            .chain(&region_max_xy_m)
            .all(|v| v.is_finite());
        if !finite
            || region_min_xy_m[0] > region_max_xy_m[0]
            || region_min_xy_m[1] > region_max_xy_m[1]
        {
            return Err(bad(
                "region_min_xy_m/region_max_xy_m",
                format!("{region_min_xy_m:?}..{region_max_xy_m:?}"),
                "finite with min <= max",
            ));
        }
        if !(min_spacing_m.is_finite() && min_spacing_m >= 0.0) {
            return Err(bad("min_spacing_m", min_spacing_m.to_string(), ">= 0"));
        }
        if max_tries == 0 {
            return Err(bad("max_tries", "0".into(), ">= 1"));
        }
        for s in specs {
            super::validate::validate_object(s)?;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let first = self.objects.len();
        let n = specs.len();
        let mut slot: Vec<Option<usize>> = vec![None; n];
        let mut spawn_rot: Vec<UnitQuaternion<f64>> = vec![UnitQuaternion::identity(); n];
        let mut pending: Vec<usize> = (0..n).collect();
        let mut reasons: Vec<String> = vec![String::new(); n];
        let top = self.table.top_height_m;
        let mut tries = 0;
        while !pending.is_empty() && tries < max_tries {
            tries += 1;
            // Centres of objects staying in the world.
            let mut taken: Vec<[f64; 2]> = (0..self.objects.len())
                .filter(|i| !self.objects[*i].colliders.is_empty())
                .filter_map(|i| self.object_pose(i))
                .map(|p| [p.translation.x, p.translation.y])
                .collect();
            let mut spawned = Vec::new();
            for &k in &pending {
                let spec = &specs[k];
                let spot = (0..SPOT_SAMPLES).find_map(|_| {
                    let x = rng.random_range(region_min_xy_m[0]..=region_max_xy_m[0]);
                    let y = rng.random_range(region_min_xy_m[1]..=region_max_xy_m[1]);
                    let free = taken
                        .iter()
                        .all(|t| (t[0] - x).hypot(t[1] - y) >= min_spacing_m);
                    free.then_some([x, y])
                });
                let yaw = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                let Some([x, y]) = spot else {
                    reasons[k] = format!("no spot {min_spacing_m} m from the others in the region");
                    continue;
                };
                let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
                let lowest = spec
                    .pieces
                    .iter()
                    .flatten()
                    .map(|p| (rot * Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)).z)
                    .fold(f64::INFINITY, f64::min);
                let z = top + self.config.drop_height_m - lowest;
                let pose = Isometry3::from_parts(Translation3::new(x, y, z), rot);
                match self.spawn(slot[k], spec, &pose) {
                    Ok(()) => {
                        let i = slot[k].unwrap_or(self.objects.len() - 1);
                        slot[k] = Some(i);
                        spawn_rot[k] = rot;
                        taken.push([x, y]);
                        spawned.push(k);
                    }
                    Err(e) => reasons[k] = e.to_string(),
                }
            }
            let new: Vec<usize> = spawned.iter().filter_map(|&k| slot[k]).collect();
            self.settle(&new)?;
            // Judge each new object.
            let mut failed = Vec::new();
            for &k in &spawned {
                let Some(i) = slot[k] else { continue };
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
            pending.retain(|k| failed.contains(k) || !spawned.contains(k));
        }
        if pending.is_empty() {
            return Ok(slot.into_iter().map(|s| s.unwrap_or(first)).collect());
        }
        // Leave no half-placed object from this call behind a failure.
        for i in first..self.objects.len() {
            if !self.objects[i].colliders.is_empty() {
                self.despawn(i);
            }
        }
        self.objects.truncate(first);
        let objects = pending.iter().map(|&k| specs[k].name.clone()).collect();
        let reasons = pending.iter().map(|&k| reasons[k].clone()).collect();
        Err(SimError::PlacementFailed {
            objects,
            tries,
            reasons,
        })
    }

    /// Steps until every object of `objects` is at rest for a run of steps
    /// ([`crate::sim::WorldConfig::settle_rest_run_s`]) after a short minimum
    /// ([`crate::sim::WorldConfig::settle_min_s`]), or the settle time cap.
    pub(super) fn settle(&mut self, objects: &[usize]) -> Result<(), SimError> {
        let dt = self.config.dt_s;
        let min_steps = (self.config.settle_min_s / dt).ceil() as usize;
        let rest_run = ((self.config.settle_rest_run_s / dt).ceil() as usize).max(1);
        let cap = (self.config.settle_time_cap_s / dt).ceil() as usize;
        let mut run = 0;
        for s in 0..cap.max(min_steps) {
            self.step()?;
            let all_rest = objects.iter().all(|&i| self.at_rest(i));
            run = if all_rest { run + 1 } else { 0 };
            if s + 1 >= min_steps && run >= rest_run {
                break;
            }
        }
        Ok(())
    }

    /// The pose that drops `spec` at (x, y) with `yaw`: its lowest point
    /// [`crate::sim::WorldConfig::drop_height_m`] above the table top.
    pub(super) fn drop_pose(&self, spec: &ObjectSpec, xy: [f64; 2], yaw: f64) -> Isometry3<f64> {
        let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        let lowest = spec
            .pieces
            .iter()
            .flatten()
            .map(|p| (rot * Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)).z)
            .fold(f64::INFINITY, f64::min);
        let z = self.table.top_height_m + self.config.drop_height_m - lowest;
        Isometry3::from_parts(Translation3::new(xy[0], xy[1], z), rot)
    }

    pub(super) fn at_rest(&self, i: usize) -> bool {
        self.object_velocity(i).is_some_and(|v| {
            v.linear_m_s.norm() < self.config.rest_linear_speed_m_s
                && v.angular_rad_s.norm() < self.config.rest_angular_speed_rad_s
        })
    }

    /// Why object `i` is not properly placed, if it is not.
    pub(super) fn placement_fault(
        &self,
        i: usize,
        spawn_rot: &UnitQuaternion<f64>,
    ) -> Option<String> {
        let pose = self.object_pose(i)?;
        let t = &self.table;
        let (x, y, z) = (pose.translation.x, pose.translation.y, pose.translation.z);
        let inside = (x - t.center_xy_m[0]).abs() <= t.size_xy_m[0] / 2.0
            && (y - t.center_xy_m[1]).abs() <= t.size_xy_m[1] / 2.0
            && z > t.top_height_m - 0.01;
        if !inside {
            return Some(format!("fell off the table (at {x:.3}, {y:.3}, {z:.3})"));
        }
        let tilt = self.tilt_from(i, spawn_rot);
        if tilt > self.config.max_tilt_rad {
            return Some(format!("tipped over ({tilt:.2} rad)"));
        }
        if !self.at_rest(i) {
            return Some("not at rest within the settle time cap".into());
        }
        let o = &self.objects[i];
        let shapes: Vec<_> = o
            .colliders
            .iter()
            .filter_map(|c| self.pw.colliders.get(*c))
            .map(|c| c.shared_shape().clone())
            .collect();
        let body_pose = *self.pw.bodies[o.body].position();
        if let Some((other, depth)) = self.deepest_overlap(&shapes, &body_pose, Some(o.body)) {
            return Some(format!("interpenetrates {other} by {depth:.4} m"));
        }
        None
    }
}
