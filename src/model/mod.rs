//! The retrieval model: a text encoder and an image encoder trained so that the cosine
//! similarity of a command and an object crop says whether the object affords the verb
//! (Nguyen et al., RSS 2020), with the paper's evaluation protocol and an inference API.
//!
//! Inputs are plain: object classes as [`ClassRecord`]s and crops from a [`CropSource`]
//! (the renderer implements it; [`SyntheticCrops`] draws coloured shapes for tests).

mod crops;
mod data;
mod error;
mod eval;
mod files;
mod inference;
#[allow(clippy::module_inception)]
mod model;
mod render_crops;
mod sheet;
mod split;
mod train_config;
mod training;

pub(crate) use crops::fnv1a;
pub use crops::{CachedCrops, CropError, CropSource, SyntheticCrops, image_to_chw};
pub use data::{
    ClassRecord, DataConfig, Pair, TrainingData, apply_colour_matrix, colour_jitter_matrix,
};
pub use error::ModelError;
pub use eval::{
    CANDIDATES, EvalConfig, EvalExample, EvalReport, EvalSplit, Task, TaskPlan, TaskRules, VerbRow,
    evaluate, make_tasks,
};
pub use inference::{EmbeddingModel, bundled_model_dir};
pub use model::{ImageEncoder, ImageEncoderConfig, ModelConfig, RetrievalModel, TextEncoder};
pub use render_crops::{
    CropRenderConfig, CropStyle, RENDER_CROPS_VERSION, RenderedCrops, ScanCrops, class_records,
    default_crop_cache_dir,
};
pub use sheet::write_contact_sheet;
pub use split::{
    FUNCTION_WORDS, SPLIT_PROCEDURE_VERSION, Side, Split, SplitFile, SplitFractions, VerbTwin,
    content_tokens, head_noun, head_noun_groups, held_out_tokens, official_split_path,
    shared_tokens, verb_twins,
};
pub use train_config::{LrSchedule, TrainConfig, load_train_config};
pub use training::{EpochMetrics, Progress, TrainSummary, load_model_split, train};
