//! Command-line values that would otherwise mean something silently: each is a usage error
//! (exit 2) naming the option, and nothing runs.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

#[test]
fn zero_threads_is_a_usage_error_not_serial() {
    let tmp = tempfile::tempdir().expect("tmp");
    let run = tmp.path().join("run");
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .current_dir(repo())
        .args([
            "train",
            "--scenario",
            "scenarios/smoke.toml",
            "--policy",
            "random",
        ])
        .args(["--epochs", "2", "--threads", "0", "--out"])
        .arg(&run)
        .output()
        .expect("xtask runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("--threads"), "{stderr}");
    assert!(stderr.contains("at least 1"), "{stderr}");
    assert!(!run.exists(), "nothing runs");
}
