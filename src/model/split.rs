//! The class split: every class on exactly one of three sides, `train`, `val` (validation:
//! held out of training, used to choose configs and epochs) and `test` (held out, evaluated
//! once per frozen config), drawn by a seeded, verb-stratified procedure.
//!
//! The rules, which [`Split::stratified`] follows and [`Split::check`] enforces:
//! - **Head nouns.** Classes that share a head noun (the last content token of one of their
//!   noun phrases: `flathead screwdriver` and `phillips screwdriver`, `tennis ball` and
//!   `ball`) form one group and always land on the same side.
//! - **Verb coverage.** Every verb afforded by a `val` or `test` class is afforded by at least
//!   one `train` class, so every held-out task is answerable from what was trained. A split
//!   that breaks this (a hand-written file, a training subset) still loads: evaluation
//!   excludes the uncovered verbs' tasks and counts them ([`Split::uncovered_verbs`]).
//! - **Unknown nouns, token by token.** A training noun phrase that contains any content
//!   token of a held-out class's nouns is not used in training
//!   ([`held_out_tokens`], applied by [`super::TrainingData::new`]). Content tokens are all
//!   tokens but the fixed shared set [`shared_tokens`]: the words of the command templates
//!   and [`FUNCTION_WORDS`].
//! - **Verb twins** (classes with the same verb set, such as two fruits) may sit on both
//!   sides; evaluation reports top-1 on test classes with an identical-verb-set training twin
//!   and without ([`verb_twins`]).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::ModelError;
use super::data::{ClassRecord, shuffle, sub_seed};
use super::error::{read_json, write_json};
use crate::lang::{NOUN_AND_VERB_TEMPLATES, VERB_ONLY_TEMPLATES, render_command, tokenize};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Function words that may appear in noun phrases of classes on different sides ("can *of*
/// soup", "box *of* crackers"), besides the template words.
pub const FUNCTION_WORDS: &[&str] = &["a", "an", "and", "for", "of", "the", "with"];

/// The version of the split procedure (written into split files).
pub const SPLIT_PROCEDURE_VERSION: u32 = 1;

/// The tokens classes on different sides may share in their nouns: every word of the command
/// templates (verb-only and noun-and-verb, training and held-out phrasings) and
/// [`FUNCTION_WORDS`]. A fixed, listed set: `handme split` prints it.
/// Built once: every noun check of training and evaluation asks for it.
pub fn shared_tokens() -> &'static BTreeSet<String> {
    static SHARED: std::sync::OnceLock<BTreeSet<String>> = std::sync::OnceLock::new();
    SHARED.get_or_init(|| {
        VERB_ONLY_TEMPLATES
            .iter()
            .chain(NOUN_AND_VERB_TEMPLATES)
            .flat_map(|t| tokenize(&render_command(t, "", "")))
            .chain(FUNCTION_WORDS.iter().map(|w| w.to_string()))
            .filter(|t| t.chars().all(char::is_alphanumeric))
            .collect()
    })
}

/// The content tokens of a noun phrase: its alphanumeric tokens outside `shared`, in order.
pub fn content_tokens(noun: &str, shared: &BTreeSet<String>) -> Vec<String> {
    tokenize(noun)
        .into_iter()
        .filter(|t| t.chars().all(char::is_alphanumeric) && !shared.contains(t))
        .collect()
}

/// The head noun of a noun phrase: its last content token (`phillips screwdriver` →
/// `screwdriver`); `None` when it has no content token.
pub fn head_noun(noun: &str, shared: &BTreeSet<String>) -> Option<String> {
    content_tokens(noun, shared).pop()
}

/// The content tokens of every noun of `held_out` classes: training noun phrases containing
/// any of them are not used.
pub fn held_out_tokens(held_out: &[ClassRecord]) -> BTreeSet<String> {
    let shared = shared_tokens();
    held_out
        .iter()
        .flat_map(|c| c.nouns.iter().flat_map(|n| content_tokens(n, shared)))
        .collect()
}

