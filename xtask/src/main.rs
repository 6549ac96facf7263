//! `cargo xtask`: the QMDRL command line — train, sweep, eval, replay, merge, config, bench.
//!
//! Every subcommand has `--help`. The binary holds no numerics: it parses arguments, installs
//! the signal handler, drives progress bars, and calls the library crates.
//!
//! Exit status: 0 done; 75 ([`EXIT_INTERRUPTED`]) a `train` or `sweep` stopped by Ctrl-C,
//! SIGTERM or SIGHUP after checkpointing — run the same command again (`train` with
//! `--resume`) to continue; 130 ([`EXIT_ABORTED`]) a second signal aborted at once; 1 an error;
//! 2 a command-line usage error (clap).

mod bench_acting;
mod bench_device;
mod bench_env;
mod bench_qpolicy;
mod bench_qsim;
mod bench_scale;
mod device;
mod export;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use drone_run::{Override, PolicyKind, RunConfig};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use trainer::RunOutcome;

/// The QMDRL command line.
#[derive(Parser)]
#[command(
    name = "cargo xtask",
    version,
    about = "Quantum multi-drone RL: train, sweep, evaluate, visualise"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Train one run = (scenario, policy, seed) into a run folder.
    Train {
        /// Scenario file (environment, training and policy sections).
        #[arg(long, default_value = "scenarios/nominal.toml")]
        scenario: PathBuf,
        /// A network trained by `train.algorithm` (quantum | mlp | mlp-small), a scripted
        /// controller of the environment (random | greedy | greedy_replan), or qmacn-quantum |
        /// qmacn-mlp (QMACN with that network).
        #[arg(long, default_value = "quantum")]
        policy: String,
        /// Run seed.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Override `train.epochs`.
        #[arg(long)]
        epochs: Option<usize>,
        /// Run folder (default `runs/{scenario}__{policy}__s{seed}`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue an interrupted run from its checkpoint.
        #[arg(long)]
        resume: bool,
        /// `key=value` override (TOML value), e.g. `--set train.epochs=300`; repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Worker threads for the drones' updates, at least 1 (1 = serial; default: all cores;
        /// results do not depend on it).
        #[arg(long, value_parser = parse_threads)]
        threads: Option<usize>,
    },
    /// Run a sweep: scenarios × policies × seeds, resumable and shardable, then summarise it.
    Sweep {
        /// Sweep file.
        #[arg(default_value = "scenarios/paper.toml")]
        file: PathBuf,
        /// Runs in parallel (each single-threaded); default: one per core.
        #[arg(long)]
        jobs: Option<usize>,
        /// Output folder (default `runs/{sweep name}`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run only the K-th of N slices of the grid (1-based), e.g. `--shard 2/4`.
        #[arg(long)]
        shard: Option<sweep::Shard>,
        /// `key=value` override applied to every run, after the sweep file's `[set]`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Print the grid (cells, runs, finished runs, an estimated wall time from the
        /// `timing.csv` of finished runs of each cell) and run nothing.
        #[arg(long)]
        dry_run: bool,
    },
    /// Build summary.csv, summary.md and figures from any set of run folders.
    Merge {
        /// Run folders, or folders holding run folders (e.g. sweep shards).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where to write the summary (default `runs/merged`).
        #[arg(long, default_value = "runs/merged")]
        out: PathBuf,
    },
    /// Greedy evaluation of a finished or checkpointed run.
    Eval {
        /// Run folder.
        run_dir: PathBuf,
        /// Evaluation episodes (when they are not all the same episode; see docs/training.md).
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// Deploy under a changed configuration, e.g.
        /// `--set policy.quantum.noise.depolarizing=0.01`; repeatable. The trained parameters
        /// are used unchanged.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Write the HTML replay pages (and trajectories.png, decisions.png) of a run's recorded
    /// episodes; with a second run folder, one page playing the same evaluation episode of
    /// both runs in lockstep.
    Replay {
        /// Run folder.
        run_dir: PathBuf,
        /// A second run folder to play side by side with the first (same scenario and
        /// evaluation seeds, so the same layout and failures).
        other: Option<PathBuf>,
        /// With two runs: the evaluation episode (default: the first run's episode with a
        /// malfunction when it recorded one, else 0).
        #[arg(long, requires = "other")]
        episode: Option<usize>,
        /// With two runs: the page to write (default `replay-A-vs-B.html` here).
        #[arg(short = 'o', long = "out", requires = "other")]
        out: Option<PathBuf>,
    },
    /// Print the fully resolved configuration of a scenario file.
    Config {
        /// Scenario file.
        scenario: PathBuf,
        /// `key=value` override; repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Run benchmarks and print one JSON object (`qsim`, `qpolicy`, `env`, or all of them when
    /// omitted; `scale`, the cost model from 4 to 12 qubits with whole runs and sweeps, only
    /// when named: it takes minutes; `device`, the Q-policy on each shipped device's model
    /// beside uniform noise at the same native gate count, only when named).
    Bench {
        /// Which benchmark group to run.
        #[arg(value_parser = ["qsim", "qpolicy", "env", "scale", "device"])]
        group: Option<String>,
    },
    /// Write agent I's trained circuit of a finished quantum run (any learner) as OpenQASM
    /// with the trained angles baked in: the paper's gates, or compiled to a device's native
    /// gates (docs/devices.md).
    Export {
        /// Run folder.
        run_dir: PathBuf,
        /// The agent whose actor is exported.
        #[arg(long, default_value_t = 0)]
        agent: usize,
        /// qasm3 (observation as `input float[64]` unless --obs) or qasm2 (needs --obs).
        #[arg(long, default_value = "qasm3", value_parser = ["qasm3", "qasm2"])]
        format: String,
        /// A device, shipped (`manila`, …) or a calibration file's path: native gates on its
        /// physical qubits; without it the logical circuit (the paper's gates).
        #[arg(long)]
        device: Option<String>,
        /// One observation, comma-separated, baked in as concrete angles (a shared network's
        /// agent one-hot is appended).
        #[arg(long, allow_hyphen_values = true, value_name = "V1,V2,...")]
        obs: Option<String>,
        /// Also print one JSON line: qsim's ⟨Z_k⟩ for --obs, noiseless and on the device.
        #[arg(long)]
        expvals: bool,
    },
    /// Calibrated devices (`devices/NAME.toml`).
    Device {
        #[command(subcommand)]
        command: DeviceCommand,
    },
}

#[derive(Subcommand)]
enum DeviceCommand {
    /// Convert an IBM fake-backend snapshot (`conf_*.json` + `props_*.json`, as
    /// qiskit-ibm-runtime ships them) into the project's calibration file.
    Import {
        /// A folder holding both files, or the two files.
        #[arg(required = true)]
        paths: Vec<PathBuf>,
        /// The device's name: writes `OUT/NAME.toml`.
        #[arg(long)]
        name: String,
        /// The package and version the files come from (default: detected from the
        /// installed qiskit_ibm_runtime they lie in).
        #[arg(long)]
        source: Option<String>,
        /// Output folder.
        #[arg(long, default_value = "devices")]
        out: PathBuf,
    },
}

/// The default side-by-side page: `replay-A-vs-B.html` in the current folder, A and B the run
/// folders' names.
fn side_by_side_name(a: &Path, b: &Path) -> PathBuf {
    let name = |p: &Path| {
        p.file_name()
            .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned())
    };
    PathBuf::from(format!("replay-{}-vs-{}.html", name(a), name(b)))
}

