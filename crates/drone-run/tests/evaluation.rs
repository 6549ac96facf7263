//! Evaluation of drone runs: held-out layouts, evaluation and controller streams, saved runs
//! evaluated again (deployed under noise), scripted policies, and shot-noise runs that resume
//! identically.

use std::path::Path;

use drone_env::DroneEnv;
use drone_run::{Override, PolicyKind, RunConfig};
use trainer::{RunOutcome, TrainError};

mod common;
use common::{finished, opts, read, resume, run, short, stop_at};

/// The nominal scenario, shortened (fixed layout: it has held-out layouts).
fn nominal_short(extra: &[&str]) -> RunConfig {
    let sets = [
        "train.epochs=4",
        "train.warmup=40",
        "train.eval_every=2",
        "eval.held_out_layouts=3",
    ];
    common::scenario("nominal", &sets, extra)
}

#[test]
fn every_evaluation_also_runs_on_held_out_layouts() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = nominal_short(&[]);
    let s = finished(run(
        &cfg,
        PolicyKind::Scripted("greedy"),
        tmp.path(),
        opts(1),
    ));
    let eval = trainer::read_eval(tmp.path()).expect("eval");
    assert_eq!(
        eval[0].columns.to_vec(),
        [
            "support_rate",
            "qos",
            "reward",
            "post_failure_support",
            "held_out_support_rate",
            "held_out_qos",
            "held_out_reward",
            "held_out_post_failure_support"
        ]
    );
    let held = s.held_out.clone().expect("held-out summary");
    assert_eq!(
        held.layouts.keys().collect::<Vec<_>>(),
        ["users.seed=1000", "users.seed=1001", "users.seed=1002"]
    );
    // each layout evaluated on its own: the greedy controller on a fresh environment of that
    // layout, one episode (deterministic resets and controller)
    let mut per_layout = Vec::new();
    for users_seed in 1000..1003 {
        let mut sc = cfg.env.clone();
        sc.users.seed = users_seed;
        let mut env = DroneEnv::new(sc, 0).expect("env");
        let mut c = drone_env::Greedy::new();
        let seed = trainer::evaluation_seeds(cfg.train.eval_seed, 1)[0];
        let st = drone_env::run_episode(&mut env, &mut c, Some(seed)).expect("episode");
        let name = format!("users.seed={users_seed}");
        assert_eq!(
            held.layouts[&name]["support_rate"],
            st.mean_support_rate(),
            "{name}"
        );
        per_layout.push(st.mean_support_rate());
    }
    let mean = per_layout.iter().sum::<f64>() / 3.0;
    assert_eq!(held.mean["support_rate"], mean);
    assert_eq!(
        eval.last().and_then(|r| r.get("held_out_support_rate")),
        Some(mean)
    );
    // the training layout's numbers are not the held-out ones
    assert_ne!(s.metric("support_rate"), Some(mean));
    // a training run on a layout inside the held-out set is refused, naming the key; the
    // configuration itself (e.g. a bare environment on a held-out layout) is valid
    let o = [Override::parse_cli("env.users.seed=1001").expect("o")];
    let held_out_layout = RunConfig::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/nominal.toml"),
        &o,
    )
    .expect("a configuration on a held-out layout loads");
    let e = held_out_layout
        .resolve(PolicyKind::QUANTUM)
        .expect_err("training inside the held-out set");
    assert_eq!(e.key.as_deref(), Some("env.users.seed"), "{e}");
    let dir = tmp.path().join("held-out-layout");
    let e = run(&held_out_layout, PolicyKind::MLP, &dir, opts(1)).expect_err("refused");
    assert!(e.to_string().contains("held-out layouts"), "{e}");
    // explicit user positions have none, and say so
    let smoke = finished(run(
        &short(&[]),
        PolicyKind::Scripted("greedy"),
        &tmp.path().join("s"),
        opts(1),
    ));
    assert!(smoke.held_out.is_none());
    assert!(smoke.held_out_note.is_some_and(|n| n.contains("explicit")));
}

#[test]
fn evaluation_seeds_come_from_stream_one_and_controllers_from_their_own_stream() {
    // TRAINING.md: the evaluation stream is stream 1 of the evaluation seed
    let seeds = trainer::evaluation_seeds(1_000_000, 3);
    assert_ne!(seeds, vec![1_000_000, 1_000_001, 1_000_002]);
    let mut rng = mdrl::stream_rng(1_000_000, 1);
    let want: Vec<u64> = (0..3).map(|_| rand::RngCore::next_u64(&mut rng)).collect();
    assert_eq!(seeds, want);
    // a recorded evaluation episode was reset with the first of them
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = nominal_short(&["train.epochs=2", "eval.held_out_layouts=0"]);
    finished(run(
        &cfg,
        PolicyKind::Scripted("random"),
        tmp.path(),
        opts(1),
    ));
    let eps = trainer::load_episodes::<drone_env::EpisodeRecord>(tmp.path()).expect("episodes");
    let first = trainer::evaluation_seeds(cfg.train.eval_seed, 1)[0];
    assert_eq!(eps[0].1.seed, Some(first));
    // the random controller of an evaluation episode does not replay the episode's stream
    for s in [0u64, 7, first] {
        assert_ne!(trainer::controller_seed(s), s);
    }
}

