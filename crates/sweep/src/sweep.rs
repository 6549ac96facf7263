//! Sweeps: expand a sweep file into runs, run them (resumable, shardable), and summarise them.
//! [`merge`] reuses the summary half on any set of run folders.

use crate::grid::{Grid, policy_cells};
use crate::summary::{EvalPoint, RunData, check_groups, group, mean, summary_csv, summary_md};
use crate::{Progress, Quiet, SweepError, io};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use trainer::config::line_of;
use drone_run::{Override, PolicyKind, RunConfig};
use trainer::RunOutcome;

type Result<T, E = SweepError> = std::result::Result<T, E>;

/// The `[sweep]` table of a sweep file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepSection {
    name: String,
    scenarios: Vec<String>,
    policies: Vec<String>,
    seeds: Vec<u64>,
}

/// A whole sweep file: `[sweep]`, the `[set]` overrides applied to every run, and the `[grid]`
/// axes ([`crate::grid`]).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFileToml {
    sweep: SweepSection,
    #[serde(default)]
    set: BTreeMap<String, toml::Spanned<toml::Value>>,
    #[serde(default)]
    grid: BTreeMap<String, toml::Spanned<toml::Value>>,
    #[serde(default)]
    deploy: BTreeMap<String, toml::Spanned<toml::Value>>,
}

/// A parsed and resolved sweep.
#[derive(Debug)]
pub struct Sweep {
    /// `[sweep] name`.
    pub name: String,
    /// The `[grid]` axes (none for a plain sweep).
    pub grid: Grid,
    /// The `[deploy]` keys and values ([`crate::deploy`]), each deployed on its own.
    pub deploy: Vec<crate::Axis>,
    /// Every run of the grid, in grid order: scenario, then policy, then cell (the policy's
    /// cells in [`crate::grid`]'s order), then seed.
    pub jobs: Vec<Job>,
}

/// One run of the grid.
#[derive(Debug, Clone)]
pub struct Job {
    /// Index in grid order (shards split on it).
    pub index: usize,
    /// Scenario name (the file stem), used in the run folder name.
    pub scenario: String,
    /// The fully resolved configuration of the run.
    pub config: RunConfig,
    /// Which policy.
    pub policy: PolicyKind,
    /// The run seed.
    pub seed: u64,
    /// The cell's label (`lr=0.003,n_blocks=2`): the grid axes that change this policy's
    /// configuration; empty when none does.
    pub cell: String,
    /// The `[deploy]` keys (indices into [`Sweep::deploy`]) that change this policy's
    /// configuration: its run is evaluated under each of their values after training.
    pub deploy: Vec<usize>,
}

impl Sweep {
    /// The default output folder, `runs/{name}`.
    pub fn default_out(&self) -> PathBuf {
        PathBuf::from("runs").join(&self.name)
    }
}

impl Job {
    /// `{scenario}__{policy}__s{seed}`, or `{scenario}__{policy}__{cell}__s{seed}` in a grid
    /// cell.
    pub fn folder_name(&self) -> String {
        if self.cell.is_empty() {
            format!("{}__{}__s{}", self.scenario, self.policy, self.seed)
        } else {
            format!(
                "{}__{}__{}__s{}",
                self.scenario, self.policy, self.cell, self.seed
            )
        }
    }
}

/// `K/N`: run only the grid indices `i` with `i % N == K − 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based shard number.
    pub k: usize,
    /// Number of shards.
    pub n: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("--shard `{s}`: expected K/N, e.g. 2/4"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| format!("--shard `{s}`: K is not a number"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("--shard `{s}`: N is not a number"))?;
        if n == 0 || k == 0 || k > n {
            return Err(format!("--shard `{s}`: expected 1 ≤ K ≤ N"));
        }
        Ok(Shard { k, n })
    }
}

impl Shard {
    /// Whether grid index `i` belongs to this shard.
    pub fn contains(&self, i: usize) -> bool {
        i % self.n == self.k - 1
    }
}

