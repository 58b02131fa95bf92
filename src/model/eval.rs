//! The paper's evaluation protocol: tasks of one command and five candidates of five distinct
//! classes (one affords the verb, four do not), top-1 and top-2 accuracy averaged over runs
//! with the standard error, the random baseline, and a per-verb table.

use std::collections::{BTreeMap, BTreeSet, HashMap};

use burn::config::Config;
use image::RgbImage;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::crops::{crop_seed, fetch_crops};
use super::data::{choose, shuffle, sub_seed};
use super::inference::dot;
use super::split::{VerbTwin, content_tokens, shared_tokens, verb_twins};
use super::{ClassRecord, CropSource, EmbeddingModel, ModelError};
use crate::lang::{TemplateKind, TemplateRole, render_command, templates};

/// Candidates per task (the paper's protocol).
pub const CANDIDATES: usize = 5;

/// Which evaluation setting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EvalSplit {
    /// Held-out classes, held-out verb-only phrasings.
    Unseen,
    /// Held-out classes, held-out noun-and-verb phrasings naming the target with its noun
    /// (a noun never seen in training).
    UnseenNouns,
    /// Another image distribution (real YCB scans) with verb-only phrasings; the caller gives
    /// its classes and crop source.
    Ycb,
}

impl EvalSplit {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            EvalSplit::Unseen => "unseen",
            EvalSplit::UnseenNouns => "unseen-nouns",
            EvalSplit::Ycb => "ycb",
        }
    }
}

impl std::str::FromStr for EvalSplit {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "unseen" => Ok(EvalSplit::Unseen),
            "unseen-nouns" => Ok(EvalSplit::UnseenNouns),
            "ycb" => Ok(EvalSplit::Ycb),
            _ => Err(format!(
                "unknown split {s:?}: expected unseen, unseen-nouns or ycb"
            )),
        }
    }
}

/// Evaluation settings.
#[derive(Config, Debug)]
pub struct EvalConfig {
    /// Independent runs (fresh commands, distractors, crops and positions) (default: 5).
    #[config(default = 5)]
    pub runs: usize,
    /// Seed of every random choice (default: 0).
    #[config(default = 0)]
    pub seed: u64,
    /// Crops fetched per class; each task candidate uses one at random (default: 4).
    #[config(default = 4)]
    pub crops_per_class: usize,
    /// Example successes and as many failures kept for the contact sheet (default: 6).
    #[config(default = 6)]
    pub examples: usize,
}

/// One retrieval task.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Task {
    /// The command text.
    pub command: String,
    /// The command's verb.
    pub verb: String,
    /// The noun in the command, for noun-and-verb commands.
    pub noun: Option<String>,
    /// Candidate classes (indices into the evaluated classes), five distinct ones.
    pub candidates: Vec<usize>,
    /// The crop index of each candidate.
    pub crops: Vec<usize>,
    /// Position in `candidates` of the one that affords the verb.
    pub correct: usize,
}

/// One row of the per-verb table (pooled over runs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VerbRow {
    /// The verb.
    pub verb: String,
    /// Tasks with this verb, over all runs.
    pub tasks: usize,
    /// Top-1 accuracy.
    pub top1: f64,
    /// Top-2 accuracy.
    pub top2: f64,
}

/// An evaluated task kept for the contact sheet.
#[derive(Debug, Clone)]
pub struct EvalExample {
    /// The command text.
    pub command: String,
    /// The command's verb.
    pub verb: String,
    /// Candidate class ids.
    pub candidates: Vec<String>,
    /// The candidates' crops.
    pub crops: Vec<RgbImage>,
    /// The candidates' scores.
    pub scores: Vec<f32>,
    /// Position of the right candidate.
    pub correct: usize,
    /// Position of the highest-scoring candidate.
    pub chosen: usize,
}

