//! A run's final figures: `summary.json` ([`RunSummary`]), written when a run finishes, rebuilt
//! from the logs when it was lost, and recognised by [`finished_summary`].

use std::collections::BTreeMap;
use std::path::Path;

use marl_env::TrainEnv;
use qpolicy::ParamCount;
use serde::{Deserialize, Serialize};

use super::{Columns, EvalEnvs};
use crate::TrainError;
use crate::algorithm::Algorithm;
use crate::checkpoint::{self, Body};
use crate::output::{Row, RunDir, RunIdentity};

/// Final figures of a run, written as `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Scenario name.
    pub scenario: String,
    /// Policy name.
    pub policy: String,
    /// Algorithm name (`qmdrl`, or the scripted controller's name).
    pub algorithm: String,
    /// Run seed.
    pub seed: u64,
    /// Epochs run.
    pub epochs: usize,
    /// Final evaluation: the mean of every evaluation metric the environment declares
    /// (absent ones omitted, e.g. post-failure support when no agent failed).
    pub final_metrics: BTreeMap<String, f64>,
    /// Final evaluation on the held-out layouts (`None`: the environment has none; see
    /// `held_out_note`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_out: Option<HeldOutSummary>,
    /// Why there is no held-out evaluation, when there is none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_out_note: Option<String>,
    /// Parameters of one agent's networks by role (`actor`, …); empty for scripted
    /// controllers.
    pub param_counts: BTreeMap<String, ParamCount>,
    /// Number of agents (networks per role).
    pub networks: usize,
    /// Wall-clock seconds of this process's share of the run (not deterministic).
    pub wall_seconds: f64,
    /// Training environment steps per second over this process's share of the run,
    /// evaluation time excluded (not deterministic).
    pub env_steps_per_s: f64,
    /// The git commit the binary was built from ([`crate::provenance::build_commit`]), when
    /// it was built in a repository.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub git_commit: Option<String>,
    /// Whether that build had uncommitted changes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub git_dirty: Option<bool>,
    /// The run identity's configuration hash.
    pub config_hash: String,
    /// The sweep-grid cell of the run ([`RunOptions::cell`]; empty outside a grid). `None`
    /// only in a `summary.json` written before the field existed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cell: Option<String>,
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

    /// A final evaluation metric by name.
    pub fn metric(&self, name: &str) -> Option<f64> {
        self.final_metrics.get(name).copied()
    }

    /// The parameter count of the network an agent acts with, whether one per agent
    /// (`actor`) or shared by all (`actor (shared)`); `None` for scripted controllers.
    pub fn actor_params(&self) -> Option<ParamCount> {
        ["actor", "actor (shared)"]
            .iter()
            .find_map(|role| self.param_counts.get(*role).copied())
    }
}

/// The final evaluation on held-out layouts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HeldOutSummary {
    /// Mean over the layouts of each evaluation metric.
    pub mean: BTreeMap<String, f64>,
    /// Per layout (by name, e.g. `users.seed=1000`): each evaluation metric.
    pub layouts: BTreeMap<String, BTreeMap<String, f64>>,
}