/// Groups of classes (indices into `classes`) that share a head noun, transitively; each
/// group sorted, groups in the order of their first member.
pub fn head_noun_groups(classes: &[ClassRecord]) -> Vec<Vec<usize>> {
    let shared = shared_tokens();
    let mut parent: Vec<usize> = (0..classes.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut first_with_head: BTreeMap<String, usize> = BTreeMap::new();
    for (i, c) in classes.iter().enumerate() {
        for head in c.nouns.iter().filter_map(|n| head_noun(n, shared)) {
            match first_with_head.get(&head) {
                Some(&j) => {
                    let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                    parent[a.max(b)] = a.min(b);
                }
                None => {
                    first_with_head.insert(head, i);
                }
            }
        }
    }
    let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for i in 0..classes.len() {
        let r = root(&mut parent, i);
        groups.entry(r).or_default().push(i);
    }
    groups.into_values().collect()
}

/// A side of the split.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Trained on.
    Train,
    /// Held out of training; used to choose configs and epochs.
    Val,
    /// Held out; evaluated once per frozen config.
    Test,
}

impl Side {
    /// `train`, `val` or `test`.
    pub fn name(self) -> &'static str {
        match self {
            Side::Train => "train",
            Side::Val => "val",
            Side::Test => "test",
        }
    }
}

impl std::fmt::Display for Side {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The sizes [`Split::stratified`] aims at, as fractions of the classes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplitFractions {
    /// Fraction of classes on the `val` side (default 0.1).
    pub val: f64,
    /// Fraction of classes on the `test` side (default 0.2).
    pub test: f64,
}

impl Default for SplitFractions {
    fn default() -> Self {
        Self {
            val: 0.1,
            test: 0.2,
        }
    }
}

impl SplitFractions {
    /// Checks that both fractions are in range and leave classes to train.
    pub fn validate(&self) -> Result<(), ModelError> {
        let ok = |x: f64| (0.0..1.0).contains(&x);
        if !(ok(self.val) && ok(self.test) && self.test > 0.0 && self.val + self.test < 1.0) {
            return Err(ModelError::Config {
                field: "val_fraction, test_fraction".into(),
                value: format!("({}, {})", self.val, self.test),
                expected: "val in [0, 1), test in (0, 1), val + test < 1".into(),
            });
        }
        Ok(())
    }
}

/// A class-level split: no class is on two sides.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Split {
    /// Training class ids, sorted.
    pub train: Vec<String>,
    /// Validation class ids, sorted (held out of training).
    #[serde(default)]
    pub val: Vec<String>,
    /// Test class ids, sorted (held out).
    pub test: Vec<String>,
}

/// Verbs of the classes marked held out in `held` that no class left in training affords.
fn uncovered(classes: &[ClassRecord], held: &[bool]) -> BTreeSet<String> {
    let trained: BTreeSet<&str> = classes
        .iter()
        .zip(held)
        .filter(|(_, h)| !**h)
        .flat_map(|(c, _)| c.verbs.iter().map(String::as_str))
        .collect();
    classes
        .iter()
        .zip(held)
        .filter(|(_, h)| **h)
        .flat_map(|(c, _)| c.verbs.iter())
        .filter(|v| !trained.contains(v.as_str()))
        .cloned()
        .collect()
}

