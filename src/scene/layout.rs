//! Object layouts: the explicit placements, then `count` classes drawn from the pool without
//! replacement and placed by seeded rejection sampling in the region.

use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::check::SceneContext;
use super::error::SceneError;
use super::types::Scene;

/// Rejection-sampling attempts per sampled object.
const ATTEMPTS: usize = 2000;

/// Fresh starts of the sampled objects' placement before the region is called too small.
const RESTARTS: usize = 20;

/// One object's resting pose on the table top.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectPose {
    /// Object class id.
    pub class: String,
    /// Position of the object origin, world x, y (m); it rests on the table top.
    pub xy_m: [f64; 2],
    /// Rotation about world z (rad).
    pub yaw_rad: f64,
    /// Whether it came from `[objects.sample]` (false: an explicit placement).
    pub sampled: bool,
}

/// The scene's objects for one layout seed: explicit placements first (in file order), then
/// `sample.count` distinct pool classes (drawn without replacement) at uniform positions in the
/// sample region with uniform yaw in [-pi, pi), each at least `max(min_spacing_m, r_a + r_b)`
/// from every earlier object (`r` = the context's footprint radius, 0 for unknown classes).
/// The same scene, context and seed always give the same layout. Callers usually pass
/// `sample.seed` (or a seed derived from it per episode).
pub fn layout_objects(
    scene: &Scene,
    ctx: &SceneContext,
    seed: u64,
) -> Result<Vec<ObjectPose>, SceneError> {
    let mut out: Vec<ObjectPose> = scene
        .objects
        .placed
        .iter()
        .map(|p| ObjectPose {
            class: p.class.clone(),
            xy_m: p.xy_m,
            yaw_rad: p.yaw_deg.to_radians(),
            sampled: false,
        })
        .collect();
    let Some(sm) = &scene.objects.sample else {
        return Ok(out);
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut pool: Vec<&String> = Vec::new();
    for c in &sm.pool {
        if !pool.contains(&c) {
            pool.push(c);
        }
    }
    pool.shuffle(&mut rng);
    let wanted = out.len() + sm.count;
    let mut chosen: Vec<&String> = pool.into_iter().take(sm.count).collect();
    // Largest footprints first: they are the hardest to fit (stable sort keeps the draw order
    // among equals).
    chosen.sort_by(|a, b| {
        ctx.footprint_radius_m(b)
            .total_cmp(&ctx.footprint_radius_m(a))
    });
    // Greedy placement can paint itself into a corner (early objects spread so that a large
    // one has no room left) where the same classes fit another way: start the sampled objects
    // over, drawing on from the same stream, before calling the region too small. A layout
    // that fits at the first pass draws exactly what it drew before restarts existed.
    let explicit = out.len();
    let mut placed_most = explicit;
    for _ in 0..RESTARTS {
        out.truncate(explicit);
        if place_greedily(&chosen, &mut out, ctx, sm, &mut rng) {
            return Ok(out);
        }
        placed_most = placed_most.max(out.len());
    }
    Err(SceneError::NoRoom {
        file: scene.source.clone(),
        placed: placed_most,
        wanted,
        min_spacing_m: sm.min_spacing_m,
        attempts: ATTEMPTS,
        restarts: RESTARTS,
    })
}

/// Places `chosen` one after the other at the first clear uniform spot (up to [`ATTEMPTS`]
/// each); false as soon as one finds none.
fn place_greedily(
    chosen: &[&String],
    out: &mut Vec<ObjectPose>,
    ctx: &SceneContext,
    sm: &super::types::Sample,
    rng: &mut ChaCha8Rng,
) -> bool {
    let (lo, hi) = (sm.region_min_xy_m, sm.region_max_xy_m);
    for class in chosen {
        let r = ctx.footprint_radius_m(class);
        let mut placed = false;
        for _ in 0..ATTEMPTS {
            let xy = [
                rng.random_range(lo[0]..=hi[0]),
                rng.random_range(lo[1]..=hi[1]),
            ];
            let clear = out.iter().all(|o| {
                let need = sm.min_spacing_m.max(r + ctx.footprint_radius_m(&o.class));
                (xy[0] - o.xy_m[0]).hypot(xy[1] - o.xy_m[1]) >= need
            });
            if clear {
                let yaw_rad = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
                out.push(ObjectPose {
                    class: (*class).clone(),
                    xy_m: xy,
                    yaw_rad,
                    sampled: true,
                });
                placed = true;
                break;
            }
        }
        if !placed {
            return false;
        }
    }
    true
}
