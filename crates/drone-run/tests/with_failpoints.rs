//! Runs `tests/failpoints.rs` — the tests of [`trainer::TestHooks`], which exist only with the
//! `failpoints` cargo feature — in a build of its own: `cargo test --release -p drone-run
//! --features failpoints --test failpoints` in the target folder `target/failpoints` (shared
//! with `xtask/tests/crash.rs`'s `xtask --features failpoints`). The main build, which users
//! run, never enables the feature, so `cargo test --workspace` builds `trainer` once.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn the_test_hooks_tests_pass_in_the_failpoints_build() {
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(repo())
        .args([
            "test",
            "--release",
            "-p",
            "drone-run",
            "--features",
            "failpoints",
        ])
        .args(["--test", "failpoints"])
        .env("CARGO_TARGET_DIR", repo().join("target/failpoints"))
        .output()
        .expect("cargo runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    // the target was built and its four tests ran (not skipped for a missing feature)
    assert!(stdout.contains("test result: ok. 4 passed"), "{stdout}");
}