impl Split {
    /// The verb-stratified split of `classes` drawn from `seed` (see the module doc): the
    /// head-noun groups, sorted by their first class id, are shuffled; each in turn goes to
    /// `test` while `test` holds fewer than `round(test * n)` classes, then to `val` up to
    /// `round(val * n)`, provided the group fits in what is left of that side's quota and every
    /// verb of the held-out classes stays afforded by a training class; otherwise it trains.
    pub fn stratified(
        classes: &[ClassRecord],
        fractions: SplitFractions,
        seed: u64,
    ) -> Result<Self, ModelError> {
        fractions.validate()?;
        check_unique(classes)?;
        let n = classes.len();
        let n_test = (fractions.test * n as f64).round() as usize;
        let n_val = (fractions.val * n as f64).round() as usize;
        let mut groups = head_noun_groups(classes);
        groups.sort_by(|a, b| classes[a[0]].id.cmp(&classes[b[0]].id));
        let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(seed, STREAM_SPLIT));
        shuffle(&mut groups, &mut rng);
        let mut side = vec![Side::Train; n];
        let (mut in_test, mut in_val) = (0usize, 0usize);
        for g in &groups {
            let (target, room) = if in_test < n_test {
                (Side::Test, n_test - in_test)
            } else if in_val < n_val {
                (Side::Val, n_val - in_val)
            } else {
                break;
            };
            if g.len() > room {
                continue;
            }
            let held: Vec<bool> = (0..n)
                .map(|i| side[i] != Side::Train || g.contains(&i))
                .collect();
            if !uncovered(classes, &held).is_empty() {
                continue;
            }
            for &i in g {
                side[i] = target;
            }
            match target {
                Side::Test => in_test += g.len(),
                _ => in_val += g.len(),
            }
        }
        if in_test == 0 {
            return Err(ModelError::data(format!(
                "no group of the {n} classes can be held out without leaving one of its verbs \
                 untrained: expected classes whose verbs other classes also afford"
            )));
        }
        Ok(Self::from_sides(classes, &side))
    }

    fn from_sides(classes: &[ClassRecord], side: &[Side]) -> Self {
        let pick = |s: Side| {
            let mut ids: Vec<String> = classes
                .iter()
                .zip(side)
                .filter(|(_, x)| **x == s)
                .map(|(c, _)| c.id.clone())
                .collect();
            ids.sort();
            ids
        };
        Self {
            train: pick(Side::Train),
            val: pick(Side::Val),
            test: pick(Side::Test),
        }
    }

    /// The side of class `id`, if the split lists it.
    pub fn side(&self, id: &str) -> Option<Side> {
        [
            (Side::Train, &self.train),
            (Side::Val, &self.val),
            (Side::Test, &self.test),
        ]
        .into_iter()
        .find(|(_, ids)| ids.iter().any(|x| x == id))
        .map(|(s, _)| s)
    }

    /// The ids of one side.
    pub fn ids(&self, side: Side) -> &[String] {
        match side {
            Side::Train => &self.train,
            Side::Val => &self.val,
            Side::Test => &self.test,
        }
    }

    /// The held-out ids: `val` then `test`.
    pub fn held_out(&self) -> Vec<String> {
        self.val.iter().chain(&self.test).cloned().collect()
    }

    /// Verbs afforded by a class of `side` that no training class affords (their tasks cannot
    /// be answered from training and are excluded from evaluation and counted).
    pub fn uncovered_verbs(&self, classes: &[ClassRecord], side: Side) -> BTreeSet<String> {
        let by_id: BTreeMap<&str, &ClassRecord> =
            classes.iter().map(|c| (c.id.as_str(), c)).collect();
        let trained: BTreeSet<&str> = self
            .train
            .iter()
            .filter_map(|id| by_id.get(id.as_str()))
            .flat_map(|c| c.verbs.iter().map(String::as_str))
            .collect();
        self.ids(side)
            .iter()
            .filter_map(|id| by_id.get(id.as_str()))
            .flat_map(|c| c.verbs.iter())
            .filter(|v| !trained.contains(v.as_str()))
            .cloned()
            .collect()
    }

    /// Checks the split against the class list: every class on exactly one side, no unknown
    /// class, head-noun groups on one side, verb coverage. Returns the problems, each a
    /// sentence naming the class or verb; empty when the split is sound.
    pub fn problems(&self, classes: &[ClassRecord]) -> Vec<String> {
        let mut out = Vec::new();
        let mut seen: BTreeMap<&str, Side> = BTreeMap::new();
        for side in [Side::Train, Side::Val, Side::Test] {
            for id in self.ids(side) {
                if let Some(prev) = seen.insert(id.as_str(), side) {
                    out.push(format!(
                        "class `{id}` is on two sides: `{prev}` and `{side}`"
                    ));
                }
                if !classes.iter().any(|c| &c.id == id) {
                    out.push(format!(
                        "`{side}` lists `{id}`, which is not an object class"
                    ));
                }
            }
        }
        for c in classes {
            if !seen.contains_key(c.id.as_str()) {
                out.push(format!(
                    "class `{}` is on no side: expected it in train, val or test",
                    c.id
                ));
            }
        }
        for g in head_noun_groups(classes) {
            let sides: BTreeSet<Option<Side>> =
                g.iter().map(|&i| self.side(&classes[i].id)).collect();
            if sides.len() > 1 {
                let ids: Vec<&str> = g.iter().map(|&i| classes[i].id.as_str()).collect();
                out.push(format!(
                    "classes {ids:?} share a head noun and must be on one side"
                ));
            }
        }
        for side in [Side::Val, Side::Test] {
            for v in self.uncovered_verbs(classes, side) {
                out.push(format!(
                    "verb `{v}` of a `{side}` class is afforded by no `train` class"
                ));
            }
        }
        out
    }

    /// The split with at most `k` of its training classes, drawn from `seed` (sorted again);
    /// the held-out classes are unchanged, and the classes left out are on no side.
    pub fn with_train_subset(mut self, k: usize, seed: u64) -> Self {
        if k < self.train.len() {
            let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(seed, 2));
            shuffle(&mut self.train, &mut rng);
            self.train.truncate(k);
            self.train.sort();
        }
        self
    }

    /// Writes the split as JSON (a model folder's `split.json`).
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        write_json(path, self)
    }

    /// Reads a split written by [`Split::save`] and checks that no class is on two sides.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let split: Split = read_json(path)?;
        let mut seen = BTreeSet::new();
        for id in split.train.iter().chain(&split.val).chain(&split.test) {
            if !seen.insert(id) {
                return Err(ModelError::Json {
                    path: path.to_path_buf(),
                    line: 0,
                    column: 0,
                    message: format!(
                        "class `{id}` is on two of `train`, `val`, `test`: expected disjoint lists"
                    ),
                });
            }
        }
        Ok(split)
    }

    /// The records of `ids` among `classes`, in the order of `ids`; an id without a record is
    /// an error.
    pub fn select(ids: &[String], classes: &[ClassRecord]) -> Result<Vec<ClassRecord>, ModelError> {
        ids.iter()
            .map(|id| {
                classes
                    .iter()
                    .find(|c| &c.id == id)
                    .cloned()
                    .ok_or_else(|| {
                        ModelError::data(format!(
                            "class `{id}` of the split is not among the {} classes given",
                            classes.len()
                        ))
                    })
            })
            .collect()
    }
}

