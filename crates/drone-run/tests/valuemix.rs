//! VDN and QMIX end to end on `scenarios/smoke.toml`: a run is a pure function of its inputs
//! (1 vs 2 threads, resume after interruption, with quantum and MLP agents and with one-hot
//! parameter sharing), summaries report agent and mixer parameter counts, the `[vdn]` /
//! `[qmix]` keys and the sharing keys are validated and named, and identities cover `[vdn]`
//! and `[qmix]` only for runs of that algorithm.

use drone_run::{Override, PolicyKind, RunConfig, run_training};

mod common;
use common::{
    finished, opts, resumed_equals_whole, same_bytes_on_one_and_two_threads, short, smoke,
    smoke_path,
};

/// The cases: (algorithm, network, extra overrides).
const CASES: [(&str, PolicyKind, &[&str]); 5] = [
    ("vdn", PolicyKind::QUANTUM, &[]),
    ("vdn", PolicyKind::MLP, &[]),
    ("qmix", PolicyKind::QUANTUM, &[]),
    ("qmix", PolicyKind::MLP, &[]),
    ("qmix", PolicyKind::MLP, &["train.share_parameters=true"]),
];

fn config(algorithm: &str, extra: &[&str]) -> RunConfig {
    let alg = format!("train.algorithm={algorithm}");
    let mut sets = vec![alg.as_str()];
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
        // the statistics are declared columns, finite once the buffer is past warmup
        // (40 transitions: epoch 2 of 20 steps each)
        let m = trainer::read_metrics(&a).expect("metrics");
        let mut cols = vec!["td_loss", "epsilon", "grad_norm", "q_tot"];
        if alg == "qmix" {
            cols.push("mixer_grad_norm");
        }
        for col in cols {
            assert!(
                m[2..]
                    .iter()
                    .all(|r| r.get(col).is_some_and(f64::is_finite)),
                "{alg} {kind}: column {col}"
            );
        }
    }
}

#[test]
fn resumed_run_is_identical_to_an_uninterrupted_one() {
    let tmp = tempfile::tempdir().expect("tmp");
    // interrupted after epoch 15 (between checkpoints), then resumed
    for (k, (alg, kind, extra)) in CASES.into_iter().enumerate() {
        let what = format!("{alg} {kind} {extra:?}");
        let dir = tmp.path().join(k.to_string());
        resumed_equals_whole(&config(alg, extra), kind, &dir, 15, &what);
    }
}

#[test]
fn summaries_report_agent_and_mixer_parameter_counts() {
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
    // smoke: N = 2, D = 3N + 4 = 10, A = 5, state 3N + 16 = 22; smoke's MLP is [32, 32]
    let v = run("vdn", PolicyKind::MLP, &[], "v");
    assert_eq!(v.param_counts["actor"].classical, 1573);
    assert!(!v.param_counts.contains_key("mixer"), "VDN's sum has none");
    assert_eq!(v.networks, 2);
    let q = run("qmix", PolicyKind::QUANTUM, &[], "q");
    // QMIX's mixer, E = 32, hypernetworks [64] on 22 inputs:
    // H₁ 22·64+64 + 64·(2·32)+64 = 5632, B₁ 22·32+32 = 736, H₂ 22·64+64 + 64·32+32 = 3552,
    // V 22·32+32 + 32+1 = 769; 10 689 classical parameters
    assert_eq!(q.param_counts["mixer"].classical, 10_689);
    assert_eq!(q.param_counts["mixer"].quantum, 0);
    assert_eq!(q.param_counts["actor"].quantum, 60);
    // one shared MLP on D + N = 12 inputs: 12·32+32 + 32·32+32 + 32·5+5 = 1637
    let s = run(
        "qmix",
        PolicyKind::MLP,
        &["train.share_parameters=true"],
        "s",
    );
    assert_eq!(s.param_counts["actor (shared)"].classical, 1637);
    assert_eq!(s.networks, 1);
}

#[test]
fn value_mix_keys_are_validated_and_named() {
    for (set, key) in [
        ("qmix.embed_dim=0", "qmix.embed_dim"),
        ("qmix.hypernet_hidden=[0]", "qmix.hypernet_hidden"),
        ("qmix.learning_rate=0", "qmix.learning_rate"),
        ("qmix.bogus=1", "qmix.bogus"),
        ("vdn.bogus=1", "vdn.bogus"),
    ] {
        let o = Override::parse_cli(set).expect("override");
        let e = RunConfig::load(&smoke_path(), &[o]).expect_err(set);
        assert_eq!(e.key.as_deref(), Some(key), "{set}: {e}");
    }
    // one-hot sharing is VDN's and QMIX's; the paper's sharing is the paper loop's
    let cfg = smoke(&["train.share_parameters=true"]);
    let e = cfg.resolve(PolicyKind::MLP).expect_err("qmdrl");
    assert_eq!(e.key.as_deref(), Some("train.share_parameters"), "{e}");
    let cfg = smoke(&["train.algorithm=vdn", "train.parameter_sharing=true"]);
    let e = cfg.resolve(PolicyKind::MLP).expect_err("vdn");
    assert_eq!(e.key.as_deref(), Some("train.parameter_sharing"), "{e}");
    let cfg = smoke(&["train.algorithm=qmix", "train.share_parameters=true"]);
    assert!(cfg.resolve(PolicyKind::QUANTUM).is_ok());
    assert!(cfg.resolve(PolicyKind::MLP_SMALL).is_ok());
}

#[test]
fn identities_cover_vdn_and_qmix_sections_only_for_their_runs() {
    let kinds = [PolicyKind::QUANTUM, PolicyKind::MLP];
    for (alg, edit) in [("vdn", "vdn.double_q=true"), ("qmix", "qmix.embed_dim=8")] {
        let set = format!("train.algorithm={alg}");
        for kind in kinds {
            // the paper's runs and QMACN's do not change with the section
            for other in ["qmdrl", "qmacn"] {
                let o = format!("train.algorithm={other}");
                assert_eq!(
                    smoke(&[&o]).hash_for(kind).ok(),
                    smoke(&[&o, edit]).hash_for(kind).ok(),
                    "{other} {kind} under {edit}"
                );
            }
            assert_ne!(
                smoke(&[&set]).hash_for(kind).ok(),
                smoke(&[&set, edit]).hash_for(kind).ok(),
                "{alg} {kind}"
            );
        }
    }
    // a scripted controller trains nothing: one identity under any algorithm, the default's
    let greedy = PolicyKind::scripted("greedy").expect("greedy");
    for alg in ["vdn", "qmix", "qmacn"] {
        let set = format!("train.algorithm={alg}");
        assert_eq!(
            smoke(&[&set]).hash_for(greedy).ok(),
            smoke(&[]).hash_for(greedy).ok(),
            "greedy under {alg}"
        );
    }
    // share_parameters = false is not written: existing identities are unchanged by the key
    let cfg = smoke(&[]);
    let text = cfg.to_toml_string().expect("toml");
    assert!(!text.contains("share_parameters"), "{text}");
    let shared = smoke(&["train.algorithm=qmix", "train.share_parameters=true"]);
    assert!(
        shared
            .to_toml_string()
            .expect("toml")
            .contains("share_parameters = true")
    );
}
