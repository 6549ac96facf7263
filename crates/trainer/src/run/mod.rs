//! The epoch loop and the run-level API.
//!
//! [`train`] is the entry point generic over any environment `E: TrainEnv` and any
//! [`Algorithm`] (which holds any [`qpolicy::Policy`]); an application (the drone runs:
//! `drone_run::run_training`) builds the environment and the algorithm and calls it;
//! [`evaluate_saved`] evaluates a saved run. The loop drives phases only — play a training episode, log it, evaluate when due, log timing,
//! report progress, checkpoint when due — each a method of the private `Loop`; what acting and learning
//! are belongs to the algorithm, what an episode measures to the environment's declared
//! metrics.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use marl_env::{EpisodeMetrics, Step, TrainEnv};
use sha2::{Digest, Sha256};

use crate::TrainError;
use crate::algorithm::{Algorithm, EpisodeStart, Experience, Mode};
use crate::checkpoint::{self, Body, CheckpointError, TrainState};
use crate::output::{LogHeaders, Logs, Resumable, Row, RunDir, RunIdentity, fmt_f64};
use crate::recorder::Recorder;

mod evaluate;
mod summary;

pub use evaluate::{EvalEnvs, EvalReport, evaluate_saved, evaluation_seeds};
use evaluate::{Recorded, evaluate};
pub use summary::{HeldOutSummary, RunSummary, finished_summary};
use summary::{make_summary, rebuild_held_out, rebuild_summary, summary_json};

/// What the progress callback sees after every epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Epochs completed.
    pub epoch: usize,
    /// Epochs of the run.
    pub total: usize,
    /// The epoch's `metrics.csv` row (environment metrics, then algorithm statistics).
    pub metrics: Row,
    /// Training environment steps per second of that epoch (wall clock, evaluation excluded).
    pub steps_per_s: f64,
    /// The latest evaluation, if one ran after this epoch.
    pub eval: Option<Row>,
}

/// The progress callback type.
pub type ProgressFn = Box<dyn FnMut(&Progress) + Send>;

/// Test hooks (all off by default), only in builds with the `failpoints` cargo feature.
#[cfg(feature = "failpoints")]
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TestHooks {
    /// Replace every agent's reward by NaN at `(epoch, step)` (step counted from 1).
    pub nan_reward_at: Option<(usize, usize)>,
    /// Return an I/O error right after `summary.json` is written, before the final
    /// checkpoint replaces the full one (a crash between the two final writes).
    pub fail_after_summary: bool,
}

/// Options of one run.
#[derive(Default)]
pub struct RunOptions {
    /// Continue a matching run from its checkpoint (or return its summary if finished).
    pub resume: bool,
    /// Checked after every epoch: when set, write a checkpoint (learning algorithms) and
    /// return `Interrupted`.
    pub stop: Option<Arc<AtomicBool>>,
    /// Called after every epoch.
    pub progress: Option<ProgressFn>,
    /// Worker threads for the agents' updates (`None`: rayon's global pool; `Some(1)`:
    /// serial). Used by [`run_training`]; with [`train`], the algorithm owns its threads.
    pub threads: Option<usize>,
    /// The label of the sweep-grid cell the run belongs to (`lr=0.003,n_blocks=2`; empty
    /// outside a grid), written into `summary.json` as [`RunSummary::cell`].
    pub cell: String,
    /// Test hooks (`failpoints` feature only).
    #[cfg(feature = "failpoints")]
    pub hooks: TestHooks,
}

/// How a run ended.
#[allow(clippy::large_enum_variant)] // one per run
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutcome {
    /// All epochs ran (or the folder already held the finished run).
    Finished(RunSummary),
    /// The stop flag was set after `epoch` completed epochs.
    Interrupted {
        /// Completed epochs.
        epoch: usize,
        /// The checkpoint written at the stop (`RUN_DIR/checkpoint/state.bin`), from which a
        /// resume continues; `None` for scripted controllers, which write none: a resume
        /// restarts them from epoch 0.
        checkpoint: Option<PathBuf>,
    },
}

