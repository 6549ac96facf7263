//! The sweep file: `[sweep]`, `[set]`, `[grid]` and `[deploy]` resolved into every run's
//! configuration ([`load_sweep`]), the runs' folder names, and [`Shard`]s of the grid.

use crate::SweepError;
use crate::grid::{Grid, policy_cells};
use drone_run::{Override, PolicyKind, RunConfig};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use trainer::config::line_of;

type Result<T, E = SweepError> = std::result::Result<T, E>;

/// The `[sweep]` table of a sweep file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepSection {
    name: String,
    scenarios: Vec<String>,
    policies: Vec<String>,
    seeds: Vec<u64>,
}

/// A whole sweep file: `[sweep]`, the `[set]` overrides applied to every run, and the `[grid]`
/// axes ([`crate::grid`]).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFileToml {
    sweep: SweepSection,
    #[serde(default)]
    set: BTreeMap<String, toml::Spanned<toml::Value>>,
    #[serde(default)]
    grid: BTreeMap<String, toml::Spanned<toml::Value>>,
    #[serde(default)]
    deploy: BTreeMap<String, toml::Spanned<toml::Value>>,
}

/// A parsed and resolved sweep.
#[derive(Debug)]
pub struct Sweep {
    /// `[sweep] name`.
    pub name: String,
    /// The `[grid]` axes (none for a plain sweep).
    pub grid: Grid,
    /// The `[deploy]` keys and values ([`crate::deploy`]), each deployed on its own.
    pub deploy: Vec<crate::Axis>,
    /// Every run of the grid, in grid order: scenario, then policy, then cell (the policy's
    /// cells in [`crate::grid`]'s order), then seed.
    pub jobs: Vec<Job>,
}

/// One run of the grid.
#[derive(Debug, Clone)]
pub struct Job {
    /// Index in grid order (shards split on it).
    pub index: usize,
    /// Scenario name (the file stem), used in the run folder name.
    pub scenario: String,
    /// The fully resolved configuration of the run.
    pub config: RunConfig,
    /// Which policy.
    pub policy: PolicyKind,
    /// The run seed.
    pub seed: u64,
    /// The cell's label (`lr=0.003,n_blocks=2`): the grid axes that change this policy's
    /// configuration; empty when none does.
    pub cell: String,
    /// The same axes as TensorBoard hyperparameters, (label, value) ([`Grid::hparams`]).
    pub grid: viz::HParams,
    /// The `[deploy]` keys (indices into [`Sweep::deploy`]) that change this policy's
    /// configuration: its run is evaluated under each of their values after training.
    pub deploy: Vec<usize>,
}

impl Sweep {
    /// The default output folder, `runs/{name}`.
    pub fn default_out(&self) -> PathBuf {
        PathBuf::from("runs").join(&self.name)
    }
}

impl Job {
    /// `{scenario}__{policy}__s{seed}`, or `{scenario}__{policy}__{cell}__s{seed}` in a grid
    /// cell.
    pub fn folder_name(&self) -> String {
        if self.cell.is_empty() {
            format!("{}__{}__s{}", self.scenario, self.policy, self.seed)
        } else {
            format!(
                "{}__{}__{}__s{}",
                self.scenario, self.policy, self.cell, self.seed
            )
        }
    }
}

/// `K/N`: run only the grid indices `i` with `i % N == K − 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based shard number.
    pub k: usize,
    /// Number of shards.
    pub n: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("--shard `{s}`: expected K/N, e.g. 2/4"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| format!("--shard `{s}`: K is not a number"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("--shard `{s}`: N is not a number"))?;
        if n == 0 || k == 0 || k > n {
            return Err(format!("--shard `{s}`: expected 1 ≤ K ≤ N"));
        }
        Ok(Shard { k, n })
    }
}

impl Shard {
    /// Whether grid index `i` belongs to this shard.
    pub fn contains(&self, i: usize) -> bool {
        i % self.n == self.k - 1
    }
}