/// `--threads N`: a thread count of at least 1; `0` is a usage error, never a silent "serial".
fn parse_threads(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(0) => Err(
            "0 threads cannot train: give at least 1 (1 = serial), or omit --threads \
                      to use all cores"
                .into(),
        ),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("not a thread count ({e})")),
    }
}

/// Exit status of a `train` or `sweep` that was interrupted (Ctrl-C, SIGTERM or SIGHUP) after
/// writing its checkpoints: `EX_TEMPFAIL` of `sysexits.h`, "try again" — rerun the command
/// (`train … --resume`, or the very same `sweep`) to continue.
pub const EXIT_INTERRUPTED: i32 = 75;
/// Exit status after a second signal, which aborts at once without a checkpoint (the run
/// resumes from its last periodic checkpoint): 128 + SIGINT, as a shell reports Ctrl-C.
pub const EXIT_ABORTED: i32 = 130;

/// SIGINT (Ctrl-C), SIGTERM (what Slurm and most schedulers send on pre-emption or at the time
/// limit) and SIGHUP (the terminal closed) set the stop flag: runs finish their epoch, write a
/// checkpoint and the process exits with [`EXIT_INTERRUPTED`]. A second signal exits at once
/// with [`EXIT_ABORTED`].
fn install_stop_handler() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            eprintln!("\nsecond signal: exiting without a checkpoint");
            std::process::exit(EXIT_ABORTED);
        }
        eprintln!(
            "\nstop signal (Ctrl-C, SIGTERM or SIGHUP): finishing the current epoch and writing a \
             checkpoint (send it again to abort)"
        );
    })
    .context("installing the signal handler")?;
    Ok(stop)
}

