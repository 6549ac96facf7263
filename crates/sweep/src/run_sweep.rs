//! Running a sweep: parallel workers over the grid (or one shard), finished runs skipped,
//! interrupted ones resumed, a stop flag, then the summary ([`crate::merge`]'s half).

use crate::eta::Eta;
use crate::merge::summarise;
use crate::{Job, Progress, Quiet, Shard, Sweep, SweepError};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use trainer::RunOutcome;

type Result<T, E = SweepError> = std::result::Result<T, E>;

/// How to run a sweep.
pub struct SweepOptions<'a> {
    /// Output folder (one run folder per job, and the summary).
    pub out: PathBuf,
    /// Runs in parallel (each single-threaded; at least 1).
    pub jobs: usize,
    /// Run only this slice of the grid.
    pub shard: Option<Shard>,
    /// Stop flag: when set, no new run starts and running ones finish their epoch and
    /// checkpoint ([`SweepReport::interrupted`]).
    pub stop: Arc<AtomicBool>,
    /// Test hook: set the stop flag once this many runs have finished in this call
    /// (deterministic with `jobs = 1`).
    pub stop_after: Option<usize>,
    /// Where progress goes.
    pub progress: &'a dyn Progress,
}

impl SweepOptions<'static> {
    /// Defaults: one run per core, the whole grid, a stop flag nobody sets, notes to stderr.
    pub fn new(out: PathBuf) -> Self {
        Self {
            out,
            jobs: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1),
            shard: None,
            stop: Arc::new(AtomicBool::new(false)),
            stop_after: None,
            progress: &Quiet,
        }
    }
}

/// What a sweep invocation did.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepReport {
    /// Stopped (stop flag or [`SweepOptions::stop_after`]) before every run finished: finished
    /// runs are kept, interrupted ones checkpointed, no summary written. Run it again to
    /// continue.
    pub interrupted: bool,
    /// Runs of this invocation (the shard's, or the whole grid's).
    pub runs: usize,
    /// Runs that finished in this call.
    pub finished: usize,
    /// Runs found finished earlier and skipped.
    pub skipped: usize,
    /// The summary files written (none when interrupted).
    pub written: Vec<PathBuf>,
    /// Wall-clock seconds of this call.
    pub wall_seconds: f64,
}

/// What happened to one job.
enum JobOutcome {
    /// Trained to the end, in this many wall seconds.
    Finished(f64),
    Skipped,
    Interrupted,
}

/// Run every job of the sweep (or of one shard), then summarise the runs it covers. Runs that
/// fail do not stop the others; they are reported together as [`SweepError::RunsFailed`].
///
/// The whole call holds the output folder's sweep lock ([`crate::SWEEP_LOCK_FILE`]): while
/// another live sweep holds it, this one runs nothing and returns
/// [`SweepError::SweepLocked`] at once.
pub fn run_sweep(sweep: &Sweep, opts: SweepOptions<'_>) -> Result<SweepReport> {
    let out = &opts.out;
    let _lock = crate::lock::lock_out(out, opts.progress)?;
    write_experiment(sweep, out)?;
    let selected: Vec<&Job> = sweep
        .jobs
        .iter()
        .filter(|j| opts.shard.is_none_or(|s| s.contains(j.index)))
        .collect();
    let n_workers = opts.jobs.max(1);
    let shard_text = opts
        .shard
        .map(|s| format!(" (shard {}/{})", s.k, s.n))
        .unwrap_or_default();
    let progress = opts.progress;
    progress.note(&format!(
        "sweep `{}`{shard_text}: {} of {} runs, {} at a time, into {}",
        sweep.name,
        selected.len(),
        sweep.jobs.len(),
        n_workers,
        out.display()
    ));
    progress.sweep_started(selected.len());
    let stop = &opts.stop;
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let skipped = AtomicUsize::new(0);
    let errors: Mutex<Vec<(usize, String, String)>> = Mutex::new(Vec::new());
    let eta = Mutex::new(Eta::measured_in(out, &selected, n_workers));
    let started = std::time::Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..n_workers.min(selected.len().max(1)) {
            scope.spawn(|| {
                loop {
                    if stop.load(Ordering::SeqCst) {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(job) = selected.get(i) else { break };
                    let dir = out.join(job.folder_name());
                    let result = run_job(job, &dir, stop, progress)
                        .and_then(|outcome| deploy_job(sweep, job, &dir, outcome, progress));
                    if let Ok(mut eta) = eta.lock() {
                        let seconds = match &result {
                            Ok(JobOutcome::Finished(s)) => Some(*s),
                            _ => None,
                        };
                        progress.run_settled(&eta.settle(i, seconds));
                    }
                    match result {
                        Ok(JobOutcome::Finished(_)) => {
                            let n = finished.fetch_add(1, Ordering::SeqCst) + 1;
                            if opts.stop_after.is_some_and(|k| n >= k) {
                                stop.store(true, Ordering::SeqCst);
                            }
                        }
                        Ok(JobOutcome::Skipped) => {
                            skipped.fetch_add(1, Ordering::SeqCst);
                        }
                        Ok(JobOutcome::Interrupted) => {}
                        Err(e) => {
                            if let Ok(mut errs) = errors.lock() {
                                errs.push((i, job.folder_name(), e.to_string()));
                            }
                        }
                    }
                }
            });
        }
    });
    progress.sweep_ended();
    let mut errors = errors.into_inner().unwrap_or_default();
    if !errors.is_empty() {
        errors.sort();
        return Err(SweepError::RunsFailed {
            failed: errors.into_iter().map(|(_, n, e)| (n, e)).collect(),
            total: selected.len(),
            scope: match opts.shard {
                Some(s) => format!("shard {}/{}", s.k, s.n),
                None => "this sweep".into(),
            },
        });
    }
    let mut report = SweepReport {
        interrupted: false,
        runs: selected.len(),
        finished: finished.into_inner(),
        skipped: skipped.into_inner(),
        written: Vec::new(),
        wall_seconds: 0.0,
    };
    if stop.load(Ordering::SeqCst) {
        report.interrupted = true;
    } else {
        let dirs: Vec<PathBuf> = selected.iter().map(|j| out.join(j.folder_name())).collect();
        report.written = summarise(&dirs, out, &format!("Sweep `{}`{shard_text}", sweep.name))?;
    }
    report.wall_seconds = started.elapsed().as_secs_f64();
    Ok(report)
}

