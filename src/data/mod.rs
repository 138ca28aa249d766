//! Training data: the LeRobot v2.1 datasets the simulator's recorder writes, and what the
//! training stages draw from them.
//!
//! - [`lerobot`] reads one dataset directory (meta + parquet episodes, PNG frames) into memory,
//!   rejecting a malformed one with an error that names the file and the problem; it can also
//!   write the same layout, for tests and fixtures.
//! - [`stats`] computes the state/action normalization statistics (`stats.json`) over one or
//!   several datasets.
//! - [`sampler`] joins several datasets (one task and instruction each, or more), draws
//!   T-frame history samples and TCL triplets, and shuffles deterministically by seed.
//! - [`augment`] holds the image augmentations of time-contrastive learning.
//!
//! Everything here is plain Rust data (RGB8 images, `f32` rows, raw unnormalized values): turning
//! it into tensors and normalizing it is the model's preprocessing, shared with serving.

pub mod augment;
pub mod lerobot;
pub mod sampler;
pub mod stats;

use std::path::PathBuf;

pub use augment::{AugmentConfig, AugmentParams};
pub use lerobot::{CameraInfo, Episode, LeRobotDataset};
pub use sampler::{Batch, FrameRef, MultiDataset, Sample, SampleConfig, TclTriplet};
pub use stats::{compute_stats, feature_stats};

/// Why a dataset could not be read or sampled. Every variant names the file (or dataset
/// directory) it is about, so a bad recording is found without a debugger.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    #[error("{}: {problem}", path.display())]
    Missing { path: PathBuf, problem: String },
    #[error("{}: cannot read: {cause}", path.display())]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{}{}: cannot parse: {cause}", path.display(), line.map(|l| format!(" line {l}")).unwrap_or_default())]
    Json {
        path: PathBuf,
        line: Option<usize>,
        cause: serde_json::Error,
    },
    /// A field of a meta file has a value this reader cannot use.
    #[error("{}: {field}: {problem}", path.display())]
    Meta {
        path: PathBuf,
        field: String,
        problem: String,
    },
    #[error("{}: feature {feature:?} has dtype \"video\": video features are not supported yet (record frames with dtype \"image\", PNG bytes in the parquet files)", path.display())]
    VideoUnsupported { path: PathBuf, feature: String },
    #[error("{}: cannot read parquet: {cause}", path.display())]
    Parquet {
        path: PathBuf,
        cause: parquet::errors::ParquetError,
    },
    #[error("{}: cannot decode parquet record batch: {cause}", path.display())]
    Arrow {
        path: PathBuf,
        cause: arrow_schema::ArrowError,
    },
    /// A whole column is missing or has the wrong type.
    #[error("{}: column {column:?}: {problem}", path.display())]
    Column {
        path: PathBuf,
        column: String,
        problem: String,
    },
    /// One value of a column is wrong.
    #[error("{}: row {row}, column {column:?}: {problem}", path.display())]
    Cell {
        path: PathBuf,
        row: usize,
        column: String,
        problem: String,
    },
    /// Datasets that cannot be used together, or a request the datasets cannot serve.
    #[error("{}: {problem}", path.display())]
    Incompatible { path: PathBuf, problem: String },
}
