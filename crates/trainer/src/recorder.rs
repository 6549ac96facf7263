//! The logging hook: `trainer` reports through [`Recorder`] and never knows file formats
//! beyond its own run folder. `viz` implements it for TensorBoard.

/// A sink for training scalars and finished evaluation episodes.
pub trait Recorder {
    /// One scalar, e.g. `("charts/support_rate", epoch, 0.81)`.
    fn scalar(&mut self, tag: &str, epoch: usize, value: f64) -> Result<(), RecorderError>;
    /// A finished evaluation episode after epoch `epoch` (`index` = which evaluation episode):
    /// the environment's [`marl_env::TrainEnv::Record`]. A recorder draws the record types it
    /// knows (downcasting) and ignores the others; the default ignores all.
    fn episode(
        &mut self,
        epoch: usize,
        index: usize,
        record: &dyn std::any::Any,
    ) -> Result<(), RecorderError> {
        let _ = (epoch, index, record);
        Ok(())
    }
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

/// A recorder that keeps everything in memory (for tests): the scalars, and the episodes
/// whose record type is `R` (the environment's [`marl_env::TrainEnv::Record`]; others are
/// ignored).
#[derive(Debug, Clone, PartialEq)]
pub struct MemoryRecorder<R = ()> {
    /// Every scalar, in order: `(tag, epoch, value)`.
    pub scalars: Vec<(String, usize, f64)>,
    /// Every episode of record type `R`: `(epoch, index, record)`.
    pub episodes: Vec<(usize, usize, R)>,
    /// Number of `flush` calls.
    pub flushes: usize,
}

impl<R> Default for MemoryRecorder<R> {
    fn default() -> Self {
        Self {
            scalars: Vec::new(),
            episodes: Vec::new(),
            flushes: 0,
        }
    }
}

impl<R> MemoryRecorder<R> {
    /// The values recorded under `tag`, as `(epoch, value)`.
    pub fn series(&self, tag: &str) -> Vec<(usize, f64)> {
        self.scalars
            .iter()
            .filter(|(t, _, _)| t == tag)
            .map(|(_, e, v)| (*e, *v))
            .collect()
    }
}

impl<R: Clone + 'static> Recorder for MemoryRecorder<R> {
    fn scalar(&mut self, tag: &str, epoch: usize, value: f64) -> Result<(), RecorderError> {
        self.scalars.push((tag.to_string(), epoch, value));
        Ok(())
    }
    fn episode(
        &mut self,
        epoch: usize,
        index: usize,
        record: &dyn std::any::Any,
    ) -> Result<(), RecorderError> {
        if let Some(r) = record.downcast_ref::<R>() {
            self.episodes.push((epoch, index, r.clone()));
        }
        Ok(())
    }
    fn flush(&mut self) -> Result<(), RecorderError> {
        self.flushes += 1;
        Ok(())
    }
}
