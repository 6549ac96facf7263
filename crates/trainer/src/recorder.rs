//! The logging hook: `trainer` reports through [`Recorder`] and never knows file formats
//! beyond its own run folder. `viz` implements it for TensorBoard.

use drone_env::EpisodeRecord;

/// A sink for training scalars and finished evaluation episodes.
pub trait Recorder {
    /// One scalar, e.g. `("charts/support_rate", epoch, 0.81)`.
    fn scalar(&mut self, tag: &str, epoch: usize, value: f64) -> Result<(), RecorderError>;
    /// A finished evaluation episode after epoch `epoch` (`index` = which evaluation episode).
    fn episode(&mut self, epoch: usize, index: usize, record: &EpisodeRecord) -> Result<(), RecorderError>;
    /// Make everything recorded so far durable.
    fn flush(&mut self) -> Result<(), RecorderError>;
}

/// A recorder that failed (I/O, encoding).
#[derive(Debug, thiserror::Error)]
#[error("recorder `{recorder}`: {message}")]
pub struct RecorderError {
    /// Which recorder failed.
    pub recorder: String,
    /// What went wrong.
    pub message: String,
}
