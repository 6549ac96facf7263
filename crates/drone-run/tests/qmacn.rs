//! QMACN end to end on `scenarios/smoke.toml`: it learns (quantum and MLP actors, 3 seeds),
//! a run is a pure function of its inputs (1 vs 2 threads, resume after interruption), and
//! summaries report actor and critic parameter counts.

use std::path::Path;

use drone_run::{Override, PolicyKind, RunConfig};
use trainer::{RunOptions, RunOutcome, TrainError};

mod common;
use common::{finished, opts, read, resume, smoke, smoke_path, stop_at};

fn run(
    cfg: &RunConfig,
    kind: PolicyKind,
    seed: u64,
    dir: &Path,
    o: RunOptions,
) -> Result<RunOutcome, TrainError> {
    drone_run::run_training(cfg, kind, seed, dir, o, &mut [])
}

/// A short smoke run: 30 epochs, checkpoints and evaluations every 10.
fn short(extra: &[&str]) -> RunConfig {
    let mut sets = vec![
        "train.epochs=30",
        "train.checkpoint_every=10",
        "train.eval_every=10",
        "qmacn.target_every_epochs=4",
    ];
    sets.extend_from_slice(extra);
    smoke(&sets)
}

const FILES: [&str; 3] = ["metrics.csv", "eval.csv", "checkpoint/state.bin"];

#[test]
fn same_seed_same_bytes_with_one_and_two_threads() {
    let tmp = tempfile::tempdir().expect("tmp");
    for kind in [PolicyKind::QMACN_QUANTUM, PolicyKind::QMACN_MLP] {
        let cfg = short(&[]);
        let a = tmp.path().join(format!("{kind}-1"));
        let b = tmp.path().join(format!("{kind}-2"));
        finished(run(&cfg, kind, 7, &a, opts(1)));
        finished(run(&cfg, kind, 7, &b, opts(2)));
        for f in FILES {
            assert_eq!(
                read(a.join(f)),
                read(b.join(f)),
                "{kind} {f}: 1 vs 2 threads"
            );
        }
        // the statistics are declared columns, filled every epoch
        let m = trainer::read_metrics(&a).expect("metrics");
        assert_eq!(m.len(), 30);
        for col in [
            "critic_loss",
            "actor_loss",
            "entropy",
            "mean_abs_td",
            "initial_value",
        ] {
            assert!(
                m.iter().all(|r| r.get(col).is_some_and(f64::is_finite)),
                "{kind}: column {col}"
            );
        }
        // entropy of a softmax over the drone actions is within [0, ln A]
        let ln_a = (drone_env::ACTION_COUNT as f64).ln();
        assert!(
            m.iter()
                .filter_map(|r| r.get("entropy"))
                .all(|h| (0.0..=ln_a + 1e-12).contains(&h))
        );
    }
}

#[test]
fn resumed_run_is_identical_to_an_uninterrupted_one() {
    let tmp = tempfile::tempdir().expect("tmp");
    for kind in [PolicyKind::QMACN_QUANTUM, PolicyKind::QMACN_MLP] {
        let cfg = short(&[]);
        let whole = tmp.path().join(format!("{kind}-whole"));
        let parts = tmp.path().join(format!("{kind}-parts"));
        let s_whole = finished(run(&cfg, kind, 7, &whole, opts(1)));
        // interrupted after epoch 15 (between checkpoints, mid target period), then resumed
        assert_eq!(
            run(&cfg, kind, 7, &parts, stop_at(15)).expect("run"),
            RunOutcome::Interrupted {
                epoch: 15,
                checkpoint: Some(parts.join("checkpoint").join("state.bin"))
            }
        );
        let s_parts = finished(run(&cfg, kind, 7, &parts, resume()));
        for f in FILES {
            assert_eq!(read(whole.join(f)), read(parts.join(f)), "{kind} {f}");
        }
        assert_eq!(s_whole.final_metrics, s_parts.final_metrics);
        // evaluate_run on the final parameters reproduces the final evaluation
        let rep = drone_run::evaluate_run(&whole, cfg.train.eval_episodes).expect("evaluate_run");
        assert_eq!(rep.row.get("support_rate"), s_whole.metric("support_rate"));
    }
}

