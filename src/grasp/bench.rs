//! Scripted grasps from scene files, and the grasp benchmark: every graspable class (and,
//! given a scan source, every scan it finds) in seeded scenes with distractors.

use std::collections::BTreeMap;
use std::time::Instant;

use nalgebra::Isometry3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::assets::{ObjectLibrary, RobotModel, ScanEntry, ScanSource, load_robot};
use crate::scene::{Sample, Scene, load_scene};
use crate::seed::grasp_trial_seed;
use crate::sim::{ObjectSpec, PlacedObject, World, WorldConfig};

use super::error::GraspError;
use super::execute::{GraspConfig, GraspOutcome, GraspSurface, GraspTarget, grasp_object};

/// The scene whose table and robot the benchmark uses.
pub const BENCH_SCENE: &str = "scenes/mixed_table.toml";

/// Distractors are drawn from these (small, stable classes).
pub const DISTRACTORS: [&str; 10] = [
    "tennis_ball",
    "apple",
    "tomato_soup_can",
    "mug",
    "orange",
    "potted_meat_can",
    "lemon",
    "baseball",
    "cup",
    "jar",
];

/// The robot of a scene.
pub fn scene_robot(scene: &Scene) -> Result<RobotModel, GraspError> {
    Ok(load_robot(
        &scene.robot_urdf,
        &crate::assets::scene_package_path(scene),
    )?)
}

/// Picks the object named `object` among `placed`: its world name (`mug_2`), its class id
/// (the first of that class), or its index.
pub fn find_object<'a>(
    scene: &Scene,
    placed: &'a [PlacedObject],
    object: &str,
) -> Result<&'a PlacedObject, GraspError> {
    placed
        .iter()
        .find(|p| p.name == object)
        .or_else(|| placed.iter().find(|p| p.class_id == object))
        .or_else(|| {
            object
                .parse::<usize>()
                .ok()
                .and_then(|i| placed.iter().find(|p| p.index == i))
        })
        .ok_or_else(|| GraspError::UnknownObject {
            scene: scene.source.clone(),
            object: object.to_string(),
            available: placed.iter().map(|p| p.name.clone()).collect(),
        })
}

/// One scripted grasp: the world of `scene` for `seed` (objects settled), then a grasp of
/// `object` (a world name, class id or index).
pub fn grasp_in_scene(
    scene: &Scene,
    lib: &ObjectLibrary,
    object: &str,
    seed: u64,
    cfg: &GraspConfig,
) -> Result<GraspOutcome, GraspError> {
    let model = scene_robot(scene)?;
    let (mut world, placed) = World::from_scene(scene, lib, seed, WorldConfig::default())?;
    let p = find_object(scene, &placed, object)?;
    grasp_object(
        &mut world,
        &model,
        scene.robot.world_from_base(),
        GraspTarget::from(p),
        cfg,
        seed,
    )
}

/// Per-class results of the benchmark.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClassResult {
    /// Class id (or `ycb:<id>` for a real scan).
    pub class_id: String,
    /// Trials run.
    pub trials: usize,
    /// Successful trials.
    pub successes: usize,
    /// Success rate.
    pub success_rate: f64,
    /// Count of each failure reason.
    pub failures: BTreeMap<String, usize>,
    /// Trials whose scene could not be built (placement failed), not counted in `trials`.
    pub setup_errors: usize,
}

/// The benchmark's report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GraspBenchReport {
    /// Trials run (all classes).
    pub trials: usize,
    /// Successful trials.
    pub successes: usize,
    /// Overall success rate over graspable classes.
    pub success_rate: f64,
    /// Per-class results, sorted by class id.
    pub per_class: Vec<ClassResult>,
    /// Count of each failure reason over all trials.
    pub failures: BTreeMap<String, usize>,
    /// Classes excluded because their file marks them ungraspable (and `ycb:<id>` scans whose
    /// proxy class is), with the reason.
    pub excluded: Vec<(String, String)>,
    /// Median planning time (ms).
    pub median_plan_ms: f64,
    /// Simulated seconds over execution wall seconds, all trials.
    pub sim_to_real: f64,
    /// Wall time of the whole benchmark (s).
    pub wall_s: f64,
    /// Every outcome.
    pub outcomes: Vec<GraspOutcome>,
}

/// The bench scene with the target and two seeded distractors in its sample region.
fn bench_scene(base: &Scene, target: &[String], seed: u64, rng: &mut ChaCha8Rng) -> Scene {
    let mut scene = base.clone();
    let mut pool: Vec<String> = target.to_vec();
    let mut choices: Vec<&str> = DISTRACTORS
        .iter()
        .copied()
        .filter(|d| !target.iter().any(|t| t == d))
        .collect();
    for _ in 0..2 {
        if choices.is_empty() {
            break;
        }
        let k = rng.random_range(0..choices.len());
        pool.push(choices.remove(k).to_string());
    }
    let region = base
        .objects
        .sample
        .as_ref()
        .map(|s| (s.region_min_xy_m, s.region_max_xy_m))
        .unwrap_or(([0.40, -0.30], [0.68, 0.30]));
    scene.objects.placed.clear();
    scene.objects.sample = Some(Sample {
        count: pool.len(),
        pool,
        region_min_xy_m: region.0,
        region_max_xy_m: region.1,
        min_spacing_m: 0.15,
        seed,
    });
    scene
}