/// The result of [`evaluate`] (the JSON of `handme eval`).
#[derive(Debug, Clone, Serialize)]
pub struct EvalReport {
    /// `unseen`, `unseen-nouns` or `ycb`.
    pub split: String,
    /// Runs averaged.
    pub runs: usize,
    /// Tasks per run (one per evaluated class and verb it affords).
    pub tasks: usize,
    /// Mean top-1 accuracy over runs.
    pub top1: f64,
    /// Standard error of top-1 over runs (0 for one run).
    pub top1_se: f64,
    /// Mean top-2 accuracy over runs.
    pub top2: f64,
    /// Standard error of top-2 over runs.
    pub top2_se: f64,
    /// Chance top-1 with five candidates: 1/5.
    pub random_top1: f64,
    /// Chance top-2 with five candidates: 2/5.
    pub random_top2: f64,
    /// Accuracy per verb, sorted by verb.
    pub per_verb: Vec<VerbRow>,
    /// (class, verb) pairs without a task: fewer than four classes lack the verb.
    pub skipped_pairs: usize,
    /// Verbs of the evaluated classes that no training class affords: their tasks cannot be
    /// answered from training and are excluded (counted in `uncovered_pairs`).
    pub uncovered_verbs: Vec<String>,
    /// (class, verb) pairs excluded because no training class affords the verb.
    pub uncovered_pairs: usize,
    /// For `unseen-nouns`: (class, verb) pairs excluded because every noun of the class has a
    /// content token the model's vocabulary knows.
    pub known_noun_pairs: usize,
    /// For `unseen-nouns`: the fraction of tasks whose noun's content tokens are all out of
    /// the vocabulary (1.0 by construction).
    pub unknown_noun_fraction: Option<f64>,
    /// Each evaluated class's nearest training class by verb set.
    pub twins: Vec<VerbTwin>,
    /// Top-1 (pooled over runs) on tasks whose answer class has a training class with the
    /// identical verb set, and their number.
    pub top1_with_twin: Option<f64>,
    /// Tasks (over all runs) whose answer class has an identical-verb-set training twin.
    pub tasks_with_twin: usize,
    /// Top-1 (pooled over runs) on the other tasks.
    pub top1_without_twin: Option<f64>,
    /// Tasks (over all runs) whose answer class has no identical-verb-set training twin.
    pub tasks_without_twin: usize,
    /// Example successes and failures (for [`super::write_contact_sheet`]); not serialised.
    #[serde(skip)]
    pub examples: Vec<EvalExample>,
}

/// Which (class, verb) pairs may become tasks, beyond the five-candidate rule.
#[derive(Debug, Clone, Default)]
pub struct TaskRules {
    /// Verbs some training class affords; a pair with another verb is excluded and counted
    /// (`None`: every verb is answerable).
    pub trained_verbs: Option<BTreeSet<String>>,
    /// Tokens the model knows; for `unseen-nouns`, a noun is used only when it has content
    /// tokens and none of them is known (`None`: every noun is used).
    pub known_tokens: Option<BTreeSet<String>>,
}

impl TaskRules {
    /// The rules for a model trained on `train` with vocabulary `known_tokens`.
    pub fn for_training(train: &[ClassRecord], known_tokens: BTreeSet<String>) -> Self {
        Self {
            trained_verbs: Some(train.iter().flat_map(|c| c.verbs.clone()).collect()),
            known_tokens: Some(known_tokens),
        }
    }

    fn verb_ok(&self, verb: &str) -> bool {
        self.trained_verbs.as_ref().is_none_or(|v| v.contains(verb))
    }

    /// The nouns of `class` a noun-and-verb task may use.
    fn nouns<'a>(&self, class: &'a ClassRecord) -> Vec<&'a String> {
        let shared = shared_tokens();
        class
            .nouns
            .iter()
            .filter(|n| {
                let content = content_tokens(n, shared);
                match &self.known_tokens {
                    None => true,
                    Some(known) => {
                        !content.is_empty() && content.iter().all(|t| !known.contains(t))
                    }
                }
            })
            .collect()
    }
}