#[test]
fn summary_reports_actor_and_critic_parameter_counts() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&["train.epochs=1"]);
    // smoke: N = 2, D = 3N + 4 = 10, A = 5, state 3N + 16 = 22
    let q = finished(run(
        &cfg,
        PolicyKind::QMACN_QUANTUM,
        7,
        &tmp.path().join("q"),
        opts(1),
    ));
    // actor: 5 qubits, ceil(10 / 5) = 2 re-uploads × (15 U3 + 15 CU3 angles) = 60, head 2·5
    assert_eq!(q.param_counts["actor"].quantum, 60);
    assert_eq!(q.param_counts["actor"].classical, 10);
    // critic: 4 qubits, ceil(22 / 4) = 6 re-uploads × (12 + 12) = 144 angles, w (4) and b
    assert_eq!(q.param_counts["critic"].quantum, 144);
    assert_eq!(q.param_counts["critic"].classical, 5);
    assert_eq!(q.networks, 2);
    let m = finished(run(
        &cfg,
        PolicyKind::QMACN_MLP,
        7,
        &tmp.path().join("m"),
        opts(1),
    ));
    // actor: smoke's [32, 32] MLP, 10·32+32 + 32·32+32 + 32·5+5 = 1573
    assert_eq!(m.param_counts["actor"].classical, 1573);
    // critic: [64, 64], 22·64+64 + 64·64+64 + 64+1 = 5697
    assert_eq!(m.param_counts["critic"].classical, 5697);
    assert_eq!(m.param_counts["critic"].quantum, 0);
}

#[test]
fn qmacn_keys_are_validated_and_named() {
    for (set, key) in [
        ("qmacn.beta=0", "qmacn.beta"),
        ("qmacn.entropy_coef=-1", "qmacn.entropy_coef"),
        ("qmacn.target_every_epochs=0", "qmacn.target_every_epochs"),
        ("qmacn.updates_per_epoch=0", "qmacn.updates_per_epoch"),
        ("qmacn.critic.qubits=0", "qmacn.critic.qubits"),
        ("qmacn.critic.learning_rate=0", "qmacn.critic.learning_rate"),
        (
            "qmacn.critic.mlp_learning_rate=-1",
            "qmacn.critic.mlp_learning_rate",
        ),
        ("qmacn.critic.hidden=[0]", "qmacn.critic.hidden"),
        ("qmacn.critic.bogus=1", "qmacn.critic.bogus"),
    ] {
        let o = Override::parse_cli(set).expect("override");
        let e = RunConfig::load(&smoke_path(), &[o]).expect_err(set);
        assert_eq!(e.key.as_deref(), Some(key), "{set}: {e}");
    }
    // per-drone actors only
    let cfg = smoke(&["train.parameter_sharing=true"]);
    let e = cfg.resolve(PolicyKind::QMACN_MLP).expect_err("sharing");
    assert_eq!(e.key.as_deref(), Some("train.parameter_sharing"));
    assert!(cfg.resolve(PolicyKind::MLP).is_ok());
    // train.algorithm = "qmacn" with a network QMACN cannot read as logits
    let cfg = smoke(&["train.algorithm=qmacn"]);
    assert!(cfg.resolve(PolicyKind::MLP_SMALL).is_err());
    assert!(cfg.resolve(PolicyKind::QUANTUM).is_ok());
}

