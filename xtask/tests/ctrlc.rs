//! Ctrl-C: a real SIGINT to `cargo xtask train` finishes the epoch, writes a checkpoint, exits
//! with status 75 ("interrupted, resumable") saying how to resume, and `--resume` ends with the
//! same files as a run never interrupted.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn train(out: &Path, extra: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_xtask"));
    cmd.current_dir(repo())
        .args([
            "train",
            "--scenario",
            "scenarios/smoke.toml",
            "--policy",
            "quantum",
            "--seed",
            "3",
        ])
        .args(["--epochs", "400", "--threads", "1", "--out"])
        .arg(out)
        .args(extra);
    cmd
}

fn rows(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .map(|s| s.lines().count())
        .unwrap_or(0)
}

#[test]
fn sigint_checkpoints_and_resume_matches_an_uninterrupted_run() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let whole = tmp.path().join("whole");
    let cut = tmp.path().join("cut");

    let out = train(&whole, &[]).output().expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let child = train(&cut, &[])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawns");
    // wait until training is under way (a few epochs written), then interrupt
    let start = Instant::now();
    while rows(&cut.join("metrics.csv")) < 12 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "training did not start"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(status.success());
    let out = child.wait_with_output().expect("waits");
    let stdout = String::from_utf8_lossy(&out.stdout);
    if stdout.contains("Finished") {
        assert!(out.status.success());
        // the run ended before the signal arrived: nothing to resume (rare, still correct)
        assert_eq!(
            std::fs::read(cut.join("metrics.csv")).ok(),
            std::fs::read(whole.join("metrics.csv")).ok()
        );
        return;
    }
    assert_eq!(
        out.status.code(),
        Some(75),
        "exit status 75 after Ctrl-C: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("Interrupted after epoch") && stdout.contains("--resume"),
        "{stdout}"
    );
    eprintln!("{stdout}");
    assert!(cut.join("checkpoint/state.bin").is_file());
    assert!(
        !cut.join("summary.json").exists(),
        "an interrupted run has no summary"
    );

    let out = train(&cut, &["--resume"]).output().expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for file in ["metrics.csv", "eval.csv", "checkpoint/state.bin"] {
        assert_eq!(
            std::fs::read(cut.join(file)).expect("resumed file"),
            std::fs::read(whole.join(file)).expect("uninterrupted file"),
            "{file} differs after resume"
        );
    }
}
