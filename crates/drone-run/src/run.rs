//! The drone runs as library calls: build the environment, its held-out layouts and the
//! algorithm from a [`RunConfig`] and a resolved [`RunSpec`], then hand them to the generic
//! core ([`trainer::train`], [`trainer::evaluate_saved`]).

use std::path::Path;

use drone_env::{DroneEnv, UserLayout};
use mdrl::{stream_rng, streams};
use rand::RngCore;
use trainer::algorithm::{
    Critic, Ppo, PpoSettings, Qmacn, QmacnSettings, ValueMix, ValueMixKind, ValueMixSettings,
    ppo_critic,
};
use trainer::{
    Algorithm, AlgorithmKind, EvalEnvs, EvalReport, Override, Qmdrl, Recorder, RunDir, RunIdentity,
    RunOptions, RunOutcome, RunSetup, RunSummary, Schedule, ScriptedAlgorithm, Threads, TrainError,
};

use crate::config::{RunConfig, ppo_kind};
use crate::spec::{PolicyKind, RunSpec, RunWhat};

/// The drone environment's errors as the core's.
pub(crate) fn env_error(e: drone_env::EnvError) -> TrainError {
    TrainError::environment(e)
}

/// The algorithm of the resolved run `spec` on `cfg` with `seed`, for the drone environment.
pub fn build_algorithm(
    cfg: &RunConfig,
    spec: &RunSpec,
    seed: u64,
    threads: Option<usize>,
) -> Result<Box<dyn Algorithm<DroneEnv>>, TrainError> {
    let (network, algorithm) = match spec.what {
        RunWhat::Scripted(name) => return scripted(name, seed),
        RunWhat::Learned { network, algorithm } => (network, algorithm),
    };
    let pc = cfg.policy_config(network);
    let (d, a) = cfg.dims();
    let make_actor =
        |rng: &mut rand_chacha::ChaCha8Rng| pc.build(d, a, rng).map_err(TrainError::from);
    let threads = Threads::from_count(threads)?;
    let agents = cfg.env.drones.count;
    match algorithm {
        AlgorithmKind::Qmdrl => Ok(Box::new(Qmdrl::new(
            &cfg.train, agents, seed, threads, make_actor,
        )?)),
        AlgorithmKind::Qmacn => {
            // quantum actors get the quantum critic, MLP actors the MLP critic (QMACN.md)
            let critic = Critic::for_actors(&pc, &cfg.qmacn.critic);
            let state_dim = cfg.state_dim();
            Ok(Box::new(Qmacn::new(
                QmacnSettings::of(&cfg.train, &cfg.qmacn),
                agents,
                seed,
                threads,
                make_actor,
                |rng| Ok(critic.build(state_dim, rng)?),
            )?))
        }
        AlgorithmKind::Vdn | AlgorithmKind::Qmix => {
            let kind = match algorithm {
                AlgorithmKind::Vdn => ValueMixKind::Vdn(cfg.vdn.clone()),
                _ => ValueMixKind::Qmix(cfg.qmix.clone()),
            };
            let settings = ValueMixSettings {
                train: cfg.train.clone(),
                kind,
            };
            // with train.share_parameters the input is the observation and the one-hot
            let make = |inputs: usize, rng: &mut rand_chacha::ChaCha8Rng| {
                pc.build(inputs, a, rng).map_err(TrainError::from)
            };
            Ok(Box::new(ValueMix::new(
                settings,
                cfg.agent_dims(),
                seed,
                threads,
                make,
            )?))
        }
        AlgorithmKind::Ippo | AlgorithmKind::Mappo => {
            let kind = ppo_kind(algorithm).expect("ippo or mappo");
            let settings = PpoSettings {
                kind,
                ppo: cfg.ppo.clone(),
                train: cfg.train.clone(),
            };
            let critic = ppo_critic(&cfg.ppo.critic, &pc, &cfg.policy.quantum);
            let make_actor = |inputs: usize, rng: &mut rand_chacha::ChaCha8Rng| {
                pc.build(inputs, a, rng).map_err(TrainError::from)
            };
            let make_critic = |inputs: usize, rng: &mut rand_chacha::ChaCha8Rng| {
                critic.build(inputs, rng).map_err(TrainError::from)
            };
            Ok(Box::new(Ppo::new(
                settings,
                cfg.agent_dims(),
                seed,
                threads,
                make_actor,
                make_critic,
            )?))
        }
    }
}

/// The scripted controller `name`, seeded from the run seed's controller stream.
fn scripted(name: &str, seed: u64) -> Result<Box<dyn Algorithm<DroneEnv>>, TrainError> {
    let controller_seed = stream_rng(seed, streams::CONTROLLER).next_u64();
    ScriptedAlgorithm::new(name, controller_seed)
        .map(|a| Box::new(a) as Box<dyn Algorithm<DroneEnv>>)
        .ok_or_else(|| TrainError::InvalidArgument {
            argument: "policy",
            expected: "a scripted controller of the drone environment",
            found: name.into(),
        })
}

/// The identity of the resolved run `spec` on `cfg` with `seed`.
pub fn identity_of(cfg: &RunConfig, spec: &RunSpec, seed: u64) -> Result<RunIdentity, TrainError> {
    Ok(RunIdentity {
        scenario: cfg.name.clone(),
        policy: spec.policy.name().into(),
        seed,
        config_hash: cfg.identity_hash(spec)?,
    })
}

