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
    ClassRecord, CropSource, ModelError, Pair, RetrievalModel, Split, TrainConfig, TrainingData,
    apply_colour_matrix, colour_jitter_matrix, held_out_tokens, image_to_chw,
};
use crate::lang::UNK_ID;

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
