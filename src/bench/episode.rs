//! Episodes: which objects are on the table, which verb is asked for and how it is phrased
//! (planned up front from the scene and the seed), and running one episode end to end.

use std::path::{Path, PathBuf};
use std::time::Instant;

use image::ImageFormat;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::assets::{ObjectLibrary, RobotModel};
use crate::grasp::{GraspTarget, scene_robot};
use crate::lang::{TemplateKind, TemplateRole, render_command, templates};
use crate::model::{Side, Split};
use crate::render::{self, CropConfig, Renderer, SceneMeshes};
use crate::scene::{Candidates, CommandStyle, Scene, TemplateSet};
use crate::seed::derive_seed;
use crate::sim::{World, WorldConfig};

use super::builtin::GroundTruth;
use super::error::BenchError;
use super::policy::{Candidate, Grasper, Observation, Retriever};
use super::record::{CandidateRecord, EpisodeFailure, EpisodeRecord, GraspRecord, Timing};

const STREAM_EPISODE: u64 = 0xe915;
const STREAM_PLAN: u64 = 0x91a2;
const STREAM_GRASP: u64 = 0x6a25;

/// One planned episode: everything about it that is decided before the world is built.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeSpec {
    /// Position in the run's episode list.
    pub index: usize,
    /// Which scene of the suite (position in the run's scene list).
    pub scene_index: usize,
    /// The scene's name.
    pub scene: String,
    /// The episode's number within its scene.
    pub episode: usize,
    /// `<scene>/<episode:04>`.
    pub episode_id: String,
    /// The episode's seed (layout, instances, grasp).
    pub seed: u64,
    /// The verb asked for.
    pub verb: String,
    /// The template the command was made from.
    pub template: String,
    /// The command.
    pub command: String,
    /// `verb-only` or `noun-and-verb`.
    pub command_style: String,
    /// The classes the scene's sampled objects are drawn from in this episode (all of them
    /// are placed); empty when the scene has no `[objects.sample]`.
    pub sampled_classes: Vec<String>,
    /// The class planned as the answer (with `one-or-more`, the one the plan drew; every
    /// object that affords the verb is of an allowed class).
    #[serde(default)]
    pub answer_class: String,
    /// Its side of the class split (`None`: the split does not list it, or no split).
    #[serde(default)]
    pub answer_side: Option<Side>,
}

/// Which classes an episode may ask for (`handme bench --answers`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Answers {
    /// Any class (seen and unseen mixed).
    #[default]
    Any,
    /// Classes on the split's `train` side only (seen classes).
    Train,
    /// Classes on the split's `val` side only.
    Val,
    /// Classes on the split's `test` side only (unseen classes: the headline suite).
    Test,
}

impl Answers {
    /// The side this restricts to (`None`: any class).
    pub fn side(self) -> Option<Side> {
        match self {
            Answers::Any => None,
            Answers::Train => Some(Side::Train),
            Answers::Val => Some(Side::Val),
            Answers::Test => Some(Side::Test),
        }
    }
}

/// Which classes may answer: `answers` on `split`'s sides.
#[derive(Clone, Copy, Debug)]
pub struct AnswerRule<'a> {
    /// The class split (the official one).
    pub split: Option<&'a Split>,
    /// The side answers come from.
    pub answers: Answers,
}

impl AnswerRule<'_> {
    /// Any class may answer.
    pub const ANY: AnswerRule<'static> = AnswerRule {
        split: None,
        answers: Answers::Any,
    };

    /// Whether `class` may be the object that affords the command's verb.
    pub fn allows(&self, class: &str) -> bool {
        match self.answers.side() {
            None => true,
            Some(side) => self.split.and_then(|s| s.side(class)) == Some(side),
        }
    }

    /// The side of `class` in the split.
    pub fn side_of(&self, class: &str) -> Option<Side> {
        self.split.and_then(|s| s.side(class))
    }
}

