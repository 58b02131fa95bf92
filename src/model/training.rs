//! The training loop: cosine embedding loss on command–crop pairs (plus an optional in-batch
//! contrastive term), Adam, per-epoch metrics and validation accuracy (on the split's `val`
//! classes; the `test` classes are never touched here), and the files a trained model
//! directory holds.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use burn::nn::loss::{CosineEmbeddingLoss, CosineEmbeddingLossConfig};
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::crops::{MemoCrops, crop_seed, fetch_crops};
use super::data::sub_seed;
use super::error::write_json;
use super::eval::{EvalConfig, EvalSplit, evaluate};
use super::files;
use super::inference::{EmbeddingModel, encode_tokens, images_tensor, training_device};
use super::{
    ClassRecord, CropRenderConfig, CropSource, DataConfig, ModelConfig, ModelError, Pair,
    RetrievalModel, Split, SplitFractions, TrainingData, apply_colour_matrix, colour_jitter_matrix,
    held_out_tokens, image_to_chw,
};
use crate::lang::UNK_ID;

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

/// The masks of [`contrastive_loss`] for a batch: `allowed[b][j]` = 1 when crop `j` may
/// compete with pair `b`'s own crop (`j == b`, or `j`'s class does not afford `b`'s verb);
/// `positive[b]` = 1 for the positive pairs.
pub(crate) fn contrastive_masks(
    batch: &[super::Pair],
    classes: &[ClassRecord],
    device: &Device,
) -> (Tensor<2>, Tensor<1>) {
    let n = batch.len();
    let mut allowed = vec![0f32; n * n];
    for (b, p) in batch.iter().enumerate() {
        for (j, q) in batch.iter().enumerate() {
            if j == b || !classes[q.class].affords(&p.verb) {
                allowed[b * n + j] = 1.0;
            }
        }
    }
    let positive: Vec<f32> = batch
        .iter()
        .map(|p| if p.target > 0 { 1.0 } else { 0.0 })
        .collect();
    (
        Tensor::from_data(TensorData::new(allowed, [n, n]), device),
        Tensor::from_data(TensorData::new(positive, [n]), device),
    )
}

/// Contrastive loss on command embeddings `t` and crop embeddings `i` (`[B, D]`): the mean,
/// over the rows with `positive` = 1, of `-log softmax_j(cos(t_b, i_j) / temperature)` at
/// `j = b`, the softmax taken over the `allowed` crops of row `b` (see
/// [`contrastive_masks`]). 0 when the batch has no positive pair.
pub(crate) fn contrastive_loss(
    t: Tensor<2>,
    i: Tensor<2>,
    allowed: Tensor<2>,
    positive: Tensor<1>,
    temperature: f32,
) -> Tensor<1> {
    let unit = |x: Tensor<2>| {
        let norm = x.clone().powf_scalar(2.0).sum_dim(1).sqrt().clamp_min(1e-8);
        x / norm
    };
    let [n, _] = t.dims();
    let cos = unit(t).matmul(unit(i).transpose());
    // Crops that afford the verb (other than the pair's own) drop out of the softmax.
    let logits = cos.div_scalar(temperature) + (allowed - 1.0).mul_scalar(1e4);
    let log_p = burn::tensor::activation::log_softmax(logits, 1);
    let eye = Tensor::<2>::eye(n, &log_p.device());
    let own = (log_p * eye).sum_dim(1).reshape([n]);
    let count = positive.clone().sum().clamp_min(1.0);
    -(own * positive).sum() / count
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

/// The metrics of one epoch (one line of `metrics.jsonl`).
#[derive(Debug, Clone, Serialize)]
pub struct EpochMetrics {
    /// 1-based epoch.
    pub epoch: usize,
    /// Mean training loss over the epoch's steps.
    pub loss: f64,
    /// Optimiser steps in the epoch.
    pub steps: usize,
    /// Pairs trained on in the epoch.
    pub pairs: usize,
    /// Training throughput (pairs per second, forward + backward + step).
    pub samples_per_s: f64,
    /// Validation top-1 accuracy (the `unseen` protocol on the `val` classes), when evaluated.
    pub val_top1: Option<f64>,
    /// Validation top-2 accuracy, when evaluated.
    pub val_top2: Option<f64>,
    /// Validation tasks a run.
    pub val_tasks: usize,
    /// Wall time of the epoch, evaluation included.
    pub seconds: f64,
}

/// What [`train`] reports as it goes.
#[derive(Debug, Clone)]
#[non_exhaustive]
pub enum Progress {
    /// Crops are being fetched for a class.
    Crops {
        /// Classes done so far.
        done: usize,
        /// All classes.
        total: usize,
    },
    /// One optimiser step finished.
    Step {
        /// 1-based epoch.
        epoch: usize,
        /// 1-based step within the epoch.
        step: usize,
        /// Steps in this epoch.
        steps: usize,
        /// The step's loss.
        loss: f64,
    },
    /// An epoch finished.
    Epoch(EpochMetrics),
}

/// The outcome of a training run.
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    /// Epochs run.
    pub epochs: usize,
    /// Optimiser steps run.
    pub steps: usize,
    /// Pairs per epoch (positives and negatives).
    pub train_pairs: usize,
    /// Mean loss of the last epoch.
    pub final_loss: f64,
    /// Mean loss of the first epoch.
    pub first_loss: f64,
    /// Validation top-1 after the last epoch, when evaluated.
    pub val_top1: Option<f64>,
    /// Validation top-2 after the last epoch, when evaluated.
    pub val_top2: Option<f64>,
    /// Mean training throughput (pairs per second).
    pub samples_per_s: f64,
    /// Training classes.
    pub train_classes: usize,
    /// Validation classes.
    pub val_classes: usize,
    /// Test classes (held out; not evaluated in training).
    pub test_classes: usize,
    /// Vocabulary size.
    pub vocab_size: usize,
    /// The model directory.
    pub out_dir: PathBuf,
}