/// The summary of `run_dir` if it holds the *finished* run `id`: `summary.json` exists, its
/// policy, seed and `config_hash` match `id`'s, and for learning algorithms (`learns`) the
/// checkpoint holds the final parameters (a summary
/// beside a full checkpoint is a crash between the two final writes: not finished, resume
/// completes it). `Ok(None)` for anything unfinished or foreign; errors only for unreadable
/// files.
pub fn finished_summary(
    run_dir: &Path,
    id: &RunIdentity,
    learns: bool,
) -> Result<Option<RunSummary>, TrainError> {
    let dir = RunDir::new(run_dir);
    if !dir.summary_path().exists() {
        return Ok(None);
    }
    let Ok(s) = RunSummary::load(run_dir) else {
        return Ok(None);
    };
    if s.policy != id.policy || s.seed != id.seed || s.config_hash != id.config_hash {
        return Ok(None);
    }
    if learns {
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

pub(super) fn make_summary<E: TrainEnv>(
    id: &RunIdentity,
    epochs: usize,
    final_eval: &Row,
    alg: &dyn Algorithm<E>,
    wall_seconds: f64,
    env_steps_per_s: f64,
) -> RunSummary {
    RunSummary {
        scenario: id.scenario.clone(),
        policy: id.policy.clone(),
        algorithm: alg.name().to_string(),
        seed: id.seed,
        epochs,
        final_metrics: final_eval
            .columns
            .iter()
            .zip(&final_eval.values)
            .filter(|(n, _)| !n.starts_with("held_out_"))
            .filter_map(|(n, v)| v.map(|v| (n.clone(), v)))
            .collect(),
        held_out: None,
        held_out_note: None,
        param_counts: alg.param_counts().into_iter().collect(),
        networks: alg.networks(),
        wall_seconds,
        env_steps_per_s,
        git_commit: crate::provenance::build_commit().map(|c| c.0),
        git_dirty: crate::provenance::build_commit().map(|c| c.1),
        config_hash: id.config_hash.clone(),
        cell: None,
    }
}

pub(super) fn summary_json(dir: &RunDir, summary: &RunSummary) -> Result<String, TrainError> {
    serde_json::to_string_pretty(summary).map_err(|e| TrainError::Io {
        path: dir.summary_path(),
        message: e.to_string(),
    })
}

/// The summary of a finished run whose `summary.json` is missing, rebuilt from `eval.csv`
/// (the final evaluation), `timing.csv` (wall time, steps per second) and the algorithm
/// (parameter counts). Refused, with how to recover, when `eval.csv` does not end with the
/// final evaluation.
pub(super) fn rebuild_summary<E: TrainEnv>(
    id: &RunIdentity,
    dir: &RunDir,
    epochs: usize,
    alg: &dyn Algorithm<E>,
    columns: &Columns,
) -> Result<RunSummary, TrainError> {
    let unrecoverable = |why: String| TrainError::NotARun {
        dir: dir.root().to_path_buf(),
        reason: format!(
            "the run finished (final checkpoint) but summary.json is missing and cannot be \
             rebuilt: {why}; delete {} to train again from epoch 0",
            dir.checkpoint_path().display()
        ),
    };
    let evals = crate::output::read_eval(dir.root()).map_err(|e| unrecoverable(e.to_string()))?;
    let last = evals
        .last()
        .filter(|r| r.epoch + 1 == epochs && r.columns == columns.eval_csv)
        .ok_or_else(|| unrecoverable("eval.csv does not end with the final evaluation".into()))?;
    // wall-clock figures are informative only: a missing or odd timing.csv gives zeros
    let (wall, train_s, steps) =
        crate::output::read_timing_totals(dir.root()).unwrap_or((0.0, 0.0, 0.0));
    let sps = if train_s > 0.0 { steps / train_s } else { 0.0 };
    let mut summary = make_summary(id, epochs, last, alg, wall, sps);
    let mean: BTreeMap<String, f64> = last
        .columns
        .iter()
        .zip(&last.values)
        .filter_map(|(n, v)| Some((n.strip_prefix("held_out_")?.to_string(), (*v)?)))
        .collect();
    if !mean.is_empty() {
        summary.held_out = Some(HeldOutSummary {
            mean,
            layouts: BTreeMap::new(),
        });
    }
    Ok(summary)
}

/// The held-out part of a rebuilt summary: the means from `eval.csv`'s `held_out_` columns
/// (per-layout values are not in `eval.csv` and stay empty), or the note.
pub(super) fn rebuild_held_out<E>(summary: &mut RunSummary, eval: &EvalEnvs<E>) {
    if eval.held_out.is_empty() {
        summary.held_out_note = eval.note.clone();
    }
}
