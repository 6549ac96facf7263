//! One run as the command line does it — the same for `cargo xtask train`, every run of a
//! sweep and `qmdrl.train` from Python: the trainer, a TensorBoard recorder (with the run's
//! HParams session: [`crate::hparams`]), a progress reporter, and at the end the pictures
//! drawn from the run's episodes ([`crate::draw_run_pictures`]).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use trainer::{Recorder, RecorderError, RunOptions, RunOutcome, TrainError};

use crate::config::RunConfig;
use crate::pictures::draw_run_pictures;
use crate::spec::PolicyKind;

/// Folder of the TensorBoard event file inside a run folder.
pub const TENSORBOARD_DIR: &str = "tensorboard";

/// Errors of [`run_one`] and [`draw_run_pictures`].
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The run failed, or its folder could not be read for the pictures.
    #[error("run {}: {cause}", dir.display())]
    Train {
        /// The run folder.
        dir: PathBuf,
        /// Why (in the message; not a separate `source`, so a printed error chain does not
        /// repeat it).
        cause: Box<TrainError>,
    },
    /// A figure or replay page could not be drawn (or a run lacks the episode it shows).
    #[error("drawing {}: {cause}", path.display())]
    Draw {
        /// The file.
        path: PathBuf,
        /// Why (in the message, as above).
        cause: Box<viz::VizError>,
    },
}

/// A TensorBoard recorder opened on first use, i.e. after the trainer has claimed the run
/// folder (the trainer refuses a fresh run in a non-empty folder). The first record is the
/// first epoch this process trains (0 for a fresh run, the checkpoint's epoch on resume), so
/// opening there with [`viz::TensorBoardRecorder::open_run`] drops exactly the stale events
/// this process is about to log again. Opening writes the run's HParams session start
/// (kept from the earlier events on resume).
struct LazyTensorBoard {
    dir: PathBuf,
    config_toml: String,
    hparams: viz::HParams,
    inner: Option<viz::TensorBoardRecorder>,
}

fn tensorboard_error(e: viz::VizError) -> RecorderError {
    RecorderError {
        recorder: "tensorboard".into(),
        message: e.to_string(),
    }
}

impl LazyTensorBoard {
    fn get(&mut self, epoch: usize) -> Result<&mut viz::TensorBoardRecorder, RecorderError> {
        let tb = match self.inner.take() {
            Some(tb) => tb,
            None => {
                let err = tensorboard_error;
                let mut tb = viz::TensorBoardRecorder::open_run(&self.dir, epoch).map_err(err)?;
                viz::write_config(&self.dir, &self.config_toml).map_err(err)?;
                tb.add_session_start(&self.hparams).map_err(err)?;
                tb
            }
        };
        Ok(self.inner.insert(tb))
    }
}

impl LazyTensorBoard {
    /// The session-end record of a run that finished in this process (`epochs` trained),
    /// synced; nothing for a run found finished (its records were written when it finished —
    /// unless a process was killed between its final checkpoint and this record: TensorBoard
    /// then shows that session's status as unknown, its hyperparameters and metrics intact).
    fn end_session(&mut self, epochs: usize) -> Result<(), RecorderError> {
        let Some(tb) = self.inner.as_mut() else {
            return Ok(());
        };
        tb.add_session_end(viz::SessionStatus::Success, epochs)
            .and_then(|()| tb.sync())
            .map_err(tensorboard_error)
    }
}

impl Recorder for LazyTensorBoard {
    fn scalar(&mut self, tag: &str, epoch: usize, value: f64) -> Result<(), RecorderError> {
        self.get(epoch)?.scalar(tag, epoch, value)
    }
    fn episode(
        &mut self,
        epoch: usize,
        index: usize,
        record: &dyn std::any::Any,
    ) -> Result<(), RecorderError> {
        self.get(epoch)?.episode(epoch, index, record)
    }
    fn flush(&mut self) -> Result<(), RecorderError> {
        match self.inner.as_mut() {
            Some(tb) => tb.flush(),
            None => Ok(()),
        }
    }
}

/// What to run.
pub struct RunRequest<'a> {
    /// Resolved configuration.
    pub config: &'a RunConfig,
    /// Policy.
    pub policy: PolicyKind,
    /// Seed.
    pub seed: u64,
    /// Run folder.
    pub dir: PathBuf,
    /// Continue a matching run.
    pub resume: bool,
    /// Stop flag (set by Ctrl-C / SIGTERM): the run finishes its epoch and checkpoints.
    pub stop: Arc<AtomicBool>,
    /// Threads for the drones' updates (`Some(1)` in sweeps; `None`: all cores).
    pub threads: Option<usize>,
    /// The sweep-grid cell's label (empty outside a grid), stored in `summary.json`.
    pub cell: String,
    /// The same cell's axes as (label, value), TensorBoard hyperparameters of the run beside
    /// scenario, policy, algorithm and seed ([`crate::run_hparams`]); empty outside a grid.
    pub grid: viz::HParams,
    /// Called after every epoch (a progress bar, a Python signal check); dropped when the run
    /// returns.
    pub progress: Option<trainer::ProgressFn>,
}

/// Train one run, then draw its pictures. Returns the trainer's outcome.
pub fn run_one(req: RunRequest<'_>) -> Result<RunOutcome, RunError> {
    let failed = |cause: TrainError| RunError::Train {
        dir: req.dir.clone(),
        cause: Box::new(cause),
    };
    let mut tb = LazyTensorBoard {
        dir: req.dir.join(TENSORBOARD_DIR),
        config_toml: req.config.to_toml_string().map_err(|e| failed(e.into()))?,
        hparams: crate::run_hparams(req.config, req.policy, req.seed, &req.grid).map_err(failed)?,
        inner: None,
    };
    // `..default()` fills `hooks`, which exists only with trainer's `failpoints` feature
    #[allow(clippy::needless_update)]
    let opts = RunOptions {
        resume: req.resume,
        stop: Some(req.stop.clone()),
        progress: req.progress,
        threads: req.threads,
        cell: req.cell,
        ..RunOptions::default()
    };
    let outcome = crate::run_training(
        req.config,
        req.policy,
        req.seed,
        &req.dir,
        opts,
        &mut [&mut tb as &mut dyn Recorder],
    )
    .map_err(failed)?;
    if let RunOutcome::Finished(summary) = &outcome {
        tb.end_session(summary.epochs)
            .map_err(|e| failed(e.into()))?;
        draw_run_pictures(&req.dir)?;
    }
    Ok(outcome)
}