fn style_name(s: CommandStyle) -> &'static str {
    match s {
        CommandStyle::VerbOnly => "verb-only",
        CommandStyle::NounAndVerb => "noun-and-verb",
    }
}

/// Whether `class` may be an object that affords the asked verb: one the gripper can lift
/// (the answer must be fetchable; ungraspable classes are only ever distractors) and of a
/// class the answer rule allows.
fn answerable(lib: &ObjectLibrary, class: &str, answers: &AnswerRule<'_>) -> bool {
    lib.get(class).is_ok_and(|k| k.graspable) && answers.allows(class)
}

/// A verb is a valid question for a set of classes under the candidate rule when every
/// object that affords it is answerable and their number fits the rule.
fn fits(
    lib: &ObjectLibrary,
    classes: &[&str],
    verb: &str,
    rule: Candidates,
    answers: &AnswerRule<'_>,
) -> bool {
    let pos: Vec<&str> = classes
        .iter()
        .copied()
        .filter(|c| affords(lib, c, verb))
        .collect();
    let all_graspable = pos.iter().all(|c| answerable(lib, c, answers));
    match rule {
        Candidates::ExactlyOne => pos.len() == 1 && all_graspable,
        Candidates::OneOrMore => !pos.is_empty() && all_graspable,
    }
}

fn affords(lib: &ObjectLibrary, class: &str, verb: &str) -> bool {
    lib.get(class)
        .is_ok_and(|k| k.verbs.iter().any(|v| v == verb))
}

/// The pool classes usable in an episode asking for `verb`: all but those that afford it and
/// are not answerable.
fn usable_pool<'a>(
    lib: &ObjectLibrary,
    pool: &'a [String],
    verb: &str,
    answers: &AnswerRule<'_>,
) -> Vec<&'a String> {
    pool.iter()
        .filter(|c| !affords(lib, c, verb) || answerable(lib, c, answers))
        .collect()
}

