//! One episode in two phases: [`Episode::setup`] builds and settles the world, renders the
//! frame and cuts the crops (the observation a policy chooses from); [`Episode::act`] takes
//! the candidates' scores, grasps the best one and scores the outcome. [`run_episode`] is the
//! two with a [`Retriever`] between them; the Python environment calls them one at a time.

use std::path::PathBuf;
use std::time::Instant;

use image::ImageFormat;

use crate::assets::RobotModel;
use crate::grasp::{GraspOutcome, GraspTarget};
use crate::render::{self, Crop, Frame, Renderer, SceneMeshes};
use crate::scene::Scene;
use crate::seed::derive_seed;
use crate::sim::{PlacedObject, World, WorldConfig};

use super::episode::{EpisodeContext, EpisodeSpec, episode_dir, episode_scene, rel_string};
use super::error::BenchError;
use super::policy::{Candidate, Grasper, Observation, PolicyError, Retriever};
use super::record::{CandidateRecord, EpisodeFailure, EpisodeRecord, GraspRecord, Timing};

const STREAM_GRASP: u64 = 0x6a25;

/// How an episode's setup ended.
#[allow(clippy::large_enum_variant)]
pub enum Setup {
    /// The world is settled and the candidates are cut: the episode waits for scores.
    Ready(Box<Episode>),
    /// The episode ended before any choice (setup failed, no visible candidate): its record.
    Finished(EpisodeRecord),
}

/// An episode between its two phases: the settled world, the frame and the observation.
pub struct Episode {
    spec: EpisodeSpec,
    scene: Scene,
    world: World,
    placed: Vec<PlacedObject>,
    frame: Option<Frame>,
    observation: Observation,
    /// Per visible candidate: its index in `candidates` and whether it affords the verb.
    slots: Vec<(usize, bool)>,
    /// Every object of the world, visible or not.
    candidates: Vec<CandidateRecord>,
    /// The record so far (truth, timing of setup and rendering).
    record: EpisodeRecord,
    settle_sim_s: f64,
    t0: Instant,
}

/// The record of an episode before its outcome is known: nothing chosen, no failure.
fn base_record(
    spec: &EpisodeSpec,
    retriever: &str,
    grasper: &str,
    timing: Timing,
) -> EpisodeRecord {
    EpisodeRecord {
        episode_id: spec.episode_id.clone(),
        index: spec.index,
        scene: spec.scene.clone(),
        episode: spec.episode,
        seed: spec.seed,
        command: spec.command.clone(),
        verb: spec.verb.clone(),
        template: spec.template.clone(),
        command_style: spec.command_style.clone(),
        answer_class: spec.answer_class.clone(),
        answer_side: spec.answer_side,
        retriever: retriever.to_string(),
        grasper: grasper.to_string(),
        candidates: Vec::new(),
        chosen: None,
        truth: Vec::new(),
        retrieval_top1: false,
        retrieval_top2: false,
        grasp: None,
        grasp_success: false,
        end_to_end_success: false,
        failure: None,
        failure_detail: String::new(),
        sim_s: 0.0,
        timing,
    }
}

/// A record of an episode that stopped before retrieval.
fn failed_record(
    base: EpisodeRecord,
    reason: EpisodeFailure,
    detail: String,
    timing: Timing,
) -> EpisodeRecord {
    EpisodeRecord {
        failure: Some(reason),
        failure_detail: detail,
        timing,
        ..base
    }
}

/// Indices of `scores` from best to worst (ties: the earlier candidate first).
fn ranking(scores: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    order
}

/// Scores a policy gave, checked: one finite number per candidate.
fn checked_scores(scores: Vec<f64>, candidates: usize) -> Result<Vec<f64>, PolicyError> {
    if scores.len() != candidates {
        Err(PolicyError::Failed(format!(
            "{} scores for {} candidates: expected one per candidate",
            scores.len(),
            candidates
        )))
    } else if let Some(bad) = scores.iter().find(|v| !v.is_finite()) {
        Err(PolicyError::Failed(format!(
            "score {bad}: expected finite numbers"
        )))
    } else {
        Ok(scores)
    }
}