/// Trains the retrieval model on the `train` side of `split` over `classes` with crops from
/// `crops`, validating on its `val` side after every epoch, and writes to `out_dir`:
/// `model.bpk` (weights), `model.json` (model config), `vocab.json`, `config.json` (resolved
/// training config), `split.json`, `metrics.jsonl` (one line an epoch) and `summary.json`. The
/// same config and seed give the same model on the CPU backend.
pub fn train(
    config: &TrainConfig,
    classes: &[ClassRecord],
    split: &Split,
    crops: &dyn CropSource,
    out_dir: &Path,
    mut progress: impl FnMut(Progress),
) -> Result<TrainSummary, ModelError> {
    config.validate()?;
    let run = RunSetup::new(config, classes, split)?;
    run.write_files(out_dir)?;
    let metrics_path = out_dir.join(files::METRICS);
    let mut metrics =
        std::fs::File::create(&metrics_path).map_err(|e| ModelError::io(&metrics_path, e))?;
    let pixels = CropPixels::load(config, &run, crops, &mut progress)?;
    let eval_crops = MemoCrops::new(crops);
    let mut trainer = Trainer::new(config, &run);
    let mut model = trainer.init_model();
    let mut totals = Totals::default();
    for epoch in 1..=config.epochs {
        let t0 = Instant::now();
        let pass;
        (model, pass) = trainer.epoch(model, epoch, &pixels, &mut totals, &mut progress);
        totals.train_pairs = pass.pairs_in_epoch;
        if pass.steps == 0 {
            break;
        }
        let train_s = t0.elapsed().as_secs_f64();
        totals.add_epoch(epoch, &pass, train_s);
        let val = trainer.validate(&model, &eval_crops)?;
        let m = EpochMetrics {
            epoch,
            loss: pass.mean_loss(),
            steps: pass.steps,
            pairs: pass.pairs,
            samples_per_s: pass.pairs as f64 / train_s.max(1e-9),
            val_top1: val.map(|v| v.0),
            val_top2: val.map(|v| v.1),
            val_tasks: val.map_or(0, |v| v.2),
            seconds: t0.elapsed().as_secs_f64(),
        };
        let line = serde_json::to_string(&m).map_err(|e| ModelError::json(&metrics_path, &e))?;
        writeln!(metrics, "{line}").map_err(|e| ModelError::io(&metrics_path, e))?;
        progress(Progress::Epoch(m.clone()));
        totals.last = Some(m);
    }
    trainer.scorer(&model).save(out_dir)?;
    let summary = totals.summary(&run, out_dir);
    write_json(&out_dir.join(files::SUMMARY), &summary)?;
    Ok(summary)
}

/// What a run trains on: the split (after any training-class subset), its validation classes,
/// the training data and the resolved config.
struct RunSetup<'c> {
    config: &'c TrainConfig,
    split: Split,
    val_classes: Vec<ClassRecord>,
    data: TrainingData,
    resolved: TrainConfig,
}

