//! One run as the command line does it: the trainer, a TensorBoard recorder, a progress
//! reporter, and at the end `trajectories.png` and the replay pages drawn from the run's
//! episodes.

use crate::{RunProgress, SweepError};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use trainer::{PolicyKind, Recorder, RecorderError, RunConfig, RunOptions, RunOutcome};

/// Folder of the TensorBoard event file inside a run folder.
pub const TENSORBOARD_DIR: &str = "tensorboard";

/// A TensorBoard recorder opened on first use, i.e. after the trainer has claimed the run
/// folder (the trainer refuses a fresh run in a non-empty folder). The first record is the
/// first epoch this process trains (0 for a fresh run, the checkpoint's epoch on resume), so
/// opening there with [`viz::TensorBoardRecorder::open_run`] drops exactly the stale events
/// this process is about to log again.
struct LazyTensorBoard {
    dir: PathBuf,
    config_toml: String,
    inner: Option<viz::TensorBoardRecorder>,
}

impl LazyTensorBoard {
    fn get(&mut self, epoch: usize) -> Result<&mut viz::TensorBoardRecorder, RecorderError> {
        if self.inner.is_none() {
            let err = |e: viz::VizError| RecorderError {
                recorder: "tensorboard".into(),
                message: e.to_string(),
            };
            let tb = viz::TensorBoardRecorder::open_run(&self.dir, epoch).map_err(err)?;
            viz::write_config(&self.dir, &self.config_toml).map_err(err)?;
            self.inner = Some(tb);
        }
        // just set above
        self.inner.as_mut().ok_or_else(|| RecorderError {
            recorder: "tensorboard".into(),
            message: "not open".into(),
        })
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
    /// Threads for the drones' updates (`Some(1)` in sweeps).
    pub threads: Option<usize>,
    /// Where epochs are reported; dropped when the run returns.
    pub progress: Box<dyn RunProgress>,
}

/// Train one run, then draw its pictures. Returns the trainer's outcome.
pub fn run_one(req: RunRequest<'_>) -> Result<RunOutcome, SweepError> {
    let mut tb = LazyTensorBoard {
        dir: req.dir.join(TENSORBOARD_DIR),
        config_toml: req.config.to_toml_string()?,
        inner: None,
    };
    let mut progress = req.progress;
    // `..default()` fills `hooks`, which exists only with trainer's `failpoints` feature
    #[allow(clippy::needless_update)]
    let opts = RunOptions {
        resume: req.resume,
        stop: Some(req.stop.clone()),
        progress: Some(Box::new(move |p: &trainer::Progress| progress.epoch(p))),
        threads: req.threads,
        ..RunOptions::default()
    };
    let outcome = trainer::run_training(
        req.config,
        req.policy,
        req.seed,
        &req.dir,
        opts,
        &mut [&mut tb as &mut dyn Recorder],
    )
    .map_err(|source| SweepError::Run {
        dir: req.dir.clone(),
        cause: Box::new(source),
    })?;
    if let RunOutcome::Finished(_) = &outcome {
        draw_run_pictures(&req.dir)?;
    }
    Ok(outcome)
}

/// `trajectories.png` (the first recorded episode) and one replay page per recorded episode,
/// in the run folder. Returns the files written.
pub fn draw_run_pictures(dir: &Path) -> Result<Vec<PathBuf>, SweepError> {
    let episodes = trainer::load_episodes(dir).map_err(|source| SweepError::ReadRun {
        dir: dir.to_path_buf(),
        cause: Box::new(source),
    })?;
    let mut written = Vec::new();
    for (i, (name, record)) in episodes.iter().enumerate() {
        if i == 0 {
            let t_max = record.frames.len().saturating_sub(1);
            let path = dir.join("trajectories.png");
            viz::trajectories_png(record, &path, &viz::snapshot_steps(t_max, 5)).map_err(
                |source| SweepError::Draw {
                    path: path.clone(),
                    cause: Box::new(source),
                },
            )?;
            written.push(path);
        }
        let path = dir.join(format!("replay-{name}.html"));
        let title = format!(
            "{} — {}",
            dir.file_name().and_then(|s| s.to_str()).unwrap_or("run"),
            name
        );
        viz::write_replay(record, &title, &path).map_err(|source| SweepError::Draw {
            path: path.clone(),
            cause: Box::new(source),
        })?;
        written.push(path);
    }
    Ok(written)
}
