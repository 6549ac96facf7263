//! `[grid]` sweeps: cells, names and order, policies that no axis changes, errors before
//! anything runs, and shards of a grid merged into the unsharded summary.

use std::path::{Path, PathBuf};
use sweep::{Shard, SweepError, SweepOptions};

mod support;

/// A sweep file `g.toml` on the smoke scenario with the given policies, seeds 0 and 1, and
/// `[grid]` lines.
fn sweep_file(dir: &Path, policies: &str, grid: &str) -> PathBuf {
    support::sweep_file(dir, "g", policies, "0, 1", grid)
}

const LR_AXIS: &str =
    "\"policy.quantum.learning_rate\" = { label = \"lr\", values = [0.003, 0.1] }\n";

#[test]
fn cells_multiply_only_the_policies_they_change() {
    let tmp = tempfile::tempdir().expect("tmp");
    let path = sweep_file(
        tmp.path(),
        "\"quantum\", \"mlp\", \"greedy\"",
        &format!("{LR_AXIS}\"policy.quantum.n_blocks\" = [1, 2]\n"),
    );
    let s = sweep::load_sweep(&path, &[]).expect("sweep");
    let names: Vec<String> = s.jobs.iter().map(|j| j.folder_name()).collect();
    // scenario, policy, cell (odometer over the axes in file order), seed; the MLP and the
    // greedy controller have no quantum section in their configuration: once per seed
    let want = [
        "smoke__quantum__lr=0.003,n_blocks=1__s0",
        "smoke__quantum__lr=0.003,n_blocks=1__s1",
        "smoke__quantum__lr=0.003,n_blocks=2__s0",
        "smoke__quantum__lr=0.003,n_blocks=2__s1",
        "smoke__quantum__lr=0.1,n_blocks=1__s0",
        "smoke__quantum__lr=0.1,n_blocks=1__s1",
        "smoke__quantum__lr=0.1,n_blocks=2__s0",
        "smoke__quantum__lr=0.1,n_blocks=2__s1",
        "smoke__mlp__s0",
        "smoke__mlp__s1",
        "smoke__greedy__s0",
        "smoke__greedy__s1",
    ];
    assert_eq!(names, want);
    let indices: Vec<usize> = s.jobs.iter().map(|j| j.index).collect();
    assert_eq!(indices, (0..12).collect::<Vec<_>>());
    // the values reach the resolved configuration
    let q = &s.jobs[6].config.policy.quantum;
    assert_eq!((q.learning_rate, q.n_blocks), (0.1, 2));
    let q = &s.jobs[0].config.policy.quantum;
    assert_eq!((q.learning_rate, q.n_blocks), (0.003, 1));
    assert_eq!(s.grid.axes.len(), 2);
    assert_eq!(s.grid.axes[1].label, "n_blocks");
}

#[test]
fn an_axis_over_a_shared_key_multiplies_every_policy() {
    let tmp = tempfile::tempdir().expect("tmp");
    let path = sweep_file(
        tmp.path(),
        "\"mlp\", \"greedy\"",
        "\"train.gamma\" = [0.9, 0.99]\n",
    );
    let s = sweep::load_sweep(&path, &[]).expect("sweep");
    let names: Vec<String> = s.jobs.iter().map(|j| j.folder_name()).collect();
    assert_eq!(
        names,
        [
            "smoke__mlp__gamma=0.9__s0",
            "smoke__mlp__gamma=0.9__s1",
            "smoke__mlp__gamma=0.99__s0",
            "smoke__mlp__gamma=0.99__s1",
            "smoke__greedy__gamma=0.9__s0",
            "smoke__greedy__gamma=0.9__s1",
            "smoke__greedy__gamma=0.99__s0",
            "smoke__greedy__gamma=0.99__s1",
        ]
    );
}

#[test]
fn bad_axes_are_errors_naming_file_line_and_key_before_anything_runs() {
    let tmp = tempfile::tempdir().expect("tmp");
    let check = |grid: &str, set: &[&str], want: &[&str]| {
        let path = sweep_file(tmp.path(), "\"quantum\", \"mlp\"", grid);
        let overrides: Vec<trainer::Override> = set
            .iter()
            .map(|s| trainer::Override::parse_cli(s).expect("override"))
            .collect();
        let e = sweep::load_sweep(&path, &overrides)
            .expect_err(grid)
            .to_string();
        for w in want {
            assert!(e.contains(w), "`{e}` lacks `{w}`");
        }
    };
    // the first axis is on line 12 of the file sweep_file writes
    check(
        "\"policy.quantum.learnin_rate\" = [0.1]\n",
        &[],
        &["g.toml, [grid] line 12", "policy.quantum.learnin_rate"],
    );
    check(
        "\"train.gamma\" = [0.9]\n\"policy.quantum.learning_rate\" = [\"fast\"]\n",
        &[],
        &["[grid] line 13", "policy.quantum.learning_rate", "fast"],
    );
    check(
        "\"policy.quantum.learning_rate\" = [-1.0]\n",
        &[],
        &[
            "[grid] line 12",
            "key `policy.quantum`",
            "learning_rate must be finite and > 0",
        ],
    );
    check(
        LR_AXIS,
        &["policy.quantum.learning_rate=0.5"],
        &[
            "--set",
            "key `policy.quantum.learning_rate` is a grid axis",
            "line 12",
        ],
    );
    check(
        LR_AXIS,
        &["policy.quantum={ learning_rate = 0.5 }"],
        &["is a grid axis"],
    );
    // no run folder was created by any of these
    assert!(!tmp.path().join("runs").exists());
}

