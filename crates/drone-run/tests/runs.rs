//! End-to-end runs on `scenarios/smoke.toml`: learning, determinism across thread counts,
//! resume, the non-finite guard, refused checkpoints and folders, configuration errors.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use drone_env::{DroneEnv, EpisodeStats};
use drone_run::{Override, PolicyKind, RunConfig};
use trainer::checkpoint::{self, Body, CheckpointError};
use trainer::{RunOptions, RunOutcome, TrainError};

mod common;
use common::{deterministic, finished, opts, read, resume, run, short, smoke, stop_at};

/// Greedy evaluation of "always action a" on the evaluation seeds of `cfg`.
fn constant_support(cfg: &RunConfig, action: usize) -> f64 {
    let mut env = DroneEnv::new(cfg.env.clone(), cfg.train.eval_seed).expect("env");
    let mut total = 0.0;
    for k in 0..cfg.train.eval_episodes {
        env.reset(Some(cfg.train.eval_seed + k as u64));
        let mut st = EpisodeStats::default();
        while !env.is_truncated() {
            let step = env.step(&vec![action; env.n_agents()]).expect("step");
            st.push(&step.info, &step.rewards);
        }
        total += st.mean_support_rate();
    }
    total / cfg.train.eval_episodes as f64
}

/// Smoke is built so that no constant action serves anyone (see the scenario file's comment):
/// every constant action's greedy support on the evaluation seeds is below 0.05. So a policy
/// that clears the learning bar over the random controller (+ 0.1, asserted by the learning
/// tests here and in `qmacn.rs`) also clears every constant action by more than 0.05
/// (QMACN.md's second criterion): that follows from this test, which fails if the scenario
/// stops being built that way, and is asserted nowhere else.
#[test]
fn smoke_is_built_so_that_no_constant_action_serves_anyone() {
    let cfg = smoke(&[]);
    for a in 0..drone_env::ACTION_COUNT {
        let support = constant_support(&cfg, a);
        assert!(support < 0.05, "constant action {a}: support {support}");
    }
}

#[test]
fn learning_beats_random() {
    let cfg = smoke(&[]);
    let tmp = tempfile::tempdir().expect("tmp");
    let random = finished(run(
        &cfg,
        PolicyKind::Scripted("random"),
        &tmp.path().join("random"),
        opts(1),
    ));
    // The quantum policy in single precision clears the same bar (issue 15).
    let f32_cfg = smoke(&["policy.quantum.precision=\"f32\""]);
    for (kind, cfg, name) in [
        (PolicyKind::QUANTUM, &cfg, "quantum"),
        (PolicyKind::MLP, &cfg, "mlp"),
        (PolicyKind::QUANTUM, &f32_cfg, "quantum-f32"),
    ] {
        let kind_name = format!("{kind} ({name})");
        let s = finished(run(cfg, kind, &tmp.path().join(name), opts(1)));
        assert!(
            s.metric("support_rate").unwrap_or(f64::NAN)
                >= random.metric("support_rate").unwrap_or(f64::NAN) + 0.1,
            "{kind_name}: {} vs random {}",
            s.metric("support_rate").unwrap_or(f64::NAN),
            random.metric("support_rate").unwrap_or(f64::NAN)
        );
        let dir = tmp.path().join(name);
        let eval = trainer::read_eval(&dir).expect("eval.csv");
        assert_eq!(
            eval.last().and_then(|r| r.get("support_rate")),
            s.metric("support_rate")
        );
        assert!(
            !trainer::load_episodes::<drone_env::EpisodeRecord>(&dir)
                .expect("episodes")
                .is_empty()
        );
        // evaluate_run on the final parameters reproduces the final evaluation
        let rep = drone_run::evaluate_run(&dir, cfg.train.eval_episodes).expect("evaluate_run");
        assert_eq!(
            rep.row.get("support_rate").unwrap_or(f64::NAN),
            s.metric("support_rate").unwrap_or(f64::NAN)
        );
    }
    // Single precision really ran: its training curve is not the f64 one.
    let q = |name: &str| read(tmp.path().join(name).join("metrics.csv"));
    assert_ne!(q("quantum"), q("quantum-f32"));
}

