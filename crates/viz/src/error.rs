//! The one error type of the crate.

use std::path::PathBuf;

/// What can go wrong while drawing or writing a picture, page or log.
#[derive(Debug, thiserror::Error)]
pub enum VizError {
    /// A file or folder could not be created, written or renamed.
    #[error("{action} `{}`: {source}", path.display())]
    Io {
        /// What was being done ("create folder", "write", ...).
        action: &'static str,
        /// The path concerned.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// The episode record is inconsistent (e.g. a frame with the wrong number of drones).
    #[error("invalid episode record: {0}")]
    InvalidRecord(String),
    /// An argument is out of range (a step past the episode's end, a zero image size, ...).
    #[error("invalid input: {0}")]
    InvalidInput(String),
    /// The plotting library failed.
    #[error("drawing failed: {0}")]
    Draw(String),
    /// PNG encoding failed.
    #[error("PNG encoding failed: {0}")]
    Png(String),
    /// The TensorBoard writer failed (encoding, or a panic caught inside `tensorboard-rs`).
    #[error("TensorBoard: {0}")]
    TensorBoard(String),
    /// JSON serialisation of an episode failed.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
}

impl VizError {
    pub(crate) fn io(
        action: &'static str,
        path: impl Into<PathBuf>,
        source: std::io::Error,
    ) -> Self {
        VizError::Io {
            action,
            path: path.into(),
            source,
        }
    }

    pub(crate) fn draw(e: impl std::fmt::Display) -> Self {
        VizError::Draw(e.to_string())
    }
}