#[test]
fn a_set_key_may_not_also_be_an_axis() {
    let tmp = tempfile::tempdir().expect("tmp");
    let e = sweep::load_sweep(
        &sweep_file(tmp.path(), "\"quantum\"", "\"train.epochs\" = [4, 6]\n"),
        &[],
    )
    .expect_err("train.epochs is in [set] and in [grid]");
    assert!(matches!(e, SweepError::SweepFile { .. }), "{e:?}");
    assert!(e.to_string().contains("[set] line 8"), "{e}");
}

#[test]
fn a_grid_runs_sharded_and_merged_equals_the_unsharded_summary() {
    let tmp = tempfile::tempdir().expect("tmp");
    let path = sweep_file(tmp.path(), "\"quantum\", \"greedy\"", LR_AXIS);
    let s = sweep::load_sweep(&path, &[]).expect("sweep");
    assert_eq!(s.jobs.len(), 6);
    let whole = tmp.path().join("whole");
    let mut opts = SweepOptions::new(whole.clone());
    opts.jobs = 2;
    sweep::run_sweep(&s, opts).expect("unsharded");
    let mut shards = Vec::new();
    for k in 1..=2 {
        let out = tmp.path().join(format!("shard-{k}"));
        let mut opts = SweepOptions::new(out.clone());
        opts.jobs = 1;
        opts.shard = Some(Shard { k, n: 2 });
        sweep::run_sweep(&s, opts).expect("shard");
        shards.push(out);
    }
    let merged = tmp.path().join("merged");
    sweep::merge(&shards, &merged).expect("merge");
    let csv = std::fs::read_to_string(whole.join("summary.csv")).expect("summary.csv");
    assert_eq!(
        std::fs::read_to_string(merged.join("summary.csv")).expect("merged"),
        csv
    );
    // one row per (policy, cell): two quantum cells in value order, the greedy row without one
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 3, "{csv}");
    assert!(rows[0].starts_with("smoke,quantum,lr=0.003,2,"), "{csv}");
    assert!(rows[1].starts_with("smoke,quantum,lr=0.1,2,"), "{csv}");
    assert!(rows[2].starts_with("smoke,greedy,,2,"), "{csv}");
    let md = std::fs::read_to_string(whole.join("summary.md")).expect("summary.md");
    assert!(md.contains("| quantum lr=0.003 |"), "{md}");
    assert!(
        whole
            .join("trajectories-smoke__quantum__lr=0.1.png")
            .is_file()
    );
}

#[test]
fn a_summary_draws_interval_estimates_and_performance_profiles_per_scenario() {
    let tmp = tempfile::tempdir().expect("tmp");
    let path = sweep_file(tmp.path(), "\"quantum\", \"random\"", LR_AXIS);
    let s = sweep::load_sweep(&path, &[]).expect("sweep");
    let out = tmp.path().join("out");
    let report = sweep::run_sweep(&s, SweepOptions::new(out.clone())).expect("sweep");
    for name in ["intervals-smoke.png", "profiles-smoke.png"] {
        let p = out.join(name);
        assert!(report.written.contains(&p), "{:?}", report.written);
        // the real PNG decoder reads it
        let decoder = png::Decoder::new(std::io::BufReader::new(
            std::fs::File::open(&p).expect("open"),
        ));
        let reader = decoder.read_info().expect("a PNG");
        assert!(reader.info().width >= 480, "{name}");
    }
}

/// `scenarios/marl.toml`: the algorithm axis multiplies the networks, not the scripted
/// reference (its identity does not depend on `train.algorithm`): 2 scenarios × 10 seeds ×
/// (2 networks × 6 algorithms + greedy once) = 260 runs.
#[test]
fn the_marl_sweep_runs_every_algorithm_per_network_and_greedy_once() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/marl.toml");
    let s = sweep::load_sweep(&path, &[]).expect("marl.toml");
    assert_eq!(s.jobs.len(), 260);
    let count = |policy: &str, cell: &str| {
        s.jobs
            .iter()
            .filter(|j| j.policy.name() == policy && j.cell == cell)
            .count()
    };
    for alg in ["qmdrl", "vdn", "qmix", "ippo", "mappo", "qmacn"] {
        for net in ["quantum", "mlp"] {
            assert_eq!(count(net, &format!("alg={alg}")), 20, "{net} {alg}");
        }
    }
    assert_eq!(count("greedy", ""), 20);
    let epochs: Vec<usize> = s.jobs.iter().map(|j| j.config.train.epochs).collect();
    assert!(epochs.iter().all(|&e| e == 1000));
}
