//! Which checkpoint a resume continues from: `checkpoint/state.bin` if it is whole, of this
//! run, and its logs still hold every row it counted; otherwise `checkpoint/previous.bin` on
//! the same terms, with a warning naming both. The logs are then cut to the chosen
//! checkpoint's lengths ([`RunDir::open_csv`]).

use std::path::{Path, PathBuf};

use super::csv_files::{LogHeaders, check_log};
use super::{RunDir, RunIdentity};
use crate::TrainError;
use crate::checkpoint::{self, Body, CheckpointError, TrainState};

/// What a run folder's checkpoints offer a resume.
#[allow(clippy::large_enum_variant)] // built once per run
#[derive(Debug, Clone, PartialEq)]
pub enum Resumable {
    /// No checkpoint at all.
    Nothing,
    /// The final checkpoint of a finished run (its completed epochs).
    Finished {
        /// Completed epochs.
        epochs: usize,
    },
    /// A full checkpoint whose logs hold every row it counted.
    Full(TrainState),
}

impl RunDir {
    /// The checkpoint to resume the run `id` from (see the module docs). A checkpoint of
    /// another run is refused at once ([`CheckpointError::Mismatch`]); a corrupted one, or one
    /// whose logs lost rows it counted, makes way for `previous.bin`. When nothing usable is
    /// left the error is the refused checkpoint's own (both, when both were refused:
    /// [`TrainError::NoUsableCheckpoint`]).
    pub fn resumable(&self, id: &RunIdentity, logs: &LogHeaders) -> Result<Resumable, TrainError> {
        let latest = self.checkpoint_path();
        let mut refused: Vec<(PathBuf, TrainError)> = Vec::new();
        let mut latest_missing = false;
        for path in [latest.clone(), self.previous_checkpoint_path()] {
            let Some(bytes) = self.read_optional(&path)? else {
                latest_missing |= path == latest;
                continue;
            };
            match self.usable(&bytes, id, logs) {
                Ok(found) => {
                    if path != latest {
                        self.warn_fallback(&refused, latest_missing, &path, &found);
                    }
                    return Ok(found);
                }
                Err(e @ TrainError::Checkpoint(CheckpointError::Mismatch { .. })) => {
                    return Err(e);
                }
                Err(e) => refused.push((path, e)),
            }
        }
        match refused.len() {
            0 => Ok(Resumable::Nothing),
            1 => Err(refused.remove(0).1),
            _ => Err(TrainError::NoUsableCheckpoint {
                dir: self.root().to_path_buf(),
                reasons: refused
                    .iter()
                    .map(|(p, e)| format!("{}: {e}", self.relative(p)))
                    .collect(),
            }),
        }
    }

    /// The checkpoint `bytes` decoded for `id`, a full one only if its logs fit.
    fn usable(
        &self,
        bytes: &[u8],
        id: &RunIdentity,
        logs: &LogHeaders,
    ) -> Result<Resumable, TrainError> {
        match checkpoint::decode(bytes, Some(id))? {
            (_, Body::Final { epochs, .. }) => Ok(Resumable::Finished { epochs }),
            (_, Body::Full(state)) => {
                for (path, header, len) in [
                    (self.metrics_path(), &logs.metrics, state.csv.metrics),
                    (self.eval_path(), &logs.eval, state.csv.eval),
                    (self.timing_path(), &logs.timing, state.csv.timing),
                ] {
                    let old = self.read_optional(&path)?.unwrap_or_default();
                    check_log(&path, &old, header, len, state.epoch)?;
                }
                Ok(Resumable::Full(state))
            }
        }
    }

    /// The warning of a resume from `previous.bin`, naming both checkpoints.
    fn warn_fallback(
        &self,
        refused: &[(PathBuf, TrainError)],
        latest_missing: bool,
        used: &Path,
        found: &Resumable,
    ) {
        let latest = self.relative(&self.checkpoint_path());
        let why = match refused.first() {
            Some((_, e)) => format!("{latest} is refused ({e})"),
            None if latest_missing => {
                format!("{latest} is missing (the process died while replacing it)")
            }
            None => format!("{latest} is not usable"),
        };
        let epoch = match found {
            Resumable::Full(s) => s.epoch.to_string(),
            Resumable::Finished { epochs } => epochs.to_string(),
            Resumable::Nothing => "?".into(),
        };
        tracing::warn!(
            "{}: {why}; resuming from the previous checkpoint {} (after epoch {epoch}) instead, \
             its logs cut back to its lengths",
            self.root().display(),
            self.relative(used)
        );
    }

    /// `path` relative to the run folder, for messages.
    fn relative(&self, path: &Path) -> String {
        path.strip_prefix(self.root())
            .unwrap_or(path)
            .display()
            .to_string()
    }
}
