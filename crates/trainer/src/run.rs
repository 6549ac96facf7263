//! The epoch loop: act, step, store, learn, evaluate, checkpoint; and the run-level API.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use drone_env::{DroneEnv, EpisodeRecord, EpisodeStats};
use mdrl::{Agent, Batch, Exploration, Team, Transition, stream_rng, streams};
use qpolicy::{AnyPolicy, ParamCount, Policy};
use rand::RngCore;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::TrainError;
use crate::checkpoint::{self, AgentStateRef, Body, CheckpointError, CsvLengths, TrainStateRef};
use crate::config::{PolicyKind, RunConfig, TrainConfig};
use crate::env::{Scripted, ScriptedController, TrainEnv};
use crate::loss::{td_loss, td_targets};
use crate::optim::{Adam, clip_grad_norm};
use crate::output::{
    CsvFile, EVAL_HEADER, EvalRow, METRICS_HEADER, MetricsRow, RunDir, RunIdentity, TIMING_HEADER,
    fmt_f64,
};
use crate::recorder::Recorder;

/// What the progress callback sees after every epoch.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Epochs completed.
    pub epoch: usize,
    /// Epochs of the run.
    pub total: usize,
    /// Training support rate of the epoch just finished.
    pub support_rate: f64,
    /// ε of that epoch.
    pub epsilon: f64,
    /// Training environment steps per second of that epoch (wall clock, evaluation excluded).
    pub steps_per_s: f64,
    /// The latest evaluation, if one ran after this epoch.
    pub eval: Option<EvalRow>,
}

/// The progress callback type.
pub type ProgressFn = Box<dyn FnMut(&Progress) + Send>;

/// Test hooks (all off by default).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TestHooks {
    /// Replace every drone's reward by NaN at `(epoch, step)` (step counted from 1).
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
    /// Checked after every epoch: when set, write a checkpoint (learning policies) and return
    /// `Interrupted`.
    pub stop: Option<Arc<AtomicBool>>,
    /// Called after every epoch.
    pub progress: Option<ProgressFn>,
    /// Worker threads for the drones' updates (`None`: rayon's global pool; `Some(1)`: serial).
    pub threads: Option<usize>,
    /// Test hooks.
    pub hooks: TestHooks,
}

/// Final figures of a run, written as `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// Policy name.
    pub policy: String,
    /// Run seed.
    pub seed: u64,
    /// Epochs run.
    pub epochs: usize,
    /// Final evaluation: mean support rate.
    pub final_support_rate: f64,
    /// Final evaluation: mean QoS.
    pub final_qos: f64,
    /// Final evaluation: mean cumulative reward.
    pub final_reward: f64,
    /// Final evaluation: mean post-failure support (episodes with a failure only).
    pub final_post_failure_support: Option<f64>,
    /// Parameters of one agent's actor (`None` for scripted controllers).
    pub param_count: Option<ParamCount>,
    /// Number of agents (networks).
    pub n_agents: usize,
    /// Wall-clock seconds of this process's share of the run (not deterministic).
    pub wall_seconds: f64,
    /// Training environment steps per second over this process's share of the run,
    /// evaluation time excluded (not deterministic).
    pub env_steps_per_s: f64,
    /// `git rev-parse HEAD` of the working directory, when obtainable.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub git_commit: Option<String>,
    /// [`RunConfig::hash_for`] of the run's policy (the run identity's hash).
    pub config_hash: String,
}

impl RunSummary {
    /// Read `summary.json` of a run folder.
    pub fn load(run_dir: &Path) -> Result<RunSummary, TrainError> {
        let dir = RunDir::new(run_dir);
        let p = dir.summary_path();
        let bytes = dir.read_optional(&p)?.ok_or_else(|| TrainError::NotARun {
            dir: run_dir.to_path_buf(),
            reason: "no summary.json (the run has not finished)".into(),
        })?;
        serde_json::from_slice(&bytes).map_err(|e| TrainError::Io {
            path: p,
            message: format!("bad summary.json: {e}"),
        })
    }
}

/// The summary of `run_dir` if it holds the *finished* run of (`cfg`, `kind`, `seed`):
/// `summary.json` exists, its policy, seed and `config_hash` (= [`RunConfig::hash_for`]`(kind)`)
/// match, and for learning policies the checkpoint holds the final parameters (a summary
/// beside a full checkpoint is a crash between the two final writes: not finished, resume
/// completes it). `Ok(None)` for anything unfinished or foreign; errors only for unreadable
/// files.
pub fn finished_summary(
    run_dir: &Path,
    cfg: &RunConfig,
    kind: PolicyKind,
    seed: u64,
) -> Result<Option<RunSummary>, TrainError> {
    let dir = RunDir::new(run_dir);
    if !dir.summary_path().exists() {
        return Ok(None);
    }
    let Ok(s) = RunSummary::load(run_dir) else {
        return Ok(None);
    };
    if s.policy != kind.name() || s.seed != seed || s.config_hash != cfg.hash_for(kind)? {
        return Ok(None);
    }
    if kind.learns() {
        let Some(bytes) = dir.read_optional(&dir.checkpoint_path())? else {
            return Ok(None);
        };
        if !matches!(
            checkpoint::decode(&bytes, None),
            Ok((_, Body::Final { .. }))
        ) {
            return Ok(None);
        }
    }
    Ok(Some(s))
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutcome {
    /// All epochs ran (or the folder already held the finished run).
    Finished(RunSummary),
    /// The stop flag was set after `epoch` completed epochs.
    Interrupted {
        /// Completed epochs.
        epoch: usize,
        /// The checkpoint written at the stop (`RUN_DIR/checkpoint/state.bin`), from which a
        /// resume continues; `None` for the scripted `random` / `greedy` controllers, which
        /// write none: a resume restarts them from epoch 0.
        checkpoint: Option<std::path::PathBuf>,
    },
}

/// A greedy evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalReport {
    /// Means over the episodes (`epoch` = epochs the policy was trained for).
    pub row: EvalRow,
    /// Per-episode statistics.
    pub episodes: Vec<EpisodeStats>,
}