/// The random stream of the split's shuffle.
const STREAM_SPLIT: u64 = 0x5917;

fn check_unique(classes: &[ClassRecord]) -> Result<(), ModelError> {
    let mut ids: Vec<&str> = classes.iter().map(|c| c.id.as_str()).collect();
    ids.sort();
    if let Some(w) = ids.windows(2).find(|w| w[0] == w[1]) {
        return Err(ModelError::data(format!(
            "class id `{}` appears twice: expected unique ids",
            w[0]
        )));
    }
    if ids.len() < 2 {
        return Err(ModelError::data(format!(
            "{} classes: a split needs at least 2",
            ids.len()
        )));
    }
    Ok(())
}

/// A held-out class and its nearest training class by verb set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VerbTwin {
    /// The held-out class.
    pub class: String,
    /// The training class whose verb set is closest (Jaccard index; ties: the first id).
    pub nearest_train: String,
    /// The Jaccard index of the two verb sets.
    pub jaccard: f64,
    /// Whether the verb sets are identical.
    pub identical: bool,
}

/// For each of `held_out`, its nearest class of `train` by verb set.
pub fn verb_twins(held_out: &[ClassRecord], train: &[ClassRecord]) -> Vec<VerbTwin> {
    let set = |c: &ClassRecord| c.verbs.iter().cloned().collect::<BTreeSet<String>>();
    held_out
        .iter()
        .filter_map(|h| {
            let hv = set(h);
            let mut best: Option<(f64, &ClassRecord)> = None;
            for t in train {
                let tv = set(t);
                let union = hv.union(&tv).count().max(1);
                let j = hv.intersection(&tv).count() as f64 / union as f64;
                if best.is_none_or(|(b, bt)| j > b || (j == b && t.id < bt.id)) {
                    best = Some((j, t));
                }
            }
            best.map(|(j, t)| VerbTwin {
                class: h.id.clone(),
                nearest_train: t.id.clone(),
                jaccard: j,
                identical: set(t) == hv,
            })
        })
        .collect()
}

/// The official split file (`objects/splits/v1.toml`): the procedure's settings and its three
/// sides, checked against the class library when loaded.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SplitFile {
    /// The split procedure's version ([`SPLIT_PROCEDURE_VERSION`]).
    pub procedure: u32,
    /// The seed the sides were drawn from.
    pub seed: u64,
    /// The target fractions.
    pub fractions: SplitFractions,
    /// The sides.
    #[serde(flatten)]
    pub split: Split,
}

