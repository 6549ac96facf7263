//! `testkit`: the rules the workspace's integration tests share, in one place. A
//! dev-dependency only (`publish = false`); no library or binary depends on it.
//!
//! - **Skip unless CI** ([`skip_or_fail`]): a test that needs an external tool (Python with a
//!   package, Chromium, Slurm) skips with a `SKIPPED: …` line on a machine without it, and
//!   fails when `CI=true`, where every tool is installed and a skip would hide a gap.
//! - **Slow tests** ([`slow_tests_enabled`]): run when `CI=true` or their own variable is set.
//! - **Finding Python** ([`python_with`]): `$QMDRL_PYTHON`, the workspace's `.venv`, `python3`;
//!   [`run_python`] runs a script on a text given on stdin.
//! - **Driving a process** ([`wait_until`], [`line_count`]): wait for a file a child writes.
//!
//! It knows nothing about the crates it tests.

#![warn(missing_docs)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Whether the tests run in CI (`CI=true`, as CI services set it).
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// Skip (return `None`) with a `SKIPPED: {why}` line on stderr, or panic with
/// `CI=true and {why}` when running in CI ([`in_ci`]).
pub fn skip_or_fail<T>(why: &str) -> Option<T> {
    if in_ci() {
        panic!("CI=true and {why}");
    }
    eprintln!("SKIPPED: {why}");
    None
}

/// Whether a slow test runs: in CI ([`in_ci`]), or when the environment variable `var` is
/// `1` or `true`.
pub fn slow_tests_enabled(var: &str) -> bool {
    in_ci() || std::env::var(var).is_ok_and(|v| v == "1" || v == "true")
}

/// The workspace root (two levels above this crate).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A Python interpreter that can `import {modules}`: `$QMDRL_PYTHON`, else
/// `<workspace>/.venv/bin/python`, else `python3`. Without one, [`skip_or_fail`] with a
/// message naming the candidates and `setup` (how to get one).
pub fn python_with(modules: &str, setup: &str) -> Option<PathBuf> {
    let mut candidates = Vec::new();
    if let Some(p) = std::env::var_os("QMDRL_PYTHON") {
        candidates.push(PathBuf::from(p));
    }
    candidates.push(workspace().join(".venv/bin/python"));
    candidates.push(PathBuf::from("python3"));
    for c in &candidates {
        let imports = Command::new(c)
            .args(["-c", &format!("import {modules}")])
            .output()
            .is_ok_and(|o| o.status.success());
        if imports {
            return Some(c.clone());
        }
    }
    skip_or_fail(&format!(
        "no Python with `{modules}` among {candidates:?} ({setup})"
    ))
}

/// The first of `candidates` that runs with `--version` and exits 0; without one,
/// [`skip_or_fail`] with `no {what} among {candidates:?} ({setup})`.
pub fn program_with_version(what: &str, candidates: &[PathBuf], setup: &str) -> Option<PathBuf> {
    for c in candidates {
        let runs = Command::new(c)
            .arg("--version")
            .output()
            .is_ok_and(|o| o.status.success());
        if runs {
            return Some(c.clone());
        }
    }
    skip_or_fail(&format!("no {what} among {candidates:?} ({setup})"))
}

/// `python -c script` with `stdin` on its standard input; its standard output. Panics with
/// the script's stderr when it fails.
pub fn run_python(python: &Path, script: &str, stdin: &str) -> Vec<u8> {
    let mut child = Command::new(python)
        .args(["-c", script])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python starts");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin.as_bytes())
        .expect("writes to python");
    let out = child.wait_with_output().expect("python runs");
    assert!(
        out.status.success(),
        "the python script failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// Poll `ready()` every 5 ms until it holds, failing if `child` exits first. The 300 s limit
/// only keeps a broken test from hanging; nothing is measured.
pub fn wait_until(child: &mut Child, what: &str, ready: impl Fn() -> bool) {
    let start = Instant::now();
    while !ready() {
        if let Some(status) = child.try_wait().expect("try_wait") {
            panic!("the process exited ({status}) before {what}");
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "timed out waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// The lines of a text file; 0 while it does not exist.
pub fn line_count(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .map(|s| s.lines().count())
        .unwrap_or(0)
}