/// How a command ended, when it did not fail.
enum Ended {
    /// Done.
    Finished,
    /// Stopped by a signal with its state checkpointed: exit with [`EXIT_INTERRUPTED`].
    Interrupted,
}

fn parse_overrides(set: &[String]) -> Result<Vec<Override>> {
    set.iter()
        .map(|s| Override::parse_cli(s).map_err(anyhow::Error::from))
        .collect()
}

fn parse_policy(s: &str) -> Result<PolicyKind> {
    s.parse::<PolicyKind>()
        .map_err(|e| anyhow::anyhow!("--policy: {e}"))
}

/// Environment variable (a test hook): stop the sweep, as Ctrl-C would, once this many runs have
/// finished in this invocation. With `--jobs 1` the stop point is deterministic.
const STOP_AFTER_ENV: &str = "QMDRL_SWEEP_STOP_AFTER";

/// The style of a run's progress bar.
fn run_bar_style() -> ProgressStyle {
    ProgressStyle::with_template("{prefix:<32} [{bar:25}] {pos}/{len} {msg}")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ")
}

/// A run's progress bar (hidden when stderr is not a terminal). Dropped when the run returns:
/// removed from the sweep's bars, or left finished for `train`.
struct RunBar {
    bar: ProgressBar,
    multi: Option<MultiProgress>,
}

impl RunBar {
    fn new(name: &str, epochs: usize, multi: Option<MultiProgress>) -> Self {
        let bar = ProgressBar::new(epochs as u64);
        let bar = match &multi {
            Some(m) => m.add(bar),
            None => bar,
        };
        bar.set_style(run_bar_style());
        bar.set_prefix(name.to_string());
        Self { bar, multi }
    }
}

impl sweep::RunProgress for RunBar {
    fn epoch(&mut self, p: &trainer::Progress) {
        self.bar.set_length(p.total as u64);
        self.bar.set_position(p.epoch as u64);
        self.bar.set_message(format!(
            "support {:.3}  ε {:.2}  {:.0} steps/s",
            p.metrics.get("support_rate").unwrap_or(f64::NAN),
            p.metrics.get("epsilon").unwrap_or(0.0),
            p.steps_per_s
        ));
    }
}

impl Drop for RunBar {
    fn drop(&mut self) {
        match &self.multi {
            Some(m) => m.remove(&self.bar),
            None => self.bar.finish(),
        }
    }
}

/// A sweep's bars: one per running run and an overall one; notes go above them (plain stderr
/// lines when the bars are hidden, i.e. not on a terminal).
struct SweepBars {
    multi: MultiProgress,
    overall: ProgressBar,
}

