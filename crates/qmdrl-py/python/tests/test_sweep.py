"""qmdrl.sweep: a sweep file run through the Rust sweep library from Python; a second call
skips every finished run and rewrites the same summary."""

from __future__ import annotations

import os
import shutil
import signal
import threading
import time
from pathlib import Path

import pytest

import qmdrl

REPO = Path(__file__).resolve().parents[4]


def test_sweep_runs_a_grid_and_skips_finished_runs(tmp_path):
    shutil.copy(REPO / "scenarios" / "smoke.toml", tmp_path / "smoke.toml")
    (tmp_path / "tiny.toml").write_text(
        '[sweep]\nname = "tiny"\nscenarios = ["smoke"]\npolicies = ["quantum", "greedy"]\n'
        'seeds = [0, 1]\n\n[set]\n"train.epochs" = 6\n"train.eval_every" = 3\n'
        '"train.warmup" = 20\n'
    )
    out = tmp_path / "out"
    first = qmdrl.sweep(tmp_path / "tiny.toml", out, jobs=1)
    assert (first["runs"], first["finished"], first["skipped"]) == (4, 4, 0)
    summary = (out / "summary.csv").read_bytes()
    rows = summary.decode().splitlines()
    assert rows[0].startswith("scenario,policy,cell,seeds,")
    assert [r.split(",")[:4] for r in rows[1:]] == [
        ["smoke", "quantum", "", "2"],
        ["smoke", "greedy", "", "2"],
    ]
    again = qmdrl.sweep(tmp_path / "tiny.toml", out, jobs=2)
    assert (again["finished"], again["skipped"]) == (0, 4)
    assert (out / "summary.csv").read_bytes() == summary


def test_ctrl_c_checkpoints_raises_and_a_second_call_finishes_identically(tmp_path):
    shutil.copy(REPO / "scenarios" / "smoke.toml", tmp_path / "smoke.toml")
    (tmp_path / "long.toml").write_text(
        '[sweep]\nname = "long"\nscenarios = ["smoke"]\npolicies = ["quantum"]\nseeds = [0]\n\n'
        '[set]\n"train.epochs" = 900\n"train.eval_every" = 50\n"train.checkpoint_every" = 1000\n'
    )
    reference = tmp_path / "reference"
    qmdrl.sweep(tmp_path / "long.toml", reference, jobs=1)
    out = tmp_path / "out"
    run = out / "smoke__quantum__s0"

    def watch():  # SIGINT to this process once the run has started (GIL released)
        deadline = time.monotonic() + 300
        while not (run / "config.toml").exists() and time.monotonic() < deadline:
            time.sleep(0.001)
        os.kill(os.getpid(), signal.SIGINT)

    t = threading.Thread(target=watch, daemon=True)
    t.start()
    with pytest.raises(KeyboardInterrupt, match="sweep interrupted"):
        qmdrl.sweep(tmp_path / "long.toml", out, jobs=1)
    t.join()
    assert (run / "checkpoint" / "state.bin").is_file()
    assert not (out / "summary.csv").exists()
    again = qmdrl.sweep(tmp_path / "long.toml", out, jobs=1)
    assert again["finished"] == 1
    for name in ["metrics.csv", "eval.csv"]:
        assert (run / name).read_bytes() == (reference / "smoke__quantum__s0" / name).read_bytes()
    assert (out / "summary.csv").read_bytes() == (reference / "summary.csv").read_bytes()


def test_sweep_errors_name_the_file(tmp_path):
    with pytest.raises(ValueError, match="missing.toml"):
        qmdrl.sweep(tmp_path / "missing.toml", tmp_path / "out")
