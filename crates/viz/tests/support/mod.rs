//! Helpers shared by the integration tests: finding external tools, and the skip rule
//! (skip with a clear message on a developer's machine, fail when `CI=true`).

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

/// The workspace root (two levels above this crate).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Skip (return `None`) with a message, or panic when running in CI.
pub fn skip_or_fail<T>(why: &str) -> Option<T> {
    if std::env::var("CI").map(|v| v == "true").unwrap_or(false) {
        panic!("CI=true and {why}");
    }
    eprintln!("SKIPPED: {why}");
    None
}

/// A Python interpreter that can `import tensorboard`: `$QMDRL_PYTHON`, else
/// `<workspace>/.venv/bin/python`, else `python3`.
pub fn python_with_tensorboard() -> Option<PathBuf> {
    let mut candidates = Vec::new();
    if let Some(p) = std::env::var_os("QMDRL_PYTHON") {
        candidates.push(PathBuf::from(p));
    }
    candidates.push(workspace().join(".venv/bin/python"));
    candidates.push(PathBuf::from("python3"));
    for c in &candidates {
        let ok = Command::new(c)
            .args([
                "-c",
                "import tensorboard.backend.event_processing.event_accumulator",
            ])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false);
        if ok {
            return Some(c.clone());
        }
    }
    skip_or_fail(&format!(
        "no Python with the `tensorboard` package among {candidates:?} \
         (set up: python3 -m venv .venv && .venv/bin/pip install tensorboard)"
    ))
}

/// Headless Chromium: `$CHROMIUM`, else `chromium`, `chromium-browser` on the PATH.
pub fn chromium() -> Option<PathBuf> {
    let mut candidates = Vec::new();
    if let Some(p) = std::env::var_os("CHROMIUM") {
        candidates.push(PathBuf::from(p));
    }
    candidates.extend(["chromium", "chromium-browser"].map(PathBuf::from));
    for c in &candidates {
        if Command::new(c)
            .arg("--version")
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
        {
            return Some(c.clone());
        }
    }
    skip_or_fail(&format!(
        "no headless Chromium among {candidates:?} (Debian: apt-get install -y chromium)"
    ))
}
