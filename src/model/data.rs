//! Training data: object classes and command–crop pairs
//! (half positive: the class affords the command's verb; half negative: it does not).

use std::collections::BTreeSet;

use burn::config::Config;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::ModelError;
use crate::lang::{TemplateKind, TemplateRole, Vocab, render_command, templates, tokenize};

/// An object class as the model sees it: an id, the nouns that name it, the verbs it affords.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassRecord {
    /// Unique class id (`kitchen_knife`).
    pub id: String,
    /// Nouns (synonyms) naming the class (`knife`).
    pub nouns: Vec<String>,
    /// Verbs (base form) the class affords (`cut`).
    pub verbs: Vec<String>,
}

impl ClassRecord {
    /// Whether the class affords `verb`.
    pub fn affords(&self, verb: &str) -> bool {
        self.verbs.iter().any(|v| v == verb)
    }
}

/// Fisher–Yates shuffle from our own RNG calls (stable across `rand` releases).
pub(crate) fn shuffle<T>(items: &mut [T], rng: &mut ChaCha8Rng) {
    for i in (1..items.len()).rev() {
        let j = rng.random_range(0..=i);
        items.swap(i, j);
    }
}

/// A uniformly chosen element.
pub(crate) fn choose<'a, T>(items: &'a [T], rng: &mut ChaCha8Rng) -> Option<&'a T> {
    if items.is_empty() {
        None
    } else {
        Some(&items[rng.random_range(0..items.len())])
    }
}

/// The model's seed mixer (it lives in [`crate::seed`] with the crate's others).
pub(crate) use crate::seed::sub_seed;

/// How training pairs are drawn.
#[derive(Config, Debug)]
pub struct DataConfig {
    /// Positive pairs per (training class, verb) per epoch; each comes with one negative.
    #[config(default = 4)]
    pub pairs_per_verb: usize,
    /// Fraction of commands drawn from noun-and-verb templates (when the class has a noun
    /// that is not a held-out noun).
    #[config(default = 0.5)]
    pub noun_command_fraction: f64,
    /// Probability that a word of a training command is replaced by `<unk>` (word dropout,
    /// so that unknown nouns at test time hurt less). 0 disables it.
    #[config(default = 0.1)]
    pub word_dropout: f64,
    /// Crops rendered per class (drawn once and kept in memory).
    #[config(default = 8)]
    pub crops_per_class: usize,
    /// Mirror each training crop left-right with probability 1/2 (augmentation; default: off).
    #[config(default = false)]
    pub flip: bool,
    /// Each training crop's hue is turned by an angle drawn uniformly from this many degrees
    /// either way (augmentation, so that the model leans less on the proxies' colours;
    /// default: 0, off). Greys, such as the masked crops' background, do not change.
    #[config(default = 0.0)]
    pub hue_jitter_deg: f64,
    /// Each training crop's saturation is scaled by a factor drawn uniformly from
    /// `[1 - s, 1 + s]` (augmentation; default: 0, off). Greys do not change.
    #[config(default = 0.0)]
    pub saturation_jitter: f64,
}

/// The colour matrix that turns hue by `hue_rad` about the grey axis and scales saturation
/// by `saturation` (both about the pixel's own grey level, so greys stay put). It acts on
/// channel values with the same offset and scale in every channel, such as
/// [`super::image_to_chw`]'s `[-1, 1]`.
pub fn colour_jitter_matrix(hue_rad: f64, saturation: f64) -> [[f32; 3]; 3] {
    // Rodrigues' rotation about the unit grey axis g = (1, 1, 1) / sqrt(3):
    // R = cos I + sin [g]x + (1 - cos) g g^T; the chroma part (I - g g^T) is then scaled.
    let (sin, cos) = hue_rad.sin_cos();
    let third = 1.0 / 3.0;
    let k = 3f64.sqrt().recip();
    let mut m = [[0f32; 3]; 3];
    for (r, row) in m.iter_mut().enumerate() {
        for (c, out) in row.iter_mut().enumerate() {
            let identity = if r == c { 1.0 } else { 0.0 };
            // [g]x: the cross-product matrix of g.
            let cross = match (r, c) {
                (0, 1) | (1, 2) | (2, 0) => -k,
                (1, 0) | (2, 1) | (0, 2) => k,
                _ => 0.0,
            };
            let rotation = cos * identity + sin * cross + (1.0 - cos) * third;
            // M = g g^T + s (R - g g^T): R keeps g g^T fixed, so this scales the chroma only.
            *out = (third + saturation * (rotation - third)) as f32;
        }
    }
    m
}

/// Applies [`colour_jitter_matrix`] `m` to a `3 x n` channel-first image in `[-1, 1]` in
/// place, clamping the results to that range.
pub fn apply_colour_matrix(chw: &mut [f32], m: &[[f32; 3]; 3]) {
    let n = chw.len() / 3;
    let (r, rest) = chw.split_at_mut(n);
    let (g, b) = rest.split_at_mut(n);
    for ((r, g), b) in r.iter_mut().zip(g.iter_mut()).zip(b.iter_mut()) {
        let v = [*r, *g, *b];
        let px = |row: &[f32; 3]| (row[0] * v[0] + row[1] * v[1] + row[2] * v[2]).clamp(-1.0, 1.0);
        *r = px(&m[0]);
        *g = px(&m[1]);
        *b = px(&m[2]);
    }
}

/// One training example: a command, a crop of a class, and whether the class affords the verb.
#[derive(Debug, Clone, PartialEq)]
pub struct Pair {
    /// The command text.
    pub command: String,
    /// The verb of the command.
    pub verb: String,
    /// Index of the crop's class in [`TrainingData::classes`].
    pub class: usize,
    /// Index of the crop among that class's crops.
    pub crop: usize,
    /// +1 when the class affords the verb, -1 when it does not.
    pub target: i64,
}

