//! `trained_quantum_actor` reads any learner's quantum network back from a finished run: for
//! the paper's loop, QMACN, VDN (shared network), QMIX, IPPO (shared) and MAPPO on a shortened
//! `scenarios/malfunction.toml`, the network read from the run folder, fed each recorded
//! observation (with the agent's one-hot when shared), gives the recorded readout `⟨Z_k⟩` bit
//! for bit and the recorded values (Q-values as they are; the actors' probabilities as the
//! softmax of its outputs), and the run summary counts its parameters. Runs without a quantum
//! actor and agents out of range are refused.

use std::path::Path;

use drone_run::{ActorError, PolicyKind, trained_quantum_actor};
use qpolicy::Policy;
use trainer::{RunDir, ValueKind};

mod common;
use common::{finished, malfunction_short, opts};

fn softmax(v: &[f64]) -> Vec<f64> {
    let m = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let e: Vec<f64> = v.iter().map(|x| (x - m).exp()).collect();
    let s: f64 = e.iter().sum();
    e.iter().map(|x| x / s).collect()
}

/// Checks every decision of `final_eval_0` against the network read back (probabilities
/// as `softmax(beta · outputs)`); returns how many.
fn recorded_decisions_match(dir: &Path, shared: bool, beta: f64) -> usize {
    let record = RunDir::new(dir)
        .read_decisions("final_eval_0")
        .expect("readable")
        .expect("recorded");
    let mut checked = 0;
    for step in &record.steps {
        for dec in step {
            let mut actor = trained_quantum_actor(dir, dec.agent).expect("actor");
            assert_eq!(actor.one_hot.is_some(), shared);
            let inputs = actor.inputs(&dec.obs);
            assert_eq!(inputs.len(), actor.policy.obs_dim());
            let mut values = vec![0.0; actor.policy.action_count()];
            actor
                .policy
                .forward(&inputs, 1, &mut values)
                .expect("forward");
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(actor.policy.last_readout()), bits(&dec.readout));
            match record.values {
                ValueKind::QValues => assert_eq!(bits(&values), bits(&dec.values)),
                ValueKind::Probabilities => {
                    let scaled: Vec<f64> = values.iter().map(|v| beta * v).collect();
                    for (p, q) in softmax(&scaled).iter().zip(&dec.values) {
                        assert!((p - q).abs() < 1e-12, "{p} vs {q}");
                    }
                }
            }
            checked += 1;
        }
    }
    checked
}

#[test]
fn every_learners_quantum_network_reads_back_as_it_acted() {
    let cases: [(&[&str], PolicyKind, bool); 6] = [
        (&[], PolicyKind::QUANTUM, false),
        (&["qmacn.beta=2"], PolicyKind::QMACN_QUANTUM, false),
        (
            &["train.algorithm=vdn", "train.share_parameters=true"],
            PolicyKind::QUANTUM,
            true,
        ),
        (&["train.algorithm=qmix"], PolicyKind::QUANTUM, false),
        // one PPO update per episode, so the saved actors have learnt
        (
            &[
                "train.algorithm=ippo",
                "ppo.rollout_steps=40",
                "train.share_parameters=true",
            ],
            PolicyKind::QUANTUM,
            true,
        ),
        (
            &["train.algorithm=mappo", "ppo.rollout_steps=40"],
            PolicyKind::QUANTUM,
            false,
        ),
    ];
    for (sets, kind, shared) in cases {
        let cfg = malfunction_short(sets);
        let tmp = tempfile::tempdir().expect("tmp");
        let summary = finished(drone_run::run_training(
            &cfg,
            kind,
            7,
            tmp.path(),
            opts(1),
            &mut [],
        ));
        // QMACN's probabilities are softmax(β f), PPO's softmax(f)
        let beta = if kind == PolicyKind::QMACN_QUANTUM {
            cfg.qmacn.beta
        } else {
            1.0
        };
        let n = recorded_decisions_match(tmp.path(), shared, beta);
        // the summary counts the network an agent acts with, shared or not
        let actor = trained_quantum_actor(tmp.path(), 0).expect("actor");
        assert_eq!(summary.actor_params(), Some(actor.policy.param_count()));
        println!("{} {sets:?}: {n} decisions read back", kind.name());
        assert!(n > 0);
        let agents = cfg.env.drones.count;
        let err = trained_quantum_actor(tmp.path(), agents).expect_err("out of range");
        assert!(
            matches!(err, ActorError::Agent { agent, agents: a } if agent == agents && a == agents)
        );
    }
}

#[test]
fn runs_without_a_quantum_actor_are_refused() {
    let cfg = malfunction_short(&[]);
    let tmp = tempfile::tempdir().expect("tmp");
    finished(drone_run::run_training(
        &cfg,
        PolicyKind::MLP,
        7,
        tmp.path(),
        opts(1),
        &mut [],
    ));
    let err = trained_quantum_actor(tmp.path(), 0).expect_err("mlp");
    assert!(
        err.to_string()
            .contains("trained no quantum actor (policy mlp"),
        "{err}"
    );
}