#[test]
fn same_seed_same_bytes_with_one_and_two_threads() {
    let tmp = tempfile::tempdir().expect("tmp");
    for (kind, sets, tag) in [
        (PolicyKind::QUANTUM, &[][..], ""),
        (PolicyKind::MLP, &[], ""),
        (
            PolicyKind::QUANTUM,
            &["policy.quantum.precision=\"f32\""],
            "-f32",
        ),
    ] {
        let cfg = short(sets);
        let a = tmp.path().join(format!("{kind}{tag}-1"));
        let b = tmp.path().join(format!("{kind}{tag}-2"));
        let c = tmp.path().join(format!("{kind}{tag}-1b"));
        finished(run(&cfg, kind, &a, opts(1)));
        finished(run(&cfg, kind, &b, opts(2)));
        finished(run(&cfg, kind, &c, opts(1)));
        for f in ["metrics.csv", "eval.csv", "checkpoint/state.bin"] {
            assert_eq!(
                read(a.join(f)),
                read(b.join(f)),
                "{kind} {f}: 1 vs 2 threads"
            );
            assert_eq!(read(a.join(f)), read(c.join(f)), "{kind} {f}: repeat");
        }
        // the TD loss column is populated (learning happened) and ε follows the schedule
        let m = trainer::read_metrics(&a).expect("metrics");
        assert_eq!(m.len(), 30);
        assert!(
            m.last()
                .is_some_and(|r| r.get("td_loss").is_some_and(f64::is_finite))
        );
        assert_eq!(m[0].get("epsilon"), Some(1.0));
    }
}

/// Append whole rows of `fields` fields for epochs 16..19 and a torn `14,0.25,0.` line.
fn append_junk(path: &Path, fields: usize) {
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .expect("open");
    for e in 16..19 {
        let row: Vec<String> = (0..fields)
            .map(|i| if i == 0 { e.to_string() } else { "9.5".into() })
            .collect();
        writeln!(f, "{}", row.join(",")).expect("w");
    }
    write!(f, "14,0.25,0.").expect("w");
}

#[test]
fn resumed_run_is_identical_to_an_uninterrupted_one() {
    let tmp = tempfile::tempdir().expect("tmp");
    for (kind, sets) in [
        (PolicyKind::QUANTUM, vec![]),
        (PolicyKind::MLP, vec!["train.parameter_sharing=true"]),
    ] {
        let cfg = short(&sets);
        let whole = tmp.path().join(format!("{kind}-whole"));
        let parts = tmp.path().join(format!("{kind}-parts"));
        finished(run(&cfg, kind, &whole, opts(1)));
        // interrupted after epoch 15 (between checkpoints), then resumed
        assert_eq!(
            run(&cfg, kind, &parts, stop_at(15)).expect("run"),
            RunOutcome::Interrupted {
                epoch: 15,
                checkpoint: Some(parts.join("checkpoint").join("state.bin"))
            }
        );
        let ck = read(parts.join("checkpoint/state.bin"));
        assert!(matches!(checkpoint::decode(&ck, None), Ok((_, Body::Full(s))) if s.epoch == 15));
        // a crashed later process appended rows for later epochs and a torn line whose
        // epoch field is below the checkpoint's
        append_junk(&parts.join("metrics.csv"), 8);
        append_junk(&parts.join("eval.csv"), 5);
        // without resume the folder is refused
        assert!(matches!(
            run(&cfg, kind, &parts, opts(1)),
            Err(TrainError::RunExists { .. })
        ));
        finished(run(
            &cfg,
            kind,
            &parts,
            RunOptions {
                resume: true,
                ..opts(1)
            },
        ));
        for f in ["metrics.csv", "eval.csv", "checkpoint/state.bin"] {
            assert_eq!(read(whole.join(f)), read(parts.join(f)), "{kind} {f}");
        }
        // resuming a finished run returns its summary
        assert!(matches!(
            run(
                &cfg,
                kind,
                &parts,
                RunOptions {
                    resume: true,
                    ..opts(1)
                }
            ),
            Ok(RunOutcome::Finished(_))
        ));
    }
}