/// The crops of a rendered episode, written under the run folder: every object's record,
/// and the visible ones as candidates (with whether they afford the verb).
struct Cut {
    records: Vec<CandidateRecord>,
    candidates: Vec<(usize, bool, Candidate)>,
    truth_names: Vec<String>,
}

impl Episode {
    /// The first phase: builds and settles the episode's world, renders the camera's frame
    /// and cuts one crop per visible object (written under the run folder, with the frames
    /// when `ctx.keep_frames`). Writes the episode's ground truth to `ctx.ground_truth` when
    /// it holds a table. An episode that cannot go on is [`Setup::Finished`] with its record;
    /// an error is returned only when the run folder cannot be written.
    pub fn setup(
        spec: &EpisodeSpec,
        ctx: &EpisodeContext<'_>,
        renderer: &mut Renderer,
        retriever_name: &str,
        grasper_name: &str,
    ) -> Result<Setup, BenchError> {
        let t0 = Instant::now();
        let mut timing = Timing::default();
        let base = base_record(spec, retriever_name, grasper_name, Timing::default());
        let scene = episode_scene(ctx.scene, spec);

        // Setup: the world, settled.
        let (world, placed) =
            match World::from_scene(&scene, ctx.library, spec.seed, WorldConfig::default()) {
                Ok(w) => w,
                Err(e) => {
                    timing.setup_s = t0.elapsed().as_secs_f64();
                    timing.total_s = timing.setup_s;
                    let rec =
                        failed_record(base, EpisodeFailure::SetupFailed, e.to_string(), timing);
                    return Ok(Setup::Finished(rec));
                }
            };
        let settle_sim_s = world.time_s();
        // The robot's meshes stay uploaded across episodes (below the mark); the episode's
        // own are freed after it.
        let robot_kept = render::keep_robot_meshes(renderer, ctx.robot);
        let mesh_mark = renderer.mesh_count();
        let meshes = robot_kept
            .and_then(|()| SceneMeshes::upload(renderer, &scene, ctx.robot, &placed, &world));
        timing.setup_s = t0.elapsed().as_secs_f64();

        // Render.
        let t = Instant::now();
        let Some(cam) = scene.cameras.first() else {
            renderer.truncate_meshes(mesh_mark);
            let detail = format!("{}: the scene has no camera", scene.source.display());
            let rec = failed_record(base, EpisodeFailure::SetupFailed, detail, timing);
            return Ok(Setup::Finished(rec));
        };
        let camera = render::camera_from_scene(cam);
        let rendered = meshes.and_then(|m| {
            let draw = m.render_scene(&world);
            renderer
                .render_observation(&draw, &camera, &ctx.crop, ctx.keep_frames || ctx.full_frame)
                .map(|(f, c)| (m, f, c))
        });
        renderer.truncate_meshes(mesh_mark);
        let (meshes, frame, crops) = match rendered {
            Ok(r) => r,
            Err(e) => {
                timing.render_s = t.elapsed().as_secs_f64();
                timing.total_s = t0.elapsed().as_secs_f64();
                let detail = format!("rendering: {e}");
                let rec = failed_record(base, EpisodeFailure::SetupFailed, detail, timing);
                return Ok(Setup::Finished(rec));
            }
        };
        let objects: Vec<(String, String, u32)> = meshes
            .objects()
            .map(|o| (o.name.clone(), o.class_id.clone(), o.instance_id))
            .collect();
        let cut = cut_candidates(spec, ctx, &objects, &crops)?;
        let (rgb_png, depth_png) = write_frames(spec, ctx, frame.as_ref())?;
        timing.render_s = t.elapsed().as_secs_f64();

        let mut rec = EpisodeRecord { timing, ..base };
        rec.truth = cut.truth_names;
        if cut.candidates.is_empty() {
            rec.candidates = cut.records;
            rec.failure = Some(EpisodeFailure::NoVisibleCandidates);
            rec.failure_detail = "no object of the scene is visible from the camera".into();
            rec.sim_s = settle_sim_s;
            rec.timing.total_s = t0.elapsed().as_secs_f64();
            return Ok(Setup::Finished(rec));
        }
        let observation = Observation {
            episode_id: spec.episode_id.clone(),
            command: spec.command.clone(),
            candidates: cut.candidates.iter().map(|(_, _, c)| c.clone()).collect(),
            camera: render::camera_json(&camera),
            rgb_png,
            depth_png,
        };
        if let Some(table) = ctx.ground_truth {
            let affords = cut.candidates.iter().map(|(_, a, c)| (c.name.clone(), *a));
            table.set(&spec.episode_id, affords);
        }
        Ok(Setup::Ready(Box::new(Episode {
            spec: spec.clone(),
            scene,
            world,
            placed,
            frame,
            observation,
            slots: cut.candidates.iter().map(|(i, a, _)| (*i, *a)).collect(),
            candidates: cut.records,
            record: rec,
            settle_sim_s,
            t0,
        })))
    }

