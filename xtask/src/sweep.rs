//! `cargo xtask sweep`: expand a sweep file into runs, run them (resumable, shardable), and
//! summarise them. `cargo xtask merge` reuses the summary half on any set of run folders.

use crate::summary::{EvalPoint, RunData, check_groups, group, mean, summary_csv, summary_md};
use anyhow::{Context, Result, bail};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use trainer::config::line_of;
use trainer::{Override, PolicyKind, RunConfig, RunOutcome};

/// The `[sweep]` table of a sweep file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepSection {
    name: String,
    scenarios: Vec<String>,
    policies: Vec<String>,
    seeds: Vec<u64>,
}

/// A whole sweep file: `[sweep]` and the `[set]` overrides applied to every run.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFileToml {
    sweep: SweepSection,
    #[serde(default)]
    set: BTreeMap<String, toml::Spanned<toml::Value>>,
}

/// A parsed and resolved sweep.
#[derive(Debug)]
pub struct Sweep {
    /// `[sweep] name`.
    pub name: String,
    /// Every run of the grid, in grid order (scenario, then policy, then seed).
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
}

impl Job {
    /// `{scenario}__{policy}__s{seed}`.
    pub fn folder_name(&self) -> String {
        format!("{}__{}__s{}", self.scenario, self.policy, self.seed)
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
/// sweep's `[set]` ← `cli` overrides).
pub fn load_sweep(path: &Path, cli: &[Override]) -> Result<Sweep> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read sweep file {}", path.display()))?;
    let file: SweepFileToml =
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("sweep file {}: {e}", path.display()))?;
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

    let s = &file.sweep;
    for (what, empty) in [
        ("scenarios", s.scenarios.is_empty()),
        ("policies", s.policies.is_empty()),
        ("seeds", s.seeds.is_empty()),
    ] {
        if empty {
            bail!(
                "sweep file {}: key `sweep.{what}` is empty; expected at least one entry",
                path.display()
            );
        }
    }
    let mut policies = Vec::new();
    for p in &s.policies {
        let kind: PolicyKind = p.parse().map_err(|e| {
            anyhow::anyhow!("sweep file {}: key `sweep.policies`: {e}", path.display())
        })?;
        policies.push(kind);
    }
    let mut jobs = Vec::new();
    for scen in &s.scenarios {
        let scen_path = scenario_path(base, scen);
        let name = scen_path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or(scen)
            .to_string();
        let config = RunConfig::load(&scen_path, &overrides)
            .with_context(|| format!("in sweep file {}, scenario `{scen}`", path.display()))?;
        for &policy in &policies {
            for &seed in &s.seeds {
                jobs.push(Job {
                    index: jobs.len(),
                    scenario: name.clone(),
                    config: config.clone(),
                    policy,
                    seed,
                });
            }
        }
    }
    Ok(Sweep {
        name: s.name.clone(),
        jobs,
    })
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
    fn line_of_counts_from_one() {
        assert_eq!(line_of("a\nb\nc", 0), 1);
        assert_eq!(line_of("a\nb\nc", 2), 2);
        assert_eq!(line_of("a\nb\nc", 4), 3);
    }
}

// ---------------------------------------------------------------------------------------------
// Running a sweep

/// Environment variable (a test hook): stop the sweep, as Ctrl-C would, once this many runs have
/// finished in this invocation. With `--jobs 1` the stop point is deterministic.
pub const STOP_AFTER_ENV: &str = "QMDRL_SWEEP_STOP_AFTER";

/// What a sweep invocation did.
#[derive(Debug)]
pub struct SweepReport {
    /// Stopped (Ctrl-C, SIGTERM, SIGHUP, or the test hook) before every run finished: finished
    /// runs are kept, interrupted ones checkpointed, no summary written.
    pub interrupted: bool,
}