#[test]
fn corrupted_and_foreign_checkpoints_are_refused() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&[]);
    let q = tmp.path().join("q");
    let m = tmp.path().join("m");
    let other = tmp.path().join("other");
    let other_cfg = short(&["name=\"smoke-b\""]);
    assert!(matches!(
        run(&cfg, PolicyKind::QUANTUM, &q, stop_at(10)),
        Ok(RunOutcome::Interrupted { epoch: 10, .. })
    ));
    assert!(matches!(
        run(&cfg, PolicyKind::MLP, &m, stop_at(10)),
        Ok(RunOutcome::Interrupted { epoch: 10, .. })
    ));
    assert!(matches!(
        run(&other_cfg, PolicyKind::QUANTUM, &other, stop_at(10)),
        Ok(RunOutcome::Interrupted { epoch: 10, .. })
    ));
    let resume = || RunOptions {
        resume: true,
        ..opts(1)
    };
    let good = read(q.join("checkpoint/state.bin"));

    // another policy's checkpoint
    std::fs::write(
        q.join("checkpoint/state.bin"),
        read(m.join("checkpoint/state.bin")),
    )
    .expect("w");
    assert!(matches!(
        run(&cfg, PolicyKind::QUANTUM, &q, resume()),
        Err(TrainError::Checkpoint(CheckpointError::Mismatch {
            field: "policy",
            ..
        }))
    ));
    // another scenario's checkpoint
    std::fs::write(
        q.join("checkpoint/state.bin"),
        read(other.join("checkpoint/state.bin")),
    )
    .expect("w");
    assert!(matches!(
        run(&cfg, PolicyKind::QUANTUM, &q, resume()),
        Err(TrainError::Checkpoint(CheckpointError::Mismatch {
            field: "scenario",
            ..
        }))
    ));
    // a flipped byte
    let mut bad = good.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x40;
    std::fs::write(q.join("checkpoint/state.bin"), &bad).expect("w");
    assert!(matches!(
        run(&cfg, PolicyKind::QUANTUM, &q, resume()),
        Err(TrainError::Checkpoint(CheckpointError::Checksum))
    ));
    // a truncated file
    std::fs::write(q.join("checkpoint/state.bin"), &good[..20]).expect("w");
    assert!(matches!(
        run(&cfg, PolicyKind::QUANTUM, &q, resume()),
        Err(TrainError::Checkpoint(CheckpointError::BadMagic))
    ));
    // a folder holding another run (other seed) is not written into
    assert!(matches!(
        drone_run::run_training(&cfg, PolicyKind::QUANTUM, 8, &q, resume(), &mut []),
        Err(TrainError::OtherRun { field: "seed", .. })
    ));
    // the intact checkpoint resumes
    std::fs::write(q.join("checkpoint/state.bin"), &good).expect("w");
    finished(run(&cfg, PolicyKind::QUANTUM, &q, resume()));
}

#[test]
fn scripted_controllers_and_malfunction_episodes() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&["env.malfunction.prob=1.0", "env.malfunction.steps=[5, 10]"]);
    let mut mem = trainer::MemoryRecorder::<drone_env::EpisodeRecord>::default();
    let s = match drone_run::run_training(
        &cfg,
        PolicyKind::Scripted("random"),
        1,
        &tmp.path().join("r"),
        opts(1),
        &mut [&mut mem],
    )
    .expect("run")
    {
        RunOutcome::Finished(s) => s,
        o => panic!("{o:?}"),
    };
    assert!(s.metric("post_failure_support").is_some());
    let names: Vec<String> =
        trainer::load_episodes::<drone_env::EpisodeRecord>(&tmp.path().join("r"))
            .expect("eps")
            .into_iter()
            .map(|(n, _)| n)
            .collect();
    // every episode fails: episode 0 is written once, the malfunction example is the next
    assert_eq!(names, ["final_eval_0", "final_eval_1_malfunction"]);
    let eps =
        trainer::load_episodes::<drone_env::EpisodeRecord>(&tmp.path().join("r")).expect("eps");
    assert_ne!(eps[0].1, eps[1].1);
    assert!(
        eps.iter()
            .all(|(_, r)| r.frames.iter().any(|f| !f.newly_failed.is_empty()))
    );
    // evaluating zero episodes is an error, not a report of zeros
    assert!(matches!(
        drone_run::evaluate_run(&tmp.path().join("r"), 0),
        Err(TrainError::InvalidArgument {
            argument: "episodes",
            ..
        })
    ));
    assert!(drone_run::evaluate_run(&tmp.path().join("r"), 1).is_ok());
    assert_eq!(mem.series("charts/support_rate").len(), 30);
    assert_eq!(mem.series("eval/support_rate").len(), 3);
    assert_eq!(mem.episodes.len(), 3);
    assert!(mem.flushes >= 1);
}