/// Per-agent working memory of the update (allocated once) and its optimiser.
struct Work {
    adam: Adam,
    batch: Batch,
    q: Vec<f64>,
    next_q: Vec<f64>,
    y: Vec<f64>,
    dq: Vec<f64>,
    grads: Vec<f64>,
    loss_sum: f64,
    norm_sum: f64,
    updates: u64,
    error: Option<(&'static str, f64)>,
}

impl Work {
    fn new(adam: Adam) -> Self {
        let n = adam.m.len();
        Self {
            adam,
            batch: Batch::default(),
            q: Vec::new(),
            next_q: Vec::new(),
            y: Vec::new(),
            dq: Vec::new(),
            grads: vec![0.0; n],
            loss_sum: 0.0,
            norm_sum: 0.0,
            updates: 0,
            error: None,
        }
    }
}

/// One gradient step of one agent (when any of its drones is past warmup).
fn update_one<P: Policy>(
    agent: &mut Agent<P>,
    w: &mut Work,
    tc: &TrainConfig,
) -> Result<(), TrainError> {
    if agent.sample_ready(tc.batch_size, tc.warmup, &mut w.batch)? == 0 {
        return Ok(());
    }
    let rows = w.batch.len();
    let a = agent.actor.action_count();
    w.next_q.resize(rows * a, 0.0);
    w.q.resize(rows * a, 0.0);
    w.dq.resize(rows * a, 0.0);
    w.y.resize(rows, 0.0);
    agent
        .target
        .forward(&w.batch.next_obs, rows, &mut w.next_q)?;
    td_targets(
        &w.batch.rewards,
        &w.batch.terminated,
        &w.next_q,
        a,
        tc.gamma,
        &mut w.y,
    );
    agent.actor.forward(&w.batch.obs, rows, &mut w.q)?;
    let loss = td_loss(tc.loss, &w.q, &w.batch.actions, &w.y, a, &mut w.dq);
    if !loss.is_finite() {
        w.error = Some(("TD loss", loss));
        return Ok(());
    }
    agent.actor.zero_grad();
    agent.actor.backward(&w.dq)?;
    w.grads.copy_from_slice(agent.actor.grads());
    let norm = clip_grad_norm(&mut w.grads, Some(tc.max_grad_norm));
    if !norm.is_finite() {
        w.error = Some(("gradient norm", norm));
        return Ok(());
    }
    w.adam.step(agent.actor.params_mut(), &w.grads);
    if let Some(&p) = agent.actor.params().iter().find(|p| !p.is_finite()) {
        w.error = Some(("parameter", p));
        return Ok(());
    }
    agent.grad_steps += 1;
    tc.target_update.apply(
        agent.grad_steps,
        agent.actor.params(),
        agent.target.params_mut(),
    );
    w.loss_sum += loss;
    w.norm_sum += norm;
    w.updates += 1;
    Ok(())
}

/// Where the agents' updates run.
#[derive(Clone, Copy)]
enum Par<'a> {
    Serial,
    Global,
    Pool(&'a rayon::ThreadPool),
}

/// The learning side of a run.
struct Learner {
    team: Team<AnyPolicy>,
    works: Vec<Work>,
}

impl Learner {
    fn update(&mut self, tc: &TrainConfig, par: Par<'_>, epoch: usize) -> Result<(), TrainError> {
        let agents = &mut self.team.agents;
        let works = &mut self.works;
        let parallel = |agents: &mut Vec<Agent<AnyPolicy>>,
                        works: &mut Vec<Work>|
         -> Vec<Result<(), TrainError>> {
            agents
                .par_iter_mut()
                .zip(works.par_iter_mut())
                .map(|(a, w)| update_one(a, w, tc))
                .collect()
        };
        let results: Vec<Result<(), TrainError>> =
            if agents.len() > 1 && !matches!(par, Par::Serial) {
                match par {
                    Par::Pool(p) => p.install(|| parallel(agents, works)),
                    _ => parallel(agents, works),
                }
            } else {
                agents
                    .iter_mut()
                    .zip(works.iter_mut())
                    .map(|(a, w)| update_one(a, w, tc))
                    .collect()
            };
        for (i, r) in results.into_iter().enumerate() {
            r?;
            if let Some((what, value)) = self.works[i].error {
                return Err(TrainError::NonFinite {
                    epoch,
                    agent: i,
                    what,
                    value,
                });
            }
        }
        Ok(())
    }