/// When a run evaluates and checkpoints, and how long it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    /// Epochs (one training episode each).
    pub epochs: usize,
    /// Evaluate after every epoch `e` with `(e + 1) % eval_every == 0`, and after the last.
    pub eval_every: usize,
    /// Evaluation episodes.
    pub eval_episodes: usize,
    /// Evaluation episode k is reset with [`evaluation_seeds`]`(eval_seed, …)[k]`.
    pub eval_seed: u64,
    /// Checkpoint every this many epochs.
    pub checkpoint_every: usize,
}

impl Schedule {
    /// The schedule of a `[train]` section.
    pub fn of(tc: &crate::TrainConfig) -> Self {
        Self {
            epochs: tc.epochs,
            eval_every: tc.eval_every.max(1),
            eval_episodes: tc.eval_episodes,
            eval_seed: tc.eval_seed,
            checkpoint_every: tc.checkpoint_every.max(1),
        }
    }
}

/// What a run is and where it goes, for [`train`].
#[derive(Debug, Clone)]
pub struct RunSetup<'a> {
    /// The run folder.
    pub dir: &'a Path,
    /// The run's identity (scenario, policy, seed, configuration hash).
    pub identity: RunIdentity,
    /// The resolved configuration, written as `config.toml` (any TOML the caller wants kept).
    pub config_toml: String,
    /// Length, evaluation and checkpoint schedule.
    pub schedule: Schedule,
}

/// Train `algorithm` on `env` (evaluating on `eval_env`), writing the run folder of `setup`:
/// the entry point for any environment and any algorithm or policy. Refuses a folder that
/// holds another run; resumes (with `opts.resume`) from its checkpoint; a finished run
/// returns its summary. `env` and `eval_env` must be freshly built (no episode played).
pub fn train<E>(
    setup: RunSetup<'_>,
    env: E,
    eval: impl Into<EvalEnvs<E>>,
    algorithm: &mut dyn Algorithm<E>,
    mut opts: RunOptions,
    recorders: &mut [&mut dyn Recorder],
) -> Result<RunOutcome, TrainError>
where
    E: TrainEnv,
{
    let dir = RunDir::new(setup.dir);
    let id = setup.identity.clone();
    // lock the folder after read-only checks, so a foreign folder is never written
    check_identity(&dir, &id)?;
    let _lock = dir.lock()?;
    let eval = eval.into();
    let metric_names = Columns::of(&env, algorithm, &eval);
    let resume_state = match prepare_folder(&dir, &id, &opts, algorithm, &metric_names, &eval)? {
        Prepared::Finished(s) => return Ok(RunOutcome::Finished(s)),
        Prepared::Start(state) => state,
    };
    dir.write_config(&id, &setup.config_toml)?;
    let files = Logs::open(&dir, &metric_names.headers(), resume_state.as_ref())?;
    let mut lp = Loop {
        env,
        eval,
        alg: algorithm,
        schedule: setup.schedule,
        id: &id,
        dir: &dir,
        files,
        columns: metric_names,
        recorders,
        opts: &mut opts,
        epoch: 0,
        steps_total: 0,
        steps_here: 0,
        train_s_here: 0.0,
        last_eval: None,
        last_held_out: Vec::new(),
        started: Instant::now(),
        acc: EpisodeMetrics::default(),
        values: Vec::new(),
        actions: Vec::new(),
        step: Step::default(),
        checkpoint_bufs: (Vec::new(), Vec::new()),
    };
    lp.acc = EpisodeMetrics::new(lp.env.metric_specs());
    lp.values = vec![0.0; lp.env.metric_specs().len()];
    if let Some(state) = resume_state {
        lp.restore(state)?;
    }
    lp.run()
}