#[test]
fn config_errors_name_file_key_and_line() {
    let tmp = tempfile::tempdir().expect("tmp");
    let check = |text: &str, sets: &[&str], origin_ends: &str, key: &str, line: Option<usize>| {
        let p = tmp.path().join("c.toml");
        std::fs::write(&p, text).expect("w");
        let o: Vec<Override> = sets
            .iter()
            .map(|s| Override::parse_cli(s).expect("o"))
            .collect();
        let e = RunConfig::load(&p, &o).expect_err("must fail");
        assert!(e.origin.ends_with(origin_ends), "{e}");
        assert_eq!(e.key.as_deref(), Some(key), "{e}");
        assert_eq!(e.line, line, "{e}");
    };
    check(
        "name = \"x\"\n[train]\nepoch = 3\n",
        &[],
        "c.toml",
        "train.epoch",
        Some(3),
    );
    check(
        "[train]\ngamma = 1.5\n",
        &[],
        "c.toml",
        "train.gamma",
        Some(2),
    );
    check(
        "[env.drones]\ncount = 2\nspeed = -1.0\n",
        &[],
        "c.toml",
        "env.drones.speed",
        Some(3),
    );
    check(
        "[train]\nepochs = \"many\"\n",
        &[],
        "c.toml",
        "train.epochs",
        Some(2),
    );
    check(
        "[train]\ntarget_update = { kind = \"soft\", tau = 2.0 }\n",
        &[],
        "c.toml",
        "train.target_update.tau",
        Some(2),
    );
    check(
        "[policy.quantum]\nlearning_rat = 0.1\n",
        &[],
        "c.toml",
        "policy.quantum.learning_rat",
        Some(2),
    );
    check(
        "[train]\n",
        &["train.epochs=\"x\""],
        "--set",
        "train.epochs",
        None,
    );
    check(
        "[train]\n",
        &["train.gamma=2.0"],
        "--set",
        "train.gamma",
        None,
    );
    check(
        "[train]\n",
        &["train.bogus=1"],
        "--set",
        "train.bogus",
        None,
    );
    // defaults ← file ← overrides
    std::fs::write(
        tmp.path().join("ok.toml"),
        "[train]\nepochs = 5\ngamma = 0.9\n",
    )
    .expect("w");
    let c = RunConfig::load(
        &tmp.path().join("ok.toml"),
        &[Override::parse_cli("train.epochs=7").expect("o")],
    )
    .expect("ok");
    assert_eq!(
        (
            c.train.epochs,
            c.train.gamma,
            c.train.batch_size,
            c.name.as_str()
        ),
        (7, 0.9, 32, "ok")
    );
    // the resolved TOML reads back to the same config and hash
    let text = c.to_toml_string().expect("toml");
    std::fs::write(tmp.path().join("ok.toml"), &text).expect("w");
    let back = RunConfig::load(&tmp.path().join("ok.toml"), &[]).expect("back");
    assert_eq!(back, c);
    assert_eq!(back.hash().expect("h"), c.hash().expect("h"));
    assert!(matches!(
        "mlp-small".parse::<PolicyKind>(),
        Ok(PolicyKind::MLP_SMALL)
    ));
    assert!("classical".parse::<PolicyKind>().is_err());
    // the shipped scenarios load
    for s in ["nominal", "malfunction", "smoke"] {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{s}.toml"));
        assert_eq!(RunConfig::load(&p, &[]).expect(s).name, s);
    }
}