impl<'c> RunSetup<'c> {
    fn new(
        config: &'c TrainConfig,
        classes: &[ClassRecord],
        split: &Split,
    ) -> Result<Self, ModelError> {
        let mut split = split.clone();
        if let Some(k) = config.max_train_classes {
            split = split.with_train_subset(k, config.split_seed.unwrap_or(config.seed));
        }
        let train_classes = Split::select(&split.train, classes)?;
        let val_classes = Split::select(&split.val, classes)?;
        let held_out = Split::select(&split.held_out(), classes)?;
        let data = TrainingData::new(train_classes, &held_out_tokens(&held_out), &config.data)?;
        let mut resolved = config.clone();
        resolved.model.vocab_size = data.vocab.len();
        resolved.model.validate()?;
        Ok(Self {
            config,
            split,
            val_classes,
            data,
            resolved,
        })
    }

    /// The image side the model takes, in pixels.
    fn image_px(&self) -> u32 {
        self.resolved.model.image.image_size as u32
    }

    /// Writes the resolved config, the split and the vocabulary to `out_dir`.
    fn write_files(&self, out_dir: &Path) -> Result<(), ModelError> {
        std::fs::create_dir_all(out_dir).map_err(|e| ModelError::io(out_dir, e))?;
        write_json(&out_dir.join(files::TRAIN_CONFIG), &self.resolved)?;
        self.split.save(&out_dir.join(files::SPLIT))?;
        self.data.vocab.save(&out_dir.join(files::VOCAB))?;
        Ok(())
    }
}

/// All training crops, kept in memory as CHW vectors (and their mirror images when flipping is
/// on); they go through the (trained) image encoder at every step.
struct CropPixels {
    pixels: Vec<Vec<Vec<f32>>>,
    flipped: Vec<Vec<Vec<f32>>>,
}

impl CropPixels {
    fn load(
        config: &TrainConfig,
        run: &RunSetup,
        crops: &dyn CropSource,
        progress: &mut impl FnMut(Progress),
    ) -> Result<Self, ModelError> {
        let (size, total) = (run.image_px(), run.data.classes.len());
        let n_crops = config.data.crops_per_class;
        let mut out = Self {
            pixels: Vec::with_capacity(total),
            flipped: Vec::new(),
        };
        for (k, c) in run.data.classes.iter().enumerate() {
            progress(Progress::Crops { done: k, total });
            let imgs = fetch_crops(crops, &c.id, n_crops, crop_seed(config.seed, &c.id, 1))?;
            out.pixels
                .push(imgs.iter().map(|im| image_to_chw(im, size)).collect());
            if config.data.flip {
                out.flipped.push(
                    imgs.iter()
                        .map(|im| image_to_chw(&image::imageops::flip_horizontal(im), size))
                        .collect(),
                );
            }
        }
        progress(Progress::Crops { done: total, total });
        Ok(out)
    }
}

/// One epoch's pass over its pairs.
struct EpochPass {
    /// Pairs the epoch draws (every epoch draws as many).
    pairs_in_epoch: usize,
    steps: usize,
    pairs: usize,
    loss_sum: f64,
}

impl EpochPass {
    fn mean_loss(&self) -> f64 {
        self.loss_sum / self.steps as f64
    }
}

/// Running totals over the epochs, for the summary.
#[derive(Default)]
struct Totals {
    steps: usize,
    epochs_run: usize,
    first_loss: Option<f64>,
    train_seconds: f64,
    train_samples: usize,
    train_pairs: usize,
    last: Option<EpochMetrics>,
}

impl Totals {
    fn add_epoch(&mut self, epoch: usize, pass: &EpochPass, train_s: f64) {
        self.epochs_run = epoch;
        self.train_seconds += train_s;
        self.train_samples += pass.pairs;
        self.first_loss.get_or_insert(pass.mean_loss());
    }

    fn summary(&self, run: &RunSetup, out_dir: &Path) -> TrainSummary {
        let last = self.last.as_ref();
        TrainSummary {
            epochs: self.epochs_run,
            steps: self.steps,
            train_pairs: self.train_pairs,
            final_loss: last.map_or(f64::NAN, |m| m.loss),
            first_loss: self.first_loss.unwrap_or(f64::NAN),
            val_top1: last.and_then(|m| m.val_top1),
            val_top2: last.and_then(|m| m.val_top2),
            samples_per_s: self.train_samples as f64 / f64::max(self.train_seconds, 1e-9),
            train_classes: run.split.train.len(),
            val_classes: run.split.val.len(),
            test_classes: run.split.test.len(),
            vocab_size: run.data.vocab.len(),
            out_dir: out_dir.to_path_buf(),
        }
    }
}

/// The model, its optimiser and losses, and what a step needs.
struct Trainer<'r, 'c> {
    run: &'r RunSetup<'c>,
    device: Device,
    optim: ModuleOptimizer,
    loss_fn: CosineEmbeddingLoss,
    planned_steps: usize,
    eval_config: EvalConfig,
}

