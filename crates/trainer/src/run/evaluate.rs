//! Greedy evaluation: the evaluation environments (training layout and held-out layouts), the
//! episodes of one evaluation and their report, and a saved run evaluated again.

use marl_env::{EpisodeMetrics, Step, TrainEnv, mean_over_episodes};
use mdrl::{stream_rng, streams};
use rand::RngCore;

use super::{Columns, Schedule};
use crate::TrainError;
use crate::algorithm::{Algorithm, DecisionRecord, EpisodeStart, Mode};
use crate::checkpoint::{self, Body};
use crate::output::{Row, RunDir, RunIdentity};

/// A greedy evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalReport {
    /// Means over the episodes (`epoch` = the index of the last epoch trained, as in
    /// `eval.csv`).
    pub row: Row,
    /// Per-episode values of the evaluation metrics on the training layout (the environment's
    /// evaluation metrics, in order).
    pub episodes: Vec<Vec<Option<f64>>>,
    /// Per held-out layout: its name and the mean over its episodes of each metric.
    pub held_out: Vec<(String, Vec<Option<f64>>)>,
}

/// The environments a run evaluates on: the training layout's and the held-out ones.
pub struct EvalEnvs<E> {
    /// The evaluation environment of the training configuration.
    pub main: E,
    /// Named held-out environments (e.g. other user layouts), evaluated at every evaluation.
    pub held_out: Vec<(String, E)>,
    /// Why `held_out` is empty, when it is (written to the summary).
    pub note: Option<String>,
}

impl<E> From<E> for EvalEnvs<E> {
    fn from(main: E) -> Self {
        Self {
            main,
            held_out: Vec::new(),
            note: Some("no held-out environments were given".into()),
        }
    }
}

/// The reset seeds of evaluation episodes `0..n`: the draws of stream 1
/// ([`streams::EVAL`]) of `eval_seed`, the same for every policy and run.
pub fn evaluation_seeds(eval_seed: u64, n: usize) -> Vec<u64> {
    let mut rng = stream_rng(eval_seed, streams::EVAL);
    (0..n).map(|_| rng.next_u64()).collect()
}

/// One recorded evaluation episode.
pub(super) struct Recorded<R> {
    pub(super) index: usize,
    pub(super) terminated: bool,
    pub(super) record: R,
    /// The algorithm's decisions in the episode (`None` for an algorithm that describes none).
    pub(super) decisions: Option<DecisionRecord>,
}

/// One environment's evaluation episodes: per episode the metric values, and the records kept.
type Played<R> = (Vec<Vec<Option<f64>>>, Vec<Recorded<R>>);

/// An evaluation's report and the episode records kept.
type Evaluation<R> = (EvalReport, Vec<Recorded<R>>);

/// Greedy evaluation after epoch `epoch`: on the training layout's environment, then on every
/// held-out one, each with [`evaluation_seeds`] — one episode when the environment's resets
/// and the algorithm's evaluation are both deterministic (every episode would be the same),
/// otherwise `schedule.eval_episodes`. Episode records (training layout only) are kept for
/// the indices `keep(k)` accepts.
pub(super) fn evaluate<E>(
    alg: &mut dyn Algorithm<E>,
    envs: &mut EvalEnvs<E>,
    columns: &Columns,
    schedule: &Schedule,
    epoch: usize,
    keep: impl Fn(usize) -> bool,
) -> Result<Evaluation<E::Record>, TrainError>
where
    E: TrainEnv,
{
    let (episodes, records) = play_evaluation(alg, &mut envs.main, columns, schedule, &keep)?;
    let mut values = mean_over_episodes(&episodes);
    let mut held_out = Vec::with_capacity(envs.held_out.len());
    for (name, env) in &mut envs.held_out {
        let (eps, _) = play_evaluation(alg, env, columns, schedule, &|_| false)?;
        held_out.push((name.clone(), mean_over_episodes(&eps)));
    }
    if !held_out.is_empty() {
        let layouts: Vec<Vec<Option<f64>>> = held_out.iter().map(|(_, v)| v.clone()).collect();
        values.extend(mean_over_episodes(&layouts));
    }
    let row = Row {
        epoch,
        columns: columns.eval_csv.clone(),
        values,
    };
    Ok((
        EvalReport {
            row,
            episodes,
            held_out,
        },
        records,
    ))
}