/// The sweep's TensorBoard HParams experiment, an event file in `out` (replacing an earlier
/// invocation's): every hyperparameter with the values the whole grid's runs take (each run
/// writes its own session, [`drone_run::run_one`]), and [`drone_run::HPARAMS_METRICS`].
/// TensorBoard opened on `out` lists the runs in its HParams dashboard.
fn write_experiment(sweep: &Sweep, out: &Path) -> Result<PathBuf> {
    let sessions = sweep
        .jobs
        .iter()
        .map(|j| {
            drone_run::run_hparams(&j.config, j.policy, j.seed, &j.grid).map_err(|cause| {
                SweepError::Run {
                    dir: out.join(j.folder_name()),
                    cause: Box::new(cause),
                }
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let draw = |cause| SweepError::Draw {
        path: out.to_path_buf(),
        cause: Box::new(cause),
    };
    let experiment = viz::HParamsExperiment::from_sessions(
        &sweep.name,
        &format!("sweep `{}`: {} runs", sweep.name, sweep.jobs.len()),
        &sessions,
        drone_run::hparams_metrics(),
    )
    .map_err(draw)?;
    viz::write_hparams_experiment(out, &experiment).map_err(draw)
}

/// After a run finished (now or earlier): its `[deploy]` evaluations.
fn deploy_job(
    sweep: &Sweep,
    job: &Job,
    dir: &Path,
    outcome: JobOutcome,
    progress: &dyn Progress,
) -> Result<JobOutcome> {
    if matches!(outcome, JobOutcome::Interrupted) {
        return Ok(outcome);
    }
    for axis in job.deploy.iter().filter_map(|&k| sweep.deploy.get(k)) {
        if crate::deploy::deploy_run(job, dir, axis)? {
            progress.note(&format!(
                "{}: evaluated under {} value(s) of `{}`",
                job.folder_name(),
                axis.values.len(),
                axis.key
            ));
        }
    }
    Ok(outcome)
}

/// Whether `dir` holds this job's finished run (its summary matching the resolved config).
fn is_finished(job: &Job, dir: &Path) -> Result<bool> {
    drone_run::finished_summary(dir, &job.config, job.policy, job.seed)
        .map(|s| s.is_some())
        .map_err(|source| SweepError::ReadRun {
            dir: dir.to_path_buf(),
            cause: Box::new(source),
        })
}

/// Run (or skip, or resume) one job.
fn run_job(
    job: &Job,
    dir: &Path,
    stop: &Arc<AtomicBool>,
    progress: &dyn Progress,
) -> Result<JobOutcome> {
    if is_finished(job, dir)? {
        progress.note(&format!("{}: finished earlier, skipped", job.folder_name()));
        return Ok(JobOutcome::Skipped);
    }
    let mut run_progress = progress.run_started(&job.folder_name(), job.config.train.epochs);
    let outcome = drone_run::run_one(drone_run::RunRequest {
        config: &job.config,
        policy: job.policy,
        seed: job.seed,
        dir: dir.to_path_buf(),
        resume: true,
        stop: stop.clone(),
        threads: Some(1),
        cell: job.cell.clone(),
        grid: job.grid.clone(),
        progress: Some(Box::new(move |p: &trainer::Progress| run_progress.epoch(p))),
    })?;
    match outcome {
        RunOutcome::Finished(s) => {
            progress.note(&format!(
                "{}: support {:.3}, QoS {:.3} in {:.1} s",
                job.folder_name(),
                s.metric("support_rate").unwrap_or(f64::NAN),
                s.metric("qos").unwrap_or(f64::NAN),
                s.wall_seconds
            ));
            Ok(JobOutcome::Finished(s.wall_seconds))
        }
        RunOutcome::Interrupted { epoch, .. } => {
            progress.note(&format!(
                "{}: interrupted after epoch {epoch}, checkpointed",
                job.folder_name()
            ));
            Ok(JobOutcome::Interrupted)
        }
    }
}