/// Line and column (1-based) of byte `offset` in `text`.
fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// The file's raw form, with the position of every class id.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSplitFile {
    procedure: u32,
    seed: u64,
    fractions: SplitFractions,
    train: Vec<toml::Spanned<String>>,
    #[serde(default)]
    val: Vec<toml::Spanned<String>>,
    test: Vec<toml::Spanned<String>>,
}

impl SplitFile {
    /// The file of the split drawn by [`Split::stratified`] from `seed`.
    pub fn generate(
        classes: &[ClassRecord],
        fractions: SplitFractions,
        seed: u64,
    ) -> Result<Self, ModelError> {
        Ok(Self {
            procedure: SPLIT_PROCEDURE_VERSION,
            seed,
            fractions,
            split: Split::stratified(classes, fractions, seed)?,
        })
    }

    /// The file as TOML, with a header comment.
    pub fn to_toml(&self) -> String {
        let list = |ids: &[String]| {
            let items: Vec<String> = ids.iter().map(|i| format!("  \"{i}\",\n")).collect();
            format!("[\n{}]", items.concat())
        };
        format!(
            "# The official class split of handme's object library (verb-stratified, head nouns\n\
             # grouped; see src/model/split.rs). Written by `handme split --seed {seed} --write`;\n\
             # `handme split --check` checks it. Train only on `train` (and `val` for\n\
             # selection) to report comparable numbers: docs/policy-protocol.md.\n\
             procedure = {procedure}\nseed = {seed}\nfractions = {{ val = {val}, test = {test} }}\n\n\
             train = {train}\n\nval = {vals}\n\ntest = {tests}\n",
            seed = self.seed,
            procedure = self.procedure,
            val = self.fractions.val,
            test = self.fractions.test,
            train = list(&self.split.train),
            vals = list(&self.split.val),
            tests = list(&self.split.test),
        )
    }

    /// Reads a split file and checks it against `classes`: a syntax error, an unknown class,
    /// a class on two sides or a class on no side is an error naming the file, line and
    /// column (the file itself for a missing class). Head-noun and coverage rules are not
    /// errors here (see [`Split::problems`]).
    pub fn load(path: &Path, classes: &[ClassRecord]) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::io(path, e))?;
        let at = |offset: usize, message: String| {
            let (line, column) = line_column(&text, offset);
            ModelError::SplitFile {
                path: path.to_path_buf(),
                line,
                column,
                message,
            }
        };
        let raw: RawSplitFile = toml::from_str(&text).map_err(|e| {
            let offset = e.span().map_or(0, |s| s.start);
            at(offset, e.message().to_string())
        })?;
        let mut seen: BTreeMap<String, Side> = BTreeMap::new();
        let sides = [
            (Side::Train, &raw.train),
            (Side::Val, &raw.val),
            (Side::Test, &raw.test),
        ];
        for (side, ids) in sides {
            for id in ids {
                let name = id.get_ref();
                if !classes.iter().any(|c| &c.id == name) {
                    return Err(at(
                        id.span().start,
                        format!("`{side}` lists `{name}`: expected an object class id"),
                    ));
                }
                if let Some(prev) = seen.insert(name.clone(), side) {
                    return Err(at(
                        id.span().start,
                        format!(
                            "class `{name}` is already on the `{prev}` side: expected each class on exactly one side"
                        ),
                    ));
                }
            }
        }
        if let Some(missing) = classes.iter().find(|c| !seen.contains_key(&c.id)) {
            return Err(ModelError::SplitFile {
                path: path.to_path_buf(),
                line: 0,
                column: 0,
                message: format!(
                    "class `{}` is on no side: expected every object class in train, val or test",
                    missing.id
                ),
            });
        }
        let ids = |v: &[toml::Spanned<String>]| {
            let mut out: Vec<String> = v.iter().map(|s| s.get_ref().clone()).collect();
            out.sort();
            out
        };
        Ok(Self {
            procedure: raw.procedure,
            seed: raw.seed,
            fractions: raw.fractions,
            split: Split {
                train: ids(&raw.train),
                val: ids(&raw.val),
                test: ids(&raw.test),
            },
        })
    }
}

/// Where the official split file of a class folder lives: `<objects>/splits/v1.toml`.
pub fn official_split_path(objects_dir: &Path) -> PathBuf {
    objects_dir.join("splits").join("v1.toml")
}