fn tally(result: &mut ClassResult, o: &GraspOutcome) {
    result.trials += 1;
    if o.success {
        result.successes += 1;
    } else if let Some(f) = o.failure {
        *result.failures.entry(f.as_str().to_string()).or_default() += 1;
    }
}

/// Grasps every graspable class of `lib` `trials_per_class` times in seeded scenes built on
/// [`BENCH_SCENE`] (its table and robot; the target and two distractors placed in its
/// sample region). Every scan of `scans` (the command line's: the bundled YCB scans, then
/// `--assets`, later ones overriding) is grasped as well (in place of a proxy, beside two
/// proxy distractors). `classes` restricts the run to those class ids and
/// `<source>:<id>` scans ([`ScanSource::qualified_id`], e.g. `ycb:025_mug`; all when
/// empty); an id that names neither is an [`GraspError::InvalidArgument`]. A scan that is
/// found but does not load is an error naming its folder and the file that failed.
pub fn grasp_bench(
    lib: &ObjectLibrary,
    trials_per_class: usize,
    seed: u64,
    scans: &ScanSource,
    classes: &[String],
    cfg: &GraspConfig,
) -> Result<GraspBenchReport, GraspError> {
    let wall = Instant::now();
    // Found once: a folder that cannot be read is an error here, not an unknown class.
    let entries = scans.discover()?;
    check_classes(lib, scans, &entries, classes)?;
    let scene_path = crate::data::data_path(BENCH_SCENE)?;
    let base = load_scene(&scene_path)?;
    let model = scene_robot(&base)?;
    let world_from_base = base.robot.world_from_base();
    let mut per_class = Vec::new();
    let mut outcomes = Vec::new();
    let mut excluded = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for class in lib.classes() {
        if !classes.is_empty() && !classes.contains(&class.id) {
            continue;
        }
        if !class.graspable {
            excluded.push((
                class.id.clone(),
                class.ungraspable_reason.clone().unwrap_or_default(),
            ));
            continue;
        }
        let mut res = ClassResult {
            class_id: class.id.clone(),
            trials: 0,
            successes: 0,
            success_rate: 0.0,
            failures: BTreeMap::new(),
            setup_errors: 0,
        };
        for t in 0..trials_per_class {
            let trial_seed = grasp_trial_seed(seed, t as u64);
            let scene = bench_scene(&base, std::slice::from_ref(&class.id), trial_seed, &mut rng);
            let (mut world, placed) =
                match World::from_scene(&scene, lib, trial_seed, WorldConfig::default()) {
                    Ok(w) => w,
                    Err(_) => {
                        res.setup_errors += 1;
                        continue;
                    }
                };
            let Some(p) = placed.iter().find(|p| p.class_id == class.id) else {
                res.setup_errors += 1;
                continue;
            };
            let o = grasp_object(
                &mut world,
                &model,
                world_from_base,
                GraspTarget::from(p),
                cfg,
                trial_seed,
            )?;
            tally(&mut res, &o);
            outcomes.push(o);
        }
        res.success_rate = res.successes as f64 / res.trials.max(1) as f64;
        per_class.push(res);
    }
    if !entries.is_empty() {
        scan_trials(
            lib,
            &base,
            &model,
            world_from_base,
            scans,
            &entries,
            trials_per_class,
            seed,
            classes,
            cfg,
            &mut rng,
            &mut per_class,
            &mut outcomes,
            &mut excluded,
        )?;
    }
    Ok(bench_report(per_class, outcomes, excluded, wall))
}

/// The report of a run: totals and failure counts over the classes (sorted by id), the
/// median planning time and the simulated-to-execution time ratio; `wall` is its start.
fn bench_report(
    mut per_class: Vec<ClassResult>,
    outcomes: Vec<GraspOutcome>,
    excluded: Vec<(String, String)>,
    wall: Instant,
) -> GraspBenchReport {
    let mut failures = BTreeMap::new();
    for r in &per_class {
        for (k, v) in &r.failures {
            *failures.entry(k.clone()).or_default() += v;
        }
    }
    let trials: usize = per_class.iter().map(|r| r.trials).sum();
    let successes: usize = per_class.iter().map(|r| r.successes).sum();
    let mut plan: Vec<f64> = outcomes.iter().map(|o| o.plan_ms).collect();
    plan.sort_by(f64::total_cmp);
    let median_plan_ms = if plan.is_empty() {
        0.0
    } else {
        plan[plan.len() / 2]
    };
    let sim: f64 = outcomes.iter().map(|o| o.sim_s).sum();
    let exec: f64 = outcomes.iter().map(|o| o.exec_wall_s).sum();
    per_class.sort_by(|a, b| a.class_id.cmp(&b.class_id));
    GraspBenchReport {
        trials,
        successes,
        success_rate: successes as f64 / trials.max(1) as f64,
        per_class,
        failures,
        excluded,
        median_plan_ms,
        sim_to_real: if exec > 0.0 { sim / exec } else { 0.0 },
        wall_s: wall.elapsed().as_secs_f64(),
        outcomes,
    }
}

