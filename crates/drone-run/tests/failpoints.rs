//! The trainer's test hooks ([`trainer::TestHooks`]), which exist only with the `failpoints`
//! cargo feature: a NaN reward injected at one step (paper loop, QMACN, VDN, QMIX, IPPO, MAPPO), and a process that
//! dies between `summary.json` and the final checkpoint. Cargo builds this target only with
//! the feature (`required-features`); `tests/with_failpoints.rs` builds and runs it in
//! `target/failpoints`, so the main build never carries the hooks.

use drone_run::PolicyKind;
use trainer::checkpoint::{self, Body};
use trainer::{RunOptions, TrainError};

mod common;
use common::{deterministic, finished, opts, read, resume, run, short, smoke};

/// Options that replace every reward by NaN at (`epoch`, `step`).
fn nan_reward_at(epoch: usize, step: usize) -> RunOptions {
    RunOptions {
        hooks: trainer::TestHooks {
            nan_reward_at: Some((epoch, step)),
            ..Default::default()
        },
        ..opts(1)
    }
}

#[test]
fn non_finite_reward_stops_the_run_and_keeps_the_last_checkpoint() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&[]);
    let dir = tmp.path().join("nan");
    let o = nan_reward_at(12, 3);
    match run(&cfg, PolicyKind::MLP, &dir, o) {
        Err(TrainError::NonFinite {
            epoch, agent, what, ..
        }) => {
            // the NaN is stored at epoch 12 and caught at the first minibatch that samples it
            assert!(epoch >= 12 && agent < 2, "epoch {epoch} agent {agent}");
            assert_eq!(what, "TD loss");
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
    let ck = read(dir.join("checkpoint/state.bin"));
    assert!(matches!(checkpoint::decode(&ck, None), Ok((_, Body::Full(s))) if s.epoch == 10));
}

#[test]
fn a_nan_reward_stops_the_run_at_that_epoch_and_keeps_the_last_checkpoint() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg_qmacn = smoke(&[
        "train.epochs=30",
        "train.checkpoint_every=10",
        "train.eval_every=10",
        "qmacn.target_every_epochs=4",
    ]); // qmacn.rs's `short`
    let dir = tmp.path().join("nan");
    let o = nan_reward_at(12, 3);
    match run(&cfg_qmacn, PolicyKind::QMACN_QUANTUM, &dir, o) {
        // the episode's update (end of epoch 12) sees the NaN team reward first in δ
        Err(TrainError::NonFinite { epoch, what, .. }) => {
            assert_eq!((epoch, what), (12, "critic loss"));
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
    let ck = read(dir.join("checkpoint/state.bin"));
    assert!(matches!(
        trainer::checkpoint::decode(&ck, None),
        Ok((_, trainer::checkpoint::Body::Full(s))) if s.epoch == 10
    ));
}

/// VDN, QMIX, IPPO and MAPPO: the NaN team reward injected at epoch 12 reaches their first
/// update that uses it (a replay minibatch; PPO's next rollout update, `ppo.rollout_steps`
/// = 40 here) and stops the run there, naming it; the checkpoint on disk is the last one
/// before that epoch, never one written after the NaN entered the learner.
#[test]
fn the_cooperative_learners_stop_at_a_nan_reward_and_keep_the_checkpoint_before_it() {
    for algorithm in ["vdn", "qmix", "ippo", "mappo"] {
        let tmp = tempfile::tempdir().expect("tmp");
        let alg = format!("train.algorithm={algorithm}");
        let cfg = short(&[&alg, "ppo.rollout_steps=40"]);
        let dir = tmp.path().join("nan");
        let stopped_at = match run(&cfg, PolicyKind::MLP, &dir, nan_reward_at(12, 3)) {
            Err(TrainError::NonFinite { epoch, what, .. }) => {
                eprintln!("{algorithm}: non-finite {what} at epoch {epoch}");
                assert!((12..30).contains(&epoch), "{algorithm}: epoch {epoch}");
                epoch
            }
            other => panic!("{algorithm}: expected NonFinite, got {other:?}"),
        };
        let ck = read(dir.join("checkpoint/state.bin"));
        let before = stopped_at / 10 * 10;
        assert!(
            matches!(checkpoint::decode(&ck, None), Ok((_, Body::Full(s))) if s.epoch == before),
            "{algorithm}: the checkpoint of epoch {before}"
        );
        assert!(
            !dir.join("summary.json").exists(),
            "{algorithm}: not finished"
        );
    }
}

#[test]
fn a_crash_between_the_final_writes_is_recoverable() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&[]);
    let kind = PolicyKind::MLP;
    let whole = tmp.path().join("whole");
    let s = finished(run(&cfg, kind, &whole, opts(1)));

    // summary.json written, then the process died before the final checkpoint
    let crashed = tmp.path().join("crashed");
    let o = RunOptions {
        hooks: trainer::TestHooks {
            fail_after_summary: true,
            ..Default::default()
        },
        ..opts(1)
    };
    assert!(matches!(
        run(&cfg, kind, &crashed, o),
        Err(TrainError::Io { .. })
    ));
    assert!(crashed.join("summary.json").exists());
    // a summary beside a full checkpoint is not a finished run
    assert_eq!(
        drone_run::finished_summary(&crashed, &cfg, kind, 7).expect("f"),
        None
    );
    assert_eq!(
        drone_run::finished_summary(&whole, &cfg, kind, 7)
            .expect("f")
            .map(|x| deterministic(&x)),
        Some(deterministic(&s))
    );
    assert_eq!(
        drone_run::finished_summary(&whole, &cfg, kind, 8).expect("f"),
        None
    );
    assert_eq!(
        drone_run::finished_summary(&whole, &cfg, PolicyKind::QUANTUM, 7).expect("f"),
        None
    );
    let ck = read(crashed.join("checkpoint/state.bin"));
    assert!(matches!(checkpoint::decode(&ck, None), Ok((_, Body::Full(st))) if st.epoch == 20));
    let again = finished(run(&cfg, kind, &crashed, resume()));
    assert!(
        drone_run::finished_summary(&crashed, &cfg, kind, 7)
            .expect("f")
            .is_some()
    );
    assert_eq!(deterministic(&again), deterministic(&s));
    for f in ["metrics.csv", "eval.csv", "checkpoint/state.bin"] {
        assert_eq!(read(whole.join(f)), read(crashed.join(f)), "{f}");
    }

    // a final checkpoint without summary.json: the summary is rebuilt from the files
    std::fs::remove_file(whole.join("summary.json")).expect("rm");
    let rebuilt = finished(run(&cfg, kind, &whole, resume()));
    assert_eq!(deterministic(&rebuilt), deterministic(&s));
    let on_disk = trainer::RunSummary::load(&whole).expect("rewritten summary.json");
    assert_eq!(deterministic(&on_disk), deterministic(&s));

    // ... unless eval.csv lost the final evaluation: refused, saying how to recover
    std::fs::remove_file(whole.join("summary.json")).expect("rm");
    let eval = std::fs::read_to_string(whole.join("eval.csv")).expect("eval");
    let first_line = eval.lines().next().expect("header");
    std::fs::write(whole.join("eval.csv"), format!("{first_line}\n")).expect("w");
    match run(&cfg, kind, &whole, resume()) {
        Err(TrainError::NotARun { reason, .. }) => {
            assert!(reason.contains("summary.json is missing"), "{reason}");
            assert!(reason.contains("delete"), "{reason}");
        }
        other => panic!("expected NotARun, got {other:?}"),
    }
}