/// Column names of a run's CSV files: indices into the environment's declared metrics, and
/// the names written.
#[derive(Debug, Clone)]
struct Columns {
    train: Vec<usize>,
    eval: Vec<usize>,
    metrics_csv: Arc<[String]>,
    eval_csv: Arc<[String]>,
}

impl Columns {
    fn of<E: TrainEnv>(env: &E, alg: &dyn Algorithm<E>, eval: &EvalEnvs<E>) -> Self {
        let specs = env.metric_specs();
        let index = |names: Vec<&'static str>| -> Vec<usize> {
            names
                .iter()
                .filter_map(|n| specs.iter().position(|m| m.name == *n))
                .collect()
        };
        let train = index(env.training_metrics());
        let eval_ix = index(env.evaluation_metrics());
        let metrics_csv = train
            .iter()
            .map(|&i| specs[i].name.to_string())
            .chain(alg.statistics().iter().map(|s| s.name.to_string()))
            .collect();
        let held_out = eval_envs_prefix(eval);
        let eval_csv = held_out
            .iter()
            .flat_map(|prefix| {
                eval_ix
                    .iter()
                    .map(move |&i| format!("{prefix}{}", specs[i].name))
            })
            .collect();
        Self {
            train,
            eval: eval_ix,
            metrics_csv,
            eval_csv,
        }
    }

    /// The headers of the run's logs.
    fn headers(&self) -> LogHeaders {
        LogHeaders::new(&self.metrics_csv, &self.eval_csv)
    }
}

/// The column prefixes of `eval.csv`: none for the training layout, `held_out_` for the mean
/// over the held-out layouts when there are any.
fn eval_envs_prefix<E>(eval: &EvalEnvs<E>) -> Vec<&'static str> {
    if eval.held_out.is_empty() {
        vec![""]
    } else {
        vec!["", "held_out_"]
    }
}

/// What the folder holds for this run before the loop starts.
#[allow(clippy::large_enum_variant)] // built once per run
enum Prepared {
    /// The run is finished: its summary.
    Finished(RunSummary),
    /// Train from epoch 0 (`None`) or from a full checkpoint.
    Start(Option<TrainState>),
}

/// Decide fresh, resume or finished (under the lock), and clear what a fresh start replaces.
fn prepare_folder<E: TrainEnv>(
    dir: &RunDir,
    id: &RunIdentity,
    opts: &RunOptions,
    alg: &dyn Algorithm<E>,
    columns: &Columns,
    eval: &EvalEnvs<E>,
) -> Result<Prepared, TrainError> {
    let mut resume_state = None;
    // checked again under the lock: another writer may have claimed the folder meanwhile
    if check_identity(dir, id)?.is_some() {
        if !opts.resume {
            return Err(TrainError::RunExists {
                dir: dir.root().to_path_buf(),
            });
        }
        match dir.resumable(id, &columns.headers())? {
            Resumable::Finished { epochs } => {
                // a process killed after the final checkpoint may have left the previous one
                dir.remove_previous_checkpoint()?;
                if dir.summary_path().exists() {
                    return RunSummary::load(dir.root()).map(Prepared::Finished);
                }
                // finished, but summary.json was lost: rebuild it from the files
                let mut summary = rebuild_summary(id, dir, epochs, alg, columns)?;
                rebuild_held_out(&mut summary, eval);
                summary.cell = Some(opts.cell.clone());
                dir.write_summary(&summary_json(dir, &summary)?)?;
                return Ok(Prepared::Finished(summary));
            }
            Resumable::Full(s) => resume_state = Some(s),
            Resumable::Nothing => {}
        }
        if resume_state.is_none() && !alg.learns() && dir.summary_path().exists() {
            // scripted controllers write no checkpoint: their summary marks them finished
            let s = RunSummary::load(dir.root())?;
            if s.config_hash == id.config_hash {
                return Ok(Prepared::Finished(s));
            }
        }
    }
    if resume_state.is_none() {
        dir.clear_outputs()?;
    } else {
        // a summary beside a full checkpoint is a crash between the two final writes: the
        // run finishes again from the checkpoint and rewrites it
        dir.remove_summary()?;
    }
    Ok(Prepared::Start(resume_state))
}