#[test]
fn timing_separates_evaluation_from_training_steps() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&[]);
    let dir = tmp.path().join("t");
    finished(run(&cfg, PolicyKind::Scripted("greedy"), &dir, opts(1)));
    let text = std::fs::read_to_string(dir.join("timing.csv")).expect("timing");
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("epoch,wall_s,steps_per_s,eval_s"));
    let steps = cfg.env.world.episode_steps as f64;
    let mut n = 0;
    for (e, line) in lines.enumerate() {
        let f: Vec<f64> = line
            .split(',')
            .map(|x| x.parse().expect("number"))
            .collect();
        let (wall, sps, eval) = (f[1], f[2], f[3]);
        assert_eq!(f[0], e as f64);
        // evaluation after epochs 9, 19, 29 only; the others spend no time on it
        let evaluated = (e + 1) % cfg.train.eval_every == 0;
        assert_eq!(eval > 0.0, evaluated, "epoch {e}: eval_s {eval}");
        assert!(eval <= wall, "epoch {e}");
        // steps_per_s counts the episode's steps over the training time only
        let train = wall - eval;
        assert!(
            (sps * train - steps).abs() < 1e-6 * steps,
            "epoch {e}: {sps} × {train}"
        );
        n += 1;
    }
    assert_eq!(n, cfg.train.epochs);
}

#[test]
fn resume_restores_the_environment_stream_when_every_drone_fails_and_users_walk() {
    // every drone fails in every episode, so episodes end early (all terminated) at a step
    // drawn from the stream, while walking users draw from it at every step: the stream after
    // an epoch depends on the actions, and only a restored generator resumes it
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&[
        "env.users.speed=1.5",
        "env.malfunction.prob=1.0",
        "env.malfunction.count=2",
        "env.malfunction.steps=[3, 15]",
    ]);
    assert_eq!(cfg.env.drones.count, 2);
    let kind = PolicyKind::MLP;
    let whole = tmp.path().join("whole");
    let parts = tmp.path().join("parts");
    finished(run(&cfg, kind, &whole, opts(1)));
    assert!(matches!(
        run(&cfg, kind, &parts, stop_at(13)),
        Ok(RunOutcome::Interrupted {
            epoch: 13,
            checkpoint: Some(_)
        })
    ));
    finished(run(&cfg, kind, &parts, resume()));
    for f in ["metrics.csv", "eval.csv", "checkpoint/state.bin"] {
        assert_eq!(read(whole.join(f)), read(parts.join(f)), "{f}");
    }
    // failures did happen in every evaluation
    let eval = trainer::read_eval(&whole).expect("eval");
    assert!(eval.iter().all(|r| r.get("post_failure_support").is_some()));
}

/// Re-encode `ck` (a valid checksum) with drone 0's replay buffer edited by `edit`.
fn craft(ck: &[u8], edit: impl FnOnce(&mut mdrl::ReplayParts)) -> Vec<u8> {
    let (id, body) = checkpoint::decode(ck, None).expect("decode");
    let Body::Full(mut st) = body else {
        panic!("a full checkpoint")
    };
    let mut agents: Vec<trainer::algorithm::AgentState> =
        postcard::from_bytes(&st.algorithm).expect("qmdrl state");
    let drone = &mut agents[0].drones[0];
    let mut raw: mdrl::ReplayParts =
        postcard::from_bytes(&postcard::to_stdvec(&drone.replay).expect("ser")).expect("de");
    edit(&mut raw);
    drone.replay = postcard::from_bytes(&postcard::to_stdvec(&raw).expect("ser")).expect("de");
    st.algorithm = postcard::to_stdvec(&agents).expect("ser");
    checkpoint::encode(&id, &Body::Full(st)).expect("encode")
}