/// Checks that every id of `classes` names a class of `lib` or a scan of `entries` (as
/// `<source>:<id>`): a misspelt class would otherwise just be left out of the report.
fn check_classes(
    lib: &ObjectLibrary,
    scans: &ScanSource,
    entries: &[ScanEntry],
    classes: &[String],
) -> Result<(), GraspError> {
    let prefix = scans.qualified_id("");
    for c in classes {
        let known = if c.starts_with(&prefix) {
            entries.iter().any(|e| &scans.qualified_id(&e.id) == c)
        } else {
            lib.classes().iter().any(|k| &k.id == c)
        };
        if !known {
            return Err(GraspError::InvalidArgument {
                function: "grasp_bench".into(),
                field: "classes".into(),
                value: c.clone(),
                expected: if c.starts_with(&prefix) {
                    format!(
                        "`{prefix}<id>` of a scan found in {}",
                        folder_list(&scans.roots())
                    )
                } else {
                    "an object class id of the library".into()
                },
            });
        }
    }
    Ok(())
}

/// `a, b` of the folders, or `no folders given`.
fn folder_list(dirs: &[std::path::PathBuf]) -> String {
    if dirs.is_empty() {
        return "no folders (none given)".into();
    }
    dirs.iter()
        .map(|d| d.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The scans' part of [`grasp_bench`]: each scan dropped into a scene with two proxy
/// distractors. Every scan in the run is loaded first, so a broken one is an error naming its
/// folder even when its proxy class is ungraspable; such a scan is then listed in `excluded`
/// under its `<source>:<id>` with the proxy's reason.
#[allow(clippy::too_many_arguments)]
fn scan_trials(
    lib: &ObjectLibrary,
    base: &Scene,
    model: &RobotModel,
    world_from_base: Isometry3<f64>,
    scans: &ScanSource,
    entries: &[ScanEntry],
    trials_per_class: usize,
    seed: u64,
    classes: &[String],
    cfg: &GraspConfig,
    rng: &mut ChaCha8Rng,
    per_class: &mut Vec<ClassResult>,
    outcomes: &mut Vec<GraspOutcome>,
    excluded: &mut Vec<(String, String)>,
) -> Result<(), GraspError> {
    for entry in entries {
        // The proxy class with this scan id decides graspability and friction.
        let class = lib
            .classes()
            .iter()
            .find(|c| scans.class_scan_id(c) == Some(entry.id.as_str()));
        let id = scans.qualified_id(&entry.id);
        if !classes.is_empty() && !classes.contains(&id) {
            continue;
        }
        // A scan that is there but broken is an error, never a quiet gap in the report.
        let obj = scans.load(entry)?;
        if let Some(c) = class
            && !c.graspable
        {
            excluded.push((id, c.ungraspable_reason.clone().unwrap_or_default()));
            continue;
        }
        let (friction, restitution) = class
            .map(|c| (c.friction, c.restitution))
            .unwrap_or((0.7, 0.1));
        let mut spec = ObjectSpec::from_scan(&obj, friction, restitution).map_err(|e| {
            GraspError::InvalidArgument {
                function: "grasp_bench".into(),
                field: "scans".into(),
                value: entry.dir.display().to_string(),
                expected: format!("a scan that can be simulated ({e})"),
            }
        })?;
        spec.name = id.clone();
        let mut res = ClassResult {
            class_id: id.clone(),
            trials: 0,
            successes: 0,
            success_rate: 0.0,
            failures: BTreeMap::new(),
            setup_errors: 0,
        };
        for t in 0..trials_per_class {
            let trial_seed = grasp_trial_seed(seed, t as u64);
            let mut scene = bench_scene(base, &[], trial_seed, rng);
            if let Some(s) = &mut scene.objects.sample {
                s.region_max_xy_m[1] = 0.0;
            }
            let Ok((mut world, _)) =
                World::from_scene(&scene, lib, trial_seed, WorldConfig::default())
            else {
                res.setup_errors += 1;
                continue;
            };
            let Ok(idx) = world.place_sampled(
                std::slice::from_ref(&spec),
                [0.45, 0.08],
                [0.65, 0.30],
                0.15,
                trial_seed,
                8,
            ) else {
                res.setup_errors += 1;
                continue;
            };
            let o = grasp_object(
                &mut world,
                model,
                world_from_base,
                GraspTarget {
                    index: idx[0],
                    class_id: &id,
                    visual: &obj.visual,
                    surface: GraspSurface::Collision,
                },
                cfg,
                trial_seed,
            )?;
            tally(&mut res, &o);
            outcomes.push(o);
        }
        res.success_rate = res.successes as f64 / res.trials.max(1) as f64;
        per_class.push(res);
    }
    Ok(())
}
