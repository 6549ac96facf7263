//! Helpers shared by the integration tests: finding external tools, under the workspace's skip
//! rule (`testkit`: skip with a clear message on a developer's machine, fail when `CI=true`).

#![allow(dead_code)]

use std::path::PathBuf;

/// The workspace root ([`testkit::workspace`]).
pub fn workspace() -> PathBuf {
    testkit::workspace()
}

/// A Python interpreter that can `import tensorboard` ([`testkit::python_with`]).
pub fn python_with_tensorboard() -> Option<PathBuf> {
    testkit::python_with(
        "tensorboard.backend.event_processing.event_accumulator",
        "set up: python3 -m venv .venv && .venv/bin/pip install tensorboard",
    )
}

/// Headless Chromium: `$CHROMIUM`, else `chromium`, `chromium-browser` on the PATH.
pub fn chromium() -> Option<PathBuf> {
    let mut candidates = Vec::new();
    if let Some(p) = std::env::var_os("CHROMIUM") {
        candidates.push(PathBuf::from(p));
    }
    candidates.extend(["chromium", "chromium-browser"].map(PathBuf::from));
    testkit::program_with_version(
        "headless Chromium",
        &candidates,
        "Debian: apt-get install -y chromium",
    )
}