/// Plans `count` episodes of `scene` (the scene's `[episodes]` settings, `run_seed` and the
/// scene's own episode seed). For a scene with `[objects.sample]`, each episode draws a verb,
/// then the sampled classes so that the rule holds over all objects on the table (explicit
/// ones included): `exactly-one` (one object affords the verb, like the paper's tasks) or
/// `one-or-more` (like its robot demo). The object that affords it is always graspable and of
/// a class `answers` allows. A scene with explicit objects only asks for verbs that fit its
/// objects.
pub fn plan_scene_episodes(
    scene: &Scene,
    scene_index: usize,
    lib: &ObjectLibrary,
    run_seed: u64,
    count: usize,
    first_index: usize,
    answers: &AnswerRule<'_>,
) -> Result<Vec<EpisodeSpec>, BenchError> {
    let eps = &scene.episodes;
    let file = scene.source.display().to_string();
    let bad = |message: String| BenchError::Scene {
        file: file.clone(),
        message,
    };
    let explicit: Vec<&str> = scene
        .objects
        .placed
        .iter()
        .map(|p| p.class.as_str())
        .collect();
    for c in &explicit {
        lib.get(c)
            .map_err(|e| bad(format!("objects.placed: {e}")))?;
    }
    let pool: Vec<String> = scene
        .objects
        .sample
        .as_ref()
        .map(|s| s.pool.clone())
        .unwrap_or_default();
    for c in &pool {
        lib.get(c)
            .map_err(|e| bad(format!("objects.sample.pool: {e}")))?;
    }
    let n_sample = scene.objects.sample.as_ref().map_or(0, |s| s.count);

    // Every verb any object of the scene affords, sorted.
    let mut verbs: Vec<String> = explicit
        .iter()
        .map(|c| c.to_string())
        .chain(pool.iter().cloned())
        .filter_map(|c| lib.get(&c).ok().map(|k| k.verbs.clone()))
        .flatten()
        .collect();
    verbs.sort();
    verbs.dedup();

    // The verbs for which a table can be drawn at all.
    let possible: Vec<String> = verbs
        .into_iter()
        .filter(|v| {
            if n_sample == 0 {
                return fits(lib, &explicit, v, eps.candidates, answers);
            }
            let explicit_pos: Vec<&str> = explicit
                .iter()
                .copied()
                .filter(|c| affords(lib, c, v))
                .collect();
            if explicit_pos.iter().any(|c| !answerable(lib, c, answers)) {
                return false;
            }
            let usable = usable_pool(lib, &pool, v, answers);
            let pool_pos = usable.iter().filter(|c| affords(lib, c, v)).count();
            let pool_neg = usable.len() - pool_pos;
            match eps.candidates {
                Candidates::ExactlyOne => match explicit_pos.len() {
                    0 => pool_pos >= 1 && pool_neg >= n_sample - 1,
                    1 => pool_neg >= n_sample,
                    _ => false,
                },
                Candidates::OneOrMore => {
                    (!explicit_pos.is_empty() || pool_pos >= 1) && usable.len() >= n_sample
                }
            }
        })
        .collect();
    if possible.is_empty() {
        return Err(BenchError::NoAnswer {
            file: file.clone(),
            message: format!(
                "no verb can be asked for under candidates = {:?}{}: expected objects of which \
                 {} affords a verb (and is graspable{})",
                eps.candidates,
                answers.answers.side().map_or(String::new(), |s| format!(
                    " with answers from the `{s}` classes"
                )),
                match eps.candidates {
                    Candidates::ExactlyOne => "exactly one",
                    Candidates::OneOrMore => "at least one",
                },
                answers
                    .answers
                    .side()
                    .map_or(String::new(), |s| format!(" and of a `{s}` class"))
            ),
        });
    }

    let kind = match eps.command_style {
        CommandStyle::VerbOnly => TemplateKind::VerbOnly,
        CommandStyle::NounAndVerb => TemplateKind::NounAndVerb,
    };
    let role = match eps.templates {
        TemplateSet::Train => TemplateRole::Train,
        TemplateSet::Eval => TemplateRole::HeldOut,
        TemplateSet::All => TemplateRole::All,
    };
    let phrasings = templates(kind, role);
    let scene_seed = derive_seed(run_seed, STREAM_EPISODE, eps.seed);

    let mut out = Vec::with_capacity(count);
    for k in 0..count {
        let seed = derive_seed(scene_seed, STREAM_EPISODE, k as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(seed, STREAM_PLAN, 0));
        let verb = possible[rng.random_range(0..possible.len())].clone();
        let mut sampled = Vec::new();
        let positive: String;
        if n_sample == 0 {
            let mut pos: Vec<&str> = explicit
                .iter()
                .copied()
                .filter(|c| affords(lib, c, &verb) && answerable(lib, c, answers))
                .collect();
            pos.sort();
            positive = pos[rng.random_range(0..pos.len())].to_string();
        } else {
            let explicit_pos: Vec<&str> = explicit
                .iter()
                .copied()
                .filter(|c| affords(lib, c, &verb))
                .collect();
            let usable = usable_pool(lib, &pool, &verb, answers);
            let mut pos: Vec<&String> = usable
                .iter()
                .copied()
                .filter(|c| affords(lib, c, &verb))
                .collect();
            if let Some(p) = explicit_pos.first() {
                positive = p.to_string();
            } else {
                // Planning kept only verbs with a usable positive in the pool.
                if pos.is_empty() {
                    return Err(bad(format!(
                        "no graspable class of the pool affords {verb:?}"
                    )));
                }
                let p = pos.remove(rng.random_range(0..pos.len()));
                positive = p.clone();
                sampled.push(p.clone());
            }
            let rest = n_sample - sampled.len();
            let mut others: Vec<&String> = usable
                .iter()
                .copied()
                .filter(|c| !sampled.contains(c))
                .filter(|c| eps.candidates == Candidates::OneOrMore || !affords(lib, c, &verb))
                .collect();
            others.sort();
            others.dedup();
            others.shuffle(&mut rng);
            sampled.extend(others.into_iter().take(rest).cloned());
            sampled.shuffle(&mut rng);
        }
        let template = phrasings[rng.random_range(0..phrasings.len())].to_string();
        let noun = lib
            .get(&positive)
            .ok()
            .and_then(|c| {
                (!c.nouns.is_empty()).then(|| c.nouns[rng.random_range(0..c.nouns.len())].clone())
            })
            .unwrap_or_else(|| positive.replace('_', " "));
        let command = render_command(&template, &verb, &noun);
        out.push(EpisodeSpec {
            index: first_index + k,
            scene_index,
            scene: scene.name.clone(),
            episode: k,
            episode_id: format!("{}/{k:04}", scene.name),
            seed,
            verb,
            template,
            command,
            command_style: style_name(eps.command_style).to_string(),
            sampled_classes: sampled,
            answer_side: answers.side_of(&positive),
            answer_class: positive,
        });
    }
    Ok(out)
}

