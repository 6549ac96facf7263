//! `sweep`: the paper's experiment as a library — expand a sweep file into a grid of runs
//! (scenarios × policies × `[grid]` cells × seeds, [`grid`]), run them in parallel (resumable, shardable), and summarise
//! any set of run folders into `summary.csv`, `summary.md`, `marl_eval.json` and figures.
//!
//! `xtask` is a thin command line over it; other front ends (the Python package) call the same
//! functions:
//!
//! ```no_run
//! use std::path::Path;
//! let sweep = sweep::load_sweep(Path::new("scenarios/paper.toml"), &[])?;
//! let report = sweep::run_sweep(&sweep, sweep::SweepOptions::new(sweep.default_out()))?;
//! if report.interrupted {
//!     println!("stopped; run it again to continue");
//! } else {
//!     println!("wrote {:?}", report.written);
//! }
//! let merged = sweep::merge(&[sweep.default_out()], Path::new("runs/merged"))?;
//! # Ok::<(), sweep::SweepError>(())
//! ```
//!
//! - [`load_sweep`]`(path, overrides)` → [`Sweep`] (every run's resolved configuration);
//! - [`run_sweep`]`(&Sweep, `[`SweepOptions`]`)` → [`SweepReport`]: runs the grid (or one
//!   [`Shard`]), skips finished runs, resumes interrupted ones, honours the stop flag, then
//!   summarises; one sweep per output folder (a second is refused: [`SweepError::SweepLocked`]);
//! - [`merge`]`(dirs, out)` → the files written: the summary half on any run folders (each
//!   run's grid cell read from its `summary.json`);
//! - every run is `drone_run::run_one` (one run as the command line does it: trainer +
//!   TensorBoard + pictures), the same function `cargo xtask train` and Python call;
//! - [`summary`]: the pure aggregation functions behind `summary.csv` and `summary.md`;
//!   [`marl_eval`]: `marl_eval.json`, the evaluations in `marl-eval`'s raw-data format.
//!
//! Progress goes through the [`Progress`] and [`RunProgress`] traits, so the library draws no
//! terminal UI: `xtask` implements them with indicatif bars, [`Quiet`] prints notes to stderr.
//! Errors are [`SweepError`] values.
//!
//! What it is not: it holds no numerics beyond aggregation over runs (training is `trainer`'s,
//! pictures are `viz`'s), and it parses no command line and installs no signal handler — the
//! caller owns the stop flag.

#![warn(missing_docs)]

mod deploy;
mod eta;
pub mod grid;
mod lock;
pub mod marl_eval;
mod merge;
mod plan;
mod run_sweep;
pub mod summary;
mod sweep_file;

use std::path::PathBuf;

pub use grid::{Axis, Grid};
pub use lock::SWEEP_LOCK_FILE;
pub use merge::merge;
pub use plan::{Plan, PlannedCell, plan};
pub use run_sweep::{SweepOptions, SweepReport, run_sweep};
pub use sweep_file::{Job, Shard, Sweep, load_sweep};

