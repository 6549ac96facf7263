//! One grammar for what a run is: a network trained by an algorithm, or a scripted controller
//! named by the environment — resolved once into a `RunSpec`; today's names keep working.

use std::path::Path;

use drone_env::DroneEnv;
use drone_run::{Network, Override, PolicyKind, RunConfig, RunWhat};
use marl_env::TrainEnv;
use trainer::AlgorithmKind;

fn smoke(sets: &[&str]) -> RunConfig {
    let o: Vec<Override> = sets
        .iter()
        .map(|s| Override::parse_cli(s).expect("override"))
        .collect();
    RunConfig::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/smoke.toml"),
        &o,
    )
    .expect("smoke")
}

#[test]
fn both_separator_spellings_name_one_policy_and_keep_the_historical_label() {
    for (given, label) in [
        ("mlp-small", "mlp-small"),
        ("mlp_small", "mlp-small"),
        ("greedy_replan", "greedy_replan"),
        ("greedy-replan", "greedy_replan"),
        ("qmacn-quantum", "qmacn-quantum"),
        ("qmacn_mlp", "qmacn-mlp"),
    ] {
        let k: PolicyKind = given.parse().unwrap_or_else(|e| panic!("{given}: {e}"));
        assert_eq!(k.name(), label, "{given}");
    }
}

#[test]
fn scripted_names_come_from_the_environment() {
    let scripted: Vec<&str> = PolicyKind::every()
        .filter_map(|k| match k {
            PolicyKind::Scripted(n) => Some(n),
            _ => None,
        })
        .collect();
    assert_eq!(scripted, DroneEnv::scripted_names());
    for name in DroneEnv::scripted_names() {
        let k: PolicyKind = name.parse().expect("scripted");
        assert!(!k.learns());
        assert_eq!(
            smoke(&[]).resolve(k).expect("spec").what,
            RunWhat::Scripted(name)
        );
    }
}

#[test]
fn an_unknown_policy_is_an_error_listing_every_accepted_name() {
    let e = "classical".parse::<PolicyKind>().expect_err("unknown");
    let m = e.to_string();
    for name in ["quantum", "mlp", "mlp-small", "qmacn-quantum", "qmacn-mlp"]
        .iter()
        .chain(DroneEnv::scripted_names())
    {
        assert!(m.contains(name), "{m} lacks {name}");
    }
    assert!(m.contains("train.algorithm"), "{m}");
}

#[test]
fn a_network_is_trained_by_train_algorithm() {
    let q = smoke(&[]).resolve(PolicyKind::QUANTUM).expect("spec");
    assert_eq!(
        q.what,
        RunWhat::Learned {
            network: Network::Quantum,
            algorithm: AlgorithmKind::Qmdrl
        }
    );
    let q = smoke(&["train.algorithm=\"qmacn\""])
        .resolve(PolicyKind::QUANTUM)
        .expect("spec");
    assert_eq!(q.algorithm(), Some(AlgorithmKind::Qmacn));
    assert_eq!(q.policy.name(), "quantum");
}

#[test]
fn the_legacy_qmacn_names_select_qmacn_whatever_train_algorithm_says() {
    for cfg in [smoke(&[]), smoke(&["train.algorithm=\"qmacn\""])] {
        let s = cfg.resolve(PolicyKind::QMACN_MLP).expect("spec");
        assert_eq!(
            s.what,
            RunWhat::Learned {
                network: Network::Mlp,
                algorithm: AlgorithmKind::Qmacn
            }
        );
        // the label is the name asked for: existing folders and identities stay valid
        assert_eq!(s.policy.name(), "qmacn-mlp");
    }
}

#[test]
fn qmacn_refuses_mlp_small_actors_with_the_key() {
    let e = smoke(&["train.algorithm=\"qmacn\""])
        .resolve(PolicyKind::MLP_SMALL)
        .expect_err("mlp-small under qmacn");
    assert_eq!(e.key.as_deref(), Some("train.algorithm"), "{e}");
}

#[test]
fn words_for_off_mean_the_same_as_the_numbers() {
    let numbers = smoke(&["train.max_grad_norm=inf", "policy.quantum.shots=0"]);
    let words = smoke(&[
        "train.max_grad_norm=\"off\"",
        "policy.quantum.shots=\"exact\"",
    ]);
    assert_eq!(words, numbers);
    assert!(words.train.max_grad_norm.is_infinite());
    assert_eq!(words.policy.quantum.shots, 0);
    assert_eq!(
        words.hash_for(PolicyKind::QUANTUM).ok(),
        numbers.hash_for(PolicyKind::QUANTUM).ok()
    );
    for bad in [
        "train.max_grad_norm=\"none\"",
        "policy.quantum.shots=\"all\"",
    ] {
        let o = [Override::parse_cli(bad).expect("o")];
        let e = RunConfig::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/smoke.toml"),
            &o,
        )
        .expect_err(bad);
        let key = bad.split('=').next().expect("key");
        assert_eq!(e.key.as_deref(), Some(key), "{e}");
    }
}

#[test]
fn a_held_out_seed_range_that_overflows_is_a_configuration_error() {
    // u64::MAX cannot be written in TOML (its integers are i64), so the range is set directly
    let mut cfg = smoke(&["eval.held_out_layouts=5"]);
    cfg.eval.held_out_seed = u64::MAX - 3;
    let e = cfg.validate().expect_err("overflow");
    assert_eq!(e.key.as_deref(), Some("eval.held_out_seed"), "{e}");
    cfg.eval.held_out_layouts = 4;
    assert!(cfg.validate().is_ok(), "u64::MAX - 3 + 3 = u64::MAX fits");
}