#[test]
fn names_parse_and_identities_cover_the_qmacn_section_only_for_qmacn_runs() {
    assert_eq!(
        "qmacn-quantum".parse::<PolicyKind>().ok(),
        Some(PolicyKind::QMACN_QUANTUM)
    );
    assert_eq!(
        "qmacn-mlp".parse::<PolicyKind>().ok(),
        Some(PolicyKind::QMACN_MLP)
    );
    let base = smoke(&[]);
    let edited = smoke(&["qmacn.entropy_coef=0.5"]);
    for kind in PolicyKind::every().filter(|k| !matches!(k, PolicyKind::Qmacn(_))) {
        assert_eq!(
            base.hash_for(kind).ok(),
            edited.hash_for(kind).ok(),
            "{kind}"
        );
    }
    for kind in [PolicyKind::QMACN_QUANTUM, PolicyKind::QMACN_MLP] {
        assert_ne!(
            base.hash_for(kind).ok(),
            edited.hash_for(kind).ok(),
            "{kind}"
        );
    }
    // qmacn-quantum depends on [policy.quantum] (actors and critic layers), not [policy.mlp]
    let q_edit = smoke(&["policy.quantum.learning_rate=0.5"]);
    let m_edit = smoke(&["policy.mlp.learning_rate=0.5"]);
    let q = PolicyKind::QMACN_QUANTUM;
    let m = PolicyKind::QMACN_MLP;
    assert_ne!(base.hash_for(q).ok(), q_edit.hash_for(q).ok());
    assert_eq!(base.hash_for(q).ok(), m_edit.hash_for(q).ok());
    assert_ne!(base.hash_for(m).ok(), m_edit.hash_for(m).ok());
    assert_eq!(base.hash_for(m).ok(), q_edit.hash_for(m).ok());
    // train.algorithm = "qmacn" makes the paper's names QMACN runs, covering [qmacn]
    let alg = smoke(&["train.algorithm=qmacn"]);
    let alg_edited = smoke(&["train.algorithm=qmacn", "qmacn.entropy_coef=0.5"]);
    assert_ne!(
        alg.hash_for(PolicyKind::QUANTUM).ok(),
        alg_edited.hash_for(PolicyKind::QUANTUM).ok()
    );
}

#[test]
fn train_algorithm_qmacn_runs_qmacn_under_the_papers_name() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&["train.epochs=2", "train.algorithm=qmacn"]);
    let s = finished(run(
        &cfg,
        PolicyKind::QUANTUM,
        7,
        &tmp.path().join("q"),
        opts(1),
    ));
    assert_eq!(
        (s.policy.as_str(), s.algorithm.as_str()),
        ("quantum", "qmacn")
    );
    assert!(s.param_counts.contains_key("critic"));
    // the same run under the QMACN name (same networks, same seed streams): same curves
    let cfg2 = short(&["train.epochs=2"]);
    let dir2 = tmp.path().join("qq");
    finished(run(&cfg2, PolicyKind::QMACN_QUANTUM, 7, &dir2, opts(1)));
    assert_eq!(
        read(tmp.path().join("q/metrics.csv")),
        read(dir2.join("metrics.csv"))
    );
}

fn support(s: &trainer::RunSummary) -> f64 {
    s.metric("support_rate").unwrap_or(f64::NAN)
}

/// The smoke scenario as the learning test runs it (see `learning_on_smoke_*`).
fn learning_cfg() -> RunConfig {
    smoke(&[])
}

/// QMACN.md's learning criteria on `smoke`: final greedy support above the random
/// controller's + 0.1 on 3 seeds, asserted here; above the best constant action's + 0.05,
/// which follows from it because no constant action serves anyone on `smoke`
/// (`runs.rs`: `smoke_is_built_so_that_no_constant_action_serves_anyone`).
fn check_learns(kind: PolicyKind) {
    let cfg = learning_cfg();
    let tmp = tempfile::tempdir().expect("tmp");
    let random = support(&finished(run(
        &cfg,
        PolicyKind::Scripted("random"),
        0,
        &tmp.path().join("random"),
        opts(1),
    )));
    for seed in [0, 1, 2] {
        let dir = tmp.path().join(format!("{kind}-{seed}"));
        let s = finished(run(&cfg, kind, seed, &dir, opts(2)));
        assert_eq!(s.algorithm, "qmacn");
        eprintln!(
            "{kind} seed {seed}: support {} (random {random})",
            support(&s)
        );
        assert!(
            support(&s) >= random + 0.1,
            "{kind} seed {seed}: {} vs random {random}",
            support(&s)
        );
    }
}

#[test]
fn learning_on_smoke_qmacn_quantum_beats_random() {
    check_learns(PolicyKind::QMACN_QUANTUM);
}

#[test]
fn learning_on_smoke_qmacn_mlp_beats_random() {
    check_learns(PolicyKind::QMACN_MLP);
}