#[test]
fn crafted_checkpoints_with_bad_actions_or_capacity_are_refused() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&[]);
    let dir = tmp.path().join("q");
    assert!(matches!(
        run(&cfg, PolicyKind::MLP, &dir, stop_at(10)),
        Ok(RunOutcome::Interrupted { epoch: 10, .. })
    ));
    let path = dir.join("checkpoint/state.bin");
    let good = read(path.clone());
    // re-encoding an untouched state reproduces the file
    assert_eq!(craft(&good, |_| {}), good);
    let a = drone_env::ACTION_COUNT;
    std::fs::write(&path, craft(&good, |r| r.actions[3] = a as u32)).expect("w");
    match run(&cfg, PolicyKind::MLP, &dir, resume()) {
        Err(TrainError::Checkpoint(CheckpointError::ActionRange {
            drone: 0,
            action,
            action_count,
        })) => assert_eq!((action, action_count), (a, a)),
        other => panic!("expected ActionRange, got {other:?}"),
    }
    let cap = cfg.train.buffer_capacity;
    std::fs::write(&path, craft(&good, |r| r.capacity = cap + 1)).expect("w");
    match run(&cfg, PolicyKind::MLP, &dir, resume()) {
        Err(TrainError::Checkpoint(CheckpointError::Capacity {
            drone: 0,
            expected,
            found,
        })) => assert_eq!((expected, found), (cap, cap + 1)),
        other => panic!("expected Capacity, got {other:?}"),
    }
    std::fs::write(&path, &good).expect("w");
    finished(run(&cfg, PolicyKind::MLP, &dir, resume()));
}

#[test]
fn run_identity_covers_only_the_selected_policy_sections() {
    const QUANTUM: PolicyKind = PolicyKind::QUANTUM;
    const MLP: PolicyKind = PolicyKind::MLP;
    const MLP_SMALL: PolicyKind = PolicyKind::MLP_SMALL;
    const RANDOM: PolicyKind = PolicyKind::Scripted("random");
    const GREEDY: PolicyKind = PolicyKind::Scripted("greedy");
    let base = short(&[]);
    let edits = [
        ("mlp", short(&["policy.mlp.learning_rate=0.5"])),
        ("quantum", short(&["policy.quantum.learning_rate=0.5"])),
        ("mlp_small", short(&["policy.mlp_small.learning_rate=0.5"])),
        ("train", short(&["train.gamma=0.5"])),
    ];
    // which edits change which kind's identity
    let changes = |kind: PolicyKind, edit: &str| match edit {
        "train" => true,
        "mlp" => kind == MLP,
        "quantum" => matches!(kind, QUANTUM | MLP_SMALL),
        "mlp_small" => kind == MLP_SMALL,
        _ => unreachable!(),
    };
    for kind in PolicyKind::every().filter(|k| !matches!(k, PolicyKind::Qmacn(_))) {
        let h = base.hash_for(kind).expect("hash");
        for (edit, cfg) in &edits {
            let h2 = cfg.hash_for(kind).expect("hash");
            assert_eq!(h != h2, changes(kind, edit), "{kind} under a {edit} edit");
        }
    }
    assert_eq!(base.hash_for(RANDOM), base.hash_for(GREEDY));

    // finished runs stay valid when another policy's section is edited
    let tmp = tempfile::tempdir().expect("tmp");
    let (mlp_edit, quantum_edit) = (&edits[0].1, &edits[1].1);
    for kind in [GREEDY, QUANTUM] {
        let dir = tmp.path().join(kind.name());
        let s = finished(run(&base, kind, &dir, opts(1)));
        assert_eq!(s.config_hash, base.hash_for(kind).expect("hash"));
        let again = finished(drone_run::run_training(
            mlp_edit,
            kind,
            7,
            &dir,
            resume(),
            &mut [],
        ));
        // the stored summary is returned (JSON round trip of the wall-clock floats aside,
        // equal to what the run returned), nothing re-run
        let stored = trainer::RunSummary::load(&dir).expect("summary");
        assert_eq!(again, stored, "{kind}");
        assert_eq!(deterministic(&again), deterministic(&s), "{kind}");
    }
    // ... and are refused when their own section is
    assert!(matches!(
        run(quantum_edit, QUANTUM, &tmp.path().join("quantum"), resume()),
        Err(TrainError::OtherRun {
            field: "config hash",
            ..
        })
    ));
}