    /// What the policy is given: the command and the visible candidates (no ground truth).
    pub fn observation(&self) -> &Observation {
        &self.observation
    }

    /// The camera's frame (colour, depth in metres, instance ids), when it was drawn (frames
    /// kept, or `EpisodeContext::full_frame`).
    pub fn frame(&self) -> Option<&Frame> {
        self.frame.as_ref()
    }

    /// The episode's plan.
    pub fn spec(&self) -> &EpisodeSpec {
        &self.spec
    }

    /// How many objects the world holds, visible or not (the records' candidates).
    pub fn object_count(&self) -> usize {
        self.candidates.len()
    }

    /// For each candidate of [`Episode::observation`], its place among the world's objects
    /// (in world order, `0..object_count()`).
    pub fn candidate_objects(&self) -> Vec<usize> {
        self.slots.iter().map(|(i, _)| *i).collect()
    }

    /// The second phase: `scores` (one per candidate of [`Episode::observation`], or the
    /// policy's failure; `retrieve_s` the time it took) choose the best candidate, the
    /// `grasper` grasps it with `robot` (the scene's) and the outcome is scored. Every
    /// failure is in the returned record.
    pub fn act(
        self,
        robot: &RobotModel,
        grasper: &mut dyn Grasper,
        scores: Result<Vec<f64>, PolicyError>,
        retrieve_s: f64,
    ) -> EpisodeRecord {
        let Episode {
            spec,
            scene,
            mut world,
            placed,
            slots,
            mut candidates,
            record: mut rec,
            settle_sim_s,
            t0,
            observation,
            ..
        } = self;
        rec.timing.retrieve_s = retrieve_s;
        let truth: Vec<bool> = slots.iter().map(|(_, a)| *a).collect();
        let scores = match scores.and_then(|s| checked_scores(s, truth.len())) {
            Ok(s) => s,
            Err(e) => {
                rec.candidates = candidates;
                rec.failure = Some(e.reason());
                rec.failure_detail = e.to_string();
                rec.sim_s = settle_sim_s;
                rec.timing.total_s = t0.elapsed().as_secs_f64();
                return rec;
            }
        };
        for ((ri, _), s) in slots.iter().zip(&scores) {
            candidates[*ri].score = Some(*s);
        }
        let order = ranking(&scores);
        let best = order[0];
        rec.retrieval_top1 = truth[best];
        rec.retrieval_top2 = order.iter().take(2).any(|&i| truth[i]);
        let chosen = &observation.candidates[best];
        rec.chosen = Some(chosen.name.clone());
        rec.candidates = candidates;

        // Grasp the chosen object.
        let Some(p) = placed.iter().find(|p| p.name == chosen.name) else {
            rec.failure = Some(EpisodeFailure::SetupFailed);
            rec.failure_detail = format!("candidate {} is not in the world", chosen.name);
            return rec;
        };
        let grasp_seed = derive_seed(spec.seed, STREAM_GRASP, 0);
        let t = Instant::now();
        let outcome = grasper.grasp(
            &mut world,
            robot,
            scene.robot.world_from_base(),
            GraspTarget::from(p),
            grasp_seed,
        );
        let grasp_wall = t.elapsed().as_secs_f64();
        rec.sim_s = world.time_s();
        match outcome {
            Ok(o) => score_grasp(&mut rec, &spec, &truth, o, grasp_wall),
            Err(e) => {
                rec.timing.execute_s = grasp_wall;
                rec.failure = Some(EpisodeFailure::GraspError);
                rec.failure_detail = e.to_string();
            }
        }
        rec.timing.total_s = t0.elapsed().as_secs_f64();
        rec
    }
}