/// The tasks of one run and the pairs left out.
#[derive(Debug, Clone, Default)]
pub struct TaskPlan {
    /// The tasks.
    pub tasks: Vec<Task>,
    /// Pairs without four classes that lack the verb.
    pub skipped_pairs: usize,
    /// Pairs whose verb no training class affords.
    pub uncovered_pairs: usize,
    /// `unseen-nouns` pairs whose class has no unknown noun.
    pub known_noun_pairs: usize,
}

/// The tasks of one run over `classes`, drawn from `seed`: for each class (in order) and each
/// verb it affords (in order) that `rules` allow, a held-out phrasing of the split's kind, the
/// class and four distinct classes that do not afford the verb, in random positions, each
/// with a random crop index below `crops_per_class`.
pub fn make_tasks(
    split: EvalSplit,
    classes: &[ClassRecord],
    crops_per_class: usize,
    seed: u64,
    rules: &TaskRules,
) -> TaskPlan {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let kind = match split {
        EvalSplit::UnseenNouns => TemplateKind::NounAndVerb,
        EvalSplit::Unseen | EvalSplit::Ycb => TemplateKind::VerbOnly,
    };
    let phrasings = templates(kind, TemplateRole::HeldOut);
    let mut plan = TaskPlan::default();
    for (p, class) in classes.iter().enumerate() {
        let mut verbs = class.verbs.clone();
        verbs.sort();
        verbs.dedup();
        let nouns = rules.nouns(class);
        for verb in verbs {
            if !rules.verb_ok(&verb) {
                plan.uncovered_pairs += 1;
                continue;
            }
            let mut others: Vec<usize> = (0..classes.len())
                .filter(|&k| !classes[k].affords(&verb))
                .collect();
            let noun = match kind {
                TemplateKind::NounAndVerb => match choose(&nouns, &mut rng) {
                    Some(n) => Some((*n).clone()),
                    None => {
                        plan.known_noun_pairs += 1;
                        continue;
                    }
                },
                TemplateKind::VerbOnly => None,
            };
            if others.len() < CANDIDATES - 1 {
                plan.skipped_pairs += 1;
                continue;
            }
            shuffle(&mut others, &mut rng);
            let mut candidates = vec![p];
            candidates.extend_from_slice(&others[..CANDIDATES - 1]);
            shuffle(&mut candidates, &mut rng);
            let correct = candidates.iter().position(|&c| c == p).unwrap_or(0);
            let template = choose(phrasings, &mut rng).copied().unwrap_or("{verb}");
            let command = render_command(template, &verb, noun.as_deref().unwrap_or(""));
            let crops = candidates
                .iter()
                .map(|_| rand::RngExt::random_range(&mut rng, 0..crops_per_class.max(1)))
                .collect();
            plan.tasks.push(Task {
                command,
                verb,
                noun,
                candidates,
                crops,
                correct,
            });
        }
    }
    plan
}

/// Rank of the right candidate (0 = best); ties go to the earlier position, as for the
/// chosen one.
fn rank(scores: &[f32], correct: usize) -> usize {
    let s = scores[correct];
    scores
        .iter()
        .enumerate()
        .filter(|&(j, &x)| x > s || (x == s && j < correct))
        .count()
}