/// Errors of sweeps, runs driven by this crate, and summaries.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A file or folder could not be read or written.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// The sweep file is invalid.
    #[error("sweep file {}: {message}", path.display())]
    SweepFile {
        /// The sweep file.
        path: PathBuf,
        /// What is wrong, naming the key.
        message: String,
    },
    /// A scenario of the sweep file does not load.
    #[error("in sweep file {}, scenario `{scenario}`: {cause}", path.display())]
    Scenario {
        /// The sweep file.
        path: PathBuf,
        /// The scenario entry.
        scenario: String,
        /// Why (in the message; not a separate `source`, so a printed error chain does not
        /// repeat it).
        cause: Box<trainer::ConfigError>,
    },
    /// A configuration could not be serialised.
    #[error(transparent)]
    Config(Box<trainer::ConfigError>),
    /// A run failed.
    #[error("run {}: {cause}", dir.display())]
    Run {
        /// The run folder.
        dir: PathBuf,
        /// Why (in the message; not a separate `source`, so a printed error chain does not
        /// repeat it).
        cause: Box<trainer::TrainError>,
    },
    /// A run folder could not be read for the summary.
    #[error("reading run {}: {cause}", dir.display())]
    ReadRun {
        /// The run folder.
        dir: PathBuf,
        /// Why (in the message; not a separate `source`, so a printed error chain does not
        /// repeat it).
        cause: Box<trainer::TrainError>,
    },
    /// A figure or page could not be drawn.
    #[error("drawing {}: {cause}", path.display())]
    Draw {
        /// The file.
        path: PathBuf,
        /// Why (in the message; not a separate `source`, so a printed error chain does not
        /// repeat it).
        cause: Box<viz::VizError>,
    },
    /// The runs cannot be summarised together (mixed configurations, a repeated seed or run).
    #[error("{0}")]
    Summary(String),
    /// Another live sweep holds the output folder's sweep lock ([`SWEEP_LOCK_FILE`]); this one
    /// ran nothing. The kernel releases the lock when that process exits, however it exits.
    #[error(
        "{} is in use by another sweep ({holder}); wait for it to finish, stop it, or give this \
         one another --out (shards of one grid run into separate folders, then `merge`)",
        lock.parent().unwrap_or(lock).display()
    )]
    SweepLocked {
        /// The lock file (`OUT/sweep.lock`).
        lock: PathBuf,
        /// Its content (`pid N`), naming the holder.
        holder: String,
    },
    /// A run folder's `summary.json` names a policy that is not one.
    #[error("run {}: summary.json names the policy `{policy}`, which is not a policy: {message}", dir.display())]
    UnknownPolicy {
        /// The run folder.
        dir: PathBuf,
        /// The name read.
        policy: String,
        /// Why it does not parse (the accepted names).
        message: String,
    },
    /// No finished run under the given folders.
    #[error("no finished run (a folder with summary.json) under the given folders")]
    NoRuns,
    /// Some runs of this invocation failed; the others are kept.
    #[error(
        "{} of the {total} runs of {scope} failed; fix the cause and run the same command again \
         (finished runs are kept)",
        failed.len()
    )]
    RunsFailed {
        /// `(run folder name, error message)` of each failed run.
        failed: Vec<(String, String)>,
        /// Runs this invocation covers (the shard's, or the whole grid's).
        total: usize,
        /// `this sweep` or `shard K/N`.
        scope: String,
    },
}

impl From<drone_run::RunError> for SweepError {
    fn from(e: drone_run::RunError) -> Self {
        match e {
            drone_run::RunError::Train { dir, cause } => SweepError::Run { dir, cause },
            drone_run::RunError::Draw { path, cause } => SweepError::Draw { path, cause },
        }
    }
}

impl From<trainer::ConfigError> for SweepError {
    fn from(e: trainer::ConfigError) -> Self {
        SweepError::Config(Box::new(e))
    }
}

/// How a sweep reports what it does. Called from the worker threads.
pub trait Progress: Sync {
    /// A line for the user: the sweep's plan, a run finished, skipped or interrupted.
    fn note(&self, line: &str);
    /// The sweep starts `runs` runs.
    fn sweep_started(&self, runs: usize) {
        let _ = runs;
    }
    /// A run of `epochs` epochs, folder name `name`, starts training: its epoch reporter.
    fn run_started(&self, name: &str, epochs: usize) -> Box<dyn RunProgress> {
        let _ = (name, epochs);
        Box::new(NoRunProgress)
    }
    /// One run is settled (finished, skipped, interrupted or failed); `status` counts the
    /// settled runs and estimates the time left.
    fn run_settled(&self, status: &SweepStatus) {
        let _ = status;
    }
    /// Every worker has stopped.
    fn sweep_ended(&self) {}
}

/// Where a sweep stands, after each settled run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepStatus {
    /// Runs settled so far in this invocation.
    pub settled: usize,
    /// Runs of this invocation.
    pub total: usize,
    /// Estimated seconds until the last run settles: the runs not yet settled, each at the
    /// measured mean wall time of finished runs of its scenario and policy (this call's, and
    /// earlier ones' `timing.csv` in the output folder; the mean over all measured kinds for a
    /// kind not measured yet), spread over the workers. `None` until some run is measured.
    pub eta_seconds: Option<f64>,
}

/// Per-epoch progress of one run; dropped when the run returns.
pub trait RunProgress: Send {
    /// An epoch completed.
    fn epoch(&mut self, progress: &trainer::Progress);
}

/// Notes to stderr, nothing else.
#[derive(Debug, Clone, Copy, Default)]
pub struct Quiet;

impl Progress for Quiet {
    fn note(&self, line: &str) {
        eprintln!("{line}");
    }
}

/// A [`RunProgress`] that ignores every epoch.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoRunProgress;

impl RunProgress for NoRunProgress {
    fn epoch(&mut self, _progress: &trainer::Progress) {}
}

fn io(path: &std::path::Path, e: std::io::Error) -> SweepError {
    SweepError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}