impl<'r, 'c> Trainer<'r, 'c> {
    fn new(config: &TrainConfig, run: &'r RunSetup<'c>) -> Self {
        let device = training_device();
        // Steps of the whole run, for the learning-rate schedule: every epoch has as many pairs.
        let steps_per_epoch = run
            .data
            .pairs(sub_seed(config.seed, 1001))
            .chunks(config.batch_size)
            .filter(|b| b.len() >= 2)
            .count();
        let all_steps = steps_per_epoch * config.epochs;
        Self {
            run,
            device,
            optim: AdamConfig::new().init(),
            loss_fn: CosineEmbeddingLossConfig::new()
                .with_margin(config.margin)
                .init(),
            planned_steps: config.max_steps.map_or(all_steps, |m| m.min(all_steps)),
            eval_config: EvalConfig::new()
                .with_runs(config.eval_runs)
                .with_seed(sub_seed(config.seed, 3))
                .with_examples(0),
        }
    }

    /// The model before training, from the run seed.
    fn init_model(&self) -> RetrievalModel {
        let seed = sub_seed(self.run.config.seed, 2);
        self.run.resolved.model.init_seeded(&self.device, seed)
    }

    /// One epoch: the epoch's pairs in batches, one optimiser step a batch, until the epoch
    /// ends or the run's `max_steps` is reached.
    fn epoch(
        &mut self,
        mut model: RetrievalModel,
        epoch: usize,
        pixels: &CropPixels,
        totals: &mut Totals,
        progress: &mut impl FnMut(Progress),
    ) -> (RetrievalModel, EpochPass) {
        let config = self.run.config;
        let pairs = self
            .run
            .data
            .pairs(sub_seed(config.seed, 1000 + epoch as u64));
        let mut rng = ChaCha8Rng::seed_from_u64(sub_seed(config.seed, 2000 + epoch as u64));
        let batches: Vec<_> = pairs
            .chunks(config.batch_size)
            .filter(|b| b.len() >= 2)
            .collect();
        let mut pass = EpochPass {
            pairs_in_epoch: pairs.len(),
            steps: 0,
            pairs: 0,
            loss_sum: 0.0,
        };
        for (s, batch) in batches.iter().enumerate() {
            if config.max_steps.is_some_and(|m| totals.steps >= m) {
                break;
            }
            let loss;
            (model, loss) = self.step(model, batch, pixels, &mut rng, totals.steps);
            pass.loss_sum += loss;
            pass.steps += 1;
            pass.pairs += batch.len();
            totals.steps += 1;
            progress(Progress::Step {
                epoch,
                step: s + 1,
                steps: batches.len(),
                loss,
            });
        }
        (model, pass)
    }

    /// One optimiser step on `batch`; returns its loss.
    fn step(
        &mut self,
        model: RetrievalModel,
        batch: &[Pair],
        pixels: &CropPixels,
        rng: &mut ChaCha8Rng,
        step: usize,
    ) -> (RetrievalModel, f64) {
        let config = self.run.config;
        let (tokens, last_mask) = encode_tokens(&self.batch_tokens(batch, rng), &self.device);
        let images = self.batch_images(batch, pixels, rng);
        let targets: Vec<i64> = batch.iter().map(|p| p.target).collect();
        let targets =
            Tensor::<1, Int>::from_data(TensorData::new(targets, [batch.len()]), &self.device);
        let t = model.text.forward(tokens, last_mask);
        let i = model.image.forward(images);
        let mut loss = self.loss_fn.forward(t.clone(), i.clone(), targets);
        if config.contrastive_weight > 0.0 {
            let (allowed, positive) =
                contrastive_masks(batch, &self.run.data.classes, &self.device);
            let c = contrastive_loss(t, i, allowed, positive, config.contrastive_temperature);
            loss = loss + c.mul_scalar(config.contrastive_weight);
        }
        let loss_value = f64::from(loss.clone().into_scalar::<f32>());
        let grads = GradientsParams::from_grads(loss.backward(), &model);
        let lr = config
            .lr_schedule
            .rate(config.learning_rate, step, self.planned_steps);
        (self.optim.step(lr, model, grads), loss_value)
    }

    /// The batch's commands as token ids, each word replaced by `UNK` with the word-dropout
    /// probability.
    fn batch_tokens(&self, batch: &[Pair], rng: &mut ChaCha8Rng) -> Vec<Vec<usize>> {
        let dropout = self.run.config.data.word_dropout;
        batch
            .iter()
            .map(|p| {
                let mut ids = self.run.data.vocab.encode(&p.command);
                if dropout > 0.0 {
                    for id in ids.iter_mut() {
                        if rng.random_bool(dropout) {
                            *id = UNK_ID;
                        }
                    }
                }
                ids
            })
            .collect()
    }

