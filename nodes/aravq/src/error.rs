//! The crate's one error type.

use std::path::PathBuf;

/// Everything that can go wrong in ARAVQ: a bad config, a bad frame, a bad model-vector file,
/// or a plot that could not be drawn. Messages name the field, index, path and the values
/// expected and got.
#[derive(Debug, thiserror::Error)]
pub enum AravqError {
    /// A config field holds a value ARAVQ cannot run with.
    #[error("invalid ARAVQ config: `{field}` = {value}: {reason}")]
    InvalidConfig {
        /// The field, e.g. `epsilon` or `scale.min[2]`.
        field: String,
        /// The offending value, formatted.
        value: String,
        /// What a valid value looks like.
        reason: String,
    },
    /// A frame with a different number of components than the extractor's dimension.
    #[error("frame has {got} components, expected {expected}")]
    FrameLength {
        /// The extractor's input dimension.
        expected: usize,
        /// The frame's length.
        got: usize,
    },
    /// A frame component that is NaN or infinite (before or after scaling).
    #[error("frame component {index} is {value} (must be finite{stage})")]
    NonFinite {
        /// Index of the component.
        index: usize,
        /// Its value (raw, or scaled when `stage` says so).
        value: f32,
        /// Empty for a raw value, " after scaling" for a value the scaling overflowed.
        stage: &'static str,
    },
    /// A model-vector set that is inconsistent (wrong dimension, non-finite value…).
    #[error("invalid model vectors in {source_name}: {reason}")]
    InvalidModels {
        /// Where the set came from: a file path, or `bytes`.
        source_name: String,
        /// What is wrong.
        reason: String,
    },
    /// Reading or writing a file failed.
    #[error("{action} {path}: {source}")]
    Io {
        /// `reading` or `writing`.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// A model-vector file is not the JSON ARAVQ writes.
    #[error("parsing model vectors from {source_name}: {source}")]
    Json {
        /// A file path, or `bytes`.
        source_name: String,
        /// The underlying error.
        #[source]
        source: serde_json::Error,
    },
    /// The plot's inputs disagree, or drawing/encoding failed.
    #[error("plot {path}: {reason}")]
    Plot {
        /// The PNG being written.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A bus operation of the extractor node failed.
    #[cfg(feature = "node")]
    #[error(transparent)]
    Bus(#[from] engram_bus::BusError),
}
