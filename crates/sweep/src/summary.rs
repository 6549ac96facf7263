//! Aggregation over runs: `summary.csv` (deterministic columns only) and `summary.md` (the same
//! plus wall times). Pure functions of the runs' data, so the merge of shards equals the
//! unsharded sweep byte for byte.

use std::collections::BTreeMap;
use std::fmt::Write as _;

/// One evaluation point of a run (means over its evaluation episodes).
#[derive(Debug, Clone, PartialEq)]
pub struct EvalPoint {
    /// Epoch after which the evaluation ran.
    pub epoch: usize,
    /// Support rate.
    pub support_rate: f64,
    /// QoS.
    pub qos: f64,
    /// Cumulative reward.
    pub reward: f64,
    /// Post-failure support, when a drone failed in the evaluation episodes.
    pub post_failure_support: Option<f64>,
    /// Support rate, mean over the held-out layouts (`None`: the run has none).
    pub held_out_support_rate: Option<f64>,
    /// QoS, mean over the held-out layouts.
    pub held_out_qos: Option<f64>,
}

/// What the summary needs of one run.
#[derive(Debug, Clone)]
pub struct RunData {
    /// Scenario name.
    pub scenario: String,
    /// Policy name (`quantum`, `mlp`, …).
    pub policy: String,
    /// Grid cell label (`lr=0.003`), empty outside a grid or for a policy no axis changes.
    pub cell: String,
    /// Run seed.
    pub seed: u64,
    /// Gate angles.
    pub params_quantum: usize,
    /// Classical weights.
    pub params_classical: usize,
    /// Parameters of the critic, for algorithms with one (QMACN); 0 otherwise.
    pub params_critic: usize,
    /// Evaluation points in epoch order; the last one is the final evaluation.
    pub eval: Vec<EvalPoint>,
    /// Wall time of the run in seconds (summary.md only).
    pub wall_seconds: f64,
    /// Hash of the run's resolved configuration (runs of one group must share it).
    pub config_hash: String,
    /// Evaluations of the trained policy under other values of one key, per
    /// `deployed-{label}.csv` ([`crate::deploy`]).
    pub deployed: Vec<DeployedRun>,
}

/// One `deployed-{label}.csv` of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct DeployedRun {
    /// The key's short name.
    pub label: String,
    /// The dotted key.
    pub key: String,
    /// Each value as written, and the evaluation.
    pub points: Vec<(String, EvalPoint)>,
}

impl EvalPoint {
    /// The summary's view of an `eval.csv` (or deployment) row.
    pub fn of_row(e: &trainer::Row) -> EvalPoint {
        EvalPoint {
            epoch: e.epoch,
            support_rate: e.get("support_rate").unwrap_or(f64::NAN),
            qos: e.get("qos").unwrap_or(f64::NAN),
            reward: e.get("reward").unwrap_or(f64::NAN),
            post_failure_support: e.get("post_failure_support"),
            held_out_support_rate: e.get("held_out_support_rate"),
            held_out_qos: e.get("held_out_qos"),
        }
    }
}

/// Mean of `xs` (0 for none).
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        0.0
    } else {
        xs.iter().sum::<f64>() / xs.len() as f64
    }
}

/// Sample standard deviation (n − 1 in the denominator; 0 for fewer than two values).
pub fn sample_std(xs: &[f64]) -> f64 {
    if xs.len() < 2 {
        return 0.0;
    }
    let m = mean(xs);
    (xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (xs.len() - 1) as f64).sqrt()
}

/// The policy order used in every table and figure.
pub fn policy_rank(policy: &str) -> usize {
    [
        "quantum",
        "mlp",
        "mlp-small",
        "qmacn-quantum",
        "qmacn-mlp",
        "random",
        "greedy",
        "greedy_replan",
    ]
    .iter()
    .position(|p| *p == policy)
    .unwrap_or(usize::MAX)
}

/// One row of the summary: a (scenario, policy, cell) group over seeds.
#[derive(Debug, Clone)]
pub struct Group<'a> {
    /// Scenario name.
    pub scenario: &'a str,
    /// Policy name.
    pub policy: &'a str,
    /// Grid cell label (empty outside a grid).
    pub cell: &'a str,
    /// The group's runs, by seed.
    pub runs: Vec<&'a RunData>,
}