/// Read a sweep file and resolve every run's configuration (defaults ← scenario file ← the
/// sweep's `[set]` ← its `[grid]` cell ← `cli` overrides). Every cell of every scenario is
/// resolved here, so a bad axis key or value is an error before anything runs.
pub fn load_sweep(path: &Path, cli: &[Override]) -> Result<Sweep> {
    let bad = |message: String| SweepError::SweepFile {
        path: path.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read it: {e}")))?;
    let file: SweepFileToml = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut overrides: Vec<Override> = file
        .set
        .iter()
        .map(|(key, value)| Override {
            key: key.clone(),
            value: value.get_ref().clone(),
            origin: format!(
                "sweep file {}, [set] line {}",
                path.display(),
                line_of(&text, value.span().start)
            ),
        })
        .collect();
    overrides.extend(cli.iter().cloned());
    let grid = Grid::parse(path, &text, &file.grid)?;
    grid.check_not_overridden(path, &overrides)?;
    let deploy = crate::deploy::parse(path, &text, &file.deploy)?;

    let s = &file.sweep;
    for (what, empty) in [
        ("scenarios", s.scenarios.is_empty()),
        ("policies", s.policies.is_empty()),
        ("seeds", s.seeds.is_empty()),
    ] {
        if empty {
            return Err(bad(format!(
                "key `sweep.{what}` is empty; expected at least one entry"
            )));
        }
    }
    let mut policies = Vec::new();
    for p in &s.policies {
        let kind: PolicyKind = p
            .parse()
            .map_err(|e| bad(format!("key `sweep.policies`: {e}")))?;
        policies.push(kind);
    }
    let cells = grid.cells();
    let mut jobs = Vec::new();
    for scen in &s.scenarios {
        let scen_path = scenario_path(base, scen);
        let name = scen_path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or(scen)
            .to_string();
        let scenario_err = |source: trainer::ConfigError| SweepError::Scenario {
            path: path.to_path_buf(),
            scenario: scen.clone(),
            cause: Box::new(source),
        };
        let cell_overrides = |cell: &[usize]| {
            let mut o = grid.overrides(path, cell);
            o.extend(overrides.iter().cloned());
            o
        };
        let configs = cells
            .iter()
            .map(|cell| RunConfig::load(&scen_path, &cell_overrides(cell)))
            .collect::<Result<Vec<_>, _>>()
            .map_err(scenario_err)?;
        // each cell under each deployment value of each key (indexed [cell][key][value]):
        // loaded now, so a bad value fails before anything runs
        let deployed = cells
            .iter()
            .map(|cell| {
                deploy
                    .iter()
                    .map(|axis| {
                        (0..axis.values.len())
                            .map(|v| {
                                let mut o = cell_overrides(cell);
                                o.push(crate::deploy::overrides(path, axis, v));
                                RunConfig::load(&scen_path, &o)
                            })
                            .collect::<Result<Vec<_>, _>>()
                    })
                    .collect::<Result<Vec<_>, _>>()
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(scenario_err)?;
        for &policy in &policies {
            let own = policy_cells(&grid, &cells, &configs, policy).map_err(scenario_err)?;
            for &c in &own.cells {
                let cell = grid.label(&cells[c], &own.axes);
                let trained = configs[c].hash_for(policy).map_err(scenario_err)?;
                let mut deploys = Vec::new();
                for (k, values) in deployed[c].iter().enumerate() {
                    let mut changes = false;
                    for d in values {
                        changes |= d.hash_for(policy).map_err(scenario_err)? != trained;
                    }
                    if changes {
                        deploys.push(k);
                    }
                }
                for &seed in &s.seeds {
                    jobs.push(Job {
                        index: jobs.len(),
                        scenario: name.clone(),
                        config: configs[c].clone(),
                        policy,
                        seed,
                        cell: cell.clone(),
                        deploy: deploys.clone(),
                    });
                }
            }
        }
    }
    check_folder_names(path, &jobs)?;
    Ok(Sweep {
        name: s.name.clone(),
        grid,
        deploy,
        jobs,
    })
}

/// The longest run folder name accepted (file systems allow 255 bytes per component).
const MAX_FOLDER_NAME: usize = 200;

/// Run folder names are unique and short enough for any file system.
fn check_folder_names(path: &Path, jobs: &[Job]) -> Result<()> {
    let mut seen = BTreeMap::new();
    for job in jobs {
        let name = job.folder_name();
        if name.len() > MAX_FOLDER_NAME {
            return Err(SweepError::SweepFile {
                path: path.to_path_buf(),
                message: format!(
                    "run folder name `{name}` is {} bytes, more than {MAX_FOLDER_NAME}; give the \
                     [grid] axes short labels: {{ label = \"…\", values = […] }}",
                    name.len()
                ),
            });
        }
        if seen.insert(name.clone(), job.index).is_some() {
            return Err(SweepError::SweepFile {
                path: path.to_path_buf(),
                message: format!(
                    "two runs would share the folder `{name}` (a scenario or policy listed \
                     twice, or [grid] values that print alike)"
                ),
            });
        }
    }
    Ok(())
}

/// A scenario entry is a name (`nominal` → `<sweep dir>/nominal.toml`) or a path to a `.toml`.
fn scenario_path(base: &Path, entry: &str) -> PathBuf {
    let p = Path::new(entry);
    let p = if p.extension().is_some_and(|e| e == "toml") {
        p.to_path_buf()
    } else {
        PathBuf::from(format!("{entry}.toml"))
    };
    if p.is_absolute() { p } else { base.join(p) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_grid() {
        let n = 4;
        for i in 0..23 {
            let owners: Vec<usize> = (1..=n).filter(|&k| Shard { k, n }.contains(i)).collect();
            assert_eq!(owners.len(), 1, "index {i} owned by {owners:?}");
        }
    }

    #[test]
    fn shard_parse_errors_name_the_problem() {
        let check = |s: &str, ok: Option<Shard>| match (s.parse::<Shard>(), ok) {
            (Ok(got), Some(want)) => assert_eq!(got, want),
            (Err(e), None) => assert!(e.contains(s), "{e}"),
            (got, want) => panic!("{s}: got {got:?}, want {want:?}"),
        };
        check("1/2", Some(Shard { k: 1, n: 2 }));
        check("2/2", Some(Shard { k: 2, n: 2 }));
        check("0/2", None);
        check("3/2", None);
        check("1/0", None);
        check("12", None);
        check("a/b", None);
    }

    #[test]
    fn eta_prices_each_unsettled_run_at_its_kinds_mean() {
        let kind = |p: &str| ("n".to_string(), p.to_string());
        let mut eta = Eta::new(
            vec![kind("quantum"), kind("quantum"), kind("mlp"), kind("mlp")],
            2,
        );
        assert_eq!(eta.seconds_left(), None);
        // quantum measured at 10 s; the unmeasured mlp runs borrow the mean of measured kinds
        let s = eta.settle(0, Some(10.0));
        assert_eq!(
            (s.settled, s.total, s.eta_seconds),
            (1, 4, Some((10.0 + 2.0 * 10.0) / 2.0))
        );
        // mlp measured at 30 s: one quantum and one mlp run left, over two workers
        assert_eq!(
            eta.settle(2, Some(30.0)).eta_seconds,
            Some((10.0 + 30.0) / 2.0)
        );
        // a skipped run settles without a measurement
        assert_eq!(eta.settle(1, None).eta_seconds, Some(30.0 / 2.0));
        assert_eq!(eta.settle(3, Some(50.0)).eta_seconds, Some(0.0));
    }

    #[test]
    fn line_of_counts_from_one() {
        assert_eq!(line_of("a\nb\nc", 0), 1);
        assert_eq!(line_of("a\nb\nc", 2), 2);
        assert_eq!(line_of("a\nb\nc", 4), 3);
    }
}

// ---------------------------------------------------------------------------------------------
// Running a sweep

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
pub fn run_sweep(sweep: &Sweep, opts: SweepOptions<'_>) -> Result<SweepReport> {
    let out = &opts.out;
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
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

/// The time-left estimate of [`crate::SweepStatus::eta_seconds`].
struct Eta {
    /// (scenario, policy) of each selected job, and whether it has settled.
    kinds: Vec<(String, String)>,
    settled: Vec<bool>,
    /// Measured wall seconds per (scenario, policy): sum and count.
    measured: BTreeMap<(String, String), (f64, usize)>,
    workers: usize,
}

impl Eta {
    /// Seeded with the finished runs already in `out` (`timing.csv`).
    fn measured_in(out: &Path, jobs: &[&Job], workers: usize) -> Eta {
        let kinds = jobs
            .iter()
            .map(|j| (j.scenario.clone(), j.policy.name().to_string()))
            .collect();
        let mut eta = Eta::new(kinds, workers);
        for kind in eta.kinds.clone() {
            if let Some(s) = crate::plan::measured_seconds(out, &kind.0, &kind.1) {
                eta.measured.insert(kind, (s, 1));
            }
        }
        eta
    }

    fn new(kinds: Vec<(String, String)>, workers: usize) -> Eta {
        Eta {
            settled: vec![false; kinds.len()],
            kinds,
            measured: BTreeMap::new(),
            workers: workers.max(1),
        }
    }

    /// Job `i` settled (finished in `seconds`, or skipped, interrupted, failed: `None`).
    fn settle(&mut self, i: usize, seconds: Option<f64>) -> crate::SweepStatus {
        if let Some(flag) = self.settled.get_mut(i) {
            *flag = true;
        }
        if let (Some(s), Some(kind)) = (seconds, self.kinds.get(i)) {
            let e = self.measured.entry(kind.clone()).or_insert((0.0, 0));
            e.0 += s;
            e.1 += 1;
        }
        crate::SweepStatus {
            settled: self.settled.iter().filter(|&&s| s).count(),
            total: self.kinds.len(),
            eta_seconds: self.seconds_left(),
        }
    }

    fn seconds_left(&self) -> Option<f64> {
        let means: BTreeMap<&(String, String), f64> = self
            .measured
            .iter()
            .map(|(k, (sum, n))| (k, sum / *n as f64))
            .collect();
        if means.is_empty() {
            return None;
        }
        let fallback = means.values().sum::<f64>() / means.len() as f64;
        let left: f64 = self
            .kinds
            .iter()
            .zip(&self.settled)
            .filter(|(_, settled)| !**settled)
            .map(|(k, _)| means.get(k).copied().unwrap_or(fallback))
            .sum();
        Some(left / self.workers as f64)
    }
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

// ---------------------------------------------------------------------------------------------
// Summaries

/// Run folders among `dirs`: each entry is a run folder (it has `summary.json`) or a folder
/// whose sub-folders are run folders. Sorted by folder name, deduplicated.
fn collect_run_dirs(dirs: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut runs: BTreeMap<String, PathBuf> = BTreeMap::new();
    for d in dirs {
        if d.join("summary.json").is_file() {
            let name = d
                .file_name()
                .and_then(|s| s.to_str())
                .unwrap_or_default()
                .to_string();
            runs.insert(name, d.clone());
            continue;
        }
        let entries = std::fs::read_dir(d).map_err(|e| io(d, e))?;
        for e in entries {
            let p = e.map_err(|e| io(d, e))?.path();
            if p.join("summary.json").is_file() {
                let name = p
                    .file_name()
                    .and_then(|s| s.to_str())
                    .unwrap_or_default()
                    .to_string();
                if let Some(prev) = runs.insert(name.clone(), p.clone()) {
                    return Err(SweepError::Summary(format!(
                        "run {name} appears twice: {} and {}",
                        prev.display(),
                        p.display()
                    )));
                }
            }
        }
    }
    Ok(runs.into_values().collect())
}

/// Summarise any set of run folders into `out` (`cargo xtask merge`): each entry of `dirs` is
/// a run folder or a folder of run folders (e.g. sweep shards). Returns the files written.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<PathBuf>> {
    let runs = collect_run_dirs(dirs)?;
    if runs.is_empty() {
        return Err(SweepError::NoRuns);
    }
    summarise(&runs, out, "Merged runs")
}

struct LoadedRun {
    data: RunData,
    train: Vec<trainer::Row>,
    dir: PathBuf,
}

fn load_run(dir: &Path) -> Result<LoadedRun, trainer::TrainError> {
    let s = trainer::RunSummary::load(dir)?;
    let eval = trainer::read_eval(dir)?;
    let train = trainer::read_metrics(dir)?;
    let (pq, pc) = s
        .actor_params()
        .map_or((0, 0), |p| (p.quantum, p.classical));
    Ok(LoadedRun {
        data: RunData {
            cell: cell_of_folder(dir, &s.policy, s.seed),
            scenario: s.scenario,
            policy: s.policy,
            seed: s.seed,
            params_quantum: pq,
            params_classical: pc,
            params_critic: s.param_counts.get("critic").map_or(0, |c| c.total()),
            eval: eval.iter().map(EvalPoint::of_row).collect(),
            wall_seconds: s.wall_seconds,
            config_hash: s.config_hash,
            deployed: trainer::read_deployed(dir)?
                .into_iter()
                .map(|d| crate::summary::DeployedRun {
                    label: d.label,
                    key: d.key,
                    points: d
                        .rows
                        .iter()
                        .map(|(v, row)| (v.clone(), EvalPoint::of_row(row)))
                        .collect(),
                })
                .collect(),
        },
        train,
        dir: dir.to_path_buf(),
    })
}

/// The grid cell of a run folder named `{scenario}__{policy}__{cell}__s{seed}` (empty for
/// `{scenario}__{policy}__s{seed}` or a folder named otherwise): the part between the policy
/// and the seed. Cell labels never contain `__` ([`crate::grid`]), so this splits uniquely.
fn cell_of_folder(dir: &Path, policy: &str, seed: u64) -> String {
    let name = dir.file_name().and_then(|n| n.to_str()).unwrap_or_default();
    let Some(stem) = name.strip_suffix(&format!("__s{seed}")) else {
        return String::new();
    };
    match stem.rsplit_once(&format!("__{policy}__")) {
        Some((_, cell)) if !cell.contains("__") => cell.to_string(),
        _ => String::new(),
    }
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    trainer::output::write_atomic(path, text.as_bytes()).map_err(|e| SweepError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

/// `intervals-{scenario}.png` (IQM with 95 % CIs per group) and `profiles-{scenario}.png`
/// (performance profiles), training layout and held-out side by side.
fn draw_study_figures(
    out: &Path,
    groups: &[crate::summary::Group<'_>],
    scenario: &str,
) -> Result<Vec<PathBuf>> {
    let draw_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| SweepError::Draw {
            path,
            cause: Box::new(source),
        }
    };
    let mut written = Vec::new();
    let intervals = crate::summary::interval_panels(groups, scenario);
    if !intervals.is_empty() {
        let path = out.join(format!("intervals-{scenario}.png"));
        viz::intervals_png(
            &path,
            &format!("{scenario}: interval estimates over seeds"),
            &intervals,
        )
        .map_err(draw_err(&path))?;
        written.push(path);
    }
    let profiles = crate::summary::profile_panels(groups, scenario);
    if !profiles.is_empty() {
        let path = out.join(format!("profiles-{scenario}.png"));
        viz::profiles_png(
            &path,
            &format!("{scenario}: performance profiles"),
            &profiles,
        )
        .map_err(draw_err(&path))?;
        written.push(path);
    }
    Ok(written)
}

/// `{label}-{scenario}.png` for each deployed label: final support and QoS against the value.
fn draw_level_figures(
    out: &Path,
    groups: &[crate::summary::Group<'_>],
    scenario: &str,
) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for label in crate::deploy::scenario_labels(groups, scenario) {
        let panels = crate::deploy::level_panels(groups, scenario, label);
        if panels.is_empty() {
            continue;
        }
        let path = out.join(format!("{label}-{scenario}.png"));
        viz::levels_png(
            &path,
            &format!("{scenario}: trained and deployed under {label} (mean ± std over seeds)"),
            &panels,
        )
        .map_err(|source| SweepError::Draw {
            path: path.clone(),
            cause: Box::new(source),
        })?;
        written.push(path);
    }
    Ok(written)
}

/// Write `summary.csv`, `summary.md`, `intervals-`, `profiles-` and `curves-<scenario>.png` and, per (scenario, policy), the
/// trajectories and replay page of the lowest seed's first recorded episode.
fn summarise(run_dirs: &[PathBuf], out: &Path, title: &str) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
    let mut loaded = Vec::new();
    for d in run_dirs {
        loaded.push(load_run(d).map_err(|source| SweepError::ReadRun {
            dir: d.clone(),
            cause: Box::new(source),
        })?);
    }
    let data: Vec<RunData> = loaded.iter().map(|r| r.data.clone()).collect();
    check_groups(&data).map_err(SweepError::Summary)?;
    let mut written = Vec::new();
    let csv = out.join("summary.csv");
    write_text(&csv, &summary_csv(&data))?;
    written.push(csv);
    let md = out.join("summary.md");
    write_text(&md, &summary_md(title, &data))?;
    written.push(md);

    let groups = group(&data);
    if let Some(text) = crate::deploy::deployed_csv(&groups) {
        let path = out.join("deployed.csv");
        write_text(&path, &text)?;
        written.push(path);
    }
    let scenarios: Vec<&str> = {
        let mut s: Vec<&str> = groups.iter().map(|g| g.scenario).collect();
        s.dedup();
        s
    };
    let find = |r: &RunData| {
        loaded.iter().find(|l| {
            l.data.scenario == r.scenario
                && l.data.policy == r.policy
                && l.data.cell == r.cell
                && l.data.seed == r.seed
        })
    };
    for scen in scenarios {
        let mut series = Vec::new();
        let mut references = Vec::new();
        for g in groups.iter().filter(|g| g.scenario == scen) {
            let learns = g.policy.parse::<PolicyKind>().is_ok_and(|k| k.learns());
            if learns {
                let runs = g
                    .runs
                    .iter()
                    .filter_map(|r| find(r))
                    .map(|l| viz::RunCurve {
                        seed: l.data.seed,
                        train: l
                            .train
                            .iter()
                            .map(|m| viz::EpochPoint {
                                epoch: m.epoch,
                                reward: m.get("reward").unwrap_or(f64::NAN),
                                support_rate: m.get("support_rate").unwrap_or(f64::NAN),
                                qos: m.get("qos").unwrap_or(f64::NAN),
                            })
                            .collect(),
                        eval: l
                            .data
                            .eval
                            .iter()
                            .map(|e| viz::EpochPoint {
                                epoch: e.epoch,
                                reward: e.reward,
                                support_rate: e.support_rate,
                                qos: e.qos,
                            })
                            .collect(),
                    })
                    .collect();
                series.push(viz::PolicyCurves {
                    policy: g.name(),
                    runs,
                });
            } else {
                let last = |f: fn(&EvalPoint) -> f64| {
                    mean(
                        &g.runs
                            .iter()
                            .filter_map(|r| r.eval.last().map(f))
                            .collect::<Vec<_>>(),
                    )
                };
                references.push(viz::ReferenceLevel {
                    label: g.name(),
                    reward: last(|e| e.reward),
                    support_rate: last(|e| e.support_rate),
                    qos: last(|e| e.qos),
                });
            }
        }
        written.extend(draw_study_figures(out, &groups, scen)?);
        written.extend(draw_level_figures(out, &groups, scen)?);
        if !series.is_empty() {
            let path = out.join(format!("curves-{scen}.png"));
            viz::curves_png(
                &path,
                &format!("{scen}: mean ± 1 std over seeds"),
                &series,
                &references,
                &viz::CurveOptions::default(),
            )
            .map_err(|source| SweepError::Draw {
                path: path.clone(),
                cause: Box::new(source),
            })?;
            written.push(path);
        }
    }
    for g in &groups {
        let Some(first) = g.runs.first().and_then(|r| find(r)) else {
            continue;
        };
        let episodes =
            trainer::load_episodes::<drone_env::EpisodeRecord>(&first.dir).map_err(|source| SweepError::ReadRun {
                dir: first.dir.clone(),
                cause: Box::new(source),
            })?;
        let Some((name, record)) = episodes.first() else {
            continue;
        };
        let stem = if g.cell.is_empty() {
            format!("{}__{}", g.scenario, g.policy)
        } else {
            format!("{}__{}__{}", g.scenario, g.policy, g.cell)
        };
        let t_max = record.frames.len().saturating_sub(1);
        let png = out.join(format!("trajectories-{stem}.png"));
        viz::trajectories_png(record, &png, &viz::snapshot_steps(t_max, 5)).map_err(|source| {
            SweepError::Draw {
                path: png.clone(),
                cause: Box::new(source),
            }
        })?;
        written.push(png);
        let html = out.join(format!("replay-{stem}.html"));
        viz::write_replay(
            record,
            &format!("{stem} seed {} — {name}", first.data.seed),
            &html,
        )
        .map_err(|source| SweepError::Draw {
            path: html.clone(),
            cause: Box::new(source),
        })?;
        written.push(html);
    }
    Ok(written)
}
