"""Shared fixtures; a skipped test counts as a failure (every test must run, in CI and here)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

#: The workspace root (crates/qmdrl-py/python/tests -> four levels up).
REPO = Path(__file__).resolve().parents[4]


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.skipped:
        report.outcome = "failed"
        report.longrepr = f"a skipped test is a failure here: {report.longrepr}"


@pytest.fixture(scope="session")
def episode_bits_binary() -> Path:
    """The Rust example that dumps an episode's f64 bit patterns, built with cargo."""
    cargo = shutil.which("cargo")
    assert cargo is not None, "cargo is needed to build the Rust reference (examples/episode_bits.rs)"
    subprocess.run(
        [cargo, "build", "--release", "--quiet", "-p", "qmdrl-py", "--example", "episode_bits"],
        cwd=REPO,
        check=True,
        env={**os.environ, "CARGO_TERM_COLOR": "never"},
    )
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    binary = target / "release" / "examples" / "episode_bits"
    assert binary.is_file(), binary
    return binary