impl Group<'_> {
    /// `quantum` or `quantum lr=0.003`: how tables and figures name the group.
    pub fn name(&self) -> String {
        if self.cell.is_empty() {
            self.policy.to_string()
        } else {
            format!("{} {}", self.policy, self.cell)
        }
    }
}

/// Cell labels in grid order as far as the labels tell it: axis by axis (`,`-separated
/// `label=value`), numbers compared as numbers (`n=2` before `n=10`), other values as text; the
/// empty label (no cell) first.
#[derive(Debug, Clone, PartialEq, Eq)]
struct CellOrder<'a>(&'a str);

impl CellOrder<'_> {
    fn parts(&self) -> impl Iterator<Item = (&str, &str)> {
        self.0
            .split(',')
            .filter(|p| !p.is_empty())
            .map(|p| p.split_once('=').unwrap_or((p, "")))
    }
}

impl Ord for CellOrder<'_> {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        let value_order = |a: &str, b: &str| match (a.parse::<f64>(), b.parse::<f64>()) {
            (Ok(x), Ok(y)) => x.total_cmp(&y),
            _ => a.cmp(b),
        };
        let mut a = self.parts();
        let mut b = other.parts();
        loop {
            match (a.next(), b.next()) {
                (None, None) => return self.0.cmp(other.0),
                (None, Some(_)) => return std::cmp::Ordering::Less,
                (Some(_), None) => return std::cmp::Ordering::Greater,
                (Some((la, va)), Some((lb, vb))) => {
                    let o = la.cmp(lb).then_with(|| value_order(va, vb));
                    if o.is_ne() {
                        return o;
                    }
                }
            }
        }
    }
}

impl PartialOrd for CellOrder<'_> {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

/// Refuse to average runs of one (scenario, policy, cell) that were trained with different
/// configurations (e.g. other `[set]` values), or two runs with the same seed.
pub fn check_groups(runs: &[RunData]) -> Result<(), String> {
    for g in group(runs) {
        let first = g.runs[0];
        if let Some(other) = g.runs.iter().find(|r| r.config_hash != first.config_hash) {
            return Err(format!(
                "runs of {} / {} have different configurations (seed {}: {}, seed {}: {}); \
                 summarise them separately",
                g.scenario,
                g.name(),
                first.seed,
                first.config_hash,
                other.seed,
                other.config_hash
            ));
        }
        if let Some(w) = g.runs.windows(2).find(|w| w[0].seed == w[1].seed) {
            return Err(format!(
                "{} / {} has two runs with seed {}",
                g.scenario,
                g.name(),
                w[0].seed
            ));
        }
    }
    Ok(())
}

/// Group runs by (scenario, policy, cell) in a fixed order: scenario name, then the policy
/// order of [`policy_rank`], then cells (numbers in their labels compared as numbers), runs
/// sorted by seed.
pub fn group(runs: &[RunData]) -> Vec<Group<'_>> {
    type GroupKey<'a> = (&'a str, usize, &'a str, CellOrder<'a>);
    let mut map: BTreeMap<GroupKey<'_>, Vec<&RunData>> = BTreeMap::new();
    for r in runs {
        map.entry((
            r.scenario.as_str(),
            policy_rank(&r.policy),
            r.policy.as_str(),
            CellOrder(r.cell.as_str()),
        ))
        .or_default()
        .push(r);
    }
    map.into_iter()
        .map(|((scenario, _, policy, cell), mut runs)| {
            runs.sort_by_key(|r| r.seed);
            Group {
                scenario,
                policy,
                cell: cell.0,
                runs,
            }
        })
        .collect()
}

/// The group of policy `reference` a group is compared with (P(X > reference)): the one of the
/// same scenario in the same cell, else the one outside any cell (run once for all cells).
pub fn reference_group<'g, 'a>(
    groups: &'g [Group<'a>],
    g: &Group<'_>,
    reference: &str,
) -> Option<&'g Group<'a>> {
    let find = |cell: &str| {
        groups
            .iter()
            .find(|m| m.scenario == g.scenario && m.policy == reference && m.cell == cell)
    };
    find(g.cell).or_else(|| find(""))
}

/// The references every group is compared with in `summary.md`, and whether their columns are
/// shown when the scenario has no run of them: the MLP (always) and the scripted greedy
/// controller (only where the sweep ran it).
const REFERENCES: [(&str, bool); 2] = [("mlp", true), ("greedy", false)];