impl SweepBars {
    fn new() -> Self {
        let multi = MultiProgress::new();
        let overall = multi.add(ProgressBar::new(0));
        overall.set_style(
            ProgressStyle::with_template(
                "{prefix:<32} [{bar:25}] {pos}/{len} runs  {elapsed_precise}  {msg}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        overall.set_prefix("sweep");
        Self { multi, overall }
    }
}

impl sweep::Progress for SweepBars {
    fn note(&self, line: &str) {
        if self.multi.is_hidden() {
            eprintln!("{line}");
        } else {
            let _ = self.multi.println(line);
        }
    }
    fn sweep_started(&self, runs: usize) {
        self.overall.set_length(runs as u64);
    }
    fn run_started(&self, name: &str, epochs: usize) -> Box<dyn sweep::RunProgress> {
        Box::new(RunBar::new(name, epochs, Some(self.multi.clone())))
    }
    fn run_settled(&self, status: &sweep::SweepStatus) {
        self.overall.set_position(status.settled as u64);
        self.overall.set_message(match status.eta_seconds {
            Some(s) => format!("ETA {}", human_duration(s)),
            None => "ETA unknown".into(),
        });
    }
    fn sweep_ended(&self) {
        self.overall.finish();
    }
}

/// `1 h 05 min`, `12 min 30 s`, `45 s`.
fn human_duration(seconds: f64) -> String {
    let s = seconds.max(0.0).round() as u64;
    match (s / 3600, (s % 3600) / 60, s % 60) {
        (0, 0, s) => format!("{s} s"),
        (0, m, s) => format!("{m} min {s:02} s"),
        (h, m, _) => format!("{h} h {m:02} min"),
    }
}

/// `cargo xtask sweep`: run it and say what happened; `Ok(true)` when it was interrupted.
fn run_sweep_command(
    file: &Path,
    jobs: Option<usize>,
    out: Option<PathBuf>,
    shard: Option<sweep::Shard>,
    set: &[String],
) -> Result<bool> {
    let s = sweep::load_sweep(file, &parse_overrides(set)?)?;
    let stop_after = match std::env::var(STOP_AFTER_ENV) {
        Ok(v) => Some(
            v.trim()
                .parse()
                .with_context(|| format!("{STOP_AFTER_ENV}=`{v}`: expected a number of runs"))?,
        ),
        Err(_) => None,
    };
    let bars = SweepBars::new();
    let mut opts = sweep::SweepOptions::new(out.unwrap_or_else(|| s.default_out()));
    opts.jobs = jobs.unwrap_or(opts.jobs);
    opts.shard = shard;
    opts.stop = install_stop_handler()?;
    opts.stop_after = stop_after;
    opts.progress = &bars;
    let report = match sweep::run_sweep(&s, opts) {
        Ok(r) => r,
        Err(e) => {
            if let sweep::SweepError::RunsFailed { failed, .. } = &e {
                for (name, message) in failed {
                    eprintln!("run {name} failed: {message}");
                }
            }
            return Err(anyhow::Error::from(e).context(format!("sweep {}", file.display())));
        }
    };
    if report.interrupted {
        eprintln!(
            "sweep stopped after {:.0} s; finished runs are kept and interrupted ones have a checkpoint.\n\
             Run the same command again to continue.",
            report.wall_seconds
        );
        return Ok(true);
    }
    eprintln!("sweep finished in {:.0} s", report.wall_seconds);
    for p in report.written {
        println!("wrote {}", p.display());
    }
    Ok(false)
}

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    match real_main() {
        Ok(Ended::Finished) => {}
        Ok(Ended::Interrupted) => std::process::exit(EXIT_INTERRUPTED),
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(1);
        }
    }
}

