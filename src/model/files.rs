//! Names of the files in a model directory.

/// The weights (burnpack).
pub const WEIGHTS: &str = "model.bpk";
/// The model's [`super::ModelConfig`].
pub const MODEL_CONFIG: &str = "model.json";
/// The vocabulary.
pub const VOCAB: &str = "vocab.json";
/// The resolved training config.
pub const TRAIN_CONFIG: &str = "config.json";
/// The class split.
pub const SPLIT: &str = "split.json";
/// Per-epoch metrics, one JSON object a line.
pub const METRICS: &str = "metrics.jsonl";
/// The [`super::TrainSummary`].
pub const SUMMARY: &str = "summary.json";
