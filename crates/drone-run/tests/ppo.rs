//! IPPO and MAPPO end to end on `scenarios/smoke.toml`: a run is a pure function of its inputs
//! (1 vs 2 threads, resume after interruption, quantum and MLP actors, quantum and MLP critics,
//! one-hot parameter sharing), MAPPO learns `smoke` (its greedy support beats the random
//! controller's by 0.1), summaries report actor and critic parameter counts, the `[ppo]` keys
//! are validated and named, and identities cover `[ppo]` only for IPPO's and MAPPO's runs.

use drone_run::{Override, PolicyKind, RunConfig, run_training};

mod common;
use common::{
    finished, opts, resumed_equals_whole, same_bytes_on_one_and_two_threads, short, smoke,
    smoke_path,
};

/// The cases: (algorithm, network, extra overrides). Rollouts of 50 steps end inside
/// episodes (20 steps each) and checkpoints fall inside rollouts.
const CASES: [(&str, PolicyKind, &[&str]); 5] = [
    ("mappo", PolicyKind::QUANTUM, &[]),
    ("ippo", PolicyKind::QUANTUM, &[]),
    ("mappo", PolicyKind::MLP, &["ppo.critic.network=quantum"]),
    ("ippo", PolicyKind::MLP, &["train.share_parameters=true"]),
    (
        "mappo",
        PolicyKind::QUANTUM,
        &["train.share_parameters=true", "ppo.critic.network=mlp"],
    ),
];

fn config(algorithm: &str, extra: &[&str]) -> RunConfig {
    let alg = format!("train.algorithm={algorithm}");
    let mut sets = vec![
        alg.as_str(),
        "ppo.rollout_steps=50",
        "ppo.epochs=3",
        "ppo.minibatches=2",
    ];
    sets.extend_from_slice(extra);
    short(&sets)
}

#[test]
fn same_seed_same_bytes_with_one_and_two_threads() {
    let tmp = tempfile::tempdir().expect("tmp");
    for (k, (alg, kind, extra)) in CASES.into_iter().enumerate() {
        let cfg = config(alg, extra);
        let what = format!("{alg} {kind} {extra:?}");
        let dir = tmp.path().join(k.to_string());
        let s = same_bytes_on_one_and_two_threads(&cfg, kind, &dir, &what);
        assert_eq!(s.algorithm, alg);
        let a = dir.join("1");
        // the statistics are declared columns, finite in the epochs an update ends (epoch 2
        // holds steps 41–60, the first update at step 50)
        let m = trainer::read_metrics(&a).expect("metrics");
        for col in [
            "actor_loss",
            "critic_loss",
            "entropy",
            "clip_fraction",
            "approx_kl",
        ] {
            assert!(
                m[2].get(col).is_some_and(f64::is_finite),
                "{alg} {kind}: column {col} at epoch 2"
            );
            assert!(
                m[0].get(col).is_some_and(f64::is_nan),
                "{alg} {kind}: no update in epoch 0"
            );
        }
    }
}

#[test]
fn resumed_run_is_identical_to_an_uninterrupted_one() {
    let tmp = tempfile::tempdir().expect("tmp");
    // interrupted after epoch 15 (320 steps: 20 of the seventh rollout recorded), resumed
    for (k, (alg, kind, extra)) in CASES.into_iter().enumerate() {
        let what = format!("{alg} {kind} {extra:?}");
        let dir = tmp.path().join(k.to_string());
        resumed_equals_whole(&config(alg, extra), kind, &dir, 15, &what);
    }
}

/// The support rate of the last greedy evaluation of the run in `dir`.
fn last_support(dir: &std::path::Path) -> f64 {
    let rows = trainer::read_eval(dir).expect("eval.csv");
    rows.last()
        .and_then(|r| r.get("support_rate"))
        .expect("an evaluation")
}

#[test]
fn mappo_learns_smoke_above_random() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = smoke(&["train.algorithm=mappo", "train.epochs=200"]);
    let random = tmp.path().join("random");
    let greedy_random = PolicyKind::scripted("random").expect("random");
    finished(run_training(
        &cfg,
        greedy_random,
        0,
        &random,
        opts(1),
        &mut [],
    ));
    let random = last_support(&random);
    for kind in [PolicyKind::QUANTUM, PolicyKind::MLP] {
        let dir = tmp.path().join(kind.name());
        finished(run_training(&cfg, kind, 0, &dir, opts(1), &mut []));
        let evals: Vec<f64> = trainer::read_eval(&dir)
            .expect("eval.csv")
            .iter()
            .map(|r| r.get("support_rate").expect("support_rate"))
            .collect();
        eprintln!("mappo {kind}: greedy support {evals:?} (random {random})");
        let last = last_support(&dir);
        assert!(
            last >= random + 0.1,
            "mappo {kind}: last evaluation {last:.3} < random {random:.3} + 0.1"
        );
    }
}

