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