    fn take_epoch_means(&mut self) -> (f64, f64) {
        let (mut l, mut g, mut n) = (0.0, 0.0, 0u64);
        for w in &mut self.works {
            l += w.loss_sum;
            g += w.norm_sum;
            n += w.updates;
            w.loss_sum = 0.0;
            w.norm_sum = 0.0;
            w.updates = 0;
        }
        if n == 0 {
            (f64::NAN, f64::NAN)
        } else {
            (l / n as f64, g / n as f64)
        }
    }
}

fn build_team(cfg: &RunConfig, kind: PolicyKind, seed: u64) -> Result<Team<AnyPolicy>, TrainError> {
    let pc = cfg.policy_config(kind)?;
    let (d, a) = cfg.dims();
    Team::new(
        cfg.env.drones.count,
        cfg.train.parameter_sharing,
        cfg.train.buffer_capacity,
        seed,
        |rng| pc.build(d, a, rng).map_err(TrainError::from),
    )
}

/// How drones are driven in an episode.
enum Acting<'a, E> {
    Team(&'a mut Team<AnyPolicy>),
    Controller(&'a mut dyn ScriptedController<E>),
}

impl<E: TrainEnv> Acting<'_, E> {
    fn reset(&mut self, env: &E) {
        if let Acting::Controller(c) = self {
            c.reset(env);
        }
    }
    fn greedy(&mut self, env: &E, obs: &[f64], actions: &mut Vec<usize>) -> Result<(), TrainError> {
        match self {
            Acting::Team(t) => {
                actions.resize(env.n_agents(), 0);
                t.act(obs, env.alive(), None, actions)?;
            }
            Acting::Controller(c) => c.actions_into(env, actions),
        }
        Ok(())
    }
}

/// The scripted baseline a policy kind stands for (`None`: it learns).
fn scripted_kind(kind: PolicyKind) -> Option<Scripted> {
    match kind {
        PolicyKind::Random => Some(Scripted::Random),
        PolicyKind::Greedy => Some(Scripted::Greedy),
        _ => None,
    }
}

/// Whether a step ends the episode: the time limit, or every agent terminated.
fn episode_over(step: &drone_env::Step) -> bool {
    step.truncated.iter().any(|&x| x) || step.terminated.iter().all(|&x| x)
}

/// Greedy evaluation: `episodes` episodes reset with `eval_seed + k` on `env`. Episode
/// records are kept for the indices `keep(k)` accepts.
#[allow(clippy::too_many_arguments)]
fn evaluate<E: TrainEnv>(
    acting: &mut Acting<'_, E>,
    env: &mut E,
    kind: PolicyKind,
    tc: &TrainConfig,
    episodes: usize,
    epoch: usize,
    keep: impl Fn(usize) -> bool,
) -> Result<(EvalReport, Vec<(usize, EpisodeRecord)>), TrainError>
where
    TrainError: From<E::Error>,
{
    let mut stats = Vec::with_capacity(episodes);
    let mut records = Vec::new();
    let mut actions = Vec::new();
    for k in 0..episodes {
        let seed = tc.eval_seed + k as u64;
        let (mut obs, _) = env.reset(Some(seed));
        // scripted controllers get fresh per-episode state, the same for every run
        let mut fresh = scripted_kind(kind).map(|s| E::scripted(s, seed));
        let mut local = match (fresh.as_mut(), &mut *acting) {
            (Some(c), _) => Acting::Controller(c.as_mut()),
            (None, Acting::Team(t)) => Acting::Team(t),
            (None, Acting::Controller(c)) => Acting::Controller(&mut **c),
        };
        local.reset(env);
        let mut rec = keep(k).then(|| EpisodeRecord {
            world: env.world_info(),
            seed: Some(seed),
            frames: vec![env.frame()],
        });
        let mut st = EpisodeStats::default();
        loop {
            local.greedy(env, &obs, &mut actions)?;
            let step = env.step(&actions)?;
            st.push(&step.info, &step.rewards);
            if let Some(r) = rec.as_mut() {
                r.frames.push(env.frame());
            }
            let over = episode_over(&step);
            obs = step.observations;
            if over {
                break;
            }
        }
        if let Some(r) = rec {
            records.push((k, r));
        }
        stats.push(st);
    }
    let n = stats.len().max(1) as f64;
    let failed: Vec<f64> = stats
        .iter()
        .filter_map(|s| s.post_failure_support())
        .collect();
    let row = EvalRow {
        epoch,
        support_rate: stats.iter().map(|s| s.mean_support_rate()).sum::<f64>() / n,
        qos: stats.iter().map(|s| s.mean_qos()).sum::<f64>() / n,
        reward: stats.iter().map(|s| s.cumulative_reward).sum::<f64>() / n,
        post_failure_support: if failed.is_empty() {
            None
        } else {
            Some(failed.iter().sum::<f64>() / failed.len() as f64)
        },
    };
    Ok((
        EvalReport {
            row,
            episodes: stats,
        },
        records,
    ))
}

/// Fingerprint of the environment at an epoch boundary, on a clone: the next episode
/// (reset with `None`) played with action 0 throughout — its observations, global states,
/// rewards and failures at every step.
fn env_probe<E: TrainEnv>(env: &E) -> Result<Vec<u8>, TrainError>
where
    TrainError: From<E::Error>,
{
    let mut c = env.clone();
    let (obs, _) = c.reset(None);
    let mut h = Sha256::new();
    let floats = |h: &mut Sha256, v: &[f64]| v.iter().for_each(|x| h.update(x.to_le_bytes()));
    floats(&mut h, &obs);
    floats(&mut h, &c.state());
    let zeros = vec![0; c.n_agents()];
    loop {
        let step = c.step(&zeros)?;
        floats(&mut h, &step.observations);
        floats(&mut h, &step.rewards);
        for &f in &step.info.newly_failed {
            h.update((f as u64).to_le_bytes());
        }
        if episode_over(&step) {
            break;
        }
    }
    floats(&mut h, &c.state());
    Ok(h.finalize().to_vec())
}

fn git_commit() -> Option<String> {
    let out = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let s = String::from_utf8(out.stdout).ok()?.trim().to_string();
    if s.is_empty() { None } else { Some(s) }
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

/// Train (or, for `random` / `greedy`, just run) `policy` on `cfg` with `seed`, writing the run
/// folder `out_dir`. See the crate docs for the files and the resume rules.
pub fn run_training(
    cfg: &RunConfig,
    policy: PolicyKind,
    seed: u64,
    out_dir: &Path,
    mut opts: RunOptions,
    recorders: &mut [&mut dyn Recorder],
) -> Result<RunOutcome, TrainError> {
    cfg.validate_for(policy)?;
    let dir = RunDir::new(out_dir);
    let id = RunIdentity {
        scenario: cfg.name.clone(),
        policy: policy.name().into(),
        seed,
        config_hash: cfg.hash_for(policy)?,
    };

    // --- lock the folder (after read-only checks, so a foreign folder is never written) ---
    check_identity(&dir, &id)?;
    let _lock = dir.lock()?;

    // --- decide: fresh, resume, or already finished -------------------------------------
    let mut resume_state = None;
    // checked again under the lock: another writer may have claimed the folder meanwhile
    match check_identity(&dir, &id)? {
        Some(_) => {
            if !opts.resume {
                return Err(TrainError::RunExists {
                    dir: out_dir.to_path_buf(),
                });
            }
            if let Some(bytes) = dir.read_optional(&dir.checkpoint_path())? {
                match checkpoint::decode(&bytes, Some(&id))? {
                    (_, Body::Final { epochs, actors }) => {
                        if dir.summary_path().exists() {
                            return RunSummary::load(out_dir).map(RunOutcome::Finished);
                        }
                        // finished, but summary.json was lost: rebuild it from the files
                        let summary =
                            rebuild_summary(cfg, policy, seed, &id, &dir, epochs, actors.len())?;
                        dir.write_summary(&summary_json(&dir, &summary)?)?;
                        return Ok(RunOutcome::Finished(summary));
                    }
                    (_, Body::Full(s)) => resume_state = Some(s),
                }
            } else if !policy.learns() && dir.summary_path().exists() {
                // scripted controllers write no checkpoint: their summary marks them finished
                let s = RunSummary::load(out_dir)?;
                if s.config_hash == id.config_hash {
                    return Ok(RunOutcome::Finished(s));
                }
            }
        }
        None => {}
    }
    let start_epoch = resume_state.as_ref().map_or(0, |s| s.epoch);
    if start_epoch == 0 {
        dir.clear_outputs()?;
    } else {
        // a summary beside a full checkpoint is a crash between the two final writes: the
        // run finishes again from the checkpoint and rewrites it
        dir.remove_summary()?;
    }
    dir.write_config(&id, &cfg.to_toml_string()?)?;
    let lens = resume_state.as_ref().map(|s| (s.csv, s.epoch));
    let mut metrics = dir.open_csv(
        &dir.metrics_path(),
        METRICS_HEADER,
        lens.map(|(l, e)| (l.metrics, e)),
    )?;
    let mut evals = dir.open_csv(
        &dir.eval_path(),
        EVAL_HEADER,
        lens.map(|(l, e)| (l.eval, e)),
    )?;
    let mut timing = dir.open_csv(
        &dir.timing_path(),
        TIMING_HEADER,
        lens.map(|(l, e)| (l.timing, e)),
    )?;

    let pool = match opts.threads {
        Some(n) => Some(
            rayon::ThreadPoolBuilder::new()
                .num_threads(n.max(1))
                .build()
                .map_err(|e| TrainError::Threads(e.to_string()))?,
        ),
        None => None,
    };
    let par = match (&pool, opts.threads) {
        (_, Some(1)) => Par::Serial,
        (Some(p), _) => Par::Pool(p),
        (None, _) => Par::Global,
    };
    let envs = (
        DroneEnv::new(cfg.env.clone(), seed)?,
        DroneEnv::new(cfg.env.clone(), cfg.train.eval_seed)?,
    );
    epoch_loop(
        envs,
        cfg,
        policy,
        seed,
        &id,
        &dir,
        resume_state,
        &mut opts,
        recorders,
        par,
        (&mut metrics, &mut evals, &mut timing),
    )
}

/// The epoch loop, generic over the environment (`envs` = training and evaluation
/// environments, freshly built from the configuration with the run seed and `eval_seed`).
#[allow(clippy::too_many_arguments)]
fn epoch_loop<E: TrainEnv>(
    envs: (E, E),
    cfg: &RunConfig,
    policy: PolicyKind,
    seed: u64,
    id: &RunIdentity,
    dir: &RunDir,
    resume_state: Option<checkpoint::TrainState>,
    opts: &mut RunOptions,
    recorders: &mut [&mut dyn Recorder],
    par: Par<'_>,
    files: (&mut CsvFile, &mut CsvFile, &mut CsvFile),
) -> Result<RunOutcome, TrainError>
where
    TrainError: From<E::Error>,
{
    let (metrics, evals, timing) = files;
    let tc = &cfg.train;
    let started = Instant::now();
    let (mut env, mut eval_env) = envs;
    let n = env.n_agents();
    let d = env.observation_dim();

    let mut learner = if policy.learns() {
        let team = build_team(cfg, policy, seed)?;
        let works = team
            .agents
            .iter()
            .map(|a| {
                Work::new(Adam::new(
                    a.actor.params().len(),
                    a.actor.learning_rate(),
                    tc.adam,
                ))
            })
            .collect();
        Some(Learner { team, works })
    } else {
        None
    };
    let mut controller: Option<Box<dyn ScriptedController<E>>> = scripted_kind(policy)
        .map(|k| E::scripted(k, stream_rng(seed, streams::CONTROLLER).next_u64()));

    let mut epoch = 0;
    let mut steps_total = 0u64;
    if let Some(state) = resume_state {
        let l = learner.as_mut().ok_or_else(|| {
            CheckpointError::Shape("a scripted controller has no checkpoint".into())
        })?;
        if state.agents.len() != l.team.agents.len() {
            return Err(CheckpointError::Shape(format!(
                "{} agents, expected {}",
                state.agents.len(),
                l.team.agents.len()
            ))
            .into());
        }
        for ((agent, work), s) in l.team.agents.iter_mut().zip(&mut l.works).zip(state.agents) {
            agent
                .actor
                .set_params(&s.actor)
                .map_err(|e| CheckpointError::Shape(e.to_string()))?;
            agent
                .target
                .set_params(&s.target)
                .map_err(|e| CheckpointError::Shape(e.to_string()))?;
            if s.adam.m.len() != s.actor.len() || s.adam.v.len() != s.actor.len() {
                return Err(CheckpointError::Shape("optimiser state length".into()).into());
            }
            agent.grad_steps = s.grad_steps;
            agent.drones = s.drones;
            work.adam = s.adam;
        }
        l.team
            .check(n, d, env.action_count(), tc.buffer_capacity)
            .map_err(CheckpointError::from)?;
        // every reset redraws the episode from the scenario and the environment's stream
        // alone, so restoring the stream restores the environment; the fingerprint checks it
        env.set_rng_state(state.env_rng);
        if env_probe(&env)? != state.env_probe {
            return Err(CheckpointError::Shape(
                "the training environment restored from the checkpoint differs from the one \
                 that wrote it (another environment version?)"
                    .into(),
            )
            .into());
        }
        epoch = state.epoch;
        steps_total = state.steps_total;
    }

    let exploration: Exploration = tc.exploration;
    let mut actions = vec![0usize; n];
    let mut alive = vec![true; n];
    let mut total_steps_here = 0u64;
    let mut train_s_here = 0.0;
    let mut last_eval: Option<EvalRow> = None;
    while epoch < tc.epochs {
        let t0 = Instant::now();
        let eps = exploration.epsilon(epoch, tc.epochs);
        let (mut obs, _) = env.reset(None);
        if let Some(c) = controller.as_mut() {
            c.reset(&env);
        }
        let mut stats = EpisodeStats::default();
        let mut rate_sum = 0.0;
        let mut t = 0usize;
        loop {
            alive.copy_from_slice(env.alive());
            match (&mut learner, &mut controller) {
                (Some(l), _) => {
                    l.team
                        .act(&obs, &alive, Some((&exploration, eps)), &mut actions)?
                }
                (None, Some(c)) => c.actions_into(&env, &mut actions),
                (None, None) => unreachable!("a run has a learner or a controller"),
            }
            let mut step = env.step(&actions)?;
            t += 1;
            steps_total += 1;
            total_steps_here += 1;
            if opts.hooks.nan_reward_at == Some((epoch, t)) {
                step.rewards.iter_mut().for_each(|r| *r = f64::NAN);
            }
            stats.push(&step.info, &step.rewards);
            rate_sum += step.info.metrics.mean_rate_gbps;
            if let Some(l) = learner.as_mut() {
                for i in 0..n {
                    if env.alive()[i] {
                        l.team.store(
                            i,
                            &Transition {
                                obs: &obs[i * d..(i + 1) * d],
                                action: actions[i],
                                reward: step.rewards[i],
                                next_obs: &step.observations[i * d..(i + 1) * d],
                                terminated: step.terminated[i],
                                truncated: step.truncated[i],
                            },
                        )?;
                    }
                }
                if steps_total.is_multiple_of(tc.train_every as u64) {
                    l.update(tc, par, epoch)?;
                }
            }
            let done = episode_over(&step);
            obs = step.observations;
            if done {
                break;
            }
        }
        let (loss, grad) = learner
            .as_mut()
            .map_or((f64::NAN, f64::NAN), |l| l.take_epoch_means());
        let row = MetricsRow {
            epoch,
            reward: stats.cumulative_reward,
            support_rate: stats.mean_support_rate(),
            qos: stats.mean_qos(),
            mean_rate_gbps: if stats.steps == 0 {
                0.0
            } else {
                rate_sum / stats.steps as f64
            },
            td_loss: loss,
            epsilon: if learner.is_some() { eps } else { 0.0 },
            grad_norm: grad,
        };
        metrics.row(&row.fields())?;
        for r in recorders.iter_mut() {
            r.scalar("charts/reward", epoch, row.reward)?;
            r.scalar("charts/support_rate", epoch, row.support_rate)?;
            r.scalar("charts/qos", epoch, row.qos)?;
            r.scalar("charts/epsilon", epoch, row.epsilon)?;
            if loss.is_finite() {
                r.scalar("losses/td", epoch, loss)?;
                r.scalar("losses/grad_norm", epoch, grad)?;
            }
        }

        // --- evaluation ---------------------------------------------------------------
        let is_last = epoch + 1 == tc.epochs;
        let mut this_eval = None;
        let mut eval_s = 0.0;
        if (epoch + 1) % tc.eval_every == 0 || is_last {
            let e0 = Instant::now();
            // episode 0 of every evaluation; every episode of the final one (to pick from)
            let keep = |k: usize| k == 0 || is_last;
            let (report, records) = match (&mut learner, &mut controller) {
                (Some(l), _) => evaluate(
                    &mut Acting::Team(&mut l.team),
                    &mut eval_env,
                    policy,
                    tc,
                    tc.eval_episodes,
                    epoch,
                    keep,
                )?,
                (None, Some(c)) => evaluate(
                    &mut Acting::Controller(c.as_mut()),
                    &mut eval_env,
                    policy,
                    tc,
                    tc.eval_episodes,
                    epoch,
                    keep,
                )?,
                (None, None) => unreachable!("a run has a learner or a controller"),
            };
            evals.row(&report.row.fields())?;
            for r in recorders.iter_mut() {
                r.scalar("eval/support_rate", epoch, report.row.support_rate)?;
                r.scalar("eval/qos", epoch, report.row.qos)?;
                r.scalar("eval/reward", epoch, report.row.reward)?;
                if let Some(p) = report.row.post_failure_support {
                    r.scalar("eval/post_failure_support", epoch, p)?;
                }
                if let Some((k, rec)) = records.first() {
                    r.episode(epoch, *k, rec)?;
                }
            }
            if is_last {
                // episode 0, and the first other episode in which a drone failed: each once
                let failed =
                    |r: &EpisodeRecord| r.frames.iter().any(|f| !f.newly_failed.is_empty());
                if let Some((_, rec)) = records.iter().find(|(k, _)| *k == 0) {
                    dir.write_episode("final_eval_0", rec)?;
                }
                if let Some((k, rec)) = records.iter().find(|(k, r)| *k > 0 && failed(r)) {
                    dir.write_episode(&format!("final_eval_{k}_malfunction"), rec)?;
                }
            }
            this_eval = Some(report.row.clone());
            last_eval = Some(report.row);
            eval_s = e0.elapsed().as_secs_f64();
        }
        let wall = t0.elapsed().as_secs_f64();
        let train_s = (wall - eval_s).max(0.0);
        train_s_here += train_s;
        let sps = if train_s > 0.0 {
            t as f64 / train_s
        } else {
            0.0
        };
        timing.row(&[
            epoch.to_string(),
            fmt_f64(wall),
            fmt_f64(sps),
            fmt_f64(eval_s),
        ])?;
        epoch += 1;

        if let Some(p) = opts.progress.as_mut() {
            p(&Progress {
                epoch,
                total: tc.epochs,
                support_rate: row.support_rate,
                epsilon: row.epsilon,
                steps_per_s: sps,
                eval: this_eval,
            });
        }
        let stop = opts.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst));
        let due = epoch % tc.checkpoint_every == 0;
        if epoch < tc.epochs && (due || stop) {
            metrics.sync()?;
            evals.sync()?;
            timing.sync()?;
            if let Some(l) = learner.as_ref() {
                let state = TrainStateRef {
                    epoch,
                    steps_total,
                    csv: CsvLengths {
                        metrics: metrics.len(),
                        eval: evals.len(),
                        timing: timing.len(),
                    },
                    env_rng: env.rng_state(),
                    env_probe: &env_probe(&env)?,
                    agents: l
                        .team
                        .agents
                        .iter()
                        .zip(&l.works)
                        .map(|(a, w)| AgentStateRef {
                            actor: a.actor.params(),
                            target: a.target.params(),
                            grad_steps: a.grad_steps,
                            adam: &w.adam,
                            drones: &a.drones,
                        })
                        .collect(),
                };
                dir.write_checkpoint(&checkpoint::encode_full(id, state)?)?;
            }
            for r in recorders.iter_mut() {
                r.flush()?;
            }
            if stop {
                return Ok(RunOutcome::Interrupted {
                    epoch,
                    checkpoint: learner.as_ref().map(|_| dir.checkpoint_path()),
                });
            }
        }
    }
    metrics.sync()?;
    evals.sync()?;
    timing.sync()?;
    let wall = started.elapsed().as_secs_f64();
    let final_eval = last_eval.ok_or_else(|| TrainError::NotARun {
        dir: dir.root().to_path_buf(),
        reason: "no evaluation ran".into(),
    })?;
    let summary = make_summary(
        cfg,
        policy,
        seed,
        id,
        &final_eval,
        learner
            .as_ref()
            .map(|l| (l.team.agents[0].actor.param_count(), l.team.agents.len())),
        wall,
        if train_s_here > 0.0 {
            total_steps_here as f64 / train_s_here
        } else {
            0.0
        },
    );
    // summary first: a crash before the final checkpoint leaves the last full checkpoint,
    // from which resume finishes the run again (a final checkpoint without a summary is
    // repaired by `rebuild_summary`)
    dir.write_summary(&summary_json(dir, &summary)?)?;
    crate::output::test_pause("after-summary");
    if opts.hooks.fail_after_summary {
        return Err(TrainError::Io {
            path: dir.checkpoint_path(),
            message: "test hook: stopped between summary.json and the final checkpoint".into(),
        });
    }
    if let Some(l) = learner.as_ref() {
        let actors = l.team.agents.iter().map(|a| a.actor.params()).collect();
        dir.write_checkpoint(&checkpoint::encode_final(id, tc.epochs, actors)?)?;
    }
    for r in recorders.iter_mut() {
        r.flush()?;
    }
    Ok(RunOutcome::Finished(summary))
}

