//! Helpers shared by the integration tests on `scenarios/smoke.toml`.
#![allow(dead_code)] // each test file uses its own subset

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use drone_run::{Override, PolicyKind, RunConfig};
use trainer::{RunOptions, RunOutcome, TrainError};

/// `scenarios/smoke.toml`.
pub fn smoke_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/smoke.toml")
}

/// `scenarios/smoke.toml` with `sets` (`key=value`) applied.
pub fn smoke(sets: &[&str]) -> RunConfig {
    let path = smoke_path();
    let o: Vec<Override> = sets
        .iter()
        .map(|s| Override::parse_cli(s).expect("override"))
        .collect();
    RunConfig::load(&path, &o).expect("smoke config")
}

/// `scenarios/{name}.toml` with `sets`, then `extra`, applied (`key=value`).
pub fn scenario(name: &str, sets: &[&str], extra: &[&str]) -> RunConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../../scenarios/{name}.toml"));
    let o: Vec<Override> = sets
        .iter()
        .chain(extra)
        .map(|s| Override::parse_cli(s).expect("override"))
        .collect();
    RunConfig::load(&path, &o).expect(name)
}

/// `scenarios/malfunction.toml` with 3 epochs, one evaluation (3 episodes: every one has a
/// failure) and no held-out layouts; `extra` on top.
pub fn malfunction_short(extra: &[&str]) -> RunConfig {
    let sets = [
        "train.epochs=3",
        "train.warmup=40",
        "train.eval_every=3",
        "train.eval_episodes=3",
        "eval.held_out_layouts=0",
    ];
    scenario("malfunction", &sets, extra)
}

/// Options of a plain run on `threads` threads.
pub fn opts(threads: usize) -> RunOptions {
    RunOptions {
        threads: Some(threads),
        ..Default::default()
    }
}

/// Options of a resumed run (one thread).
pub fn resume() -> RunOptions {
    RunOptions {
        resume: true,
        ..opts(1)
    }
}

/// Options that stop the run after `epoch` (the stop flag: a checkpoint at `epoch`).
pub fn stop_at(epoch: usize) -> RunOptions {
    let flag = Arc::new(AtomicBool::new(false));
    let f2 = flag.clone();
    RunOptions {
        threads: Some(1),
        stop: Some(flag),
        progress: Some(Box::new(move |p| {
            if p.epoch == epoch {
                f2.store(true, Ordering::SeqCst);
            }
        })),
        ..Default::default()
    }
}

/// The summary of a finished run (panics otherwise).
pub fn finished(r: Result<RunOutcome, TrainError>) -> trainer::RunSummary {
    match r.expect("run") {
        RunOutcome::Finished(s) => s,
        RunOutcome::Interrupted { epoch, .. } => panic!("interrupted at {epoch}"),
    }
}

/// A file's bytes.
pub fn read(p: PathBuf) -> Vec<u8> {
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// A short smoke run: 30 epochs, early warmup, checkpoints every 10.
pub fn short(extra: &[&str]) -> RunConfig {
    let mut sets = vec![
        "train.epochs=30",
        "train.warmup=40",
        "train.checkpoint_every=10",
        "train.eval_every=10",
    ];
    sets.extend_from_slice(extra);
    smoke(&sets)
}

/// A run of seed 7.
pub fn run(
    cfg: &RunConfig,
    kind: PolicyKind,
    dir: &Path,
    o: RunOptions,
) -> Result<RunOutcome, TrainError> {
    drone_run::run_training(cfg, kind, 7, dir, o, &mut [])
}

/// The deterministic fields of a summary (wall-clock figures and the commit dropped).
pub fn deterministic(s: &trainer::RunSummary) -> trainer::RunSummary {
    trainer::RunSummary {
        wall_seconds: 0.0,
        env_steps_per_s: 0.0,
        git_commit: None,
        ..s.clone()
    }
}

/// The files a run's determinism is judged on.
pub const RUN_FILES: [&str; 3] = ["metrics.csv", "eval.csv", "checkpoint/state.bin"];

/// Run `cfg` with `kind` (seed 7) on one and on two threads into `dir/1` and `dir/2`: the
/// [`RUN_FILES`] are the same bytes (`what` names the case); the first run's summary.
pub fn same_bytes_on_one_and_two_threads(
    cfg: &RunConfig,
    kind: PolicyKind,
    dir: &Path,
    what: &str,
) -> trainer::RunSummary {
    let (a, b) = (dir.join("1"), dir.join("2"));
    let s = finished(run(cfg, kind, &a, opts(1)));
    finished(run(cfg, kind, &b, opts(2)));
    for f in RUN_FILES {
        assert_eq!(
            read(a.join(f)),
            read(b.join(f)),
            "{what} {f}: 1 vs 2 threads"
        );
    }
    s
}

/// Run `cfg` with `kind` (seed 7) whole into `dir/whole`, and interrupted after `epoch` then
/// resumed into `dir/parts`: the [`RUN_FILES`] are the same bytes, the final metrics equal,
/// and `evaluate_run` on the final parameters reproduces the final evaluation.
pub fn resumed_equals_whole(
    cfg: &RunConfig,
    kind: PolicyKind,
    dir: &Path,
    epoch: usize,
    what: &str,
) {
    let (whole, parts) = (dir.join("whole"), dir.join("parts"));
    let s_whole = finished(run(cfg, kind, &whole, opts(1)));
    let stopped = run(cfg, kind, &parts, stop_at(epoch)).expect("run");
    assert!(
        matches!(stopped, RunOutcome::Interrupted { epoch: e, .. } if e == epoch),
        "{what}: not interrupted at {epoch}"
    );
    let s_parts = finished(run(cfg, kind, &parts, resume()));
    for f in RUN_FILES {
        assert_eq!(read(whole.join(f)), read(parts.join(f)), "{what} {f}");
    }
    assert_eq!(s_whole.final_metrics, s_parts.final_metrics, "{what}");
    let rep = drone_run::evaluate_run(&whole, cfg.train.eval_episodes).expect("evaluate_run");
    assert_eq!(
        rep.row.get("support_rate"),
        s_whole.metric("support_rate"),
        "{what}"
    );
}