/// The scene of one episode: the scene with its sample pool replaced by the episode's
/// classes (all of them placed).
pub fn episode_scene(scene: &Scene, spec: &EpisodeSpec) -> Scene {
    let mut s = scene.clone();
    if let Some(sample) = s.objects.sample.as_mut() {
        sample.pool = spec.sampled_classes.clone();
        sample.count = spec.sampled_classes.len();
    }
    s
}

/// What an episode needs besides its spec: the loaded scene and robot, the library, the
/// renderer and policies of the worker, where to write, and the crop settings.
pub struct EpisodeContext<'a> {
    /// The episode's scene (as loaded).
    pub scene: &'a Scene,
    /// The scene's robot.
    pub robot: &'a RobotModel,
    /// The object library.
    pub library: &'a ObjectLibrary,
    /// The run folder (crops go under `episodes/`).
    pub run_dir: &'a Path,
    /// Crop settings.
    pub crop: CropConfig,
    /// Write `rgb.png` and `depth.png` of each episode (external policies get their paths).
    pub keep_frames: bool,
    /// Where the episode's ground truth is written before the retriever scores: the table
    /// an [`crate::bench::OracleRetriever`] reads (`None` for other retrievers).
    pub ground_truth: Option<&'a GroundTruth>,
}

/// The folder of an episode's files, relative to the run folder.
pub fn episode_dir(spec: &EpisodeSpec) -> PathBuf {
    PathBuf::from("episodes")
        .join(&spec.scene)
        .join(format!("{:04}", spec.episode))
}

fn rel_string(p: &Path) -> String {
    p.components()
        .map(|c| c.as_os_str().to_string_lossy().to_string())
        .collect::<Vec<_>>()
        .join("/")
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
    spec: &EpisodeSpec,
    retriever: &str,
    grasper: &str,
    reason: EpisodeFailure,
    detail: String,
    timing: Timing,
) -> EpisodeRecord {
    EpisodeRecord {
        failure: Some(reason),
        failure_detail: detail,
        ..base_record(spec, retriever, grasper, timing)
    }
}

/// Indices of `scores` from best to worst (ties: the earlier candidate first).
fn ranking(scores: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..scores.len()).collect();
    order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]).then(a.cmp(&b)));
    order
}