/// The training classes with the nouns they may use and the vocabulary of all training
/// commands.
#[derive(Debug, Clone)]
pub struct TrainingData {
    /// The training classes.
    pub classes: Vec<ClassRecord>,
    /// Per training class, its nouns minus every phrase that contains a content token of a
    /// held-out class's nouns ([`super::held_out_tokens`]).
    pub nouns: Vec<Vec<String>>,
    /// The vocabulary built from every training command that can be drawn.
    pub vocab: Vocab,
    config: DataConfig,
}

impl TrainingData {
    /// Prepares pair drawing for `train_classes`; a noun phrase with any of the `held_out`
    /// tokens (content tokens of held-out classes' nouns) is kept out of commands.
    pub fn new(
        train_classes: Vec<ClassRecord>,
        held_out: &BTreeSet<String>,
        config: &DataConfig,
    ) -> Result<Self, ModelError> {
        if !(0.0..=1.0).contains(&config.noun_command_fraction) {
            return Err(ModelError::Config {
                field: "data.noun_command_fraction".into(),
                value: config.noun_command_fraction.to_string(),
                expected: "a probability in [0, 1]".into(),
            });
        }
        if !(0.0..1.0).contains(&config.word_dropout) {
            return Err(ModelError::Config {
                field: "data.word_dropout".into(),
                value: config.word_dropout.to_string(),
                expected: "a probability in [0, 1)".into(),
            });
        }
        if !(0.0..=180.0).contains(&config.hue_jitter_deg) {
            return Err(ModelError::Config {
                field: "data.hue_jitter_deg".into(),
                value: config.hue_jitter_deg.to_string(),
                expected: "degrees in [0, 180]".into(),
            });
        }
        if !(0.0..=1.0).contains(&config.saturation_jitter) {
            return Err(ModelError::Config {
                field: "data.saturation_jitter".into(),
                value: config.saturation_jitter.to_string(),
                expected: "a fraction in [0, 1]".into(),
            });
        }
        if config.crops_per_class == 0 || config.pairs_per_verb == 0 {
            return Err(ModelError::Config {
                field: "data.crops_per_class / data.pairs_per_verb".into(),
                value: format!("{} / {}", config.crops_per_class, config.pairs_per_verb),
                expected: "at least 1 each".into(),
            });
        }
        if !train_classes.iter().any(|c| !c.verbs.is_empty()) {
            return Err(ModelError::data("no training class affords any verb"));
        }
        let nouns: Vec<Vec<String>> = train_classes
            .iter()
            .map(|c| {
                c.nouns
                    .iter()
                    .filter(|n| tokenize(n).iter().all(|t| !held_out.contains(t)))
                    .cloned()
                    .collect()
            })
            .collect();
        let mut data = Self {
            classes: train_classes,
            nouns,
            vocab: Vocab::build([]),
            config: config.clone(),
        };
        let commands = data.all_commands();
        data.vocab = Vocab::build(commands.iter().map(String::as_str));
        Ok(data)
    }

    /// Every command that [`TrainingData::pairs`] can draw (for checks and the vocabulary).
    pub fn all_commands(&self) -> Vec<String> {
        let mut all = BTreeSet::new();
        for (c, ns) in self.classes.iter().zip(&self.nouns) {
            for v in &c.verbs {
                for t in templates(TemplateKind::VerbOnly, TemplateRole::Train) {
                    all.insert(render_command(t, v, ""));
                }
                for n in ns {
                    for t in templates(TemplateKind::NounAndVerb, TemplateRole::Train) {
                        all.insert(render_command(t, v, n));
                    }
                }
            }
        }
        all.into_iter().collect()
    }

    /// The pairs of one epoch, shuffled, drawn from `seed`: for every training class and verb
    /// it affords, `pairs_per_verb` positives (a command with that verb, a crop of the class)
    /// each followed by a negative with the same command and a crop of a random training class
    /// that does not afford the verb (skipped when every class affords it).
    pub fn pairs(&self, seed: u64) -> Vec<Pair> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let verb_only = templates(TemplateKind::VerbOnly, TemplateRole::Train);
        let noun_verb = templates(TemplateKind::NounAndVerb, TemplateRole::Train);
        let mut pairs = Vec::new();
        for (ci, c) in self.classes.iter().enumerate() {
            for v in &c.verbs {
                let others: Vec<usize> = (0..self.classes.len())
                    .filter(|&k| !self.classes[k].affords(v))
                    .collect();
                for _ in 0..self.config.pairs_per_verb {
                    let noun = if rng.random_bool(self.config.noun_command_fraction) {
                        choose(&self.nouns[ci], &mut rng)
                    } else {
                        None
                    };
                    let command = match noun {
                        Some(n) => render_command(
                            choose(noun_verb, &mut rng).unwrap_or(&"{noun} {verb}"),
                            v,
                            n,
                        ),
                        None => {
                            render_command(choose(verb_only, &mut rng).unwrap_or(&"{verb}"), v, "")
                        }
                    };
                    let crop = rng.random_range(0..self.config.crops_per_class);
                    if let Some(&neg) = choose(&others, &mut rng) {
                        let neg_crop = rng.random_range(0..self.config.crops_per_class);
                        pairs.push(Pair {
                            command: command.clone(),
                            verb: v.clone(),
                            class: neg,
                            crop: neg_crop,
                            target: -1,
                        });
                    }
                    pairs.push(Pair {
                        command,
                        verb: v.clone(),
                        class: ci,
                        crop,
                        target: 1,
                    });
                }
            }
        }
        shuffle(&mut pairs, &mut rng);
        pairs
    }
}
