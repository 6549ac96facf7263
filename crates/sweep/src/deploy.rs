//! `[deploy]`: after training, evaluate each run's trained policy with one configuration key
//! set to other values — "does a policy trained noiselessly survive a noisy device?"
//!
//! ```toml
//! [deploy]
//! "policy.quantum.noise.depolarizing" = { label = "noise", values = [0.0, 0.003, 0.01] }
//! ```
//!
//! Each key is deployed on its own, the others at the run's trained values. Every run whose
//! policy's resolved configuration a key changes (the quantum policy for a
//! noise key; not the MLP or a scripted controller) is evaluated once per value, with the
//! run's evaluation seeds and episode count, and the results go to its
//! `deployed-{label}.csv` (one per key) ([`trainer::Deployed`]), never into `eval.csv`. The evaluation runs
//! in the shard that owns the run, right after it finishes (or is found finished), so shards
//! and merges carry it like any other file of the run.

use crate::Job;
use crate::SweepError;
use crate::grid::{Axis, Grid, value_text};
use drone_run::Override;
use std::path::Path;

/// The `[deploy]` table: keys in file order, each deployed on its own (not combined).
pub(crate) fn parse(
    path: &Path,
    text: &str,
    entries: &std::collections::BTreeMap<String, toml::Spanned<toml::Value>>,
) -> Result<Vec<Axis>, SweepError> {
    Ok(Grid::parse_table(path, text, entries, "deploy")?.axes)
}

/// The override that deploys `axis`'s value `v`.
pub(crate) fn overrides(path: &Path, axis: &Axis, v: usize) -> Override {
    Override {
        key: axis.key.clone(),
        value: axis.values[v].clone(),
        origin: format!("sweep file {}, [deploy] line {}", path.display(), axis.line),
    }
}

/// Evaluate `job`'s finished run (in `dir`) under every value of `axis`, unless its
/// `deployed-{label}.csv` already holds exactly these values. Returns whether it evaluated.
pub(crate) fn deploy_run(job: &Job, dir: &Path, axis: &Axis) -> Result<bool, SweepError> {
    let read_err = |source| SweepError::ReadRun {
        dir: dir.to_path_buf(),
        cause: Box::new(source),
    };
    let values: Vec<String> = axis.values.iter().map(value_text).collect();
    let existing = trainer::read_deployed(dir).map_err(read_err)?;
    let done = existing.iter().any(|d| {
        d.label == axis.label
            && d.key == axis.key
            && d.rows.iter().map(|(v, _)| v).eq(values.iter())
    });
    if done {
        return Ok(false);
    }
    let mut rows = Vec::with_capacity(values.len());
    for (v, shown) in values.iter().enumerate() {
        let o = Override {
            key: axis.key.clone(),
            value: axis.values[v].clone(),
            origin: format!("[deploy] `{}` = {shown}", axis.key),
        };
        let report = drone_run::evaluate_run_with(dir, job.config.train.eval_episodes, &[o])
            .map_err(|source| SweepError::Run {
                dir: dir.to_path_buf(),
                cause: Box::new(source),
            })?;
        rows.push((shown.clone(), report.row));
    }
    let deployed = trainer::Deployed {
        label: axis.label.clone(),
        key: axis.key.clone(),
        rows,
    };
    trainer::write_deployed(dir, &deployed).map_err(read_err)?;
    Ok(true)
}

// ---------------------------------------------------------------------------------------------
// Summaries: `deployed.csv`, the section of `summary.md`, and the figure's data

use crate::summary::{EvalPoint, Group, stats};
use std::fmt::Write as _;

/// One (group, label, value): the final evaluations of the group's runs deployed there.
struct DeployedValue<'a> {
    key: &'a str,
    value: &'a str,
    points: Vec<&'a EvalPoint>,
}

/// The labels deployed in any of `groups`, sorted.
fn labels<'a>(groups: &[Group<'a>]) -> Vec<&'a str> {
    let mut l: Vec<&str> = groups
        .iter()
        .flat_map(|g| g.runs.iter())
        .flat_map(|r| r.deployed.iter().map(|d| d.label.as_str()))
        .collect();
    l.sort_unstable();
    l.dedup();
    l
}