fn mean_se(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    if xs.len() < 2 {
        return (mean, 0.0);
    }
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// Tallies of one evaluation, pooled over runs where the report pools them.
#[derive(Default)]
struct Tally {
    run_top1: Vec<f64>,
    run_top2: Vec<f64>,
    per_verb: BTreeMap<String, (usize, usize, usize)>,
    nouns_total: usize,
    nouns_unknown: usize,
    twin: (usize, usize),
    no_twin: (usize, usize),
    successes: Vec<EvalExample>,
    failures: Vec<EvalExample>,
}

/// Per class, a run's crops and their embeddings.
type RunCrops = (Vec<Vec<RgbImage>>, Vec<Vec<Vec<f32>>>);

/// The crops of one run for every class and their embeddings.
fn run_crops(
    model: &EmbeddingModel,
    classes: &[ClassRecord],
    crops: &dyn CropSource,
    n_crops: usize,
    run_seed: u64,
) -> Result<RunCrops, ModelError> {
    let mut images = Vec::with_capacity(classes.len());
    let mut embeds = Vec::with_capacity(classes.len());
    for c in classes {
        let imgs = fetch_crops(crops, &c.id, n_crops, crop_seed(run_seed, &c.id, 7))?;
        embeds.push(model.embed_crops(&imgs)?);
        images.push(imgs);
    }
    Ok((images, embeds))
}

fn check_eval_inputs(classes: &[ClassRecord], config: &EvalConfig) -> Result<(), ModelError> {
    if config.runs == 0 {
        return Err(ModelError::Config {
            field: "runs".into(),
            value: "0".into(),
            expected: "at least 1".into(),
        });
    }
    if classes.len() < CANDIDATES {
        return Err(ModelError::data(format!(
            "{} classes to evaluate: a task needs {CANDIDATES} distinct classes",
            classes.len()
        )));
    }
    Ok(())
}

/// Runs the protocol of `split` on `classes` (the held-out classes for `unseen` and
/// `unseen-nouns`, the YCB classes for `ycb`) with crops from `crops`, for a model trained on
/// `train` (tasks whose verb no class of `train` affords are excluded and counted; empty:
/// every verb counts).
///
/// Crop embeddings are computed once per run's crops (the model is fixed), command embeddings
/// once per distinct command.
pub fn evaluate(
    model: &EmbeddingModel,
    split: EvalSplit,
    classes: &[ClassRecord],
    train: &[ClassRecord],
    crops: &dyn CropSource,
    config: &EvalConfig,
) -> Result<EvalReport, ModelError> {
    check_eval_inputs(classes, config)?;
    let known: BTreeSet<String> = model.vocab().tokens().iter().cloned().collect();
    let rules = if train.is_empty() {
        TaskRules {
            trained_verbs: None,
            known_tokens: Some(known),
        }
    } else {
        TaskRules::for_training(train, known)
    };
    let twins = verb_twins(classes, train);
    let has_twin: Vec<bool> = classes
        .iter()
        .map(|c| twins.iter().any(|t| t.class == c.id && t.identical))
        .collect();
    let n_crops = config.crops_per_class.max(1);
    let mut tally = Tally::default();
    let mut plan = TaskPlan::default();
    let mut text_cache: HashMap<String, Vec<f32>> = HashMap::new();
    for run in 0..config.runs {
        let run_seed = sub_seed(config.seed, run as u64);
        let (images, embeds) = run_crops(model, classes, crops, n_crops, run_seed)?;
        plan = make_tasks(split, classes, n_crops, sub_seed(run_seed, 11), &rules);
        if plan.tasks.is_empty() {
            break;
        }
        let (mut top1, mut top2) = (0usize, 0usize);
        for task in &plan.tasks {
            let text = text_embedding(model, &mut text_cache, &task.command)?;
            let scores: Vec<f32> = task
                .candidates
                .iter()
                .zip(&task.crops)
                .map(|(&c, &k)| dot(&embeds[c][k], &text))
                .collect();
            let r = rank(&scores, task.correct);
            top1 += usize::from(r == 0);
            top2 += usize::from(r < 2);
            tally.count_task(task, r, has_twin[task.candidates[task.correct]], &rules);
            tally.keep_example(task, scores, r, classes, &images, config.examples);
        }
        tally.run_top1.push(top1 as f64 / plan.tasks.len() as f64);
        tally.run_top2.push(top2 as f64 / plan.tasks.len() as f64);
    }
    Ok(tally.report(split, &plan, rules.trained_verbs.as_ref(), classes, twins))
}

fn text_embedding(
    model: &EmbeddingModel,
    cache: &mut HashMap<String, Vec<f32>>,
    command: &str,
) -> Result<Vec<f32>, ModelError> {
    if let Some(e) = cache.get(command) {
        return Ok(e.clone());
    }
    let e = model
        .embed_commands(&[command])?
        .into_iter()
        .next()
        .unwrap_or_default();
    cache.insert(command.to_string(), e.clone());
    Ok(e)
}

fn rate((hits, n): (usize, usize)) -> Option<f64> {
    (n > 0).then(|| hits as f64 / n as f64)
}

impl Tally {
    fn count_task(&mut self, task: &Task, rank: usize, twin: bool, rules: &TaskRules) {
        let row = self.per_verb.entry(task.verb.clone()).or_default();
        row.0 += 1;
        row.1 += usize::from(rank == 0);
        row.2 += usize::from(rank < 2);
        let t = if twin {
            &mut self.twin
        } else {
            &mut self.no_twin
        };
        t.0 += usize::from(rank == 0);
        t.1 += 1;
        if let Some(noun) = &task.noun {
            let shared = shared_tokens();
            let content = content_tokens(noun, shared);
            self.nouns_total += 1;
            self.nouns_unknown += usize::from(
                !content.is_empty()
                    && rules
                        .known_tokens
                        .as_ref()
                        .is_none_or(|k| content.iter().all(|t| !k.contains(t))),
            );
        }
    }

    fn keep_example(
        &mut self,
        task: &Task,
        scores: Vec<f32>,
        rank: usize,
        classes: &[ClassRecord],
        images: &[Vec<RgbImage>],
        limit: usize,
    ) {
        let keep = if rank == 0 {
            &mut self.successes
        } else {
            &mut self.failures
        };
        if keep.len() >= limit {
            return;
        }
        let chosen = (0..scores.len())
            .find(|&j| self::rank(&scores, j) == 0)
            .unwrap_or(0);
        keep.push(EvalExample {
            command: task.command.clone(),
            verb: task.verb.clone(),
            candidates: task
                .candidates
                .iter()
                .map(|&c| classes[c].id.clone())
                .collect(),
            crops: task
                .candidates
                .iter()
                .zip(&task.crops)
                .map(|(&c, &k)| images[c][k].clone())
                .collect(),
            scores,
            correct: task.correct,
            chosen,
        });
    }

    fn report(
        self,
        split: EvalSplit,
        plan: &TaskPlan,
        trained_verbs: Option<&BTreeSet<String>>,
        classes: &[ClassRecord],
        twins: Vec<VerbTwin>,
    ) -> EvalReport {
        let (top1, top1_se, top2, top2_se) = if self.run_top1.is_empty() {
            (0.0, 0.0, 0.0, 0.0)
        } else {
            let (a, b) = mean_se(&self.run_top1);
            let (c, d) = mean_se(&self.run_top2);
            (a, b, c, d)
        };
        let uncovered_verbs: BTreeSet<String> = classes
            .iter()
            .flat_map(|c| c.verbs.iter())
            .filter(|v| trained_verbs.is_some_and(|t| !t.contains(*v)))
            .cloned()
            .collect();
        EvalReport {
            split: split.name().to_string(),
            runs: self.run_top1.len(),
            tasks: plan.tasks.len(),
            top1,
            top1_se,
            top2,
            top2_se,
            random_top1: 1.0 / CANDIDATES as f64,
            random_top2: 2.0 / CANDIDATES as f64,
            per_verb: self
                .per_verb
                .into_iter()
                .map(|(verb, (n, a, b))| VerbRow {
                    verb,
                    tasks: n,
                    top1: a as f64 / n as f64,
                    top2: b as f64 / n as f64,
                })
                .collect(),
            skipped_pairs: plan.skipped_pairs,
            uncovered_verbs: uncovered_verbs.into_iter().collect(),
            uncovered_pairs: plan.uncovered_pairs,
            known_noun_pairs: plan.known_noun_pairs,
            unknown_noun_fraction: (self.nouns_total > 0)
                .then(|| self.nouns_unknown as f64 / self.nouns_total as f64),
            twins,
            top1_with_twin: rate(self.twin),
            tasks_with_twin: self.twin.1,
            top1_without_twin: rate(self.no_twin),
            tasks_without_twin: self.no_twin.1,
            examples: self.successes.into_iter().chain(self.failures).collect(),
        }
    }
}
