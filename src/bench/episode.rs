//! Episodes: which objects are on the table, which verb is asked for and how it is phrased
//! (planned up front from the scene and the seed), and what running one needs
//! ([`EpisodeContext`]); the run itself is in `phases.rs`.

use std::path::{Path, PathBuf};

use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::assets::{ObjectLibrary, RobotModel};
use crate::grasp::scene_robot;
use crate::lang::{TemplateKind, TemplateRole, render_command, templates};
use crate::model::{Side, Split};
use crate::render::CropConfig;
use crate::scene::{Candidates, CommandStyle, Episodes, Scene, TemplateSet};
use crate::seed::derive_seed;

use super::builtin::GroundTruth;
use super::error::BenchError;

const STREAM_EPISODE: u64 = 0xe915;
const STREAM_PLAN: u64 = 0x91a2;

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
    let objects = SceneObjects::of(scene, lib, &file)?;
    let possible = objects.possible_verbs(lib, eps.candidates, answers);
    if possible.is_empty() {
        return Err(no_verb_error(file, eps.candidates, answers));
    }
    let phrasings = phrasings(eps);
    let scene_seed = derive_seed(run_seed, STREAM_EPISODE, eps.seed);

    let mut out = Vec::with_capacity(count);
    for k in 0..count {
        let seed = derive_seed(scene_seed, STREAM_EPISODE, k as u64);
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(seed, STREAM_PLAN, 0));
        let verb = possible[rng.random_range(0..possible.len())].clone();
        let (positive, sampled) =
            objects.draw(lib, &verb, eps.candidates, answers, &mut rng, &file)?;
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

/// The phrasings an episode's command is drawn from: the scene's command style and
/// template set.
fn phrasings(eps: &Episodes) -> &'static [&'static str] {
    let kind = match eps.command_style {
        CommandStyle::VerbOnly => TemplateKind::VerbOnly,
        CommandStyle::NounAndVerb => TemplateKind::NounAndVerb,
    };
    let role = match eps.templates {
        TemplateSet::Train => TemplateRole::Train,
        TemplateSet::Eval => TemplateRole::HeldOut,
        TemplateSet::All => TemplateRole::All,
    };
    templates(kind, role)
}

/// The error of a scene none of whose verbs can be asked for under its `candidates` rule
/// and the run's answers.
fn no_verb_error(file: String, candidates: Candidates, answers: &AnswerRule<'_>) -> BenchError {
    BenchError::NoAnswer {
        file,
        message: format!(
            "no verb can be asked for under candidates = {:?}{}: expected objects of which \
             {} affords a verb (and is graspable{})",
            candidates,
            answers.answers.side().map_or(String::new(), |s| format!(
                " with answers from the `{s}` classes"
            )),
            match candidates {
                Candidates::ExactlyOne => "exactly one",
                Candidates::OneOrMore => "at least one",
            },
            answers
                .answers
                .side()
                .map_or(String::new(), |s| format!(" and of a `{s}` class"))
        ),
    }
}

/// The objects of a scene that episodes are planned from: its placed classes and its
/// sample pool (all checked to be in the library).
struct SceneObjects<'a> {
    /// The classes of `[[objects.placed]]`, in order.
    explicit: Vec<&'a str>,
    /// The classes of `[objects.sample] pool`.
    pool: Vec<String>,
    /// How many pool classes each episode samples (0: none).
    n_sample: usize,
}

