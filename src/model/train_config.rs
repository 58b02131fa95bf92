//! The training config ([`TrainConfig`]): its fields and defaults, validation, reading a
//! user's JSON over the defaults (unknown keys rejected), and reading a model directory's
//! resolved config.

use std::path::Path;

use burn::prelude::*;
use serde::Serialize;

use super::files;
use super::{
    ClassRecord, CropRenderConfig, DataConfig, ModelConfig, ModelError, Split, SplitFractions,
};

/// Everything a training run depends on; written resolved to `config.json` beside the model.
#[derive(Config, Debug)]
pub struct TrainConfig {
    /// The model (its `vocab_size` is resolved from the vocabulary).
    #[config(default = "ModelConfig::new()")]
    pub model: ModelConfig,
    /// How training pairs are drawn.
    #[config(default = "DataConfig::new()")]
    pub data: DataConfig,
    /// How rendered crops look (used by [`super::RenderedCrops`]; evaluation renders crops
    /// the same way).
    #[config(default = "CropRenderConfig::new()")]
    pub crops: CropRenderConfig,
    /// Seed of every random choice: weights, pairs, word dropout, crops (default: 0).
    #[config(default = 0)]
    pub seed: u64,
    /// The class split: none (default) is the official split (`objects/splits/v1.toml`);
    /// `N` is the verb-stratified split drawn from seed `N` with `val_fraction` and
    /// `test_fraction` (`handme split --seed N` prints it), for cross-validation over splits.
    pub split_seed: Option<u64>,
    /// Fraction of classes on the validation side of a seeded split (default: 0.1).
    #[config(default = 0.1)]
    pub val_fraction: f64,
    /// Fraction of classes on the test side of a seeded split (default: 0.2, as in the paper).
    #[config(default = 0.2)]
    pub test_fraction: f64,
    /// Train on only this many of the split's training classes, a subset drawn from the
    /// split seed (the held-out classes stay the same), to measure how accuracy grows with
    /// the size of the object library (default: none, every training class).
    pub max_train_classes: Option<usize>,
    /// Passes over freshly drawn pairs (default: 50, as in the paper).
    #[config(default = 50)]
    pub epochs: usize,
    /// Pairs per optimiser step (default: 32).
    #[config(default = 32)]
    pub batch_size: usize,
    /// Adam learning rate (default: 1e-3; the paper's 1e-4 trained a frozen-feature model,
    /// handme trains its image encoder from scratch).
    #[config(default = 1e-3)]
    pub learning_rate: f64,
    /// How the learning rate changes over the run (default: `constant`).
    #[config(default = "LrSchedule::Constant")]
    pub lr_schedule: LrSchedule,
    /// Margin of the cosine embedding loss for negative pairs (default: 0.0).
    #[config(default = 0.0)]
    pub margin: f32,
    /// Weight of a contrastive term added to the cosine embedding loss (default: 0.0, the
    /// paper's loss alone): for each positive pair of a batch, the cross-entropy of picking
    /// its crop among the batch's crops of classes that do not afford its verb, like an
    /// evaluation task, see [`contrastive_loss`].
    #[config(default = 0.0)]
    pub contrastive_weight: f32,
    /// Softmax temperature of the contrastive term, on cosines (default: 0.1).
    #[config(default = 0.1)]
    pub contrastive_temperature: f32,
    /// Evaluation runs on the validation classes after each epoch; 0 skips it (default: 1).
    #[config(default = 1)]
    pub eval_runs: usize,
    /// Stop after this many optimiser steps in all (for quick runs; default: none).
    pub max_steps: Option<usize>,
}

/// The learning rate over a training run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LrSchedule {
    /// `learning_rate` throughout.
    Constant,
    /// Half a cosine from `learning_rate` at the first step to 0 after the last one.
    Cosine,
}

impl LrSchedule {
    /// The learning rate of 0-based step `step` of `total` steps, from the base rate `base`.
    pub fn rate(self, base: f64, step: usize, total: usize) -> f64 {
        match self {
            LrSchedule::Constant => base,
            LrSchedule::Cosine => {
                let t = step as f64 / total.max(1) as f64;
                base * 0.5 * (1.0 + (std::f64::consts::PI * t.min(1.0)).cos())
            }
        }
    }
}

impl TrainConfig {
    /// The fractions of a seeded split.
    pub fn split_fractions(&self) -> SplitFractions {
        SplitFractions {
            val: self.val_fraction,
            test: self.test_fraction,
        }
    }