/// The references whose P(X > reference) columns `scenario`'s table shows.
fn shown_references(groups: &[Group<'_>], scenario: &str) -> Vec<&'static str> {
    REFERENCES
        .iter()
        .filter(|(name, always)| {
            *always
                || groups
                    .iter()
                    .any(|g| g.scenario == scenario && g.policy == *name)
        })
        .map(|(name, _)| *name)
        .collect()
}

/// The across-seed sample std of a metric at each of the last 20 % of evaluation points
/// (at least one point), averaged over those points: how much the curves fluctuate across seeds
/// at the end of training. Points are matched by position; runs with fewer points are cut to the
/// shortest.
pub fn fluctuation(runs: &[&RunData], metric: impl Fn(&EvalPoint) -> f64) -> f64 {
    let len = runs.iter().map(|r| r.eval.len()).min().unwrap_or(0);
    if len == 0 {
        return 0.0;
    }
    let tail = ((len as f64 * 0.2).ceil() as usize).clamp(1, len);
    let stds: Vec<f64> = (len - tail..len)
        .map(|i| {
            let xs: Vec<f64> = runs.iter().map(|r| metric(&r.eval[i])).collect();
            sample_std(&xs)
        })
        .collect();
    mean(&stds)
}

pub(crate) struct Stats {
    pub(crate) mean: f64,
    pub(crate) std: f64,
}

pub(crate) fn stats(xs: &[f64]) -> Stats {
    Stats {
        mean: mean(xs),
        std: sample_std(xs),
    }
}

fn final_values(g: &Group<'_>, metric: impl Fn(&EvalPoint) -> Option<f64>) -> Vec<f64> {
    g.runs
        .iter()
        .filter_map(|r| r.eval.last().and_then(&metric))
        .collect()
}

const CSV_HEADER: &str = "scenario,policy,cell,seeds,params_quantum,params_classical,params_total,\
final_support_mean,final_support_std,final_qos_mean,final_qos_std,final_reward_mean,final_reward_std,\
post_failure_support_mean,post_failure_support_std,fluctuation_support,fluctuation_qos,\
held_out_support_mean,held_out_support_std,held_out_qos_mean,held_out_qos_std,\
support_iqm,support_iqm_lo,support_iqm_hi,held_out_support_iqm,held_out_support_iqm_lo,held_out_support_iqm_hi,\
params_critic";

/// The final values of `metric` over a group's seeds, as a `stats` sample (`None` when a run
/// lacks it).
fn seeded_sample(
    g: &Group<'_>,
    metric: impl Fn(&EvalPoint) -> Option<f64>,
) -> Option<stats::Sample> {
    let pairs: Option<Vec<(u64, f64)>> = g
        .runs
        .iter()
        .map(|r| r.eval.last().and_then(&metric).map(|v| (r.seed, v)))
        .collect();
    stats::Sample::from_seeded(pairs?).ok()
}

/// IQM of `metric` over the group's seeds with its 95 % percentile-bootstrap interval
/// (10 000 resamples, generator seeded from the cell and the metric's name).
fn iqm_interval(
    g: &Group<'_>,
    name: &str,
    metric: impl Fn(&EvalPoint) -> Option<f64>,
) -> Option<stats::Interval> {
    let x = stats::Strata::new([(g.scenario, seeded_sample(g, metric)?)]).ok()?;
    let key = if g.cell.is_empty() {
        stats::Key::new([g.scenario, g.policy, name, "iqm"])
    } else {
        stats::Key::new([g.scenario, g.policy, g.cell, name, "iqm"])
    };
    Some(stats::Bootstrap::default().aggregate(&x, stats::Aggregate::Iqm, &key))
}

/// P(X > Y) of `metric` between two groups of one scenario, with its bootstrap interval.
fn improvement(
    x: &Group<'_>,
    y: &Group<'_>,
    name: &str,
    metric: impl Fn(&EvalPoint) -> Option<f64> + Copy,
) -> Option<stats::Interval> {
    let sx = stats::Strata::new([(x.scenario, seeded_sample(x, metric)?)]).ok()?;
    let sy = stats::Strata::new([(y.scenario, seeded_sample(y, metric)?)]).ok()?;
    let key = if x.cell.is_empty() && y.cell.is_empty() {
        stats::Key::new([x.scenario, x.policy, ">", y.policy, name])
    } else {
        stats::Key::new([x.scenario, x.policy, x.cell, ">", y.policy, y.cell, name])
    };
    stats::Bootstrap::default().improvement(&sx, &sy, &key).ok()
}

/// `mean,std` of the final values, or two empty fields when no run has the metric.
fn csv_mean_std(xs: &[f64]) -> String {
    if xs.is_empty() {
        ",".into()
    } else {
        let s = stats(xs);
        format!("{:.6},{:.6}", s.mean, s.std)
    }
}

/// `estimate,lo,hi`, or three empty fields.
fn csv_interval(i: Option<stats::Interval>) -> String {
    i.map_or(",,".into(), |i| {
        format!("{:.6},{:.6},{:.6}", i.estimate, i.lower, i.upper)
    })
}

/// `0.812 [0.790, 0.830]`, or `—`.
pub(crate) fn md_interval(i: Option<stats::Interval>) -> String {
    i.map_or("—".into(), |i| {
        format!("{:.3} [{:.3}, {:.3}]", i.estimate, i.lower, i.upper)
    })
}

/// `summary.csv`: deterministic columns only (no wall time), numbers with 6 decimals; an empty
/// post-failure cell means no evaluation episode of the group had a failure.
pub fn summary_csv(runs: &[RunData]) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for g in group(runs) {
        let support = stats(&final_values(&g, |e| Some(e.support_rate)));
        let qos = stats(&final_values(&g, |e| Some(e.qos)));
        let reward = stats(&final_values(&g, |e| Some(e.reward)));
        let post = final_values(&g, |e| e.post_failure_support);
        let (post_mean, post_std) = if post.is_empty() {
            (String::new(), String::new())
        } else {
            let s = stats(&post);
            (format!("{:.6}", s.mean), format!("{:.6}", s.std))
        };
        let first = g.runs[0];
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{:.6},{:.6},{},{},{},{},{}",
            g.scenario,
            g.policy,
            g.cell,
            g.runs.len(),
            first.params_quantum,
            first.params_classical,
            first.params_quantum + first.params_classical,
            support.mean,
            support.std,
            qos.mean,
            qos.std,
            reward.mean,
            reward.std,
            post_mean,
            post_std,
            fluctuation(&g.runs, |e| e.support_rate),
            fluctuation(&g.runs, |e| e.qos),
            csv_mean_std(&final_values(&g, |e| e.held_out_support_rate)),
            csv_mean_std(&final_values(&g, |e| e.held_out_qos)),
            csv_interval(iqm_interval(&g, "support_rate", |e| Some(e.support_rate))),
            csv_interval(iqm_interval(&g, "held_out_support_rate", |e| e.held_out_support_rate)),
            first.params_critic,
        );
    }
    out
}