#[allow(clippy::too_many_arguments)]
fn make_summary(
    cfg: &RunConfig,
    policy: PolicyKind,
    seed: u64,
    id: &RunIdentity,
    final_eval: &EvalRow,
    learner: Option<(ParamCount, usize)>,
    wall_seconds: f64,
    env_steps_per_s: f64,
) -> RunSummary {
    RunSummary {
        scenario: cfg.name.clone(),
        policy: policy.name().into(),
        seed,
        epochs: cfg.train.epochs,
        final_support_rate: final_eval.support_rate,
        final_qos: final_eval.qos,
        final_reward: final_eval.reward,
        final_post_failure_support: final_eval.post_failure_support,
        param_count: learner.map(|l| l.0),
        n_agents: learner.map_or(0, |l| l.1),
        wall_seconds,
        env_steps_per_s,
        git_commit: git_commit(),
        config_hash: id.config_hash.clone(),
    }
}

fn summary_json(dir: &RunDir, summary: &RunSummary) -> Result<String, TrainError> {
    serde_json::to_string_pretty(summary).map_err(|e| TrainError::Io {
        path: dir.summary_path(),
        message: e.to_string(),
    })
}

/// The summary of a finished run whose `summary.json` is missing, rebuilt from `eval.csv`
/// (the final evaluation), `timing.csv` (wall time, steps per second) and the configuration
/// (parameter counts). Refused, with how to recover, when `eval.csv` does not end with the
/// final evaluation.
fn rebuild_summary(
    cfg: &RunConfig,
    policy: PolicyKind,
    seed: u64,
    id: &RunIdentity,
    dir: &RunDir,
    epochs: usize,
    n_actors: usize,
) -> Result<RunSummary, TrainError> {
    let unrecoverable = |why: String| TrainError::NotARun {
        dir: dir.root().to_path_buf(),
        reason: format!(
            "the run finished (final checkpoint) but summary.json is missing and cannot be \
             rebuilt: {why}; delete {} to train again from epoch 0",
            dir.checkpoint_path().display()
        ),
    };
    if epochs != cfg.train.epochs {
        return Err(unrecoverable(format!(
            "the checkpoint holds {epochs} epochs, the configuration {}",
            cfg.train.epochs
        )));
    }
    let evals = crate::output::read_eval(dir.root()).map_err(|e| unrecoverable(e.to_string()))?;
    let last = evals
        .last()
        .filter(|r| r.epoch + 1 == epochs)
        .ok_or_else(|| unrecoverable("eval.csv does not end with the final evaluation".into()))?;
    let learner = if policy.learns() {
        let team = build_team(cfg, policy, seed)?;
        if team.agents.len() != n_actors {
            return Err(unrecoverable(format!(
                "{n_actors} actors in the checkpoint, {} configured",
                team.agents.len()
            )));
        }
        Some((team.agents[0].actor.param_count(), team.agents.len()))
    } else {
        None
    };
    // wall-clock figures are informative only: a missing or odd timing.csv gives zeros
    let (wall, train_s, steps) =
        crate::output::read_timing_totals(dir.root()).unwrap_or((0.0, 0.0, 0.0));
    Ok(make_summary(
        cfg,
        policy,
        seed,
        id,
        last,
        learner,
        wall,
        if train_s > 0.0 { steps / train_s } else { 0.0 },
    ))
}