/// Run every job of the sweep (or of one shard), then summarise the runs it covers.
pub fn run_sweep(
    file: &Path,
    jobs: Option<usize>,
    out: Option<PathBuf>,
    shard: Option<Shard>,
    cli: &[Override],
    stop: Arc<AtomicBool>,
) -> Result<SweepReport> {
    let sweep = load_sweep(file, cli)?;
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&sweep.name));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let selected: Vec<&Job> = sweep
        .jobs
        .iter()
        .filter(|j| shard.is_none_or(|s| s.contains(j.index)))
        .collect();
    let n_workers = jobs
        .unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        })
        .max(1);
    let stop_after: Option<usize> = match std::env::var(STOP_AFTER_ENV) {
        Ok(v) => Some(
            v.trim()
                .parse()
                .with_context(|| format!("{STOP_AFTER_ENV}=`{v}`: expected a number of runs"))?,
        ),
        Err(_) => None,
    };
    let shard_text = shard
        .map(|s| format!(" (shard {}/{})", s.k, s.n))
        .unwrap_or_default();
    eprintln!(
        "sweep `{}`{shard_text}: {} of {} runs, {} at a time, into {}",
        sweep.name,
        selected.len(),
        sweep.jobs.len(),
        n_workers,
        out.display()
    );

    let multi = MultiProgress::new();
    let overall = multi.add(ProgressBar::new(selected.len() as u64));
    overall.set_style(
        ProgressStyle::with_template("{prefix:<32} [{bar:25}] {pos}/{len} runs  {elapsed_precise}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    overall.set_prefix("sweep");
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let errors: Mutex<Vec<(String, anyhow::Error)>> = Mutex::new(Vec::new());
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
                    let result = run_job(job, &dir, &stop, &multi);
                    overall.inc(1);
                    match result {
                        Ok(true) => {
                            let n = finished.fetch_add(1, Ordering::SeqCst) + 1;
                            if stop_after.is_some_and(|k| n >= k) {
                                stop.store(true, Ordering::SeqCst);
                            }
                        }
                        Ok(false) => {}
                        Err(e) => {
                            if let Ok(mut errs) = errors.lock() {
                                errs.push((job.folder_name(), e));
                            }
                        }
                    }
                }
            });
        }
    });
    overall.finish();
    let errors = errors.into_inner().unwrap_or_default();
    if !errors.is_empty() {
        for (name, e) in &errors {
            eprintln!("run {name} failed: {e:#}");
        }
        bail!(
            "{} of {} runs failed; fix the cause and run the same command again (finished runs are kept)",
            errors.len(),
            selected.len()
        );
    }
    if stop.load(Ordering::SeqCst) {
        eprintln!(
            "sweep stopped after {:.0} s; finished runs are kept and interrupted ones have a checkpoint.\n\
             Run the same command again to continue.",
            started.elapsed().as_secs_f64()
        );
        return Ok(SweepReport { interrupted: true });
    }
    let dirs: Vec<PathBuf> = selected.iter().map(|j| out.join(j.folder_name())).collect();
    let written = summarise(&dirs, &out, &format!("Sweep `{}`{shard_text}", sweep.name))?;
    eprintln!("sweep finished in {:.0} s", started.elapsed().as_secs_f64());
    for p in written {
        println!("wrote {}", p.display());
    }
    Ok(SweepReport { interrupted: false })
}

/// Whether `dir` holds this job's finished run (its summary matching the resolved config).
fn is_finished(job: &Job, dir: &Path) -> Result<bool> {
    Ok(trainer::finished_summary(dir, &job.config, job.policy, job.seed)?.is_some())
}

/// A line above the progress bars (plain stderr when they are hidden, i.e. not on a terminal).
fn note(multi: &MultiProgress, line: String) {
    if multi.is_hidden() {
        eprintln!("{line}");
    } else {
        let _ = multi.println(line);
    }
}

/// Run (or skip, or resume) one job. `Ok(true)` when it finished in this call.
fn run_job(job: &Job, dir: &Path, stop: &Arc<AtomicBool>, multi: &MultiProgress) -> Result<bool> {
    if is_finished(job, dir)? {
        note(
            multi,
            format!("{}: finished earlier, skipped", job.folder_name()),
        );
        return Ok(false);
    }
    let bar = multi.add(ProgressBar::new(job.config.train.epochs as u64));
    bar.set_style(crate::runner::run_bar_style());
    bar.set_prefix(job.folder_name());
    let outcome = crate::runner::run_one(crate::runner::RunRequest {
        config: &job.config,
        policy: job.policy,
        seed: job.seed,
        dir: dir.to_path_buf(),
        resume: true,
        stop: stop.clone(),
        threads: Some(1),
        bar: bar.clone(),
    });
    multi.remove(&bar);
    match outcome? {
        RunOutcome::Finished(s) => {
            note(
                multi,
                format!(
                    "{}: support {:.3}, QoS {:.3} in {:.1} s",
                    job.folder_name(),
                    s.metric("support_rate").unwrap_or(f64::NAN),
                    s.metric("qos").unwrap_or(f64::NAN),
                    s.wall_seconds
                ),
            );
            Ok(true)
        }
        RunOutcome::Interrupted { epoch, .. } => {
            note(
                multi,
                format!(
                    "{}: interrupted after epoch {epoch}, checkpointed",
                    job.folder_name()
                ),
            );
            Ok(false)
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
        let entries = std::fs::read_dir(d).with_context(|| format!("reading {}", d.display()))?;
        for e in entries {
            let p = e
                .with_context(|| format!("reading {}", d.display()))?
                .path();
            if p.join("summary.json").is_file() {
                let name = p
                    .file_name()
                    .and_then(|s| s.to_str())
                    .unwrap_or_default()
                    .to_string();
                if let Some(prev) = runs.insert(name.clone(), p.clone()) {
                    bail!(
                        "run {name} appears twice: {} and {}",
                        prev.display(),
                        p.display()
                    );
                }
            }
        }
    }
    Ok(runs.into_values().collect())
}

/// `cargo xtask merge`: summarise any set of run folders into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Vec<PathBuf>> {
    let runs = collect_run_dirs(dirs)?;
    if runs.is_empty() {
        bail!("no finished run (a folder with summary.json) under the given folders");
    }
    summarise(&runs, out, "Merged runs")
}

