//! A run folder damaged between two processes, as a power loss or a bad disk would leave it:
//! a log that lost its last bytes after the checkpoint that counted them, a checkpoint with a
//! flipped byte, a checkpoint missing mid-replacement. A resume falls back to the previous
//! checkpoint — saying so, naming both — and finishes with files byte-identical to an
//! uninterrupted run's; when no checkpoint can be used the error says which epochs are missing.
//! Never a silently shorter log.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use drone_run::{PolicyKind, RunConfig};
use trainer::checkpoint::{self, Body};
use trainer::{CsvError, RunOptions, RunOutcome, TrainError};

mod common;
use common::{opts, read, resume, smoke, stop_at};

/// The smoke scenario at 300 epochs (checkpoints every 50, as `scenarios/smoke.toml` says).
fn cfg() -> RunConfig {
    smoke(&["train.epochs=300"])
}

const KIND: PolicyKind = PolicyKind::MLP;

fn run(dir: &Path, o: RunOptions) -> Result<RunOutcome, TrainError> {
    drone_run::run_training(&cfg(), KIND, 3, dir, o, &mut [])
}

/// The uninterrupted run, once per test binary.
fn whole() -> PathBuf {
    static WHOLE: std::sync::OnceLock<(tempfile::TempDir, PathBuf)> = std::sync::OnceLock::new();
    WHOLE
        .get_or_init(|| {
            let tmp = tempfile::tempdir().expect("tmp");
            let dir = tmp.path().join("whole");
            assert!(matches!(run(&dir, opts(1)), Ok(RunOutcome::Finished(_))));
            (tmp, dir)
        })
        .1
        .clone()
}

/// The folder of a run stopped right after its checkpoint at epoch 160 (the one before it is
/// at 150).
fn stopped_at_160(tmp: &Path) -> PathBuf {
    let dir = tmp.join("run");
    assert!(matches!(
        run(&dir, stop_at(160)),
        Ok(RunOutcome::Interrupted { epoch: 160, .. })
    ));
    dir
}

fn epoch_of(checkpoint: &[u8]) -> usize {
    match checkpoint::decode(checkpoint, None) {
        Ok((_, Body::Full(s))) => s.epoch,
        other => panic!("not a full checkpoint: {other:?}"),
    }
}

/// The warnings a closure logs (`tracing`, on this thread).
fn warnings_of<T>(f: impl FnOnce() -> T) -> (T, String) {
    #[derive(Clone, Default)]
    struct Captured(Arc<Mutex<Vec<u8>>>);
    impl std::io::Write for Captured {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.0.lock().expect("lock").extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let buf = Captured::default();
    let w = buf.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_ansi(false)
        .with_max_level(tracing::Level::WARN)
        .with_writer(move || w.clone())
        .finish();
    let out = tracing::subscriber::with_default(subscriber, f);
    let text = String::from_utf8_lossy(&buf.0.lock().expect("lock")).into_owned();
    (out, text)
}

/// Resume `dir` to the end; it must match the uninterrupted run byte for byte, hold no
/// previous checkpoint, and have warned of a fallback to the checkpoint after epoch 150.
fn resume_falls_back_and_matches(dir: &Path, reason: &str) {
    let (outcome, log) = warnings_of(|| run(dir, resume()));
    assert!(
        matches!(outcome, Ok(RunOutcome::Finished(_))),
        "{outcome:?}"
    );
    for needle in [
        "checkpoint/state.bin",
        reason,
        "checkpoint/previous.bin",
        "after epoch 150",
    ] {
        assert!(log.contains(needle), "the warning names {needle:?}: {log}");
    }
    let whole = whole();
    for f in ["metrics.csv", "eval.csv", "checkpoint/state.bin"] {
        assert!(read(whole.join(f)) == read(dir.join(f)), "{f} differs");
    }
    let rows = String::from_utf8(read(dir.join("metrics.csv"))).expect("utf-8");
    assert_eq!(rows.lines().count(), 301, "header and 300 epochs");
    assert!(!dir.join("checkpoint/previous.bin").exists());
}

#[test]
fn a_log_torn_after_its_checkpoint_resumes_from_the_previous_one() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = stopped_at_160(tmp.path());
    let ckpt = dir.join("checkpoint");
    assert_eq!(epoch_of(&read(ckpt.join("state.bin"))), 160);
    assert_eq!(epoch_of(&read(ckpt.join("previous.bin"))), 150);
    // the last 7 bytes of metrics.csv lost: epoch 159's row torn
    let metrics = dir.join("metrics.csv");
    let bytes = read(metrics.clone());
    std::fs::write(&metrics, &bytes[..bytes.len() - 7]).expect("cut");
    resume_falls_back_and_matches(&dir, "epochs 159–159 are missing");
}

#[test]
fn a_log_shorter_than_every_checkpoint_recorded_is_an_error_naming_the_epochs() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = stopped_at_160(tmp.path());
    // metrics.csv cut to its header and epochs 0–99
    let metrics = dir.join("metrics.csv");
    let text = String::from_utf8(read(metrics.clone())).expect("utf-8");
    let kept: String = text.split_inclusive('\n').take(101).collect();
    std::fs::write(&metrics, &kept).expect("cut");
    match run(&dir, resume()) {
        Err(e @ TrainError::NoUsableCheckpoint { .. }) => {
            let msg = e.to_string();
            for needle in [
                "checkpoint/state.bin",
                "epochs 100–159 are missing",
                "checkpoint/previous.bin",
                "epochs 100–149 are missing",
            ] {
                assert!(msg.contains(needle), "{needle:?} in {msg}");
            }
        }
        other => panic!("expected NoUsableCheckpoint, got {other:?}"),
    }
    assert_eq!(read(metrics), kept.as_bytes(), "the log is left as it was");
    // with the previous checkpoint gone, the error is the log's own
    std::fs::remove_file(dir.join("checkpoint/previous.bin")).expect("rm");
    assert!(matches!(
        run(&dir, resume()),
        Err(TrainError::Csv(CsvError::Short { epoch: 160, .. }))
    ));
}

#[test]
fn a_flipped_byte_in_the_checkpoint_resumes_from_the_previous_one() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = stopped_at_160(tmp.path());
    let state = dir.join("checkpoint/state.bin");
    let mut bytes = read(state.clone());
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&state, &bytes).expect("flip");
    resume_falls_back_and_matches(&dir, "checksum mismatch");
}

#[test]
fn a_checkpoint_missing_mid_replacement_resumes_from_the_previous_one() {
    let tmp = tempfile::tempdir().expect("tmp");
    let dir = stopped_at_160(tmp.path());
    // the state a process killed between its two renames leaves: the new checkpoint not yet
    // in place, the one it replaces already `previous.bin` (here the older one, at 150)
    std::fs::remove_file(dir.join("checkpoint/state.bin")).expect("rm");
    resume_falls_back_and_matches(&dir, "is missing");
}
