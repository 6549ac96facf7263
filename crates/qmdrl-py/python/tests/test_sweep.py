"""qmdrl.sweep: a sweep file run through the Rust sweep library from Python; a second call
skips every finished run and rewrites the same summary."""

from __future__ import annotations

import shutil
from pathlib import Path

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
    assert rows[0].startswith("scenario,policy,seeds,")
    assert [r.split(",")[:3] for r in rows[1:]] == [["smoke", "quantum", "2"], ["smoke", "greedy", "2"]]
    again = qmdrl.sweep(tmp_path / "tiny.toml", out, jobs=2)
    assert (again["finished"], again["skipped"]) == (0, 4)
    assert (out / "summary.csv").read_bytes() == summary


def test_sweep_errors_name_the_file(tmp_path):
    import pytest

    with pytest.raises(ValueError, match="missing.toml"):
        qmdrl.sweep(tmp_path / "missing.toml", tmp_path / "out")