#[test]
fn summaries_report_actor_and_critic_parameter_counts() {
    let tmp = tempfile::tempdir().expect("tmp");
    let run = |alg: &str, kind, extra: &[&str], dir: &str| {
        let cfg = config(alg, &[&["train.epochs=1"], extra].concat());
        finished(run_training(
            &cfg,
            kind,
            7,
            &tmp.path().join(dir),
            opts(1),
            &mut [],
        ))
    };
    // smoke: N = 2, D = 3N + 4 = 10, A = 5, state 3N + 16 = 22; smoke's MLP actor is [32, 32],
    // the MLP critic [64, 64] with one output
    let m = run("mappo", PolicyKind::MLP, &[], "m");
    assert_eq!(m.param_counts["actor"].classical, 1573);
    // 22·64+64 + 64·64+64 + 64·1+1 = 5697
    assert_eq!(m.param_counts["critic (centralised)"].classical, 5697);
    assert_eq!(m.networks, 2);
    // IPPO's critic on the observation: 10·64+64 + 64·64+64 + 65 = 4929
    let i = run("ippo", PolicyKind::MLP, &[], "i");
    assert_eq!(i.param_counts["critic"].classical, 4929);
    // the quantum critic on 4 qubits (quantum actors): the actor's 60 angles' layout on
    // 22 inputs, its readout 4 weights + 1 bias
    let q = run("mappo", PolicyKind::QUANTUM, &[], "q");
    assert_eq!(q.param_counts["actor"].quantum, 60);
    assert_eq!(q.param_counts["critic (centralised)"].classical, 5);
    // shared: one actor on D + N = 12 inputs (12·32+32 + 32·32+32 + 32·5+5 = 1637) and one
    // IPPO critic on 12 inputs (12·64+64 + 64·64+64 + 65 = 5057)
    let s = run(
        "ippo",
        PolicyKind::MLP,
        &["train.share_parameters=true"],
        "s",
    );
    assert_eq!(s.param_counts["actor (shared)"].classical, 1637);
    assert_eq!(s.param_counts["critic (shared)"].classical, 5057);
    assert_eq!(s.networks, 1);
}

#[test]
fn ppo_keys_are_validated_and_named() {
    for (set, key) in [
        ("ppo.clip=0", "ppo.clip"),
        ("ppo.gae_lambda=1.5", "ppo.gae_lambda"),
        ("ppo.gamma=-0.1", "ppo.gamma"),
        ("ppo.value_clip=0", "ppo.value_clip"),
        ("ppo.entropy_coef=-1", "ppo.entropy_coef"),
        ("ppo.epochs=0", "ppo.epochs"),
        ("ppo.minibatches=0", "ppo.minibatches"),
        ("ppo.rollout_steps=0", "ppo.rollout_steps"),
        (
            "ppo.value_loss={kind=\"huber\",delta=0}",
            "ppo.value_loss.delta",
        ),
        ("ppo.critic.hidden=[0]", "ppo.critic.hidden"),
        ("ppo.critic.qubits=0", "ppo.critic.qubits"),
        ("ppo.critic.network=\"classical\"", "ppo.critic.network"),
        ("ppo.bogus=1", "ppo.bogus"),
    ] {
        let o = Override::parse_cli(set).expect("override");
        let e = RunConfig::load(&smoke_path(), &[o]).expect_err(set);
        assert_eq!(e.key.as_deref(), Some(key), "{set}: {e}");
    }
    // "off" disables the value clip
    let cfg = smoke(&["ppo.value_clip=\"off\""]);
    assert_eq!(cfg.ppo.value_clip, f64::INFINITY);
    // a quantum critic that cannot be built (a CU3 ring on one qubit) is named, for MLP actors
    // too when asked for
    let cu3 = "policy.quantum.layer=\"cu3\"";
    let cfg = smoke(&["train.algorithm=mappo", "ppo.critic.qubits=1", cu3]);
    let e = cfg.resolve(PolicyKind::QUANTUM).expect_err("1 qubit");
    assert_eq!(e.key.as_deref(), Some("ppo.critic"), "{e}");
    assert!(
        cfg.resolve(PolicyKind::MLP).is_ok(),
        "the MLP critic has no qubits"
    );
    let cfg = smoke(&[
        "train.algorithm=ippo",
        "ppo.critic.qubits=1",
        "ppo.critic.network=quantum",
        cu3,
    ]);
    let e = cfg.resolve(PolicyKind::MLP).expect_err("quantum critic");
    assert_eq!(e.key.as_deref(), Some("ppo.critic"), "{e}");
    // one-hot sharing is theirs too; the paper's sharing is refused
    for alg in ["ippo", "mappo"] {
        let set = format!("train.algorithm={alg}");
        assert!(
            smoke(&[&set, "train.share_parameters=true"])
                .resolve(PolicyKind::QUANTUM)
                .is_ok()
        );
        let e = smoke(&[&set, "train.parameter_sharing=true"])
            .resolve(PolicyKind::MLP)
            .expect_err(alg);
        assert_eq!(e.key.as_deref(), Some("train.parameter_sharing"), "{e}");
    }
}

#[test]
fn identities_cover_the_ppo_section_only_for_its_runs() {
    let edit = "ppo.clip=0.1";
    for kind in [PolicyKind::QUANTUM, PolicyKind::MLP] {
        for other in ["qmdrl", "qmacn", "vdn", "qmix"] {
            let o = format!("train.algorithm={other}");
            assert_eq!(
                smoke(&[&o]).hash_for(kind).ok(),
                smoke(&[&o, edit]).hash_for(kind).ok(),
                "{other} {kind} under {edit}"
            );
        }
        for alg in ["ippo", "mappo"] {
            let set = format!("train.algorithm={alg}");
            assert_ne!(
                smoke(&[&set]).hash_for(kind).ok(),
                smoke(&[&set, edit]).hash_for(kind).ok(),
                "{alg} {kind}"
            );
        }
    }
    let greedy = PolicyKind::scripted("greedy").expect("greedy");
    assert_eq!(
        smoke(&["train.algorithm=mappo"]).hash_for(greedy).ok(),
        smoke(&[]).hash_for(greedy).ok()
    );
}
