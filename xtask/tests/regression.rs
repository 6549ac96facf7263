//! Regression tests of the reward, support-rate and QoS curves.
//!
//! - Short seeded `smoke` runs of `quantum`, `mlp`, `qmacn-quantum` and the quantum agents of
//!   VDN, QMIX, IPPO and MAPPO (`vdn-quantum`, `qmix-quantum`, `ippo-quantum`,
//!   `mappo-quantum`) are compared byte for byte with the golden
//!   `metrics.csv` / `eval.csv` in `tests/golden/`. Regenerate them after an intended change with
//!   `UPDATE_GOLDEN=1 cargo test --release -p xtask --test regression` and review the diff like code.
//! - A learning check over a longer `smoke` run, on the greedy evaluations (`eval.csv`, no
//!   exploration): the final evaluation's support rate beats the first evaluation's and the
//!   random controller's by a margin.

use drone_run::{Override, PolicyKind, RunConfig, run_training};
use std::path::{Path, PathBuf};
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
    check_golden_of(policy.name(), policy, &[]);
}

/// The golden of `policy` on `smoke` (60 epochs, seed 7) with `sets` applied, in
/// `tests/golden/smoke__{label}__s7`.
fn check_golden_of(label: &str, policy: PolicyKind, sets: &[&str]) {
    let tmp = tempfile::tempdir().expect("temp dir");
    let mut cfg = smoke(60);
    if !sets.is_empty() {
        let mut o = vec![Override::parse_cli("train.epochs=60").expect("override")];
        o.extend(
            sets.iter()
                .map(|s| Override::parse_cli(s).expect("override")),
        );
        cfg = RunConfig::load(&repo().join("scenarios/smoke.toml"), &o).expect("smoke scenario");
    }
    run(&cfg, policy, 7, tmp.path());
    let update = std::env::var_os("UPDATE_GOLDEN").is_some();
    for file in ["metrics.csv", "eval.csv"] {
        let got = std::fs::read_to_string(tmp.path().join(file)).expect("run output");
        let golden = repo()
            .join("tests/golden")
            .join(format!("smoke__{label}__s7"))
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

/// VDN (MARL.md) with quantum agents: `train.algorithm = "vdn"`.
#[test]
fn smoke_vdn_quantum_curves_match_golden() {
    check_golden_of("vdn-quantum", PolicyKind::QUANTUM, &["train.algorithm=vdn"]);
}

/// QMIX (MARL.md) with quantum agents and the classical mixer: `train.algorithm = "qmix"`.
#[test]
fn smoke_qmix_quantum_curves_match_golden() {
    check_golden_of(
        "qmix-quantum",
        PolicyKind::QUANTUM,
        &["train.algorithm=qmix"],
    );
}

/// IPPO (MARL.md) with quantum actors and per-agent quantum critics: `train.algorithm =
/// "ippo"`, every `[ppo]` constant its default.
#[test]
fn smoke_ippo_quantum_curves_match_golden() {
    check_golden_of(
        "ippo-quantum",
        PolicyKind::QUANTUM,
        &["train.algorithm=ippo"],
    );
}

/// MAPPO (MARL.md) with quantum actors and the centralised quantum critic on `state()`:
/// `train.algorithm = "mappo"`.
#[test]
fn smoke_mappo_quantum_curves_match_golden() {
    check_golden_of(
        "mappo-quantum",
        PolicyKind::QUANTUM,
        &["train.algorithm=mappo"],
    );
}

/// The support rate of every greedy evaluation of the run in `dir` (`eval.csv`), in epoch
/// order.
fn eval_support(dir: &Path) -> Vec<f64> {
    let rows = trainer::read_eval(dir).expect("eval.csv");
    rows.iter()
        .map(|r| r.get("support_rate").expect("support_rate column"))
        .collect()
}

/// Training-time support (`metrics.csv`) moves with ε as exploration decays, so learning is
/// judged on the greedy evaluations: the first (epoch 19, ten epochs past warmup) against the
/// last (epoch 199), and the last against the random controller's.
#[test]
fn greedy_evaluation_improves_over_a_longer_smoke_run() {
    let cfg = smoke(200);
    let tmp = tempfile::tempdir().expect("temp dir");
    let random_dir = tmp.path().join("random");
    run(&cfg, PolicyKind::Scripted("random"), 0, &random_dir);
    let random = *eval_support(&random_dir).last().expect("an evaluation");
    for policy in [PolicyKind::QUANTUM, PolicyKind::MLP] {
        let dir = tmp.path().join(policy.name());
        run(&cfg, policy, 0, &dir);
        let evals = eval_support(&dir);
        let (first, last) = (evals[0], evals[evals.len() - 1]);
        eprintln!("{policy}: greedy support {evals:?} (random {random})");
        assert!(
            last >= first + 0.1,
            "{policy}: last evaluation {last:.3} < first {first:.3} + 0.1"
        );
        assert!(
            last >= random + 0.1,
            "{policy}: last evaluation {last:.3} < random {random:.3} + 0.1"
        );
    }
}
