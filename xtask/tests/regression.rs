//! Regression tests of the reward, support-rate and QoS curves.
//!
//! - Short seeded `smoke` runs of `quantum`, `mlp` and `qmacn-quantum` are compared byte for byte with the golden
//!   `metrics.csv` / `eval.csv` in `tests/golden/`. Regenerate them after an intended change with
//!   `UPDATE_GOLDEN=1 cargo test --release -p xtask --test regression` and review the diff like code.
//! - A learning check over a longer `smoke` run: the last quarter's mean training support rate
//!   beats the first quarter's and the random controller's.

use std::path::{Path, PathBuf};
use drone_run::{Override, PolicyKind, RunConfig, run_training};
use trainer::{RunOptions, RunOutcome};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn smoke(epochs: usize) -> RunConfig {
    let set = Override::parse_cli(&format!("train.epochs={epochs}")).expect("override");
    RunConfig::load(&repo().join("scenarios/smoke.toml"), &[set]).expect("smoke scenario")
}

fn run(cfg: &RunConfig, policy: PolicyKind, seed: u64, dir: &Path) {
    let opts = RunOptions {
        threads: Some(1),
        ..RunOptions::default()
    };
    match run_training(cfg, policy, seed, dir, opts, &mut []) {
        Ok(RunOutcome::Finished(_)) => {}
        other => panic!("{policy} run did not finish: {other:?}"),
    }
}

fn check_golden(policy: PolicyKind) {
    let tmp = tempfile::tempdir().expect("temp dir");
    run(&smoke(60), policy, 7, tmp.path());
    let update = std::env::var_os("UPDATE_GOLDEN").is_some();
    for file in ["metrics.csv", "eval.csv"] {
        let got = std::fs::read_to_string(tmp.path().join(file)).expect("run output");
        let golden = repo()
            .join("tests/golden")
            .join(format!("smoke__{policy}__s7"))
            .join(file);
        if update {
            std::fs::create_dir_all(golden.parent().expect("parent")).expect("mkdir");
            std::fs::write(&golden, &got).expect("write golden");
            continue;
        }
        let want = std::fs::read_to_string(&golden).unwrap_or_else(|e| {
            panic!("{}: {e}; regenerate with UPDATE_GOLDEN=1 cargo test --release -p xtask --test regression", golden.display())
        });
        if got != want {
            let first = got.lines().zip(want.lines()).position(|(a, b)| a != b);
            panic!(
                "{policy} {file} differs from {} (first differing line {:?}); if the change is intended, \
                 regenerate with UPDATE_GOLDEN=1 cargo test --release -p xtask --test regression",
                golden.display(),
                first.map(|i| i + 1)
            );
        }
    }
}

#[test]
fn smoke_quantum_curves_match_golden() {
    check_golden(PolicyKind::QUANTUM);
}

#[test]
fn smoke_mlp_curves_match_golden() {
    check_golden(PolicyKind::MLP);
}

/// QMACN (QMACN.md) with quantum actors and the quantum critic, as `cargo xtask train
/// --policy qmacn-quantum` runs it.
#[test]
fn smoke_qmacn_quantum_curves_match_golden() {
    check_golden(PolicyKind::QMACN_QUANTUM);
}

fn quarter_means(dir: &Path) -> (f64, f64, f64) {
    let rows = trainer::read_metrics(dir).expect("metrics.csv");
    let q = rows.len() / 4;
    let mean = |r: &[trainer::Row]| {
        r.iter().filter_map(|m| m.get("support_rate")).sum::<f64>() / r.len() as f64
    };
    (mean(&rows[..q]), mean(&rows[rows.len() - q..]), mean(&rows))
}

#[test]
fn learning_happens_over_a_longer_smoke_run() {
    let cfg = smoke(200);
    let tmp = tempfile::tempdir().expect("temp dir");
    let random_dir = tmp.path().join("random");
    run(&cfg, PolicyKind::Scripted("random"), 0, &random_dir);
    let (_, _, random_mean) = quarter_means(&random_dir);
    for policy in [PolicyKind::QUANTUM, PolicyKind::MLP] {
        let dir = tmp.path().join(policy.name());
        run(&cfg, policy, 0, &dir);
        let (first, last, _) = quarter_means(&dir);
        assert!(
            last > first,
            "{policy}: last quarter {last:.3} ≤ first quarter {first:.3}"
        );
        assert!(
            last > random_mean,
            "{policy}: last quarter {last:.3} ≤ random {random_mean:.3}"
        );
    }
}
