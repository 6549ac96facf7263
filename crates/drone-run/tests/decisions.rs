//! Decision records of drone runs on `scenarios/malfunction.toml` (shortened): the recorded
//! episode's observations, fed through the network of the run's final checkpoint (a fresh
//! algorithm that loads it), give the recorded values, readouts and actions bit for bit, and
//! the environment replayed from the episode's seed shows the recorded observations; every
//! record is within its size bound; the pictures include `decisions.png`; the side-by-side page
//! refuses two different episodes; a folder without decision records still draws.

use std::path::Path;

use drone_env::{DroneEnv, EpisodeRecord};
use drone_run::{PolicyKind, RunConfig};
use trainer::checkpoint::{Body, decode};
use trainer::{DecisionRecord, Mode, RunDir, ValueKind};

mod common;
use common::{finished, malfunction_short, opts};

fn train(cfg: &RunConfig, kind: PolicyKind, dir: &Path) {
    finished(drone_run::run_training(cfg, kind, 7, dir, opts(1), &mut []));
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Replay `name`'s decisions of the run in `dir` through its saved network; returns the
/// record's size in bytes.
fn replay_through_saved_network(
    cfg: &RunConfig,
    (kind, expected_kind): (PolicyKind, ValueKind),
    dir: &Path,
    name: &str,
) -> usize {
    let run = RunDir::new(dir);
    let record = run
        .read_decisions(name)
        .expect("readable")
        .expect("recorded");
    let episode: EpisodeRecord = serde_json::from_slice(
        &std::fs::read(run.episodes_dir().join(format!("{name}.json"))).expect("episode"),
    )
    .expect("record");
    assert_eq!(record.values, expected_kind);
    let spec = cfg.resolve(kind).expect("spec");
    let mut alg = drone_run::build_algorithm(cfg, &spec, 7, Some(1)).expect("algorithm");
    let bytes = std::fs::read(run.checkpoint_path()).expect("checkpoint");
    let Ok((_, Body::Final { policy, .. })) = decode(&bytes, None) else {
        panic!("a finished run keeps its final policy")
    };
    alg.load_policy(&policy).expect("load");
    let mut env = DroneEnv::new(cfg.env.clone(), cfg.train.eval_seed).expect("env");
    let (mut env_obs, _) = env.reset(episode.seed);
    let d = env.observation_dim();
    let (mut actions, mut replayed) = (Vec::new(), Vec::new());
    assert_eq!(record.steps.len(), episode.frames.len() - 1);
    for (k, step) in record.steps.iter().enumerate() {
        // the recorded rows (zeros for the drones that decided nothing: failed ones)
        let mut obs = vec![0.0; env_obs.len()];
        for dec in step {
            assert_eq!(
                bits(&dec.obs),
                bits(&env_obs[dec.agent * d..(dec.agent + 1) * d])
            );
            obs[dec.agent * d..(dec.agent + 1) * d].copy_from_slice(&dec.obs);
        }
        assert_eq!(
            bits(&obs),
            bits(&env_obs),
            "step {}: dead rows are zero",
            k + 1
        );
        alg.act(
            &env,
            &obs,
            Mode::Evaluate,
            &mut actions,
            Some(&mut replayed),
        )
        .expect("act");
        assert_eq!(&replayed, step, "step {}", k + 1);
        for dec in step {
            assert!(dec.greedy);
            assert_eq!(dec.readout.len(), if spec_is_quantum(kind) { 5 } else { 0 });
            if expected_kind == ValueKind::Probabilities {
                assert!((dec.values.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            }
        }
        let s = env.step(&actions).expect("step");
        env_obs = s.observations;
    }
    let size = std::fs::metadata(run.decisions_path(name))
        .expect("file")
        .len() as usize;
    let readout = if spec_is_quantum(kind) { 5 } else { 0 };
    let bound = DecisionRecord::json_bound(record.steps.len(), 4, d, 5, readout);
    assert!(size <= bound, "{name}: {size} bytes > bound {bound}");
    size
}

fn spec_is_quantum(kind: PolicyKind) -> bool {
    kind.network() == Some(drone_run::Network::Quantum)
}

#[test]
fn recorded_decisions_replay_through_the_saved_network_bit_for_bit() {
    let (q, p) = (ValueKind::QValues, ValueKind::Probabilities);
    // one PPO update per episode, so the saved actors have learnt
    let mappo: &[&str] = &["train.algorithm=mappo", "ppo.rollout_steps=40"];
    let ippo_shared: &[&str] = &[
        "train.algorithm=ippo",
        "ppo.rollout_steps=40",
        "train.share_parameters=true",
    ];
    let vdn_shared: &[&str] = &["train.algorithm=vdn", "train.share_parameters=true"];
    for (sets, kind, values) in [
        (&[][..], PolicyKind::QUANTUM, q),
        (&[], PolicyKind::MLP, q),
        (&[], PolicyKind::QMACN_QUANTUM, p),
        // PPO's actors record their probabilities, as QMACN's
        (mappo, PolicyKind::QUANTUM, p),
        (ippo_shared, PolicyKind::MLP, p),
        // VDN's and QMIX's agents record their Q-values
        (vdn_shared, PolicyKind::QUANTUM, q),
        (&["train.algorithm=qmix"], PolicyKind::MLP, q),
    ] {
        let cfg = malfunction_short(sets);
        let tmp = tempfile::tempdir().expect("tmp");
        train(&cfg, kind, tmp.path());
        let mut sizes = Vec::new();
        for name in ["final_eval_0", "final_eval_1_malfunction"] {
            let what = (kind, values);
            sizes.push(replay_through_saved_network(&cfg, what, tmp.path(), name));
        }
        println!(
            "{} {sets:?}: decision records of {sizes:?} bytes",
            kind.name()
        );
        let written = drone_run::draw_run_pictures(tmp.path()).expect("pictures");
        assert!(written.contains(&tmp.path().join("decisions.png")));
        let page =
            std::fs::read_to_string(tmp.path().join("replay-final_eval_0.html")).expect("page");
        assert!(
            page.contains("\"decisions\":{\"values\":"),
            "the page embeds the decisions"
        );
    }
}

#[test]
fn side_by_side_needs_the_same_episode_and_old_folders_still_draw() {
    let tmp = tempfile::tempdir().expect("tmp");
    let (q, m, other) = (
        tmp.path().join("quantum"),
        tmp.path().join("mlp"),
        tmp.path().join("other-seeds"),
    );
    let cfg = malfunction_short(&[]);
    train(&cfg, PolicyKind::QUANTUM, &q);
    train(&cfg, PolicyKind::MLP, &m);
    train(
        &malfunction_short(&["train.eval_seed=5"]),
        PolicyKind::MLP,
        &other,
    );
    let out = tmp.path().join("side.html");
    let name = drone_run::write_side_by_side(&q, &m, None, &out).expect("same episode");
    assert_eq!(
        name, "final_eval_1_malfunction",
        "the default is the malfunction episode"
    );
    let page = std::fs::read_to_string(&out).expect("page");
    assert_eq!(
        page.matches("\"decisions\":{\"values\":\"q_values\"")
            .count(),
        2
    );
    let name = drone_run::write_side_by_side(&q, &m, Some(0), &out).expect("episode 0");
    assert_eq!(name, "final_eval_0");
    let err = drone_run::write_side_by_side(&q, &other, Some(0), &out).expect_err("differ");
    assert!(
        err.to_string().contains("are not the same episode"),
        "{err}"
    );
    let err = drone_run::write_side_by_side(&q, &m, Some(2), &out).expect_err("missing");
    assert!(
        err.to_string()
            .contains("no recorded evaluation episode 2 (episodes/ holds: final_eval_0, final_eval_1_malfunction)"),
        "{err}"
    );
    // a run folder from before decisions were recorded
    std::fs::remove_dir_all(q.join("episodes/decisions")).expect("remove");
    std::fs::remove_file(q.join("decisions.png")).ok();
    let written = drone_run::draw_run_pictures(&q).expect("pictures without decisions");
    assert!(!written.contains(&q.join("decisions.png")));
    let page = std::fs::read_to_string(q.join("replay-final_eval_0.html")).expect("page");
    assert!(page.contains("\"decisions\":null"));
    drone_run::write_side_by_side(&q, &m, None, &out).expect("one side without decisions");
}
