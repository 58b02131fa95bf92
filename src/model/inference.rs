//! Inference: a trained model loaded once from its directory, scoring crops against a command.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use burn::prelude::*;
use image::RgbImage;

use super::error::{read_json, write_json};
use super::files;
use super::model::l2_normalize;
use super::{ModelConfig, ModelError, RetrievalModel, image_to_chw};
use crate::lang::{PAD_ID, Vocab};

/// The device inference runs on: the first enabled backend (a GPU with the `gpu` feature,
/// otherwise burn's pure-Rust CPU backend).
pub(crate) fn inference_device() -> Device {
    Device::default()
}

/// The device training runs on: [`inference_device`] with autodiff.
pub(crate) fn training_device() -> Device {
    inference_device().autodiff()
}

/// Pads token sequences with `<pad>` and marks each one's last word.
///
/// # Shapes
/// - output: tokens `[batch, max_len]`, last-word mask `[batch, max_len, 1]`
pub(crate) fn encode_tokens(seqs: &[Vec<usize>], device: &Device) -> (Tensor<2, Int>, Tensor<3>) {
    let batch = seqs.len();
    let len = seqs.iter().map(Vec::len).max().unwrap_or(1).max(1);
    let mut ids = vec![PAD_ID as i64; batch * len];
    let mut last = vec![0.0f32; batch * len];
    for (b, s) in seqs.iter().enumerate() {
        for (t, &id) in s.iter().enumerate() {
            ids[b * len + t] = id as i64;
        }
        last[b * len + s.len().max(1) - 1] = 1.0;
    }
    (
        Tensor::from_data(TensorData::new(ids, [batch, len]), device),
        Tensor::from_data(TensorData::new(last, [batch, len, 1]), device),
    )
}

/// Stacks CHW crops into one tensor.
///
/// # Shapes
/// - each input: `3 * size * size`; output: `[batch, 3, size, size]`
pub(crate) fn images_tensor(crops: &[&[f32]], size: usize, device: &Device) -> Tensor<4> {
    let mut all = Vec::with_capacity(crops.len() * 3 * size * size);
    for c in crops {
        all.extend_from_slice(c);
    }
    Tensor::from_data(TensorData::new(all, [crops.len(), 3, size, size]), device)
}

fn to_rows(t: Tensor<2>) -> Result<Vec<Vec<f32>>, ModelError> {
    let [rows, cols] = t.dims();
    let flat = t
        .into_data()
        .try_to_vec::<f32>()
        .map_err(|e| ModelError::Backend {
            message: format!("{e:?}"),
        })?;
    Ok((0..rows)
        .map(|r| flat[r * cols..(r + 1) * cols].to_vec())
        .collect())
}

/// The bundled model's folder: `$HANDME_MODEL`, else `models/default` of the data folder
/// ([`crate::data::data_dir`]).
pub fn bundled_model_dir() -> Result<std::path::PathBuf, crate::data::DataError> {
    match std::env::var_os("HANDME_MODEL") {
        Some(d) if !d.is_empty() => Ok(std::path::PathBuf::from(d)),
        _ => crate::data::data_path("models/default"),
    }
}

/// The trained retrieval model with its vocabulary, ready to score crops against commands.
#[derive(Debug)]
pub struct EmbeddingModel {
    model: RetrievalModel,
    vocab: Vocab,
    config: ModelConfig,
    device: Device,
}

/// Crops embedded per forward pass (bounds memory for large evaluations).
const IMAGE_CHUNK: usize = 64;

impl EmbeddingModel {
    /// Wraps a model (moved to the inference device, in evaluation mode) with its vocabulary.
    pub fn from_parts(model: RetrievalModel, vocab: Vocab, config: ModelConfig) -> Self {
        let device = inference_device();
        let model = model.valid().to_device(&device);
        Self {
            model,
            vocab,
            config,
            device,
        }
    }

