"""The CleanRL-style example trains for 3 epochs and reports a finite reward."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "dqn_drones.py"


def test_dqn_example_runs_three_epochs_with_finite_reward():
    # --learning-starts 20: every drone learns from step 20 of the first epoch (T = 40)
    out = subprocess.run(
        [sys.executable, str(EXAMPLE), "--epochs", "3", "--learning-starts", "20"],
        check=True,
        capture_output=True,
        text=True,
        timeout=600,
    )
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    epochs, final = rows[:-1], rows[-1]
    assert [r["epoch"] for r in epochs] == [1, 2, 3]
    for r in epochs:
        assert math.isfinite(r["reward"]) and 0.0 <= r["support_rate"] <= 1.0
    assert math.isfinite(final["final_reward"])