/// The state of a running run; one method per phase of an epoch.
struct Loop<'a, 'r, 'g, E: TrainEnv> {
    env: E,
    eval: EvalEnvs<E>,
    alg: &'a mut (dyn Algorithm<E> + 'g),
    schedule: Schedule,
    id: &'a RunIdentity,
    dir: &'a RunDir,
    files: Logs,
    columns: Columns,
    recorders: &'a mut [&'r mut dyn Recorder],
    opts: &'a mut RunOptions,
    epoch: usize,
    steps_total: u64,
    steps_here: u64,
    train_s_here: f64,
    last_eval: Option<Row>,
    last_held_out: Vec<(String, Vec<Option<f64>>)>,
    started: Instant,
    acc: EpisodeMetrics,
    values: Vec<f64>,
    actions: Vec<usize>,
    step: Step<E::Info>,
    /// The algorithm's state and the checkpoint file, kept between checkpoints (tens of
    /// megabytes of replay buffers, so they are not allocated and faulted in anew each time).
    checkpoint_bufs: (Vec<u8>, Vec<u8>),
}

/// One epoch's wall-clock split.
struct EpochTime {
    wall: f64,
    eval: f64,
    steps: usize,
}

impl<E> Loop<'_, '_, '_, E>
where
    E: TrainEnv,
{
    /// Epochs until done or stopped, then the final writes.
    fn run(mut self) -> Result<RunOutcome, TrainError> {
        while self.epoch < self.schedule.epochs {
            let t0 = Instant::now();
            let steps = self.play_training_episode()?;
            let row = self.log_training()?;
            let is_last = self.epoch + 1 == self.schedule.epochs;
            let e0 = Instant::now();
            let eval = self.evaluate_if_due(is_last)?;
            let eval_s = if eval.is_some() {
                e0.elapsed().as_secs_f64()
            } else {
                0.0
            };
            let time = EpochTime {
                wall: t0.elapsed().as_secs_f64(),
                eval: eval_s,
                steps,
            };
            let sps = self.log_timing(&time)?;
            self.epoch += 1;
            self.report_progress(row, sps, eval);
            if let Some(outcome) = self.checkpoint_if_due()? {
                return Ok(outcome);
            }
        }
        self.finish()
    }

    /// Restore a full checkpoint: the algorithm's state and the environment's generator
    /// (checked by the fingerprint of the next episode).
    fn restore(&mut self, state: TrainState) -> Result<(), TrainError> {
        if !self.alg.learns() {
            return Err(
                CheckpointError::Shape("a scripted controller has no checkpoint".into()).into(),
            );
        }
        // every reset redraws the episode from the configuration and the environment's
        // stream alone, so restoring the stream restores the environment
        self.env.set_rng_state(state.env_rng);
        if env_probe(&self.env)? != state.env_probe {
            return Err(CheckpointError::Shape(
                "the training environment restored from the checkpoint differs from the one \
                 that wrote it (another environment version?)"
                    .into(),
            )
            .into());
        }
        self.alg.load(&state.algorithm, &self.env)?;
        self.epoch = state.epoch;
        self.steps_total = state.steps_total;
        Ok(())
    }

    /// Act, step, store and learn until the episode ends; returns its steps.
    fn play_training_episode(&mut self) -> Result<usize, TrainError> {
        let (mut obs, _) = self.env.reset(None);
        let start = EpisodeStart::Training {
            epoch: self.epoch,
            epochs: self.schedule.epochs,
        };
        self.alg.begin_episode(&self.env, start);
        self.acc.clear();
        let store_terminal = self.env.transition_on_termination();
        let mut alive_before = vec![true; self.env.n_agents()];
        let mut t = 0usize;
        loop {
            alive_before.copy_from_slice(self.env.alive());
            self.alg
                .act(&self.env, &obs, Mode::Train, &mut self.actions, None)?;
            self.env
                .step_into(&self.actions, &mut self.step)
                .map_err(TrainError::environment)?;
            t += 1;
            self.steps_total += 1;
            self.steps_here += 1;
            #[cfg(feature = "failpoints")]
            if self.opts.hooks.nan_reward_at == Some((self.epoch, t)) {
                self.step.rewards.iter_mut().for_each(|r| *r = f64::NAN);
            }
            self.env.metric_values(&self.step, &mut self.values);
            self.acc.push_values(&self.step.terminated, &self.values);
            let experience = Experience {
                obs: &obs,
                actions: &self.actions,
                alive_before: &alive_before,
                step: &self.step,
                epoch: self.epoch,
                steps_total: self.steps_total,
                store_terminal,
            };
            self.alg.observe(&self.env, &experience)?;
            obs.clone_from(&self.step.observations);
            if self.step.ends_episode() {
                return Ok(t);
            }
        }
    }

    /// The epoch's `metrics.csv` row and its TensorBoard scalars.
    fn log_training(&mut self) -> Result<Row, TrainError> {
        let episode = self.acc.values();
        let stats = self.alg.end_epoch();
        let values: Vec<Option<f64>> = self
            .columns
            .train
            .iter()
            .map(|&i| episode[i])
            .chain(stats.iter().map(|&v| Some(v)))
            .collect();
        let row = Row {
            epoch: self.epoch,
            columns: self.columns.metrics_csv.clone(),
            values,
        };
        self.files.metrics.row(&row.fields())?;
        let specs = self.env.metric_specs();
        let statistics = self.alg.statistics();
        for r in self.recorders.iter_mut() {
            for &i in &self.columns.train {
                if let Some(v) = episode[i] {
                    r.scalar(&format!("charts/{}", specs[i].name), self.epoch, v)?;
                }
            }
            for (s, &v) in statistics.iter().zip(&stats) {
                if v.is_finite() {
                    r.scalar(s.tag, self.epoch, v)?;
                }
            }
        }
        Ok(row)
    }

    /// The periodic greedy evaluation (and the final one), its `eval.csv` row, scalars and
    /// episode records.
    fn evaluate_if_due(&mut self, is_last: bool) -> Result<Option<Row>, TrainError> {
        if !((self.epoch + 1).is_multiple_of(self.schedule.eval_every) || is_last) {
            return Ok(None);
        }
        // episode 0 of every evaluation; every episode of the final one (to pick from)
        let keep = |k: usize| k == 0 || is_last;
        let (report, records) = evaluate(
            self.alg,
            &mut self.eval,
            &self.columns,
            &self.schedule,
            self.epoch,
            keep,
        )?;
        self.files.eval.row(&report.row.fields())?;
        for r in self.recorders.iter_mut() {
            for (name, v) in report.row.columns.iter().zip(&report.row.values) {
                if let Some(v) = v {
                    r.scalar(&format!("eval/{name}"), self.epoch, *v)?;
                }
            }
            if let Some(rec) = records.first() {
                r.episode(self.epoch, rec.index, &rec.record)?;
            }
        }
        if is_last {
            self.write_final_episodes(&records)?;
        }
        self.last_eval = Some(report.row.clone());
        self.last_held_out = report.held_out;
        Ok(Some(report.row))
    }

    /// Episode 0 of the final evaluation, and the first other episode in which an agent
    /// terminated: each once.
    fn write_final_episodes(&self, records: &[Recorded<E::Record>]) -> Result<(), TrainError> {
        if let Some(r) = records.iter().find(|r| r.index == 0) {
            self.write_final_episode("final_eval_0", r)?;
        }
        if let Some(r) = records.iter().find(|r| r.index > 0 && r.terminated) {
            self.write_final_episode(&format!("final_eval_{}_malfunction", r.index), r)?;
        }
        Ok(())
    }

    /// One recorded episode as `episodes/{name}.json`, its decisions (when it has them) as
    /// `episodes/decisions/{name}.json`.
    fn write_final_episode(&self, name: &str, r: &Recorded<E::Record>) -> Result<(), TrainError> {
        if let Some(d) = &r.decisions {
            self.dir.write_decisions(name, d)?;
        }
        self.dir.write_episode(name, &r.record)
    }

    /// The epoch's `timing.csv` row; returns the training steps per second.
    fn log_timing(&mut self, time: &EpochTime) -> Result<f64, TrainError> {
        let train_s = (time.wall - time.eval).max(0.0);
        self.train_s_here += train_s;
        let sps = if train_s > 0.0 {
            time.steps as f64 / train_s
        } else {
            0.0
        };
        self.files.timing.row(&[
            (self.epoch).to_string(),
            fmt_f64(time.wall),
            fmt_f64(sps),
            fmt_f64(time.eval),
        ])?;
        Ok(sps)
    }

    fn report_progress(&mut self, metrics: Row, steps_per_s: f64, eval: Option<Row>) {
        if let Some(p) = self.opts.progress.as_mut() {
            p(&Progress {
                epoch: self.epoch,
                total: self.schedule.epochs,
                metrics,
                steps_per_s,
                eval,
            });
        }
    }

    /// Write a checkpoint when one is due or a stop was asked for; `Some` when stopping.
    fn checkpoint_if_due(&mut self) -> Result<Option<RunOutcome>, TrainError> {
        let stop = self
            .opts
            .stop
            .as_ref()
            .is_some_and(|s| s.load(Ordering::SeqCst));
        let due = self.epoch.is_multiple_of(self.schedule.checkpoint_every);
        if self.epoch >= self.schedule.epochs || !(due || stop) {
            return Ok(None);
        }
        // the logs are durable before the checkpoint that records their lengths
        let csv = self.files.sync()?;
        if self.alg.learns() {
            let (mut algorithm, mut file) = std::mem::take(&mut self.checkpoint_bufs);
            algorithm.clear();
            self.alg.save(&mut algorithm)?;
            let body = Body::Full(TrainState {
                epoch: self.epoch,
                steps_total: self.steps_total,
                csv,
                env_rng: self.env.rng_state(),
                env_probe: env_probe(&self.env)?,
                algorithm,
            });
            checkpoint::encode_into(self.id, &body, &mut file)?;
            self.dir.write_checkpoint(&file)?;
            if let Body::Full(state) = body {
                self.checkpoint_bufs = (state.algorithm, file);
            }
        }
        for r in self.recorders.iter_mut() {
            r.flush()?;
        }
        Ok(stop.then(|| RunOutcome::Interrupted {
            epoch: self.epoch,
            checkpoint: self.alg.learns().then(|| self.dir.checkpoint_path()),
        }))
    }

    /// The held-out part of the summary: the mean columns of the final evaluation and the
    /// per-layout values it kept.
    fn add_held_out(&self, summary: &mut RunSummary, final_eval: &Row) {
        if self.eval.held_out.is_empty() {
            summary.held_out_note = self.eval.note.clone();
            return;
        }
        let mean = final_eval
            .columns
            .iter()
            .zip(&final_eval.values)
            .filter_map(|(n, v)| Some((n.strip_prefix("held_out_")?.to_string(), (*v)?)))
            .collect();
        let specs = self.env.metric_specs();
        let layouts = self
            .last_held_out
            .iter()
            .map(|(name, values)| {
                let m = self
                    .columns
                    .eval
                    .iter()
                    .zip(values)
                    .filter_map(|(&i, v)| Some((specs[i].name.to_string(), (*v)?)))
                    .collect();
                (name.clone(), m)
            })
            .collect();
        summary.held_out = Some(HeldOutSummary { mean, layouts });
    }

    /// `summary.json`, then the final checkpoint.
    fn finish(mut self) -> Result<RunOutcome, TrainError> {
        self.files.sync()?;
        let final_eval = self.last_eval.take().ok_or_else(|| TrainError::NotARun {
            dir: self.dir.root().to_path_buf(),
            reason: "no evaluation ran".into(),
        })?;
        let sps = if self.train_s_here > 0.0 {
            self.steps_here as f64 / self.train_s_here
        } else {
            0.0
        };
        let mut summary = make_summary(
            self.id,
            self.schedule.epochs,
            &final_eval,
            self.alg,
            self.started.elapsed().as_secs_f64(),
            sps,
        );
        self.add_held_out(&mut summary, &final_eval);
        summary.cell = Some(self.opts.cell.clone());
        // summary first: a crash before the final checkpoint leaves the last full checkpoint,
        // from which resume finishes the run again (a final checkpoint without a summary is
        // repaired by `rebuild_summary`)
        self.dir.write_summary(&summary_json(self.dir, &summary)?)?;
        crate::output::failpoint::test_pause("after-summary");
        #[cfg(feature = "failpoints")]
        if self.opts.hooks.fail_after_summary {
            return Err(TrainError::Io {
                path: self.dir.checkpoint_path(),
                message: "test hook: stopped between summary.json and the final checkpoint".into(),
            });
        }
        if self.alg.learns() {
            let body = Body::Final {
                epochs: self.schedule.epochs,
                policy: self.alg.save_policy()?,
            };
            self.dir
                .write_final_checkpoint(&checkpoint::encode(self.id, &body)?)?;
        }
        for r in self.recorders.iter_mut() {
            r.flush()?;
        }
        Ok(RunOutcome::Finished(summary))
    }
}