    /// Loads a model directory written by [`super::train`] or [`EmbeddingModel::save`]:
    /// `model.json`, `vocab.json` and `model.bpk`. A missing, truncated or mismatched file is
    /// an error naming the file and what mismatched.
    pub fn load(dir: &Path) -> Result<Self, ModelError> {
        let config_path = dir.join(files::MODEL_CONFIG);
        let config: ModelConfig = read_json(&config_path)?;
        config.validate().map_err(|e| ModelError::Json {
            path: config_path.clone(),
            line: 0,
            column: 0,
            message: e.to_string(),
        })?;
        let vocab_path = dir.join(files::VOCAB);
        let vocab = Vocab::load(&vocab_path)?;
        if vocab.len() != config.vocab_size {
            return Err(ModelError::Checkpoint {
                path: vocab_path,
                message: format!(
                    "the vocabulary has {} tokens but {} says vocab_size = {}",
                    vocab.len(),
                    config_path.display(),
                    config.vocab_size
                ),
            });
        }
        let weights = dir.join(files::WEIGHTS);
        if !weights.is_file() {
            return Err(ModelError::Checkpoint {
                path: weights,
                message: "file not found".into(),
            });
        }
        let device = inference_device();
        let fresh = config.init(&device);
        // burn reports shape mismatches and unreadable files as `RecordError`; the
        // `catch_unwind` is a last resort in case a damaged file trips a panic inside the
        // decoder instead, so that a bad checkpoint never takes the caller down.
        let loaded = catch_unwind(AssertUnwindSafe(|| fresh.try_load_file(&weights)));
        let model = match loaded {
            Ok(Ok(m)) => m,
            Ok(Err(e)) => {
                return Err(ModelError::Checkpoint {
                    path: weights,
                    message: e.to_string(),
                });
            }
            Err(panic) => {
                let what = panic
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_else(|| "the decoder panicked".into());
                return Err(ModelError::Checkpoint {
                    path: weights,
                    message: what,
                });
            }
        };
        Ok(Self::from_parts(model, vocab, config))
    }

    /// Writes `model.bpk`, `model.json` and `vocab.json` into `dir` (created if needed).
    pub fn save(&self, dir: &Path) -> Result<(), ModelError> {
        std::fs::create_dir_all(dir).map_err(|e| ModelError::io(dir, e))?;
        write_json(&dir.join(files::MODEL_CONFIG), &self.config)?;
        self.vocab.save(&dir.join(files::VOCAB))?;
        let weights = dir.join(files::WEIGHTS);
        self.model
            .clone()
            .save_file(&weights)
            .map_err(|e| ModelError::Checkpoint {
                path: weights,
                message: e.to_string(),
            })
    }

    /// The vocabulary.
    pub fn vocab(&self) -> &Vocab {
        &self.vocab
    }

    /// The model's hyper-parameters.
    pub fn config(&self) -> &ModelConfig {
        &self.config
    }

    /// Unit-length embeddings of commands (an empty command is an error).
    pub fn embed_commands(&self, commands: &[&str]) -> Result<Vec<Vec<f32>>, ModelError> {
        let seqs: Vec<Vec<usize>> = commands
            .iter()
            .map(|c| {
                let ids = self.vocab.encode(c);
                if ids.is_empty() {
                    Err(ModelError::EmptyCommand {
                        command: c.to_string(),
                    })
                } else {
                    Ok(ids)
                }
            })
            .collect::<Result<_, _>>()?;
        if seqs.is_empty() {
            return Ok(Vec::new());
        }
        let (tokens, last) = encode_tokens(&seqs, &self.device);
        to_rows(l2_normalize(self.model.text.forward(tokens, last)))
    }

    /// Unit-length embeddings of crops (resized to the model's input size).
    pub fn embed_crops(&self, crops: &[RgbImage]) -> Result<Vec<Vec<f32>>, ModelError> {
        let size = self.config.image.image_size;
        let mut out = Vec::with_capacity(crops.len());
        for (k, chunk) in crops.chunks(IMAGE_CHUNK).enumerate() {
            let mut chw = Vec::with_capacity(chunk.len());
            for (j, im) in chunk.iter().enumerate() {
                if im.width() == 0 || im.height() == 0 {
                    return Err(ModelError::Image {
                        index: k * IMAGE_CHUNK + j,
                        message: format!(
                            "{}x{} pixels: expected a non-empty crop",
                            im.width(),
                            im.height()
                        ),
                    });
                }
                chw.push(image_to_chw(im, size as u32));
            }
            let refs: Vec<&[f32]> = chw.iter().map(Vec::as_slice).collect();
            let t = images_tensor(&refs, size, &self.device);
            out.extend(to_rows(l2_normalize(self.model.image.forward(t)))?);
        }
        Ok(out)
    }

    /// Cosine similarity of `command` with each crop, in the crops' order (higher is a better
    /// match). An empty command is an error; no crops give no scores.
    pub fn score(&self, command: &str, crops: &[RgbImage]) -> Result<Vec<f32>, ModelError> {
        let text = self.embed_commands(&[command])?;
        if crops.is_empty() {
            return Ok(Vec::new());
        }
        let images = self.embed_crops(crops)?;
        Ok(images.iter().map(|i| dot(i, &text[0])).collect())
    }
}

/// Dot product of two equal-length vectors.
pub(crate) fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}