    /// The batch's crops (mirrored at random when flipping is on, colour-jittered when jitter
    /// is on) as one image tensor.
    fn batch_images(&self, batch: &[Pair], pixels: &CropPixels, rng: &mut ChaCha8Rng) -> Tensor<4> {
        let data = &self.run.config.data;
        let imgs: Vec<&[f32]> = batch
            .iter()
            .map(|p| {
                if data.flip && rng.random_bool(0.5) {
                    pixels.flipped[p.class][p.crop].as_slice()
                } else {
                    pixels.pixels[p.class][p.crop].as_slice()
                }
            })
            .collect();
        let size = self.run.image_px() as usize;
        if data.hue_jitter_deg <= 0.0 && data.saturation_jitter <= 0.0 {
            return images_tensor(&imgs, size, &self.device);
        }
        let (hue, sat) = (data.hue_jitter_deg, data.saturation_jitter);
        let jittered: Vec<Vec<f32>> = imgs
            .iter()
            .map(|img| {
                let h = rng.random_range(-hue..=hue).to_radians();
                let s = rng.random_range(1.0 - sat..=1.0 + sat);
                let mut v = img.to_vec();
                apply_colour_matrix(&mut v, &colour_jitter_matrix(h, s));
                v
            })
            .collect();
        let imgs: Vec<&[f32]> = jittered.iter().map(Vec::as_slice).collect();
        images_tensor(&imgs, size, &self.device)
    }

    /// The model as it stands, for scoring.
    fn scorer(&self, model: &RetrievalModel) -> EmbeddingModel {
        EmbeddingModel::from_parts(
            model.valid(),
            self.run.data.vocab.clone(),
            self.run.resolved.model.clone(),
        )
    }

    /// Top-1, top-2 and the task count on the validation classes, or `None` when validation is
    /// off or there are too few validation classes for 5-candidate tasks (not a training
    /// error: the epoch is then reported without validation accuracy).
    fn validate(
        &self,
        model: &RetrievalModel,
        crops: &MemoCrops,
    ) -> Result<Option<(f64, f64, usize)>, ModelError> {
        let run = self.run;
        if run.config.eval_runs == 0 || run.val_classes.is_empty() {
            return Ok(None);
        }
        let report = evaluate(
            &self.scorer(model),
            EvalSplit::Unseen,
            &run.val_classes,
            &run.data.classes,
            crops,
            &self.eval_config,
        );
        match report {
            Ok(r) if r.tasks > 0 => Ok(Some((r.top1, r.top2, r.tasks))),
            Ok(_) | Err(ModelError::Data { .. }) => Ok(None),
            Err(e) => Err(e),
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

/// Reads a model directory's `split.json`.
pub fn load_model_split(dir: &Path) -> Result<Split, ModelError> {
    Split::load(&dir.join(files::SPLIT))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t2(v: Vec<f32>, n: usize, d: usize) -> Tensor<2> {
        Tensor::from_data(TensorData::new(v, [n, d]), &training_device())
    }

    fn t1(v: Vec<f32>) -> Tensor<1> {
        let n = v.len();
        Tensor::from_data(TensorData::new(v, [n]), &training_device())
    }

    #[test]
    fn contrastive_loss_is_the_softmax_cross_entropy_over_allowed_crops() {
        // Orthogonal unit embeddings, temperature 1: each row's own cosine is 1, the other 0.
        let eye = vec![1.0, 0.0, 0.0, 1.0];
        let loss = |allowed: Vec<f32>, positive: Vec<f32>| {
            contrastive_loss(
                t2(eye.clone(), 2, 2),
                t2(vec![2.0, 0.0, 0.0, 3.0], 2, 2),
                t2(allowed, 2, 2),
                t1(positive),
                1.0,
            )
            .into_scalar::<f32>()
        };
        let both = (1.0f32 + std::f32::consts::E).ln() - 1.0;
        assert!((loss(vec![1.0; 4], vec![1.0, 1.0]) - both).abs() < 1e-5);
        // Row 0 may not compete with crop 1 (it affords row 0's verb): its term is 0.
        assert!((loss(vec![1.0, 0.0, 1.0, 1.0], vec![1.0, 1.0]) - both / 2.0).abs() < 1e-5);
        // Only positive rows count; none gives 0.
        assert!((loss(vec![1.0; 4], vec![0.0, 1.0]) - both).abs() < 1e-5);
        assert_eq!(loss(vec![1.0; 4], vec![0.0, 0.0]), 0.0);
    }
}