fn real_main() -> Result<Ended> {
    let cli = Cli::parse();
    match cli.command {
        Command::Train {
            scenario,
            policy,
            seed,
            epochs,
            out,
            resume,
            mut set,
            threads,
        } => {
            if let Some(e) = epochs {
                set.push(format!("train.epochs={e}"));
            }
            let config = RunConfig::load(&scenario, &parse_overrides(&set)?)?;
            let policy = parse_policy(&policy)?;
            let dir = out.unwrap_or_else(|| {
                PathBuf::from("runs").join(format!("{}__{}__s{seed}", config.name, policy))
            });
            let stop = install_stop_handler()?;
            let name = format!("{}__{}__s{seed}", config.name, policy);
            let mut bar = RunBar::new(&name, config.train.epochs, None);
            let outcome = drone_run::run_one(drone_run::RunRequest {
                config: &config,
                policy,
                seed,
                dir: dir.clone(),
                resume,
                stop,
                threads,
                cell: String::new(),
                grid: Vec::new(),
                progress: Some(Box::new(move |p: &trainer::Progress| {
                    sweep::RunProgress::epoch(&mut bar, p)
                })),
            })?;
            report_train(&outcome, &dir, &scenario, policy, seed, &set);
            if let RunOutcome::Interrupted { .. } = outcome {
                return Ok(Ended::Interrupted);
            }
        }
        Command::Sweep {
            file,
            jobs,
            out,
            shard,
            set,
            dry_run: true,
        } => {
            let s = sweep::load_sweep(&file, &parse_overrides(&set)?)?;
            let out = out.unwrap_or_else(|| s.default_out());
            let jobs =
                jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            print!("{}", sweep::plan(&s, &out, shard, jobs).render(&s.name));
        }
        Command::Sweep {
            file,
            jobs,
            out,
            shard,
            set,
            dry_run: false,
        } => {
            if run_sweep_command(&file, jobs, out, shard, &set)? {
                return Ok(Ended::Interrupted);
            }
        }
        Command::Merge { dirs, out } => {
            let written = sweep::merge(&dirs, &out)?;
            for p in written {
                println!("wrote {}", p.display());
            }
        }
        Command::Eval {
            run_dir,
            episodes,
            set,
        } => {
            let overrides = parse_overrides(&set)?;
            let report = drone_run::evaluate_run_with(&run_dir, episodes, &overrides)?;
            let r = &report.row;
            println!(
                "{}: greedy evaluation over {} episodes after {} epochs: support rate {:.3}, QoS {:.3}, cumulative reward {:.2}{}{}",
                run_dir.display(),
                report.episodes.len(),
                r.epoch + 1,
                r.get("support_rate").unwrap_or(f64::NAN),
                r.get("qos").unwrap_or(f64::NAN),
                r.get("reward").unwrap_or(f64::NAN),
                r.get("post_failure_support")
                    .map(|p| format!(", post-failure support {p:.3}"))
                    .unwrap_or_default(),
                r.get("held_out_support_rate")
                    .map(|p| format!("; held-out layouts: support rate {p:.3}"))
                    .unwrap_or_default()
            );
            if !overrides.is_empty() {
                let named: Vec<(String, String)> = overrides
                    .iter()
                    .map(|o| {
                        (
                            o.key.clone(),
                            o.value.to_string().trim_matches('"').to_string(),
                        )
                    })
                    .collect();
                let path = trainer::write_eval_under(&run_dir, &named, r)?;
                println!("wrote {}", path.display());
            }
        }
        Command::Replay {
            run_dir,
            other: Some(other),
            episode,
            out,
        } => {
            let out = out.unwrap_or_else(|| side_by_side_name(&run_dir, &other));
            let name = drone_run::write_side_by_side(&run_dir, &other, episode, &out)?;
            println!("wrote {} ({name} of both runs)", out.display());
        }
        Command::Replay {
            run_dir,
            other: None,
            ..
        } => {
            let written = drone_run::draw_run_pictures(&run_dir)?;
            if written.is_empty() {
                bail!(
                    "{} has no recorded episodes (episodes/ is empty)",
                    run_dir.display()
                );
            }
            for p in written {
                println!("wrote {}", p.display());
            }
        }
        Command::Export {
            run_dir,
            agent,
            format,
            device,
            obs,
            expvals,
        } => {
            let version = match format.as_str() {
                "qasm2" => qdevice::QasmVersion::V2,
                _ => qdevice::QasmVersion::V3,
            };
            let text = export::export(&export::ExportRequest {
                run_dir: &run_dir,
                agent,
                version,
                device: device.as_deref(),
                obs: obs.as_deref().map(export::parse_obs).transpose()?,
                expvals,
            })?;
            print!("{text}");
        }
        Command::Device {
            command:
                DeviceCommand::Import {
                    paths,
                    name,
                    source,
                    out,
                },
        } => {
            let written = device::import(&paths, &name, source, &out)?;
            println!("wrote {}", written.display());
        }
        Command::Config { scenario, set } => {
            let config = RunConfig::load(&scenario, &parse_overrides(&set)?)?;
            print!("{}", config.to_toml_string()?);
        }
        Command::Bench { group } => {
            let mut out = serde_json::Map::new();
            let groups: Vec<&str> = match group.as_deref() {
                Some(g) => vec![g],
                None => vec!["qsim", "qpolicy", "env"],
            };
            for g in groups {
                let v = match g {
                    "qsim" => bench_qsim::run()?,
                    "qpolicy" => bench_qpolicy::run()?,
                    "scale" => bench_scale::run()?,
                    "device" => bench_device::run()?,
                    _ => bench_env::run()?,
                };
                out.insert(g.to_string(), v);
            }
            out.insert(
                "machine_cores".into(),
                serde_json::json!(
                    std::thread::available_parallelism()
                        .map(|n| n.get())
                        .unwrap_or(1)
                ),
            );
            println!("{}", serde_json::Value::Object(out));
        }
    }
    Ok(Ended::Finished)
}