/// Fingerprint of the environment at an epoch boundary, on a clone: the next episode
/// (reset with `None`) played with action 0 throughout — its observations, global states,
/// rewards and terminations at every step.
fn env_probe<E>(env: &E) -> Result<Vec<u8>, TrainError>
where
    E: TrainEnv,
{
    let mut c = env.clone();
    let (obs, _) = c.reset(None);
    let mut h = Sha256::new();
    let floats = |h: &mut Sha256, v: &[f64]| v.iter().for_each(|x| h.update(x.to_le_bytes()));
    floats(&mut h, &obs);
    floats(&mut h, &c.state());
    let zeros = vec![0; c.n_agents()];
    loop {
        let step = c.step(&zeros).map_err(TrainError::environment)?;
        floats(&mut h, &step.observations);
        floats(&mut h, &step.rewards);
        h.update(
            step.terminated
                .iter()
                .map(|&t| u8::from(t))
                .collect::<Vec<u8>>(),
        );
        if step.ends_episode() {
            break;
        }
    }
    floats(&mut h, &c.state());
    Ok(h.finalize().to_vec())
}

/// The identity of the run already in `dir`, if any: refused when it is another run
/// (`OtherRun`) or when the folder holds files but no run (`NotARun`).
fn check_identity(dir: &RunDir, id: &RunIdentity) -> Result<Option<RunIdentity>, TrainError> {
    match dir.read_identity()? {
        Some(existing) => {
            if let Some((field, found, expected)) = existing.difference(id) {
                return Err(TrainError::OtherRun {
                    dir: dir.root().to_path_buf(),
                    field,
                    found,
                    expected,
                });
            }
            Ok(Some(existing))
        }
        None if dir.is_nonempty() => Err(TrainError::NotARun {
            dir: dir.root().to_path_buf(),
            reason: "the folder is not empty and holds no run (no config.toml)".into(),
        }),
        None => Ok(None),
    }
}