#[test]
fn evaluate_run_labels_its_row_like_eval_csv() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&[]);
    finished(run(&cfg, PolicyKind::MLP, tmp.path(), opts(1)));
    let last = trainer::read_eval(tmp.path()).expect("eval");
    let rep = drone_run::evaluate_run(tmp.path(), 2).expect("evaluate");
    assert_eq!(Some(rep.row.epoch), last.last().map(|r| r.epoch));
    assert_eq!(
        rep.row.get("support_rate"),
        last.last().and_then(|r| r.get("support_rate"))
    );
}

#[test]
fn greedy_replan_is_a_policy_of_runs_and_sweeps() {
    let k: PolicyKind = "greedy_replan".parse().expect("greedy_replan");
    assert_eq!(k, PolicyKind::Scripted("greedy_replan"));
    assert!(!k.learns());
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = nominal_short(&["eval.held_out_layouts=0"]);
    let s = finished(run(&cfg, k, tmp.path(), opts(1)));
    assert_eq!(s.policy, "greedy_replan");
    let sweep = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/paper.toml"),
    )
    .expect("paper.toml");
    assert!(sweep.contains("\"greedy_replan\""));
}

#[test]
fn a_noiselessly_trained_policy_is_evaluated_under_noise() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&["train.epochs=20"]);
    finished(run(&cfg, PolicyKind::QUANTUM, tmp.path(), opts(1)));
    let clean = drone_run::evaluate_run(tmp.path(), 1).expect("noiseless");
    let same = drone_run::evaluate_run_with(tmp.path(), 1, &[]).expect("no overrides");
    assert_eq!(clean, same);
    let noisy = |p: &str| {
        let o = [
            Override::parse_cli(&format!("policy.quantum.noise.depolarizing={p}"))
                .expect("override"),
        ];
        drone_run::evaluate_run_with(tmp.path(), 1, &o).expect("noisy evaluation")
    };
    // p = 0 is the noiseless circuit (NOISE.md): the same greedy episode
    assert_eq!(
        noisy("0.0").row.get("support_rate"),
        clean.row.get("support_rate")
    );
    // a strongly noisy deployment (the density-matrix path) still evaluates the same
    // parameters: a support rate in [0, 1]
    let mixed = noisy("0.75").row.get("support_rate").expect("support");
    assert!((0.0..=1.0).contains(&mixed), "{mixed}");
    // the run folder is untouched and still the same run
    let again = drone_run::evaluate_run(tmp.path(), 1).expect("again");
    assert_eq!(again, clean);
    // a bad override is a configuration error naming the key
    let o = [Override::parse_cli("policy.quantum.noise.depolarizing=2.0").expect("o")];
    match drone_run::evaluate_run_with(tmp.path(), 1, &o) {
        Err(TrainError::Config(e)) => assert!(e.to_string().contains("depolarizing"), "{e}"),
        other => panic!("expected a configuration error, got {other:?}"),
    }
}

/// A run of `kind` with 16 shots: resumed after epoch 10 and run with 2 threads, it equals the
/// whole 1-thread run (metrics, evaluations, checkpoint); and shots change the training (the
/// sampled ⟨Z⟩ is not the exact one).
fn check_shots_resume_identically(kind: PolicyKind) {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&["policy.quantum.shots=16", "train.epochs=20"]);
    let (whole, parts, two) = (
        tmp.path().join("w"),
        tmp.path().join("p"),
        tmp.path().join("t"),
    );
    finished(run(&cfg, kind, &whole, opts(1)));
    finished(run(&cfg, kind, &two, opts(2)));
    assert!(matches!(
        run(&cfg, kind, &parts, stop_at(10)),
        Ok(RunOutcome::Interrupted { epoch: 10, .. })
    ));
    finished(run(&cfg, kind, &parts, resume()));
    for f in ["metrics.csv", "eval.csv", "checkpoint/state.bin"] {
        assert_eq!(read(whole.join(f)), read(parts.join(f)), "resumed {f}");
        assert_eq!(read(whole.join(f)), read(two.join(f)), "2 threads {f}");
    }
    let exact = tmp.path().join("exact");
    finished(run(&short(&["train.epochs=20"]), kind, &exact, opts(1)));
    assert_ne!(
        read(whole.join("metrics.csv")),
        read(exact.join("metrics.csv"))
    );
}

#[test]
fn qmacn_with_finite_shots_resumes_identically_and_ignores_thread_count() {
    // the actors' and the quantum critic's shot generators are seeded per network and
    // checkpointed
    check_shots_resume_identically(PolicyKind::QMACN_QUANTUM);
}

#[test]
fn training_with_finite_shots_resumes_identically_and_ignores_thread_count() {
    check_shots_resume_identically(PolicyKind::QUANTUM);
}