/// The group's deployments under `label`, values in the order of its first run that has them.
fn deployed_values<'a>(g: &Group<'a>, label: &str) -> Vec<DeployedValue<'a>> {
    let mut out: Vec<DeployedValue<'a>> = Vec::new();
    for r in &g.runs {
        for d in r.deployed.iter().filter(|d| d.label == label) {
            for (value, point) in &d.points {
                match out.iter_mut().find(|v| v.value == value && v.key == d.key) {
                    Some(v) => v.points.push(point),
                    None => out.push(DeployedValue {
                        key: &d.key,
                        value,
                        points: vec![point],
                    }),
                }
            }
        }
    }
    out
}

fn mean_std_fields(xs: &[f64]) -> String {
    if xs.is_empty() {
        ",".into()
    } else {
        let s = stats(xs);
        format!("{:.6},{:.6}", s.mean, s.std)
    }
}

fn column(points: &[&EvalPoint], f: impl Fn(&EvalPoint) -> Option<f64>) -> Vec<f64> {
    points.iter().filter_map(|p| f(p)).collect()
}

/// `deployed.csv` (deterministic, like `summary.csv`), or `None` when no run was deployed.
pub(crate) fn deployed_csv(groups: &[Group<'_>]) -> Option<String> {
    let labels = labels(groups);
    if labels.is_empty() {
        return None;
    }
    let mut out = String::from(
        "scenario,policy,cell,label,key,value,seeds,support_mean,support_std,qos_mean,qos_std,\
         held_out_support_mean,held_out_support_std,held_out_qos_mean,held_out_qos_std\n",
    );
    for label in labels {
        for g in groups {
            for v in deployed_values(g, label) {
                let _ = writeln!(
                    out,
                    "{},{},{},{label},{},{},{},{},{},{},{}",
                    g.scenario,
                    g.policy,
                    g.cell,
                    v.key,
                    v.value,
                    v.points.len(),
                    mean_std_fields(&column(&v.points, |p| Some(p.support_rate))),
                    mean_std_fields(&column(&v.points, |p| Some(p.qos))),
                    mean_std_fields(&column(&v.points, |p| p.held_out_support_rate)),
                    mean_std_fields(&column(&v.points, |p| p.held_out_qos)),
                );
            }
        }
    }
    Some(out)
}

/// Per scenario (in the groups' order), the groups deployed under `label` with their values;
/// a scenario where none was is left out, so every row list is non-empty.
#[allow(clippy::type_complexity)]
fn deployed_rows<'g, 'a>(
    groups: &'g [Group<'a>],
    label: &str,
) -> Vec<(&'a str, Vec<(&'g Group<'a>, Vec<DeployedValue<'a>>)>)> {
    let mut scenarios: Vec<&str> = groups.iter().map(|g| g.scenario).collect();
    scenarios.dedup();
    scenarios
        .into_iter()
        .map(|scenario| {
            let rows: Vec<_> = groups
                .iter()
                .filter(|g| g.scenario == scenario)
                .map(|g| (g, deployed_values(g, label)))
                .filter(|(_, v)| !v.is_empty())
                .collect();
            (scenario, rows)
        })
        .filter(|(_, rows)| !rows.is_empty())
        .collect()
}

