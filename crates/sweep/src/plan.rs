//! `--dry-run`: what a sweep would run, and how long it would take, without running anything.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::{Shard, Sweep};

/// One (scenario, policy, grid cell) row of a sweep's plan.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedCell {
    /// Scenario name.
    pub scenario: String,
    /// Policy name.
    pub policy: String,
    /// Grid cell label (empty outside a grid, or when no axis changes the policy).
    pub cell: String,
    /// Runs of the cell in this invocation (the shard's).
    pub runs: usize,
    /// Of those, runs already finished in the output folder (they would be skipped).
    pub finished: usize,
    /// Mean wall seconds of a finished run of this scenario and policy (any cell; from
    /// `timing.csv`), if one exists in the output folder.
    pub seconds_per_run: Option<f64>,
}

/// What a sweep invocation would do.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Cells in grid order.
    pub cells: Vec<PlannedCell>,
    /// Runs in parallel.
    pub jobs: usize,
}

impl Plan {
    /// Runs of this invocation.
    pub fn runs(&self) -> usize {
        self.cells.iter().map(|c| c.runs).sum()
    }

    /// Runs still to do.
    pub fn remaining(&self) -> usize {
        self.cells.iter().map(|c| c.runs - c.finished).sum()
    }

    /// Estimated wall seconds of what remains: the remaining runs' measured seconds spread over
    /// `jobs` workers; `None` when a cell with remaining runs has no measurement.
    pub fn estimate_seconds(&self) -> Option<f64> {
        let mut total = 0.0;
        for c in self.cells.iter().filter(|c| c.runs > c.finished) {
            total += c.seconds_per_run? * (c.runs - c.finished) as f64;
        }
        Some(total / self.jobs.max(1) as f64)
    }

    /// The plan as the command line prints it.
    pub fn render(&self, name: &str) -> String {
        let mut out = format!(
            "sweep `{name}` (dry run): {} cells, {} runs, {} still to run, {} at a time\n",
            self.cells.len(),
            self.runs(),
            self.remaining(),
            self.jobs
        );
        for c in &self.cells {
            let per = c
                .seconds_per_run
                .map_or("unknown".to_string(), |s| format!("{s:.1} s/run"));
            let cell = if c.cell.is_empty() {
                String::new()
            } else {
                format!(" {}", c.cell)
            };
            let _ = writeln!(
                out,
                "  {} / {}{cell}: {} runs ({} finished), {per}",
                c.scenario, c.policy, c.runs, c.finished
            );
        }
        let _ = match self.estimate_seconds() {
            Some(s) => writeln!(out, "estimated wall time: {s:.0} s"),
            None => writeln!(
                out,
                "estimated wall time: unknown (no finished run of some cell in the output folder)"
            ),
        };
        out
    }
}

/// The plan of `sweep` (its `shard`, `jobs` workers) against the output folder `out`: nothing
/// is run or written. A run counts as finished when [`drone_run::finished_summary`] says so.
pub fn plan(sweep: &Sweep, out: &Path, shard: Option<Shard>, jobs: usize) -> Plan {
    let mut cells: Vec<PlannedCell> = Vec::new();
    let mut index: BTreeMap<(String, String, String), usize> = BTreeMap::new();
    for job in sweep
        .jobs
        .iter()
        .filter(|j| shard.is_none_or(|s| s.contains(j.index)))
    {
        let key = (
            job.scenario.clone(),
            job.policy.name().to_string(),
            job.cell.clone(),
        );
        let i = *index.entry(key).or_insert_with(|| {
            cells.push(PlannedCell {
                scenario: job.scenario.clone(),
                policy: job.policy.name().to_string(),
                cell: job.cell.clone(),
                runs: 0,
                finished: 0,
                seconds_per_run: None,
            });
            cells.len() - 1
        });
        cells[i].runs += 1;
        let dir = out.join(job.folder_name());
        if let Ok(Some(_)) = drone_run::finished_summary(&dir, &job.config, job.policy, job.seed) {
            cells[i].finished += 1;
        }
    }
    for c in &mut cells {
        c.seconds_per_run = measured_seconds(out, &c.scenario, &c.policy);
    }
    Plan {
        cells,
        jobs: jobs.max(1),
    }
}

/// Mean wall seconds (sum of `timing.csv`'s `wall_s`) over the finished runs of a scenario
/// and policy found in `out` (folders `{scenario}__{policy}__[{cell}__]s{seed}` with a
/// `summary.json`; a grid cell rarely changes what a run costs).
pub(crate) fn measured_seconds(out: &Path, scenario: &str, policy: &str) -> Option<f64> {
    let prefix = format!("{scenario}__{policy}__");
    let mut seconds = Vec::new();
    for entry in std::fs::read_dir(out).ok()?.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = name.strip_prefix(&prefix) else {
            continue;
        };
        let seed = rest.rsplit_once("__").map_or(rest, |(_, s)| s);
        if seed
            .strip_prefix('s')
            .is_none_or(|s| s.parse::<u64>().is_err())
        {
            continue;
        }
        let dir = entry.path();
        if !dir.join("summary.json").exists() {
            continue;
        }
        if let Ok((wall, _, _)) = trainer::output::read_timing_totals(&dir) {
            seconds.push(wall);
        }
    }
    (!seconds.is_empty()).then(|| seconds.iter().sum::<f64>() / seconds.len() as f64)
}