/// Saves the crop of every visible object under the episode's folder and makes the records
/// of all `objects` (name, class, instance id, in world order).
fn cut_candidates(
    spec: &EpisodeSpec,
    ctx: &EpisodeContext<'_>,
    objects: &[(String, String, u32)],
    crops: &[Crop],
) -> Result<Cut, BenchError> {
    let rel_dir = episode_dir(spec);
    let dir = ctx.run_dir.join(&rel_dir);
    std::fs::create_dir_all(&dir).map_err(|e| BenchError::io(&dir, e))?;
    let verb = spec.verb.as_str();
    let mut cut = Cut {
        records: Vec::new(),
        candidates: Vec::new(),
        truth_names: Vec::new(),
    };
    for (name, class_id, instance_id) in objects {
        let class = ctx.library.get(class_id).ok();
        let affords = class.is_some_and(|c| c.verbs.iter().any(|v| v == verb));
        let scan = class
            .filter(|c| c.scan.is_some())
            .and_then(|c| c.ycb.clone());
        if affords {
            cut.truth_names.push(name.clone());
        }
        let crop = crops.iter().find(|c| c.instance_id == *instance_id);
        let mut rec = CandidateRecord {
            name: name.clone(),
            class_id: class_id.clone(),
            scan,
            affords,
            visible: false,
            score: None,
            visible_px: crop.map_or(0, |c| c.visible_px),
            occluded_fraction: crop.map_or(1.0, |c| c.occluded_fraction),
            flagged_low_visibility: crop.is_none_or(|c| c.flagged_low_visibility),
            crop: None,
        };
        if let Some((c, img, box_px)) = crop.and_then(|c| Some((c, c.image.as_ref()?, c.box_px?))) {
            let k = cut.candidates.len();
            let rel = rel_dir.join(format!("c{k}.png"));
            let path = ctx.run_dir.join(&rel);
            img.save_with_format(&path, ImageFormat::Png)
                .map_err(|e| BenchError::io(&path, e))?;
            rec.visible = true;
            rec.crop = Some(rel_string(&rel));
            cut.candidates.push((
                cut.records.len(),
                affords,
                Candidate {
                    name: name.clone(),
                    instance_id: *instance_id,
                    crop: img.clone(),
                    crop_png: std::path::absolute(&path).unwrap_or(path),
                    box_px,
                    visible_px: c.visible_px,
                    occluded_fraction: c.occluded_fraction,
                    flagged_low_visibility: c.flagged_low_visibility,
                },
            ));
        }
        cut.records.push(rec);
    }
    Ok(cut)
}