/// Train (or, for scripted controllers, just run) `policy` on `cfg` with `seed`, writing the
/// run folder `out_dir`: the drone environment with [`build_algorithm`], through
/// [`trainer::train`]. Records only through `recorders`; [`crate::run_one`] is the run as the
/// command line does it (TensorBoard, pictures).
pub fn run_training(
    cfg: &RunConfig,
    policy: PolicyKind,
    seed: u64,
    out_dir: &Path,
    opts: RunOptions,
    recorders: &mut [&mut dyn Recorder],
) -> Result<RunOutcome, TrainError> {
    let spec = cfg.resolve(policy)?;
    let setup = RunSetup {
        dir: out_dir,
        identity: identity_of(cfg, &spec, seed)?,
        config_toml: cfg.to_toml_string()?,
        schedule: Schedule::of(&cfg.train),
    };
    let mut alg = build_algorithm(cfg, &spec, seed, opts.threads)?;
    let env = DroneEnv::new(cfg.env.clone(), seed).map_err(env_error)?;
    trainer::train(setup, env, eval_envs(cfg)?, alg.as_mut(), opts, recorders)
}

/// The evaluation environments of `cfg`: the training layout's, and one per held-out layout
/// (`users.layout = "fixed"` with `users.seed = eval.held_out_seed + k`); none held out when
/// the users' positions are explicit.
pub fn eval_envs(cfg: &RunConfig) -> Result<EvalEnvs<DroneEnv>, TrainError> {
    let main = DroneEnv::new(cfg.env.clone(), cfg.train.eval_seed).map_err(env_error)?;
    if cfg.env.users.layout == UserLayout::Explicit {
        return Ok(EvalEnvs {
            main,
            held_out: Vec::new(),
            note: Some("explicit user positions: no held-out layouts".into()),
        });
    }
    let mut held_out = Vec::new();
    for users_seed in cfg.eval.held_out_seeds() {
        let mut sc = cfg.env.clone();
        sc.users.layout = UserLayout::Fixed;
        sc.users.seed = users_seed;
        let env = DroneEnv::new(sc, cfg.train.eval_seed).map_err(env_error)?;
        held_out.push((format!("users.seed={users_seed}"), env));
    }
    let note = held_out
        .is_empty()
        .then(|| "eval.held_out_layouts = 0".to_string());
    Ok(EvalEnvs {
        main,
        held_out,
        note,
    })
}

/// The summary of the finished run of `policy` on `cfg` with `seed` in `run_dir`
/// ([`trainer::finished_summary`] with this run's identity); `Ok(None)` for anything
/// unfinished or foreign.
pub fn finished_summary(
    run_dir: &Path,
    cfg: &RunConfig,
    policy: PolicyKind,
    seed: u64,
) -> Result<Option<RunSummary>, TrainError> {
    let spec = cfg.spec(policy);
    trainer::finished_summary(run_dir, &identity_of(cfg, &spec, seed)?, spec.learns())
}

/// Greedy evaluation of a finished or checkpointed run: `episodes` episodes with the run's
/// evaluation seeds, using the run folder's `config.toml` and `checkpoint/state.bin`. The
/// row's epoch is the index of the last epoch trained, as in `eval.csv`.
pub fn evaluate_run(run_dir: &Path, episodes: usize) -> Result<EvalReport, TrainError> {
    evaluate_run_with(run_dir, episodes, &[])
}

/// [`evaluate_run`] deployed under a changed configuration: `overrides` (e.g.
/// `policy.quantum.noise.depolarizing=0.01`, `env.malfunction.prob=1`) are applied to the
/// run's `config.toml` for the evaluation only — the trained parameters are loaded unchanged
/// (their order does not depend on noise, shots or the environment's dynamics), so a policy
/// trained noiselessly can be evaluated on a noisy device. The run's identity is checked on
/// the unmodified configuration; a change of shape (another drone count, qubit count or
/// network) is refused when the parameters are loaded.
pub fn evaluate_run_with(
    run_dir: &Path,
    episodes: usize,
    overrides: &[Override],
) -> Result<EvalReport, TrainError> {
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
    let policy: PolicyKind = id.policy.parse()?;
    let spec = cfg.resolve(policy)?;
    let expected = identity_of(&cfg, &spec, id.seed)?;
    if expected.config_hash != id.config_hash {
        return Err(TrainError::OtherRun {
            dir: run_dir.to_path_buf(),
            field: "config hash",
            found: id.config_hash,
            expected: expected.config_hash,
        });
    }
    let cfg = if overrides.is_empty() {
        cfg
    } else {
        let deployed = RunConfig::load(&dir.config_path(), overrides)?;
        deployed.resolve(policy)?;
        deployed
    };
    let mut alg = build_algorithm(&cfg, &spec, id.seed, Some(1))?;
    let mut envs = eval_envs(&cfg)?;
    let schedule = Schedule {
        eval_episodes: episodes,
        ..Schedule::of(&cfg.train)
    };
    let make_env = || DroneEnv::new(cfg.env.clone(), id.seed).map_err(env_error);
    trainer::evaluate_saved(&dir, &id, alg.as_mut(), &mut envs, &schedule, make_env)
}