/// The evaluation episodes of one environment: per episode the values of the evaluation
/// metrics, and the records `keep` asks for.
pub(super) fn play_evaluation<E>(
    alg: &mut dyn Algorithm<E>,
    env: &mut E,
    columns: &Columns,
    schedule: &Schedule,
    keep: &dyn Fn(usize) -> bool,
) -> Result<Played<E::Record>, TrainError>
where
    E: TrainEnv,
{
    let n = if env.deterministic_reset() && alg.deterministic_evaluation() {
        schedule.eval_episodes.min(1)
    } else {
        schedule.eval_episodes
    };
    let mut episodes = Vec::with_capacity(n);
    let mut records = Vec::new();
    let mut acc = EpisodeMetrics::new(env.metric_specs());
    let mut values = vec![0.0; env.metric_specs().len()];
    let (mut actions, mut step) = (Vec::new(), Step::default());
    for (k, seed) in evaluation_seeds(schedule.eval_seed, n)
        .into_iter()
        .enumerate()
    {
        let (mut obs, _) = env.reset(Some(seed));
        alg.begin_episode(env, EpisodeStart::Evaluation { seed });
        let mut rec = keep(k).then(|| env.start_record(Some(seed)));
        let mut decided = rec
            .as_ref()
            .and_then(|_| alg.decision_values())
            .map(DecisionRecord::new);
        acc.clear();
        loop {
            match decided.as_mut() {
                Some(d) => {
                    let mut step_decisions = Vec::new();
                    alg.act(
                        env,
                        &obs,
                        Mode::Evaluate,
                        &mut actions,
                        Some(&mut step_decisions),
                    )?;
                    d.steps.push(step_decisions);
                }
                None => alg.act(env, &obs, Mode::Evaluate, &mut actions, None)?,
            }
            env.step_into(&actions, &mut step)
                .map_err(TrainError::environment)?;
            env.metric_values(&step, &mut values);
            acc.push_values(&step.terminated, &values);
            if let Some(r) = rec.as_mut() {
                env.push_frame(r);
            }
            obs.clone_from(&step.observations);
            if step.ends_episode() {
                break;
            }
        }
        if let Some(record) = rec {
            records.push(Recorded {
                index: k,
                terminated: acc.any_terminated(),
                record,
                decisions: decided,
            });
        }
        let all = acc.values();
        episodes.push(columns.eval.iter().map(|&i| all[i]).collect());
    }
    Ok((episodes, records))
}

/// Greedy evaluation of a saved run: the policy of `dir`'s checkpoint (for a learning
/// algorithm; its identity must be `id`) loaded into `alg`, then `schedule.eval_episodes`
/// episodes on `envs` with the run's evaluation seeds. `make_env` builds an environment to
/// restore a full (mid-run) checkpoint against. The row's epoch is the index of the last
/// epoch trained, as in `eval.csv`.
pub fn evaluate_saved<E: TrainEnv>(
    dir: &RunDir,
    id: &RunIdentity,
    alg: &mut dyn Algorithm<E>,
    envs: &mut EvalEnvs<E>,
    schedule: &Schedule,
    make_env: impl FnOnce() -> Result<E, TrainError>,
) -> Result<EvalReport, TrainError> {
    let trained = if alg.learns() {
        load_trained(dir, id, alg, make_env)?
    } else {
        schedule.epochs
    };
    let columns = Columns::of(&envs.main, alg, envs);
    let (report, _) = evaluate(
        alg,
        envs,
        &columns,
        schedule,
        trained.saturating_sub(1),
        |_| false,
    )?;
    Ok(report)
}

/// Load the policy of `dir`'s checkpoint into `alg`; returns the epochs it was trained for.
pub(super) fn load_trained<E: TrainEnv>(
    dir: &RunDir,
    id: &RunIdentity,
    alg: &mut dyn Algorithm<E>,
    make_env: impl FnOnce() -> Result<E, TrainError>,
) -> Result<usize, TrainError> {
    let bytes = dir
        .read_optional(&dir.checkpoint_path())?
        .ok_or_else(|| TrainError::NotARun {
            dir: dir.root().to_path_buf(),
            reason: "no checkpoint yet".into(),
        })?;
    match checkpoint::decode(&bytes, Some(id))?.1 {
        Body::Final { epochs, policy } => {
            alg.load_policy(&policy)?;
            Ok(epochs)
        }
        Body::Full(s) => {
            alg.load(&s.algorithm, &make_env()?)?;
            Ok(s.epoch)
        }
    }
}