#[test]
fn a_locked_run_folder_is_refused_and_the_lock_is_released_on_exit() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&[]);
    let dir = tmp.path().join("locked");
    let lock_path = dir.join(trainer::LOCK_FILE);
    let is_locked = |d: &Path| {
        matches!(
            trainer::RunDir::new(d).lock(),
            Err(TrainError::Locked { .. })
        )
    };
    // another writer holds the folder
    let held = trainer::RunDir::new(&dir).lock().expect("lock");
    assert!(held.is_advisory(), "this file system takes advisory locks");
    assert_eq!(
        std::fs::read_to_string(&lock_path).expect("lock file"),
        format!("pid {}\n", std::process::id())
    );
    match run(&cfg, PolicyKind::Scripted("greedy"), &dir, opts(1)) {
        Err(e @ TrainError::Locked { .. }) => {
            let TrainError::Locked { lock, holder } = &e else {
                unreachable!()
            };
            assert_eq!(lock, &lock_path);
            assert_eq!(holder, &format!("pid {}", std::process::id()));
            let msg = e.to_string();
            assert!(
                msg.contains(&format!(
                    "in use by another process (pid {})",
                    std::process::id()
                )) && !msg.contains("delete"),
                "{msg}"
            );
        }
        other => panic!("expected Locked, got {other:?}"),
    }
    drop(held);
    // released, and the lock file itself is never unlinked
    assert!(lock_path.exists());
    assert!(!is_locked(&dir));
    // a lock file left by a process that died holds no lock: the run goes ahead
    std::fs::write(&lock_path, "pid 999999\n").expect("w");
    finished(run(&cfg, PolicyKind::Scripted("greedy"), &dir, opts(1)));
    // the lock is held while the run goes on and released when it returns
    let seen = Arc::new(AtomicBool::new(false));
    let s2 = seen.clone();
    let d2 = tmp.path().join("held");
    let d3 = d2.clone();
    let o = RunOptions {
        progress: Some(Box::new(move |_| {
            if is_locked(&d3) {
                s2.store(true, Ordering::SeqCst);
            }
        })),
        ..opts(1)
    };
    finished(run(&cfg, PolicyKind::MLP, &d2, o));
    assert!(seen.load(Ordering::SeqCst));
    assert!(!is_locked(&d2));
    // ... also when it fails (a recorder that refuses every scalar)
    let failed = drone_run::run_training(
        &cfg,
        PolicyKind::MLP,
        7,
        &tmp.path().join("f"),
        opts(1),
        &mut [&mut Refusing],
    );
    assert!(matches!(failed, Err(TrainError::Recorder(_))), "{failed:?}");
    assert!(!is_locked(&tmp.path().join("f")));
}

/// A recorder whose every scalar fails.
struct Refusing;

impl trainer::Recorder for Refusing {
    fn scalar(&mut self, tag: &str, _: usize, _: f64) -> Result<(), trainer::RecorderError> {
        Err(trainer::RecorderError {
            recorder: "refusing".into(),
            message: format!("refused {tag}"),
        })
    }
    fn flush(&mut self) -> Result<(), trainer::RecorderError> {
        Ok(())
    }
}

#[test]
fn interrupted_scripted_runs_say_they_restart_from_epoch_zero() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cfg = short(&[]);
    let whole = tmp.path().join("whole");
    let parts = tmp.path().join("parts");
    finished(run(&cfg, PolicyKind::Scripted("random"), &whole, opts(1)));
    assert_eq!(
        run(&cfg, PolicyKind::Scripted("random"), &parts, stop_at(12)).expect("run"),
        RunOutcome::Interrupted {
            epoch: 12,
            checkpoint: None
        }
    );
    assert!(!parts.join("checkpoint").join("state.bin").exists());
    finished(run(&cfg, PolicyKind::Scripted("random"), &parts, resume()));
    for f in ["metrics.csv", "eval.csv"] {
        assert_eq!(read(whole.join(f)), read(parts.join(f)), "{f}");
    }
}