    /// The seeded split of `classes` this config names (`split_seed`), or `None` for the
    /// official split (which the caller reads from its file).
    pub fn seeded_split(&self, classes: &[ClassRecord]) -> Result<Option<Split>, ModelError> {
        self.split_seed
            .map(|s| Split::stratified(classes, self.split_fractions(), s))
            .transpose()
    }

    /// Reads a training config from JSON. Fields left out take their defaults; an unknown
    /// field is an error naming it.
    pub fn load_file(path: &Path) -> Result<Self, ModelError> {
        Self::from_user_json(path, read_json_value(path)?)
    }

    /// The config of the JSON object `user` (read from `path`) over the defaults.
    fn from_user_json(path: &Path, user: serde_json::Value) -> Result<Self, ModelError> {
        let mut merged =
            serde_json::to_value(TrainConfig::new()).map_err(|e| ModelError::json(path, &e))?;
        merge(&mut merged, &user, "", path)?;
        serde_json::from_value(merged).map_err(|e| ModelError::json(path, &e))
    }

    /// Checks value ranges.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |field: &str, value: String, expected: &str| {
            Err(ModelError::Config {
                field: field.into(),
                value,
                expected: expected.into(),
            })
        };
        if self.epochs == 0 {
            return bad("epochs", "0".into(), "at least 1");
        }
        self.split_fractions().validate()?;
        if self.max_train_classes == Some(0) {
            return bad("max_train_classes", "0".into(), "at least 1, or left out");
        }
        if self.batch_size < 2 {
            return bad(
                "batch_size",
                self.batch_size.to_string(),
                "at least 2 (batch norm needs a batch)",
            );
        }
        if !(self.learning_rate > 0.0 && self.learning_rate.is_finite()) {
            return bad(
                "learning_rate",
                self.learning_rate.to_string(),
                "a positive number",
            );
        }
        if !(-1.0..=1.0).contains(&self.margin) {
            return bad(
                "margin",
                self.margin.to_string(),
                "a cosine margin in [-1, 1]",
            );
        }
        if !(self.contrastive_weight >= 0.0 && self.contrastive_weight.is_finite()) {
            return bad(
                "contrastive_weight",
                self.contrastive_weight.to_string(),
                "a finite number >= 0",
            );
        }
        if !(self.contrastive_temperature > 0.0 && self.contrastive_temperature <= 1.0) {
            return bad(
                "contrastive_temperature",
                self.contrastive_temperature.to_string(),
                "a temperature in (0, 1]",
            );
        }
        Ok(())
    }
}

/// Overlays `user` on `base` (the defaults), rejecting keys the defaults do not have.
fn merge(
    base: &mut serde_json::Value,
    user: &serde_json::Value,
    at: &str,
    path: &Path,
) -> Result<(), ModelError> {
    match (base, user) {
        (serde_json::Value::Object(b), serde_json::Value::Object(u)) => {
            for (k, v) in u {
                let field = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                match b.get_mut(k) {
                    Some(slot) if slot.is_object() => merge(slot, v, &field, path)?,
                    Some(slot) => *slot = v.clone(),
                    None => {
                        let mut known: Vec<&String> = b.keys().collect();
                        known.sort();
                        return Err(ModelError::Json {
                            path: path.to_path_buf(),
                            line: 0,
                            column: 0,
                            message: format!("unknown field `{field}`, expected one of {known:?}"),
                        });
                    }
                }
            }
            Ok(())
        }
        (b, u) => {
            *b = u.clone();
            Ok(())
        }
    }
}

/// Reads the resolved training config of a model directory. Fields added to the config since
/// the model was trained take their defaults (which reproduce the old behaviour), so older
/// model directories keep loading.
pub fn load_train_config(dir: &Path) -> Result<TrainConfig, ModelError> {
    let path = dir.join(files::TRAIN_CONFIG);
    let mut user = read_json_value(&path)?;
    // Written before splits had a validation side; the split itself is in `split.json`.
    if let Some(obj) = user.as_object_mut() {
        obj.remove("train_fraction");
    }
    TrainConfig::from_user_json(&path, user)
}

fn read_json_value(path: &Path) -> Result<serde_json::Value, ModelError> {
    let text = std::fs::read_to_string(path).map_err(|e| ModelError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| ModelError::json(path, &e))
}