/// The rest of a table's header after its first column: one column per deployed value, then
/// the separator line.
fn value_columns(out: &mut String, label: &str, values: &[DeployedValue<'_>]) {
    for v in values {
        let _ = write!(out, " {label}={} |", v.value);
    }
    out.push_str("\n|---|");
    for _ in values {
        out.push_str("---|");
    }
    out.push('\n');
}

/// The `summary.md` section: per scenario and label, the final support rate and QoS of each
/// deployed group at each value (mean ± std over seeds).
pub(crate) fn deployed_md(out: &mut String, groups: &[Group<'_>]) {
    for label in labels(groups) {
        for (scenario, rows) in deployed_rows(groups, label) {
            let first = &rows[0].1;
            let _ = write!(
                out,
                "\n## {scenario}: deployed under `{}`\n\nThe trained policies evaluated with \
                 `{}` set to each value (the trained parameters unchanged); final support rate \
                 / QoS, mean ± std over seeds.\n\n| policy (trained) |",
                first[0].key, first[0].key
            );
            value_columns(out, label, first);
            for (g, values) in &rows {
                let _ = write!(out, "| {} |", g.name());
                for v in first {
                    let cell = values.iter().find(|x| x.value == v.value && x.key == v.key);
                    let text = cell.map_or("—".to_string(), |x| {
                        let s = stats(&column(&x.points, |p| Some(p.support_rate)));
                        let q = stats(&column(&x.points, |p| Some(p.qos)));
                        format!(
                            "{:.3} ± {:.3} / {:.3} ± {:.3}",
                            s.mean, s.std, q.mean, q.std
                        )
                    });
                    let _ = write!(out, " {text} |");
                }
                out.push('\n');
            }
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Named values (devices): interval estimates per value instead of a line against the value

/// Whether some value deployed under `label` is not a number (a device name): such a label is
/// summarised per value with interval estimates, not drawn against the value.
pub(crate) fn is_named(groups: &[Group<'_>], label: &str) -> bool {
    groups.iter().any(|g| {
        deployed_values(g, label)
            .iter()
            .any(|v| v.value.parse::<f64>().is_err())
    })
}

/// IQM of `metric` over the group's runs deployed at `value` under `label`, with its 95 %
/// percentile-bootstrap interval (seeded from the cell, the label, the value and the metric).
fn deployed_iqm(
    g: &Group<'_>,
    label: &str,
    value: &str,
    (name, _, metric): crate::summary::Judged,
) -> Option<stats::Interval> {
    let pairs: Option<Vec<(u64, f64)>> = g
        .runs
        .iter()
        .filter_map(|r| {
            let d = r.deployed.iter().find(|d| d.label == label)?;
            let (_, p) = d.points.iter().find(|(v, _)| v == value)?;
            Some(metric(p).map(|x| (r.seed, x)))
        })
        .collect();
    let sample = stats::Sample::from_seeded(pairs?).ok()?;
    let x = stats::Strata::new([(g.scenario, sample)]).ok()?;
    let key = stats::Key::new([g.scenario, g.policy, g.cell, label, value, name, "iqm"]);
    Some(stats::Bootstrap::default().aggregate(&x, stats::Aggregate::Iqm, &key))
}

/// The `summary.md` tables of a named label: per scenario and judged metric, the IQM over
/// seeds with its 95 % interval of each deployed group at each value.
pub(crate) fn named_md(out: &mut String, groups: &[Group<'_>]) {
    for label in labels(groups).into_iter().filter(|l| is_named(groups, l)) {
        for (scenario, rows) in deployed_rows(groups, label) {
            let first = &rows[0].1;
            for judged in crate::summary::JUDGED {
                let _ = write!(
                    out,
                    "\n## {scenario}: deployed under `{}`, IQM of the final {} [95 % CI]\n\n\
                     | policy (trained) |",
                    first[0].key, judged.1
                );
                value_columns(out, label, first);
                for (g, _) in &rows {
                    let _ = write!(out, "| {} |", g.name());
                    for v in first {
                        let i = deployed_iqm(g, label, v.value, judged);
                        let _ = write!(out, " {} |", crate::summary::md_interval(i));
                    }
                    out.push('\n');
                }
            }
        }
    }
}

/// `{label}-{scenario}.png`'s data for a named label: per judged metric, one row per
/// (deployed group, value) — the IQM of `named_md` with its interval.
pub(crate) fn named_panels(
    groups: &[Group<'_>],
    scenario: &str,
    label: &str,
) -> Vec<viz::IntervalPanel> {
    let mine: Vec<&Group<'_>> = groups.iter().filter(|g| g.scenario == scenario).collect();
    crate::summary::JUDGED
        .iter()
        .filter_map(|&judged| {
            let rows: Vec<viz::IntervalRow> = mine
                .iter()
                .flat_map(|g| {
                    deployed_values(g, label).into_iter().map(move |v| {
                        let i = deployed_iqm(g, label, v.value, judged);
                        viz::IntervalRow {
                            label: format!("{} on {label}={}", g.name(), v.value),
                            estimate: i.map_or(f64::NAN, |i| i.estimate),
                            lower: i.map_or(f64::NAN, |i| i.lower),
                            upper: i.map_or(f64::NAN, |i| i.upper),
                        }
                    })
                })
                .collect();
            rows.iter()
                .any(|r| r.estimate.is_finite())
                .then(|| viz::IntervalPanel {
                    title: format!("IQM of the final {} (95 % CI)", judged.1),
                    rows,
                })
        })
        .collect()
}

/// `cell` without its `label=…` segment, and that segment's value.
fn split_cell(cell: &str, label: &str) -> Option<(f64, String)> {
    let mut value = None;
    let mut rest = Vec::new();
    for part in cell.split(',').filter(|p| !p.is_empty()) {
        match part.split_once('=') {
            Some((l, v)) if l == label => value = v.parse::<f64>().ok(),
            _ => rest.push(part),
        }
    }
    Some((value?, rest.join(",")))
}

fn level_point(level: f64, xs: &[f64]) -> viz::LevelPoint {
    let s = stats(xs);
    viz::LevelPoint {
        level,
        mean: if xs.is_empty() { f64::NAN } else { s.mean },
        std: s.std,
    }
}

/// The labels deployed in any group of `scenario`.
pub(crate) fn scenario_labels<'a>(groups: &[Group<'a>], scenario: &str) -> Vec<&'a str> {
    let mine: Vec<Group<'a>> = groups
        .iter()
        .filter(|g| g.scenario == scenario)
        .cloned()
        .collect();
    labels(&mine)
}

/// `{label}-{scenario}.png`'s data: final support rate and QoS against the key's value, one
/// line per policy trained at each value of a `[grid]` axis with the same label ("trained
/// under"), and one per deployed group ("deployed") — for a policy on the grid axis only its
/// run trained at the lowest value (e.g. noiselessly), so the two lines share that point.
pub(crate) fn level_panels(
    groups: &[Group<'_>],
    scenario: &str,
    label: &str,
) -> Vec<viz::LevelPanel> {
    type Metric = fn(&EvalPoint) -> f64;
    let metrics: [(&str, Metric); 2] = [
        ("final support rate", |e| e.support_rate),
        ("final QoS", |e| e.qos),
    ];
    let mine: Vec<&Group<'_>> = groups.iter().filter(|g| g.scenario == scenario).collect();
    let key = mine
        .iter()
        .find_map(|g| deployed_values(g, label).first().map(|v| v.key.to_string()))
        .unwrap_or_default();
    let x_title = format!("{label}: {key}");
    // trained-under lines: (policy, rest of cell) → groups by value
    type Line<'g, 'a> = ((&'a str, String), Vec<(f64, &'g Group<'a>)>);
    let mut trained: Vec<Line<'_, '_>> = Vec::new();
    for g in &mine {
        if let Some((v, rest)) = split_cell(g.cell, label) {
            let key = (g.policy, rest);
            match trained.iter_mut().find(|(k, _)| *k == key) {
                Some((_, list)) => list.push((v, g)),
                None => trained.push((key, vec![(v, g)])),
            }
        }
    }
    let lowest_trained = |g: &Group<'_>| match split_cell(g.cell, label) {
        None => true,
        Some((v, rest)) => trained
            .iter()
            .find(|(k, _)| k.0 == g.policy && k.1 == rest)
            .is_some_and(|(_, list)| list.iter().all(|(w, _)| v <= *w)),
    };
    metrics
        .iter()
        .map(|&(y_title, metric)| {
            let mut series = Vec::new();
            for ((policy, rest), list) in &trained {
                let name = if rest.is_empty() {
                    format!("{policy} trained under {label}")
                } else {
                    format!("{policy} {rest} trained under {label}")
                };
                let points = list
                    .iter()
                    .map(|(v, g)| {
                        let xs: Vec<f64> = g
                            .runs
                            .iter()
                            .filter_map(|r| r.eval.last().map(metric))
                            .collect();
                        level_point(*v, &xs)
                    })
                    .collect();
                series.push(viz::LevelSeries {
                    label: name,
                    points,
                });
            }
            for g in mine.iter().filter(|g| lowest_trained(g)) {
                let values = deployed_values(g, label);
                let points: Vec<viz::LevelPoint> = values
                    .iter()
                    .filter_map(|v| {
                        let level = v.value.parse::<f64>().ok()?;
                        let xs: Vec<f64> = v.points.iter().map(|p| metric(p)).collect();
                        Some(level_point(level, &xs))
                    })
                    .collect();
                if !points.is_empty() {
                    series.push(viz::LevelSeries {
                        label: format!("{} deployed under {label}", g.name()),
                        points,
                    });
                }
            }
            viz::LevelPanel {
                y_title: y_title.to_string(),
                x_title: x_title.clone(),
                series,
                y_scale: viz::YScale::Linear,
            }
        })
        .filter(|p| !p.series.is_empty())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cell_splits_into_the_labels_value_and_the_rest() {
        assert_eq!(
            split_cell("noise=0.01", "noise"),
            Some((0.01, String::new()))
        );
        assert_eq!(
            split_cell("lr=0.1,noise=0.03,n=2", "noise"),
            Some((0.03, "lr=0.1,n=2".to_string()))
        );
        assert_eq!(split_cell("lr=0.1", "noise"), None);
        assert_eq!(split_cell("", "noise"), None);
        assert_eq!(split_cell("noise=high", "noise"), None);
    }
}