/// Greedy evaluation of a finished or checkpointed run: `episodes` episodes with the run's
/// evaluation seeds, using the run folder's `config.toml` and `checkpoint/state.bin`.
pub fn evaluate_run(run_dir: &Path, episodes: usize) -> Result<EvalReport, TrainError> {
    if episodes == 0 {
        return Err(TrainError::InvalidArgument {
            argument: "episodes",
            expected: "at least 1",
            found: "0".into(),
        });
    }
    let dir = RunDir::new(run_dir);
    let id = dir.read_identity()?.ok_or_else(|| TrainError::NotARun {
        dir: run_dir.to_path_buf(),
        reason: "no config.toml".into(),
    })?;
    let cfg = RunConfig::load(&dir.config_path(), &[])?;
    let kind: PolicyKind = id.policy.parse()?;
    cfg.validate_for(kind)?;
    let hash = cfg.hash_for(kind)?;
    if hash != id.config_hash {
        return Err(TrainError::OtherRun {
            dir: run_dir.to_path_buf(),
            field: "config hash",
            found: id.config_hash,
            expected: hash,
        });
    }
    let mut eval_env = DroneEnv::new(cfg.env.clone(), cfg.train.eval_seed)?;
    if !kind.learns() {
        // `evaluate` builds a fresh scripted controller per episode; this one is a placeholder
        let mut placeholder = DroneEnv::scripted(Scripted::Greedy, 0);
        let (r, _) = evaluate(
            &mut Acting::Controller(placeholder.as_mut()),
            &mut eval_env,
            kind,
            &cfg.train,
            episodes,
            cfg.train.epochs,
            |_| false,
        )?;
        return Ok(r);
    }
    let bytes = dir
        .read_optional(&dir.checkpoint_path())?
        .ok_or_else(|| TrainError::NotARun {
            dir: run_dir.to_path_buf(),
            reason: "no checkpoint yet".into(),
        })?;
    let (_, body) = checkpoint::decode(&bytes, Some(&id))?;
    let mut team = build_team(&cfg, kind, id.seed)?;
    let (epochs, actors): (usize, Vec<Vec<f64>>) = match body {
        Body::Final { epochs, actors } => (epochs, actors),
        Body::Full(s) => (s.epoch, s.agents.into_iter().map(|a| a.actor).collect()),
    };
    if actors.len() != team.agents.len() {
        return Err(CheckpointError::Shape(format!(
            "{} agents, expected {}",
            actors.len(),
            team.agents.len()
        ))
        .into());
    }
    for (a, p) in team.agents.iter_mut().zip(&actors) {
        a.actor
            .set_params(p)
            .map_err(|e| CheckpointError::Shape(e.to_string()))?;
    }
    let (r, _) = evaluate(
        &mut Acting::Team(&mut team),
        &mut eval_env,
        kind,
        &cfg.train,
        episodes,
        epochs,
        |_| false,
    )?;
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::loss::Loss;
    use crate::optim::{AdamConfig, TargetUpdate};
    use mdrl::LinearQ;

    /// A team of LinearQ agents (D = 2, A = 3) whose drones each hold one transition.
    fn setup(sharing: bool, reward: f64, terminated: bool) -> (Team<LinearQ>, Vec<Work>) {
        let mut team = Team::new(2, sharing, 10, 5, |rng| {
            Ok::<_, mdrl::MdrlError>(LinearQ::random(2, 3, rng))
        })
        .expect("team");
        for id in 0..2 {
            team.store(
                id,
                &Transition {
                    obs: &[0.5, -1.0],
                    action: 1,
                    reward,
                    next_obs: &[1.0, 0.25],
                    terminated,
                    truncated: false,
                },
            )
            .expect("store");
        }
        let works = team
            .agents
            .iter()
            .map(|a| {
                Work::new(Adam::new(
                    a.actor.params().len(),
                    0.1,
                    AdamConfig::default(),
                ))
            })
            .collect();
        (team, works)
    }

    fn tc(loss: Loss, target: TargetUpdate) -> TrainConfig {
        TrainConfig {
            batch_size: 1,
            warmup: 1,
            loss,
            target_update: target,
            max_grad_norm: f64::INFINITY,
            ..TrainConfig::default()
        }
    }

    fn q(p: &mut LinearQ, o: &[f64]) -> Vec<f64> {
        let mut v = vec![0.0; 3];
        p.forward(o, 1, &mut v).expect("fwd");
        v
    }

    /// One update by hand: y = r + γ max Q⁻(o'), e = Q(o, 1) − y; for LinearQ the bias
    /// gradient of action 1 is dℓ/de (batch 1) and Adam's first step is −lr·sign(g).
    fn check_update(loss: Loss, reward: f64, terminated: bool) {
        let (mut team, mut works) = setup(false, reward, terminated);
        let cfg = tc(loss, TargetUpdate::Hard { every: 1000 });
        let agent = &mut team.agents[0];
        let before = agent.actor.params().to_vec();
        let next = q(&mut agent.target, &[1.0, 0.25]);
        let max = next.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let y = reward + if terminated { 0.0 } else { cfg.gamma * max };
        let e = q(&mut agent.actor, &[0.5, -1.0])[1] - y;
        let (_, slope) = loss.value_and_slope(e);
        update_one(agent, &mut works[0], &cfg).expect("update");
        assert_eq!(works[0].updates, 1);
        let (l, _) = loss.value_and_slope(e);
        assert!((works[0].loss_sum - l).abs() < 1e-12, "{loss:?}");
        // gradient: W row 1 gets slope·o, bias 1 gets slope; norm = |slope|·sqrt(1 + |o|²)
        let norm = slope.abs() * (1.0f64 + 0.25 + 1.0).sqrt();
        assert!(
            (works[0].norm_sum - norm).abs() < 1e-12,
            "{loss:?}: {} vs {norm}",
            works[0].norm_sum
        );
        let after = agent.actor.params();
        // bias of action 1 is parameter A·D + 1 = 7; W[1][0] is index 2, W[1][1] index 3
        for (i, g) in [(7usize, slope), (2, slope * 0.5), (3, -slope)] {
            let want = before[i] - 0.1 * g.signum();
            assert!(
                (after[i] - want).abs() < 1e-6,
                "{loss:?} param {i}: {} vs {want}",
                after[i]
            );
        }
        for i in [0usize, 1, 4, 5, 6, 8] {
            assert_eq!(after[i], before[i], "untouched parameter {i}");
        }
    }

    #[test]
    fn td_update_matches_hand_computation() {
        check_update(Loss::Mse, 0.7, false);
        check_update(Loss::Mse, 0.7, true);
        check_update(Loss::Mse, -3.0, false);
    }

    #[test]
    fn huber_bounds_the_slope_by_delta() {
        // a TD error of about −50: MSE slope −100, Huber slope −δ
        check_update(Loss::Huber { delta: 1.0 }, 50.0, true);
        let (mut team, mut works) = setup(false, 50.0, true);
        update_one(
            &mut team.agents[0],
            &mut works[0],
            &tc(Loss::Huber { delta: 0.5 }, TargetUpdate::Hard { every: 9 }),
        )
        .expect("u");
        // |slope| = δ = 0.5, norm = 0.5·sqrt(2.25)
        assert!((works[0].norm_sum - 0.5 * 1.5).abs() < 1e-12);
    }

    #[test]
    fn soft_target_mixes_and_hard_target_copies() {
        let (mut team, mut works) = setup(false, 1.0, false);
        let old_target = team.agents[0].target.params().to_vec();
        update_one(
            &mut team.agents[0],
            &mut works[0],
            &tc(Loss::Mse, TargetUpdate::Soft { tau: 0.25 }),
        )
        .expect("u");
        let a = &team.agents[0];
        for ((t, o), p) in a
            .target
            .params()
            .iter()
            .zip(&old_target)
            .zip(a.actor.params())
        {
            assert!((t - (0.25 * p + 0.75 * o)).abs() < 1e-15);
        }
        let (mut team, mut works) = setup(false, 1.0, false);
        let cfg = tc(Loss::Mse, TargetUpdate::Hard { every: 2 });
        let t0 = team.agents[0].target.params().to_vec();
        update_one(&mut team.agents[0], &mut works[0], &cfg).expect("u");
        assert_eq!(team.agents[0].target.params(), &t0[..], "not yet");
        update_one(&mut team.agents[0], &mut works[0], &cfg).expect("u");
        assert_eq!(
            team.agents[0].target.params(),
            team.agents[0].actor.params(),
            "copied at step 2"
        );
    }

    #[test]
    fn sharing_updates_one_network_on_every_drones_batch() {
        let (mut team, mut works) = setup(true, 1.0, false);
        assert_eq!(team.agents.len(), 1);
        update_one(
            &mut team.agents[0],
            &mut works[0],
            &tc(Loss::Mse, TargetUpdate::Hard { every: 9 }),
        )
        .expect("u");
        // one batch row from each of the two drones
        assert_eq!(works[0].batch.len(), 2);
        assert_eq!(team.agents[0].grad_steps, 1);
        let (mut team, mut works) = setup(false, 1.0, false);
        update_one(
            &mut team.agents[1],
            &mut works[1],
            &tc(Loss::Mse, TargetUpdate::Hard { every: 9 }),
        )
        .expect("u");
        assert_eq!(works[1].batch.len(), 1);
        assert_eq!(team.agents[0].grad_steps, 0, "other agents untouched");
    }

    /// An environment that is not `DroneEnv`: it delegates to one through the traits and
    /// counts the steps taken by it and every clone.
    #[derive(Clone)]
    struct Counting {
        inner: DroneEnv,
        steps: Arc<std::sync::atomic::AtomicUsize>,
    }

    impl drone_env::MultiAgentEnv for Counting {
        type Error = drone_env::EnvError;
        fn n_agents(&self) -> usize {
            self.inner.n_agents()
        }
        fn observation_dim(&self) -> usize {
            self.inner.observation_dim()
        }
        fn action_count(&self) -> usize {
            drone_env::MultiAgentEnv::action_count(&self.inner)
        }
        fn state_dim(&self) -> usize {
            self.inner.state_dim()
        }
        fn reset(&mut self, seed: Option<u64>) -> (Vec<f64>, drone_env::StepInfo) {
            self.inner.reset(seed)
        }
        fn step(&mut self, actions: &[usize]) -> Result<drone_env::Step, Self::Error> {
            self.steps.fetch_add(1, Ordering::SeqCst);
            self.inner.step(actions)
        }
        fn state(&self) -> Vec<f64> {
            self.inner.state()
        }
        fn alive(&self) -> &[bool] {
            self.inner.alive()
        }
    }

    /// Scripted controllers see the wrapped environment.
    struct Inner(Box<dyn ScriptedController<DroneEnv>>);

    impl ScriptedController<Counting> for Inner {
        fn reset(&mut self, env: &Counting) {
            self.0.reset(&env.inner);
        }
        fn actions_into(&mut self, env: &Counting, out: &mut Vec<usize>) {
            self.0.actions_into(&env.inner, out);
        }
    }

    impl TrainEnv for Counting {
        fn rng_state(&self) -> rand_chacha::ChaCha8Rng {
            TrainEnv::rng_state(&self.inner)
        }
        fn set_rng_state(&mut self, rng: rand_chacha::ChaCha8Rng) {
            TrainEnv::set_rng_state(&mut self.inner, rng);
        }
        fn world_info(&self) -> drone_env::WorldInfo {
            self.inner.world_info()
        }
        fn frame(&self) -> drone_env::Frame {
            self.inner.frame()
        }
        fn scripted(kind: Scripted, seed: u64) -> Box<dyn ScriptedController<Self>> {
            Box::new(Inner(DroneEnv::scripted(kind, seed)))
        }
    }

    /// `epoch_loop` on `Counting`, in `out`; returns the steps taken.
    fn run_counting(cfg: &RunConfig, kind: PolicyKind, out: &Path) -> usize {
        let steps = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let wrap = |seed| Counting {
            inner: DroneEnv::new(cfg.env.clone(), seed).expect("env"),
            steps: steps.clone(),
        };
        let dir = RunDir::new(out);
        let id = RunIdentity {
            scenario: cfg.name.clone(),
            policy: kind.name().into(),
            seed: 7,
            config_hash: cfg.hash_for(kind).expect("hash"),
        };
        dir.write_config(&id, &cfg.to_toml_string().expect("toml"))
            .expect("config");
        let mut m = dir
            .open_csv(&dir.metrics_path(), METRICS_HEADER, None)
            .expect("m");
        let mut e = dir
            .open_csv(&dir.eval_path(), EVAL_HEADER, None)
            .expect("e");
        let mut t = dir
            .open_csv(&dir.timing_path(), TIMING_HEADER, None)
            .expect("t");
        let outcome = epoch_loop(
            (wrap(7), wrap(cfg.train.eval_seed)),
            cfg,
            kind,
            7,
            &id,
            &dir,
            None,
            &mut RunOptions::default(),
            &mut [],
            Par::Serial,
            (&mut m, &mut e, &mut t),
        )
        .expect("run");
        assert!(matches!(outcome, RunOutcome::Finished(_)));
        steps.load(Ordering::SeqCst)
    }

    #[test]
    fn the_epoch_loop_drives_any_train_env_through_the_traits() {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/smoke.toml"),
        )
        .expect("smoke");
        let sets = [
            "train.epochs=30",
            "train.warmup=40",
            "train.checkpoint_every=10",
            "train.eval_every=10",
        ]
        .map(|s| crate::Override::parse_cli(s).expect("override"));
        let cfg = RunConfig::from_str_with(&text, "smoke", "smoke", &sets).expect("cfg");
        let tmp = tempfile::tempdir().expect("tmp");
        for kind in [PolicyKind::Mlp, PolicyKind::Greedy] {
            let a = tmp.path().join(format!("{kind}-counting"));
            let b = tmp.path().join(format!("{kind}-drone"));
            let steps = run_counting(&cfg, kind, &a);
            run_training(&cfg, kind, 7, &b, RunOptions::default(), &mut []).expect("run");
            for f in ["metrics.csv", "eval.csv", "checkpoint/state.bin"] {
                let (x, y) = (std::fs::read(a.join(f)), std::fs::read(b.join(f)));
                match kind.learns() {
                    true => assert_eq!(x.expect("a"), y.expect("b"), "{kind} {f}"),
                    // scripted runs write no checkpoint
                    false if f.starts_with("checkpoint") => assert!(x.is_err() && y.is_err()),
                    false => assert_eq!(x.expect("a"), y.expect("b"), "{kind} {f}"),
                }
            }
            // T = 20 steps: 30 training episodes, 3 evaluations × 2 episodes, and (learning
            // only) the probes of the checkpoints after epochs 10 and 20, one episode each
            let probes = if kind.learns() { 2 } else { 0 };
            assert_eq!(steps, 20 * (30 + 3 * 2 + probes), "{kind}");
        }
    }

    #[test]
    fn nan_reward_is_caught_as_a_non_finite_loss() {
        let (mut team, mut works) = setup(false, f64::NAN, false);
        update_one(
            &mut team.agents[0],
            &mut works[0],
            &tc(Loss::Mse, TargetUpdate::Hard { every: 9 }),
        )
        .expect("u");
        assert_eq!(works[0].error.map(|e| e.0), Some("TD loss"));
        assert_eq!(team.agents[0].grad_steps, 0);
    }
}
