//! Summaries of run folders: [`merge`] (any folders, `cargo xtask merge`) and the summary
//! half of a sweep — `summary.csv`, `summary.md`, `deployed.csv` and the figures.

use crate::summary::{EvalPoint, RunData, check_groups, group, mean, summary_csv, summary_md};
use crate::{SweepError, io};
use drone_run::PolicyKind;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

type Result<T, E = SweepError> = std::result::Result<T, E>;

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
    /// Whether its policy learns (curves) or is a scripted controller (a reference level).
    learns: bool,
    train: Vec<trainer::Row>,
    dir: PathBuf,
}

/// Read one run folder for the summary: `summary.json` (its policy must parse: a name that is
/// not a policy is [`SweepError::UnknownPolicy`], never a reference level), `eval.csv`,
/// `metrics.csv` and the `deployed-*.csv` files.
fn load_run(dir: &Path) -> Result<LoadedRun> {
    let read = |source| SweepError::ReadRun {
        dir: dir.to_path_buf(),
        cause: Box::new(source),
    };
    let s = trainer::RunSummary::load(dir).map_err(read)?;
    let kind = s
        .policy
        .parse::<PolicyKind>()
        .map_err(|e| SweepError::UnknownPolicy {
            dir: dir.to_path_buf(),
            policy: s.policy.clone(),
            message: e.to_string(),
        })?;
    let eval = trainer::read_eval(dir).map_err(read)?;
    let train = trainer::read_metrics(dir).map_err(read)?;
    let deployed = trainer::read_deployed(dir).map_err(read)?;
    let (pq, pc) = s
        .actor_params()
        .map_or((0, 0), |p| (p.quantum, p.classical));
    Ok(LoadedRun {
        data: RunData {
            cell: cell_of_run(dir, &s),
            scenario: s.scenario,
            policy: s.policy,
            seed: s.seed,
            params_quantum: pq,
            params_classical: pc,
            params_critic: s.param_counts.get("critic").map_or(0, |c| c.total()),
            eval: eval.iter().map(EvalPoint::of_row).collect(),
            wall_seconds: s.wall_seconds,
            config_hash: s.config_hash,
            deployed: deployed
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
        learns: kind.learns(),
        train,
        dir: dir.to_path_buf(),
    })
}

/// The grid cell of a run: `summary.json`'s `cell` (written by every run since it exists). A
/// `summary.json` written before has none; then, and only then, the cell is read from the
/// folder name ([`cell_of_folder`]) with a warning saying so.
fn cell_of_run(dir: &Path, s: &trainer::RunSummary) -> String {
    if let Some(cell) = &s.cell {
        return cell.clone();
    }
    let cell = cell_of_folder(dir, &s.policy, s.seed);
    tracing::warn!(
        "{}: summary.json has no `cell` (written by an older version); grid cell read from the \
         folder name: `{cell}`",
        dir.display()
    );
    cell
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

/// The error of a figure that could not be drawn to `path`.
fn draw_err(path: &Path) -> impl FnOnce(viz::VizError) -> SweepError {
    let path = path.to_path_buf();
    move |source| SweepError::Draw {
        path,
        cause: Box::new(source),
    }
}

/// `intervals-{scenario}.png` (IQM with 95 % CIs per group) and `profiles-{scenario}.png`
/// (performance profiles), training layout and held-out side by side.
fn draw_study_figures(
    out: &Path,
    groups: &[crate::summary::Group<'_>],
    scenario: &str,
) -> Result<Vec<PathBuf>> {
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

/// `{label}-{scenario}.png` for each deployed label: final support and QoS against the value,
/// or, for named values (devices), interval estimates per value.
fn draw_level_figures(
    out: &Path,
    groups: &[crate::summary::Group<'_>],
    scenario: &str,
) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for label in crate::deploy::scenario_labels(groups, scenario) {
        let path = out.join(format!("{label}-{scenario}.png"));
        if crate::deploy::is_named(groups, label) {
            let panels = crate::deploy::named_panels(groups, scenario, label);
            if panels.is_empty() {
                continue;
            }
            viz::intervals_png(
                &path,
                &format!("{scenario}: deployed under {label} (IQM over seeds, 95 % CI)"),
                &panels,
            )
            .map_err(draw_err(&path))?;
            written.push(path);
            continue;
        }
        let panels = crate::deploy::level_panels(groups, scenario, label);
        if panels.is_empty() {
            continue;
        }
        viz::levels_png(
            &path,
            &format!("{scenario}: trained and deployed under {label} (mean ± std over seeds)"),
            &panels,
        )
        .map_err(draw_err(&path))?;
        written.push(path);
    }
    Ok(written)
}

/// Write `summary.csv`, `marl_eval.json` ([`crate::marl_eval`]), `summary.md`, `intervals-`, `profiles-` and `curves-<scenario>.png` and, per (scenario, policy), the
/// trajectories and replay page of the lowest seed's first recorded episode.
pub(crate) fn summarise(run_dirs: &[PathBuf], out: &Path, title: &str) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
    let mut loaded = Vec::new();
    for d in run_dirs {
        loaded.push(load_run(d)?);
    }
    let data: Vec<RunData> = loaded.iter().map(|r| r.data.clone()).collect();
    check_groups(&data).map_err(SweepError::Summary)?;
    let mut written = Vec::new();
    let csv = out.join("summary.csv");
    write_text(&csv, &summary_csv(&data))?;
    written.push(csv);
    let marl_eval = out.join("marl_eval.json");
    write_text(&marl_eval, &crate::marl_eval::marl_eval_json(&data))?;
    written.push(marl_eval);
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
            // every run of a group has the group's policy
            let learns = g.runs.iter().filter_map(|r| find(r)).any(|l| l.learns);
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
            trainer::load_episodes::<drone_env::EpisodeRecord>(&first.dir).map_err(|source| {
                SweepError::ReadRun {
                    dir: first.dir.clone(),
                    cause: Box::new(source),
                }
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