/// Runs one episode: builds and settles the world, renders the frame and crops, asks the
/// retriever, grasps the best candidate with the grasper and scores the outcome. Failures of
/// the episode (setup, policy, grasp) are recorded in the returned record; an error is
/// returned only when the run cannot go on (the run folder cannot be written).
pub fn run_episode(
    spec: &EpisodeSpec,
    ctx: &EpisodeContext<'_>,
    renderer: &mut Renderer,
    retriever: &mut dyn Retriever,
    grasper: &mut dyn Grasper,
) -> Result<EpisodeRecord, BenchError> {
    let t0 = Instant::now();
    let mut timing = Timing::default();
    let rname = retriever.name();
    let gname = grasper.name();
    let scene = episode_scene(ctx.scene, spec);

    // Setup: the world, settled.
    let (mut world, placed) =
        match World::from_scene(&scene, ctx.library, spec.seed, WorldConfig::default()) {
            Ok(w) => w,
            Err(e) => {
                timing.setup_s = t0.elapsed().as_secs_f64();
                timing.total_s = timing.setup_s;
                return Ok(failed_record(
                    spec,
                    &rname,
                    &gname,
                    EpisodeFailure::SetupFailed,
                    e.to_string(),
                    timing,
                ));
            }
        };
    let settle_sim_s = world.time_s();
    let mesh_mark = renderer.mesh_count();
    let meshes = SceneMeshes::upload(renderer, &scene, ctx.robot, &placed, &world);
    timing.setup_s = t0.elapsed().as_secs_f64();

    // Render.
    let t = Instant::now();
    let Some(cam) = scene.cameras.first() else {
        renderer.truncate_meshes(mesh_mark);
        return Ok(failed_record(
            spec,
            &rname,
            &gname,
            EpisodeFailure::SetupFailed,
            format!("{}: the scene has no camera", scene.source.display()),
            timing,
        ));
    };
    let camera = render::camera_from_scene(cam);
    let rendered = meshes.and_then(|m| {
        let draw = m.render_scene(&world);
        renderer
            .render_observation(&draw, &camera, &ctx.crop, ctx.keep_frames)
            .map(|(f, c)| (m, f, c))
    });
    renderer.truncate_meshes(mesh_mark);
    let (meshes, frame, crops) = match rendered {
        Ok(r) => r,
        Err(e) => {
            timing.render_s = t.elapsed().as_secs_f64();
            timing.total_s = t0.elapsed().as_secs_f64();
            return Ok(failed_record(
                spec,
                &rname,
                &gname,
                EpisodeFailure::SetupFailed,
                format!("rendering: {e}"),
                timing,
            ));
        }
    };
    let rel_dir = episode_dir(spec);
    let dir = ctx.run_dir.join(&rel_dir);
    std::fs::create_dir_all(&dir).map_err(|e| BenchError::io(&dir, e))?;
    let verb = spec.verb.as_str();
    let mut records = Vec::new();
    let mut candidates = Vec::new();
    let mut truth_names = Vec::new();
    for o in meshes.objects() {
        let class = ctx.library.get(&o.class_id).ok();
        let affords = class.is_some_and(|c| c.verbs.iter().any(|v| v == verb));
        let scan = class
            .filter(|c| c.scan.is_some())
            .and_then(|c| c.ycb.clone());
        if affords {
            truth_names.push(o.name.clone());
        }
        let crop = crops.iter().find(|c| c.instance_id == o.instance_id);
        let mut rec = CandidateRecord {
            name: o.name.clone(),
            class_id: o.class_id.clone(),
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
            let k = candidates.len();
            let rel = rel_dir.join(format!("c{k}.png"));
            let path = ctx.run_dir.join(&rel);
            img.save_with_format(&path, ImageFormat::Png)
                .map_err(|e| BenchError::io(&path, e))?;
            rec.visible = true;
            rec.crop = Some(rel_string(&rel));
            candidates.push((
                records.len(),
                affords,
                Candidate {
                    name: o.name.clone(),
                    instance_id: o.instance_id,
                    crop: img.clone(),
                    crop_png: std::path::absolute(&path).unwrap_or(path),
                    box_px,
                    visible_px: c.visible_px,
                    occluded_fraction: c.occluded_fraction,
                    flagged_low_visibility: c.flagged_low_visibility,
                },
            ));
        }
        records.push(rec);
    }
    let (mut rgb_png, mut depth_png) = (None, None);
    if let Some(frame) = &frame {
        let p = dir.join("rgb.png");
        frame
            .rgb
            .save_with_format(&p, ImageFormat::Png)
            .map_err(|e| BenchError::io(&p, e))?;
        rgb_png = Some(std::path::absolute(&p).unwrap_or(p));
        let p = dir.join("depth.png");
        frame
            .save_depth_png_mm(&p)
            .map_err(|e| BenchError::io(&p, e))?;
        depth_png = Some(std::path::absolute(&p).unwrap_or(p));
    }
    timing.render_s = t.elapsed().as_secs_f64();

    let mut rec = base_record(spec, &rname, &gname, timing);
    rec.truth = truth_names;
    if candidates.is_empty() {
        rec.candidates = records;
        rec.failure = Some(EpisodeFailure::NoVisibleCandidates);
        rec.failure_detail = "no object of the scene is visible from the camera".into();
        rec.sim_s = settle_sim_s;
        rec.timing.total_s = t0.elapsed().as_secs_f64();
        return Ok(rec);
    }

    // Retrieve.
    let t = Instant::now();
    let obs = Observation {
        episode_id: spec.episode_id.clone(),
        command: spec.command.clone(),
        candidates: candidates.iter().map(|(_, _, c)| c.clone()).collect(),
        camera: render::camera_json(&camera),
        rgb_png,
        depth_png,
    };
    let truth: Vec<bool> = candidates.iter().map(|(_, a, _)| *a).collect();
    if let Some(table) = ctx.ground_truth {
        let affords = candidates.iter().map(|(_, a, c)| (c.name.clone(), *a));
        table.set(&spec.episode_id, affords);
    }
    let scores = retriever.score(&obs).and_then(|s| {
        if s.len() != truth.len() {
            Err(super::PolicyError::Failed(format!(
                "{} scores for {} candidates: expected one per candidate",
                s.len(),
                truth.len()
            )))
        } else if let Some(bad) = s.iter().find(|v| !v.is_finite()) {
            Err(super::PolicyError::Failed(format!(
                "score {bad}: expected finite numbers"
            )))
        } else {
            Ok(s)
        }
    });
    rec.timing.retrieve_s = t.elapsed().as_secs_f64();
    let scores = match scores {
        Ok(s) => s,
        Err(e) => {
            rec.candidates = records;
            rec.failure = Some(e.reason());
            rec.failure_detail = e.to_string();
            rec.sim_s = settle_sim_s;
            rec.timing.total_s = t0.elapsed().as_secs_f64();
            return Ok(rec);
        }
    };
    for ((ri, _, _), s) in candidates.iter().zip(&scores) {
        records[*ri].score = Some(*s);
    }
    let order = ranking(&scores);
    let best = order[0];
    rec.retrieval_top1 = truth[best];
    rec.retrieval_top2 = order.iter().take(2).any(|&i| truth[i]);
    let (_, _, chosen) = &candidates[best];
    rec.chosen = Some(chosen.name.clone());
    rec.candidates = records;

    // Grasp the chosen object.
    let Some(p) = placed.iter().find(|p| p.name == chosen.name) else {
        rec.failure = Some(EpisodeFailure::SetupFailed);
        rec.failure_detail = format!("candidate {} is not in the world", chosen.name);
        return Ok(rec);
    };
    let grasp_seed = derive_seed(spec.seed, STREAM_GRASP, 0);
    let t = Instant::now();
    let outcome = grasper.grasp(
        &mut world,
        ctx.robot,
        scene.robot.world_from_base(),
        GraspTarget::from(p),
        grasp_seed,
    );
    let grasp_wall = t.elapsed().as_secs_f64();
    rec.sim_s = world.time_s();
    match outcome {
        Ok(o) => {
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
        Err(e) => {
            rec.timing.execute_s = grasp_wall;
            rec.failure = Some(EpisodeFailure::GraspError);
            rec.failure_detail = e.to_string();
        }
    }
    rec.timing.total_s = t0.elapsed().as_secs_f64();
    Ok(rec)
}

/// The robot of a scene, for [`EpisodeContext::robot`].
pub fn load_scene_robot(scene: &Scene) -> Result<RobotModel, BenchError> {
    scene_robot(scene).map_err(|e| BenchError::Scene {
        file: scene.robot_urdf.display().to_string(),
        message: e.to_string(),
    })
}