/// Per scenario: IQM with 95 % CIs of the support rate (training layout and held-out), and the
/// probability that each learned policy's support rate exceeds the MLP's and, where the sweep
/// ran it, the scripted greedy controller's.
fn statistics_md(out: &mut String, groups: &[Group<'_>]) {
    let _ = write!(
        out,
        "\n## Interval estimates\n\nInterquartile mean (IQM) over seeds of the final support rate, \
         with 95 % percentile-bootstrap confidence intervals (10 000 resamples of seeds; \
         Agarwal et al., NeurIPS 2021). Percentile intervals under-cover at 5–10 seeds: read \
         them as optimistic. P(X > MLP) is the probability that a run of X ends with a higher \
         support rate than a run of the MLP (ties count ½), with its bootstrap interval; \
         P(X > greedy) the same against the scripted greedy controller, where the sweep ran it.\n"
    );
    let mut scenario = "";
    let mut references = Vec::new();
    for g in groups {
        if g.scenario != scenario {
            scenario = g.scenario;
            references = shown_references(groups, scenario);
            statistics_header(out, scenario, &references);
        }
        let _ = write!(
            out,
            "| {} | {} | {} |",
            g.name(),
            md_interval(iqm_interval(g, "support_rate", |e| Some(e.support_rate))),
            md_interval(iqm_interval(g, "held_out_support_rate", |e| e.held_out_support_rate)),
        );
        for reference in &references {
            for (name, _, metric) in JUDGED {
                let cell = match reference_group(groups, g, reference) {
                    Some(r) if r.policy != g.policy => md_interval(improvement(g, r, name, metric)),
                    _ => "—".into(),
                };
                let _ = write!(out, " {cell} |");
            }
        }
        out.push('\n');
    }
}

/// The heading and column header of one scenario's interval table.
fn statistics_header(out: &mut String, scenario: &str, references: &[&str]) {
    let _ = write!(
        out,
        "\n### {scenario}\n\n| policy | support IQM [95 % CI] | held-out support IQM [95 % CI] |"
    );
    for r in references {
        let _ = write!(out, " P(support > {r}) | P(held-out support > {r}) |");
    }
    let _ = writeln!(
        out,
        "\n|---|---|---|{}",
        "---|".repeat(2 * references.len())
    );
}

/// The summary's two judged metrics: the final support rate on the training layout and on
/// the held-out layouts, as (name used in bootstrap keys, panel title, accessor).
pub(crate) type Judged = (&'static str, &'static str, fn(&EvalPoint) -> Option<f64>);
pub(crate) const JUDGED: [Judged; 2] = [
    ("support_rate", "support rate, training layout", |e| {
        Some(e.support_rate)
    }),
    (
        "held_out_support_rate",
        "support rate, held-out layouts",
        |e| e.held_out_support_rate,
    ),
];

/// `intervals-{scenario}.png`'s data: per judged metric that some group has, one row per
/// group — the IQM over seeds with its 95 % bootstrap interval (the numbers of `summary.md`).
pub fn interval_panels(groups: &[Group<'_>], scenario: &str) -> Vec<viz::IntervalPanel> {
    let mine: Vec<&Group<'_>> = groups.iter().filter(|g| g.scenario == scenario).collect();
    JUDGED
        .iter()
        .filter_map(|&(name, title, metric)| {
            let rows: Vec<viz::IntervalRow> = mine
                .iter()
                .map(|g| {
                    let i = iqm_interval(g, name, metric);
                    viz::IntervalRow {
                        label: g.name(),
                        estimate: i.map_or(f64::NAN, |i| i.estimate),
                        lower: i.map_or(f64::NAN, |i| i.lower),
                        upper: i.map_or(f64::NAN, |i| i.upper),
                    }
                })
                .collect();
            rows.iter()
                .any(|r| r.estimate.is_finite())
                .then(|| viz::IntervalPanel {
                    title: format!("IQM of the final {title} (95 % CI)"),
                    rows,
                })
        })
        .collect()
}

/// Thresholds of the performance profiles: support rate 0, 0.01, …, 1.
fn profile_thresholds() -> Vec<f64> {
    (0..=100).map(|i| i as f64 / 100.0).collect()
}

/// `profiles-{scenario}.png`'s data: per judged metric that some group has, one curve per
/// group — the fraction of its runs whose final value exceeds each threshold τ.
pub fn profile_panels(groups: &[Group<'_>], scenario: &str) -> Vec<viz::ProfilePanel> {
    let thresholds = profile_thresholds();
    let mine: Vec<&Group<'_>> = groups.iter().filter(|g| g.scenario == scenario).collect();
    JUDGED
        .iter()
        .filter_map(|&(_, title, metric)| {
            let curves: Vec<viz::ProfileCurve> = mine
                .iter()
                .filter_map(|g| {
                    let x = stats::Strata::from(seeded_sample(g, metric)?);
                    let fraction = stats::performance_profile(&x, &thresholds).ok()?;
                    Some(viz::ProfileCurve {
                        label: g.name(),
                        thresholds: thresholds.clone(),
                        fraction,
                    })
                })
                .collect();
            (!curves.is_empty()).then(|| viz::ProfilePanel {
                title: format!("τ (final {title})"),
                curves,
            })
        })
        .collect()
}

/// `0.812 ± 0.020`, or `—` when no run has the metric (e.g. no held-out layouts).
fn md_mean_std(xs: &[f64]) -> String {
    if xs.is_empty() {
        "—".into()
    } else {
        let s = stats(xs);
        format!("{:.3} ± {:.3}", s.mean, s.std)
    }
}

/// `summary.md`: one table per scenario with mean ± std over seeds, parameter counts and the
/// mean wall time per run.
pub fn summary_md(title: &str, runs: &[RunData]) -> String {
    let mut out = format!("# {title}\n\nFinal greedy evaluation, mean ± sample std over seeds.\n");
    let groups = group(runs);
    let mut scenario = "";
    for g in &groups {
        if g.scenario != scenario {
            scenario = g.scenario;
            let _ = write!(
                out,
                "\n## {scenario}\n\n| policy | seeds | params (quantum + classical) | critic params | support rate | QoS | cumulative reward | post-failure support | held-out support | held-out QoS | fluctuation (support) | wall s / run |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n"
            );
        }
        let support = stats(&final_values(g, |e| Some(e.support_rate)));
        let qos = stats(&final_values(g, |e| Some(e.qos)));
        let reward = stats(&final_values(g, |e| Some(e.reward)));
        let post = final_values(g, |e| e.post_failure_support);
        let post = if post.is_empty() {
            "—".to_string()
        } else {
            let s = stats(&post);
            format!("{:.3} ± {:.3}", s.mean, s.std)
        };
        let wall: Vec<f64> = g.runs.iter().map(|r| r.wall_seconds).collect();
        let first = g.runs[0];
        let _ = writeln!(
            out,
            "| {} | {} | {} ({} + {}) | {} | {:.3} ± {:.3} | {:.3} ± {:.3} | {:.2} ± {:.2} | {} | {} | {} | {:.3} | {:.1} |",
            g.name(),
            g.runs.len(),
            first.params_quantum + first.params_classical,
            first.params_quantum,
            first.params_classical,
            if first.params_critic > 0 {
                first.params_critic.to_string()
            } else {
                "—".into()
            },
            support.mean,
            support.std,
            qos.mean,
            qos.std,
            reward.mean,
            reward.std,
            post,
            md_mean_std(&final_values(g, |e| e.held_out_support_rate)),
            md_mean_std(&final_values(g, |e| e.held_out_qos)),
            fluctuation(&g.runs, |e| e.support_rate),
            mean(&wall),
        );
    }
    statistics_md(&mut out, &groups);
    crate::deploy::deployed_md(&mut out, &groups);
    crate::deploy::named_md(&mut out, &groups);
    let total: f64 = runs.iter().map(|r| r.wall_seconds).sum();
    let _ = writeln!(
        out,
        "\n{} runs, {:.0} s of run time in total.",
        runs.len(),
        total
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(scenario: &str, policy: &str, seed: u64, support: &[f64]) -> RunData {
        RunData {
            scenario: scenario.into(),
            policy: policy.into(),
            cell: String::new(),
            seed,
            params_quantum: 120,
            params_classical: 10,
            params_critic: 0,
            eval: support
                .iter()
                .enumerate()
                .map(|(i, &s)| EvalPoint {
                    epoch: 25 * (i + 1) - 1,
                    support_rate: s,
                    qos: s / 2.0,
                    reward: 40.0 * s,
                    post_failure_support: None,
                    held_out_support_rate: Some(s - 0.1),
                    held_out_qos: None,
                })
                .collect(),
            wall_seconds: 1.0,
            config_hash: format!("{scenario}-{policy}"),
            deployed: Vec::new(),
        }
    }

    #[test]
    fn sample_std_closed_form() {
        // values 1, 2, 3, 4: mean 2.5, squared deviations sum 5, / (n - 1) = 5/3
        assert!((sample_std(&[1.0, 2.0, 3.0, 4.0]) - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert_eq!(sample_std(&[7.0]), 0.0);
    }

    #[test]
    fn fluctuation_uses_the_last_fifth() {
        // 5 points → the last 1; seeds differ only there by 0 and 0.2: std = 0.2/√2
        let a = run("s", "quantum", 0, &[0.1, 0.5, 0.5, 0.5, 0.5]);
        let b = run("s", "quantum", 1, &[0.9, 0.5, 0.5, 0.5, 0.7]);
        let f = fluctuation(&[&a, &b], |e| e.support_rate);
        assert!((f - 0.2 / 2f64.sqrt()).abs() < 1e-12, "{f}");
    }

    #[test]
    fn summary_is_independent_of_run_order() {
        let runs = vec![
            run("nominal", "mlp", 1, &[0.5, 0.6]),
            run("nominal", "quantum", 0, &[0.4, 0.7]),
            run("malfunction", "quantum", 0, &[0.3, 0.6]),
            run("nominal", "quantum", 1, &[0.5, 0.8]),
            run("nominal", "mlp", 0, &[0.2, 0.4]),
        ];
        let mut reversed = runs.clone();
        reversed.reverse();
        assert_eq!(summary_csv(&runs), summary_csv(&reversed));
        let csv = summary_csv(&runs);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines.len(), 4);
        assert!(lines[1].starts_with("malfunction,quantum,,1,"));
        assert!(lines[2].starts_with("nominal,quantum,,2,"));
        assert!(lines[3].starts_with("nominal,mlp,,2,"));
        // nominal quantum final support 0.7 and 0.8: mean 0.75
        assert!(lines[2].contains(",0.750000,"), "{}", lines[2]);
        // held-out support 0.6 and 0.7: mean 0.65, sample std 0.1/√2; the IQM of two values
        // trims nothing (trim_mean(x, 0.25) cuts ⌊0.25·2⌋ = 0 per side): the mean, 0.75 and
        // 0.65, each inside its interval
        let sd = format!("{:.6}", 0.1 / 2f64.sqrt());
        assert!(
            lines[2].contains(&format!(",0.650000,{sd},")),
            "{}",
            lines[2]
        );
        let f: Vec<&str> = lines[2].split(',').collect();
        let iqm: Vec<f64> = f[21..27]
            .iter()
            .map(|x| x.parse().expect("number"))
            .collect();
        assert_eq!((iqm[0], iqm[3]), (0.75, 0.65));
        assert!(iqm[1] <= iqm[0] && iqm[0] <= iqm[2] && iqm[4] <= iqm[3] && iqm[3] <= iqm[5]);
        let md = summary_md("t", &runs);
        assert!(md.contains("## Interval estimates") && md.contains("under-cover"));
        assert!(md.contains("| quantum | 0.750 ["), "{md}");
        assert_eq!(check_groups(&runs), Ok(()));
    }

    #[test]
    fn learned_policies_are_compared_with_greedy_where_it_ran() {
        // nominal: greedy ends at 0.9 in both seeds, quantum at 0.5 and 0.95, the MLP at 0.4 and
        // 0.6. P(quantum > greedy) over the 2 × 2 pairs: 0.5 < 0.9 twice, 0.95 > 0.9 twice = 1/2;
        // P(mlp > greedy) = 0 (every resample too: the interval is the point); held-out (each
        // value − 0.1) the same comparisons. malfunction has no greedy run: no greedy columns.
        let runs = vec![
            run("nominal", "quantum", 0, &[0.5]),
            run("nominal", "quantum", 1, &[0.95]),
            run("nominal", "mlp", 0, &[0.4]),
            run("nominal", "mlp", 1, &[0.6]),
            run("nominal", "greedy", 0, &[0.9]),
            run("nominal", "greedy", 1, &[0.9]),
            run("malfunction", "quantum", 0, &[0.3]),
            run("malfunction", "mlp", 0, &[0.4]),
        ];
        let md = summary_md("t", &runs);
        let table = |scenario: &str| {
            let start = md
                .find(&format!("### {scenario}\n"))
                .expect("scenario table");
            let rest = &md[start..];
            rest[..rest.find("\n\n#").unwrap_or(rest.len())].to_string()
        };
        let nominal = table("nominal");
        assert!(nominal.contains("| P(support > mlp) | P(held-out support > mlp) | P(support > greedy) | P(held-out support > greedy) |"), "{nominal}");
        let row = |name: &str| {
            let line = nominal
                .lines()
                .find(|l| l.starts_with(&format!("| {name} |")))
                .expect("row");
            line.split(" | ").map(str::to_string).collect::<Vec<_>>()
        };
        let quantum = row("quantum");
        assert!(quantum[5].starts_with("0.500 ["), "{quantum:?}");
        assert!(quantum[6].starts_with("0.500 ["), "{quantum:?}");
        let mlp = row("mlp");
        assert_eq!(mlp[5], "0.000 [0.000, 0.000]");
        assert_eq!(mlp[3], "—", "the MLP is not compared with itself");
        let greedy = row("greedy");
        assert_eq!(greedy[5], "—");
        let malfunction = table("malfunction");
        assert!(!malfunction.contains("greedy"), "{malfunction}");
        assert!(
            malfunction.contains(
                "| P(support > mlp) | P(held-out support > mlp) |\n|---|---|---|---|---|\n"
            ),
            "{malfunction}"
        );
    }

    #[test]
    fn mixed_configurations_and_repeated_seeds_are_refused() {
        let a = run("nominal", "mlp", 0, &[0.5]);
        let mut b = run("nominal", "mlp", 1, &[0.5]);
        b.config_hash = "other".into();
        let err = check_groups(&[a.clone(), b]).expect_err("mixed hashes");
        assert!(err.contains("different configurations"), "{err}");
        let err = check_groups(&[a.clone(), a]).expect_err("same seed twice");
        assert!(err.contains("seed 0"), "{err}");
    }
}