/// Writes `rgb.png` and `depth.png` of the episode when the context keeps frames: their
/// absolute paths.
fn write_frames(
    spec: &EpisodeSpec,
    ctx: &EpisodeContext<'_>,
    frame: Option<&Frame>,
) -> Result<(Option<PathBuf>, Option<PathBuf>), BenchError> {
    let Some(frame) = frame.filter(|_| ctx.keep_frames) else {
        return Ok((None, None));
    };
    let dir = ctx.run_dir.join(episode_dir(spec));
    let p = dir.join("rgb.png");
    frame
        .rgb
        .save_with_format(&p, ImageFormat::Png)
        .map_err(|e| BenchError::io(&p, e))?;
    let rgb_png = Some(std::path::absolute(&p).unwrap_or(p));
    let p = dir.join("depth.png");
    frame
        .save_depth_png_mm(&p)
        .map_err(|e| BenchError::io(&p, e))?;
    let depth_png = Some(std::path::absolute(&p).unwrap_or(p));
    Ok((rgb_png, depth_png))
}

/// Fills the record from the grasp's outcome: success, the failure reason (the target not
/// visible, the grasp's own, the wrong object), the grasp's record.
fn score_grasp(
    rec: &mut EpisodeRecord,
    spec: &EpisodeSpec,
    truth: &[bool],
    o: GraspOutcome,
    grasp_wall: f64,
) {
    rec.timing.plan_s = o.plan_ms / 1e3;
    rec.timing.execute_s = (grasp_wall - rec.timing.plan_s).max(0.0);
    rec.grasp_success = o.success;
    rec.end_to_end_success = o.success && rec.retrieval_top1;
    if !truth.contains(&true) {
        // No visible candidate affords the verb: retrieval could not succeed, whatever
        // the grasp of the chosen object did (its outcome stays in `grasp`).
        let hidden: Vec<&str> = rec
            .candidates
            .iter()
            .filter(|c| !c.visible && rec.truth.contains(&c.name))
            .map(|c| c.name.as_str())
            .collect();
        rec.failure = Some(EpisodeFailure::TargetNotVisible);
        rec.failure_detail = format!(
            "no visible object affords \"{}\" ({} not visible from the camera); \
             the policy chose {}",
            spec.verb,
            hidden.join(", "),
            o.object
        );
    } else if let Some(f) = o.failure {
        rec.failure = Some(f.into());
        rec.failure_detail = o.detail.clone();
    } else if !rec.retrieval_top1 {
        rec.failure = Some(EpisodeFailure::WrongObject);
        rec.failure_detail = format!(
            "grasped {} ({}), which does not afford \"{}\"",
            o.object, o.class_id, spec.verb
        );
    }
    rec.grasp = Some(GraspRecord {
        object: o.object,
        class_id: o.class_id,
        success: o.success,
        failure: o.failure,
        lift_m: o.lift_m,
        lowest_above_table_m: o.lowest_above_table_m,
        sim_s: o.sim_s,
        candidates: o.candidates,
        candidate_rank: o.candidate_rank,
        approach: o.approach.map(|a| {
            serde_json::to_value(a)
                .ok()
                .and_then(|v| v.as_str().map(str::to_string))
                .unwrap_or_else(|| format!("{a:?}"))
        }),
        finger_contacts: o.finger_contacts,
        tracking_error_max_rad: o.tracking_error_max_rad,
        knocked_off: o.knocked_off,
        detail: o.detail,
    });
}

/// Runs one episode: [`Episode::setup`], the retriever's scores for its observation, and
/// [`Episode::act`]. Failures of the episode (setup, policy, grasp) are recorded in the
/// returned record; an error is returned only when the run cannot go on (the run folder
/// cannot be written).
pub fn run_episode(
    spec: &EpisodeSpec,
    ctx: &EpisodeContext<'_>,
    renderer: &mut Renderer,
    retriever: &mut dyn Retriever,
    grasper: &mut dyn Grasper,
) -> Result<EpisodeRecord, BenchError> {
    let episode = match Episode::setup(spec, ctx, renderer, &retriever.name(), &grasper.name())? {
        Setup::Finished(rec) => return Ok(rec),
        Setup::Ready(e) => e,
    };
    let t = Instant::now();
    let scores = retriever.score(episode.observation());
    let retrieve_s = t.elapsed().as_secs_f64();
    Ok(episode.act(ctx.robot, grasper, scores, retrieve_s))
}