struct LoadedRun {
    data: RunData,
    train: Vec<trainer::Row>,
    dir: PathBuf,
}

fn load_run(dir: &Path) -> Result<LoadedRun> {
    let s = trainer::RunSummary::load(dir)?;
    let eval = trainer::read_eval(dir)?;
    let train = trainer::read_metrics(dir)?;
    let (pq, pc) = s
        .actor_params()
        .map_or((0, 0), |p| (p.quantum, p.classical));
    Ok(LoadedRun {
        data: RunData {
            scenario: s.scenario,
            policy: s.policy,
            seed: s.seed,
            params_quantum: pq,
            params_classical: pc,
            eval: eval
                .iter()
                .map(|e| EvalPoint {
                    epoch: e.epoch,
                    support_rate: e.get("support_rate").unwrap_or(f64::NAN),
                    qos: e.get("qos").unwrap_or(f64::NAN),
                    reward: e.get("reward").unwrap_or(f64::NAN),
                    post_failure_support: e.get("post_failure_support"),
                })
                .collect(),
            wall_seconds: s.wall_seconds,
            config_hash: s.config_hash,
        },
        train,
        dir: dir.to_path_buf(),
    })
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    trainer::output::write_atomic(path, text.as_bytes())?;
    Ok(())
}

/// Write `summary.csv`, `summary.md`, `curves-<scenario>.png` and, per (scenario, policy), the
/// trajectories and replay page of the lowest seed's first recorded episode.
fn summarise(run_dirs: &[PathBuf], out: &Path, title: &str) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut loaded = Vec::new();
    for d in run_dirs {
        loaded.push(load_run(d).with_context(|| format!("reading run {}", d.display()))?);
    }
    let data: Vec<RunData> = loaded.iter().map(|r| r.data.clone()).collect();
    check_groups(&data).map_err(anyhow::Error::msg)?;
    let mut written = Vec::new();
    let csv = out.join("summary.csv");
    write_text(&csv, &summary_csv(&data))?;
    written.push(csv);
    let md = out.join("summary.md");
    write_text(&md, &summary_md(title, &data))?;
    written.push(md);

    let groups = group(&data);
    let scenarios: Vec<&str> = {
        let mut s: Vec<&str> = groups.iter().map(|g| g.scenario).collect();
        s.dedup();
        s
    };
    let find = |r: &RunData| {
        loaded.iter().find(|l| {
            l.data.scenario == r.scenario && l.data.policy == r.policy && l.data.seed == r.seed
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
                    policy: g.policy.to_string(),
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
                    label: g.policy.to_string(),
                    reward: last(|e| e.reward),
                    support_rate: last(|e| e.support_rate),
                    qos: last(|e| e.qos),
                });
            }
        }
        if !series.is_empty() {
            let path = out.join(format!("curves-{scen}.png"));
            viz::curves_png(
                &path,
                &format!("{scen}: mean ± 1 std over seeds"),
                &series,
                &references,
                &viz::CurveOptions::default(),
            )
            .with_context(|| format!("drawing {}", path.display()))?;
            written.push(path);
        }
    }
    for g in &groups {
        let Some(first) = g.runs.first().and_then(|r| find(r)) else {
            continue;
        };
        let episodes = trainer::load_episodes(&first.dir)?;
        let Some((name, record)) = episodes.first() else {
            continue;
        };
        let stem = format!("{}__{}", g.scenario, g.policy);
        let t_max = record.frames.len().saturating_sub(1);
        let png = out.join(format!("trajectories-{stem}.png"));
        viz::trajectories_png(record, &png, &viz::snapshot_steps(t_max, 5))
            .with_context(|| format!("drawing {}", png.display()))?;
        written.push(png);
        let html = out.join(format!("replay-{stem}.html"));
        viz::write_replay(
            record,
            &format!("{stem} seed {} — {name}", first.data.seed),
            &html,
        )
        .with_context(|| format!("writing {}", html.display()))?;
        written.push(html);
    }
    Ok(written)
}