/// Read a sweep file and resolve every run's configuration (defaults ← scenario file ← the
/// sweep's `[set]` ← its `[grid]` cell ← `cli` overrides). Every cell of every scenario is
/// resolved here, so a bad axis key or value is an error before anything runs.
pub fn load_sweep(path: &Path, cli: &[Override]) -> Result<Sweep> {
    let bad = |message: String| SweepError::SweepFile {
        path: path.to_path_buf(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(format!("cannot read it: {e}")))?;
    let file: SweepFileToml = toml::from_str(&text).map_err(|e| bad(e.to_string()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let mut overrides: Vec<Override> = file
        .set
        .iter()
        .map(|(key, value)| Override {
            key: key.clone(),
            value: value.get_ref().clone(),
            origin: format!(
                "sweep file {}, [set] line {}",
                path.display(),
                line_of(&text, value.span().start)
            ),
        })
        .collect();
    overrides.extend(cli.iter().cloned());
    let grid = Grid::parse(path, &text, &file.grid)?;
    grid.check_not_overridden(path, &overrides)?;
    let deploy = crate::deploy::parse(path, &text, &file.deploy)?;

    let s = &file.sweep;
    for (what, empty) in [
        ("scenarios", s.scenarios.is_empty()),
        ("policies", s.policies.is_empty()),
        ("seeds", s.seeds.is_empty()),
    ] {
        if empty {
            return Err(bad(format!(
                "key `sweep.{what}` is empty; expected at least one entry"
            )));
        }
    }
    let mut policies = Vec::new();
    for p in &s.policies {
        let kind: PolicyKind = p
            .parse()
            .map_err(|e| bad(format!("key `sweep.policies`: {e}")))?;
        policies.push(kind);
    }
    let cells = grid.cells();
    let mut jobs = Vec::new();
    for scen in &s.scenarios {
        let scen_path = scenario_path(base, scen);
        let name = scen_path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or(scen)
            .to_string();
        let scenario_err = |source: trainer::ConfigError| SweepError::Scenario {
            path: path.to_path_buf(),
            scenario: scen.clone(),
            cause: Box::new(source),
        };
        let cell_overrides = |cell: &[usize]| {
            let mut o = grid.overrides(path, cell);
            o.extend(overrides.iter().cloned());
            o
        };
        let configs = cells
            .iter()
            .map(|cell| RunConfig::load(&scen_path, &cell_overrides(cell)))
            .collect::<Result<Vec<_>, _>>()
            .map_err(scenario_err)?;
        // each cell under each deployment value of each key (indexed [cell][key][value]):
        // loaded now, so a bad value fails before anything runs
        let deployed = cells
            .iter()
            .map(|cell| {
                deploy
                    .iter()
                    .map(|axis| {
                        (0..axis.values.len())
                            .map(|v| {
                                let mut o = cell_overrides(cell);
                                o.push(crate::deploy::overrides(path, axis, v));
                                RunConfig::load(&scen_path, &o)
                            })
                            .collect::<Result<Vec<_>, _>>()
                    })
                    .collect::<Result<Vec<_>, _>>()
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(scenario_err)?;
        for &policy in &policies {
            let own = policy_cells(&grid, &cells, &configs, policy).map_err(scenario_err)?;
            for &c in &own.cells {
                let cell = grid.label(&cells[c], &own.axes);
                let cell_hparams = grid.hparams(&cells[c], &own.axes);
                let trained = configs[c].hash_for(policy).map_err(scenario_err)?;
                let mut deploys = Vec::new();
                for (k, values) in deployed[c].iter().enumerate() {
                    let mut changes = false;
                    for d in values {
                        changes |= d.hash_for(policy).map_err(scenario_err)? != trained;
                    }
                    if changes {
                        deploys.push(k);
                    }
                }
                for &seed in &s.seeds {
                    jobs.push(Job {
                        index: jobs.len(),
                        scenario: name.clone(),
                        config: configs[c].clone(),
                        policy,
                        seed,
                        cell: cell.clone(),
                        grid: cell_hparams.clone(),
                        deploy: deploys.clone(),
                    });
                }
            }
        }
    }
    check_folder_names(path, &jobs)?;
    Ok(Sweep {
        name: s.name.clone(),
        grid,
        deploy,
        jobs,
    })
}

/// The longest run folder name accepted (file systems allow 255 bytes per component).
const MAX_FOLDER_NAME: usize = 200;

/// Run folder names are unique and short enough for any file system.
fn check_folder_names(path: &Path, jobs: &[Job]) -> Result<()> {
    let mut seen = BTreeMap::new();
    for job in jobs {
        let name = job.folder_name();
        if name.len() > MAX_FOLDER_NAME {
            return Err(SweepError::SweepFile {
                path: path.to_path_buf(),
                message: format!(
                    "run folder name `{name}` is {} bytes, more than {MAX_FOLDER_NAME}; give the \
                     [grid] axes short labels: {{ label = \"…\", values = […] }}",
                    name.len()
                ),
            });
        }
        if seen.insert(name.clone(), job.index).is_some() {
            return Err(SweepError::SweepFile {
                path: path.to_path_buf(),
                message: format!(
                    "two runs would share the folder `{name}` (a scenario or policy listed \
                     twice, or [grid] values that print alike)"
                ),
            });
        }
    }
    Ok(())
}

/// A scenario entry is a name (`nominal` → `<sweep dir>/nominal.toml`) or a path to a `.toml`.
fn scenario_path(base: &Path, entry: &str) -> PathBuf {
    let p = Path::new(entry);
    let p = if p.extension().is_some_and(|e| e == "toml") {
        p.to_path_buf()
    } else {
        PathBuf::from(format!("{entry}.toml"))
    };
    if p.is_absolute() { p } else { base.join(p) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_grid() {
        let n = 4;
        for i in 0..23 {
            let owners: Vec<usize> = (1..=n).filter(|&k| Shard { k, n }.contains(i)).collect();
            assert_eq!(owners.len(), 1, "index {i} owned by {owners:?}");
        }
    }

    #[test]
    fn shard_parse_errors_name_the_problem() {
        let check = |s: &str, ok: Option<Shard>| match (s.parse::<Shard>(), ok) {
            (Ok(got), Some(want)) => assert_eq!(got, want),
            (Err(e), None) => assert!(e.contains(s), "{e}"),
            (got, want) => panic!("{s}: got {got:?}, want {want:?}"),
        };
        check("1/2", Some(Shard { k: 1, n: 2 }));
        check("2/2", Some(Shard { k: 2, n: 2 }));
        check("0/2", None);
        check("3/2", None);
        check("1/0", None);
        check("12", None);
        check("a/b", None);
    }

    #[test]
    fn line_of_counts_from_one() {
        assert_eq!(line_of("a\nb\nc", 0), 1);
        assert_eq!(line_of("a\nb\nc", 2), 2);
        assert_eq!(line_of("a\nb\nc", 4), 3);
    }
}