impl<'a> SceneObjects<'a> {
    /// The objects of `scene`; an unknown class is an error naming `file` and the field.
    fn of(scene: &'a Scene, lib: &ObjectLibrary, file: &str) -> Result<Self, BenchError> {
        let bad = |message: String| BenchError::Scene {
            file: file.to_string(),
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

        Ok(Self {
            explicit,
            pool,
            n_sample,
        })
    }

    /// The verbs any object of the scene affords for which a table can be drawn at all,
    /// sorted.
    fn possible_verbs(
        &self,
        lib: &ObjectLibrary,
        candidates: Candidates,
        answers: &AnswerRule<'_>,
    ) -> Vec<String> {
        let mut verbs: Vec<String> = self
            .explicit
            .iter()
            .map(|c| c.to_string())
            .chain(self.pool.iter().cloned())
            .filter_map(|c| lib.get(&c).ok().map(|k| k.verbs.clone()))
            .flatten()
            .collect();
        verbs.sort();
        verbs.dedup();
        verbs
            .into_iter()
            .filter(|v| self.verb_possible(lib, v, candidates, answers))
            .collect()
    }

    /// Whether a table asking for `v` can be drawn: the objects that afford it are
    /// answerable and the pool has enough of the right kinds for the `candidates` rule.
    fn verb_possible(
        &self,
        lib: &ObjectLibrary,
        v: &str,
        candidates: Candidates,
        answers: &AnswerRule<'_>,
    ) -> bool {
        let (explicit, pool, n_sample) = (&self.explicit, &self.pool, self.n_sample);
        if n_sample == 0 {
            return fits(lib, explicit, v, candidates, answers);
        }
        let explicit_pos: Vec<&str> = explicit
            .iter()
            .copied()
            .filter(|c| affords(lib, c, v))
            .collect();
        if explicit_pos.iter().any(|c| !answerable(lib, c, answers)) {
            return false;
        }
        let usable = usable_pool(lib, pool, v, answers);
        let pool_pos = usable.iter().filter(|c| affords(lib, c, v)).count();
        let pool_neg = usable.len() - pool_pos;
        match candidates {
            Candidates::ExactlyOne => match explicit_pos.len() {
                0 => pool_pos >= 1 && pool_neg >= n_sample - 1,
                1 => pool_neg >= n_sample,
                _ => false,
            },
            Candidates::OneOrMore => {
                (!explicit_pos.is_empty() || pool_pos >= 1) && usable.len() >= n_sample
            }
        }
    }

    /// Draws an episode's objects for `verb`: the answer class (an explicit object that
    /// affords it, else one drawn from the pool) and the sampled classes, from `rng`.
    fn draw(
        &self,
        lib: &ObjectLibrary,
        verb: &str,
        candidates: Candidates,
        answers: &AnswerRule<'_>,
        rng: &mut ChaCha8Rng,
        file: &str,
    ) -> Result<(String, Vec<String>), BenchError> {
        let (explicit, pool, n_sample) = (&self.explicit, &self.pool, self.n_sample);
        let mut sampled = Vec::new();
        let positive: String;
        if n_sample == 0 {
            let mut pos: Vec<&str> = explicit
                .iter()
                .copied()
                .filter(|c| affords(lib, c, verb) && answerable(lib, c, answers))
                .collect();
            pos.sort();
            positive = pos[rng.random_range(0..pos.len())].to_string();
        } else {
            let explicit_pos: Vec<&str> = explicit
                .iter()
                .copied()
                .filter(|c| affords(lib, c, verb))
                .collect();
            let usable = usable_pool(lib, pool, verb, answers);
            let mut pos: Vec<&String> = usable
                .iter()
                .copied()
                .filter(|c| affords(lib, c, verb))
                .collect();
            if let Some(p) = explicit_pos.first() {
                positive = p.to_string();
            } else {
                // Planning kept only verbs with a usable positive in the pool.
                if pos.is_empty() {
                    return Err(BenchError::Scene {
                        file: file.to_string(),
                        message: format!("no graspable class of the pool affords {verb:?}"),
                    });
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
                .filter(|c| candidates == Candidates::OneOrMore || !affords(lib, c, verb))
                .collect();
            others.sort();
            others.dedup();
            others.shuffle(rng);
            sampled.extend(others.into_iter().take(rest).cloned());
            sampled.shuffle(rng);
        }
        Ok((positive, sampled))
    }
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
    /// Draw the camera's full frame even when frames are not kept, for a caller that reads
    /// [`crate::bench::Episode::frame`] (the Python environment). Otherwise, without
    /// `keep_frames`, only the crop windows are drawn.
    pub full_frame: bool,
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

pub(super) fn rel_string(p: &Path) -> String {
    p.components()
        .map(|c| c.as_os_str().to_string_lossy().to_string())
        .collect::<Vec<_>>()
        .join("/")
}

/// The robot of a scene, for [`EpisodeContext::robot`].
pub fn load_scene_robot(scene: &Scene) -> Result<RobotModel, BenchError> {
    scene_robot(scene).map_err(|e| BenchError::Scene {
        file: scene.robot_urdf.display().to_string(),
        message: e.to_string(),
    })
}