fn report_train(
    outcome: &RunOutcome,
    dir: &Path,
    scenario: &Path,
    policy: PolicyKind,
    seed: u64,
    set: &[String],
) {
    match outcome {
        RunOutcome::Finished(s) => {
            let params = s
                .actor_params()
                .map(|p| {
                    format!(
                        "{} parameters per drone ({} quantum + {} classical)",
                        p.total(),
                        p.quantum,
                        p.classical
                    )
                })
                .unwrap_or_else(|| "a scripted controller (no parameters)".into());
            println!(
                "Finished {policy} on `{}` (seed {seed}, {} epochs, {params}) in {:.1} s at {:.0} env steps/s. \
                 Final greedy evaluation: support rate {:.3}, QoS {:.3}, cumulative reward {:.2}{}. \
                 Outputs in {}: metrics.csv, eval.csv, summary.json, trajectories.png, replay-*.html, \
                 and TensorBoard logs (tensorboard --logdir {}).",
                s.scenario,
                s.epochs,
                s.wall_seconds,
                s.env_steps_per_s,
                s.metric("support_rate").unwrap_or(f64::NAN),
                s.metric("qos").unwrap_or(f64::NAN),
                s.metric("reward").unwrap_or(f64::NAN),
                s.metric("post_failure_support")
                    .map(|p| format!(", post-failure support {p:.3}"))
                    .unwrap_or_default(),
                dir.display(),
                dir.join(drone_run::TENSORBOARD_DIR).display(),
            );
        }
        RunOutcome::Interrupted { epoch, checkpoint } => {
            let sets: String = set.iter().map(|s| format!(" --set {s}")).collect();
            let state = match checkpoint {
                Some(p) => format!("a checkpoint is in {}", p.display()),
                None => {
                    "this scripted controller keeps no checkpoint and restarts from epoch 0".into()
                }
            };
            println!(
                "Interrupted after epoch {epoch}; {state}. Resume with:\n  cargo xtask train --scenario {} --policy {policy} --seed {seed} --out {}{sets} --resume",
                scenario.display(),
                dir.display(),
            );
        }
    }
}
