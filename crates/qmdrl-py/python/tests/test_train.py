"""qmdrl.train: the Rust trainer from Python; Ctrl-C (SIGINT sent by the test to its own
process once the run has started) checkpoints and raises KeyboardInterrupt; resuming finishes identically."""

from __future__ import annotations

import os
import signal
import threading
import time
from pathlib import Path

import pytest

import qmdrl

# long enough (≈ 5 s) that the interrupt lands mid-run on a loaded machine (at 200 epochs,
# 1.6 s, a run under load average 7 finished before the watcher thread sent SIGINT)
OVERRIDES = {"train.epochs": 600, "train.eval_every": 50, "train.checkpoint_every": 1000}


def metrics_rows(run: Path) -> int:
    try:
        return max(0, len((run / "metrics.csv").read_text().splitlines()) - 1)
    except FileNotFoundError:
        return 0


def interrupt_when_started(run: Path) -> threading.Thread:
    """SIGINT to this process as soon as the run has started: `config.toml` is written inside
    `drone_run::run_training`, i.e. while the GIL is released, before the first epoch."""

    def watch():
        deadline = time.monotonic() + 300
        while not (run / "config.toml").exists() and time.monotonic() < deadline:
            time.sleep(0.001)
        os.kill(os.getpid(), signal.SIGINT)

    t = threading.Thread(target=watch, daemon=True)
    t.start()
    return t


def test_train_returns_the_summary(tmp_path):
    summary = qmdrl.train("smoke", "quantum", 3, tmp_path / "run", {"train.epochs": 5})
    assert summary["scenario"] == "smoke" and summary["policy"] == "quantum"
    assert summary["seed"] == 3 and summary["epochs"] == 5
    # q = A = 5 qubits, D = 3N + 4 = 10 inputs -> 2 re-uploads of 5 U3 + 5 CU3 (3 angles each)
    # = 60 angles, and a head of 2A = 10
    assert summary["param_counts"] == {"actor": {"quantum": 60, "classical": 10}}
    assert summary["algorithm"] == "qmdrl"
    assert set(summary["final_metrics"]) == {"support_rate", "qos", "reward"}
    assert (tmp_path / "run" / "summary.json").is_file()


def test_ctrl_c_checkpoints_raises_and_resume_finishes_identically(tmp_path):
    reference = tmp_path / "reference"
    qmdrl.train("smoke", "quantum", 1, reference, OVERRIDES, threads=1)

    run = tmp_path / "interrupted"
    watcher = interrupt_when_started(run)
    with pytest.raises(KeyboardInterrupt, match=r"^training interrupted after epoch \d+: checkpoint "):
        qmdrl.train("smoke", "quantum", 1, run, OVERRIDES, threads=1)
    watcher.join()
    stopped = metrics_rows(run)
    assert 1 <= stopped < OVERRIDES["train.epochs"], stopped
    assert (run / "checkpoint" / "state.bin").is_file()
    assert not (run / "summary.json").exists()

    summary = qmdrl.train("smoke", "quantum", 1, run, OVERRIDES, resume=True, threads=1)
    assert summary["epochs"] == OVERRIDES["train.epochs"]
    for name in ["metrics.csv", "eval.csv"]:
        assert (run / name).read_bytes() == (reference / name).read_bytes(), name
    expected = qmdrl.train("smoke", "quantum", 1, reference, OVERRIDES, resume=True)
    for key in ["final_metrics", "config_hash"]:
        assert summary[key] == expected[key], key


def test_a_finished_run_is_not_overwritten(tmp_path):
    qmdrl.train("smoke", "greedy", 0, tmp_path / "run", {"train.epochs": 2})
    with pytest.raises(ValueError, match=r"already holds this run; resume it"):
        qmdrl.train("smoke", "greedy", 0, tmp_path / "run", {"train.epochs": 2})


def folder_listing(run: Path) -> list[str]:
    """Every file of a run folder, relative, except the lock and the TensorBoard event file
    (whose name carries the host, the pid and the time)."""
    names = []
    for p in sorted(run.rglob("*")):
        if p.is_file() and p.name != "run.lock" and not p.name.startswith("events.out.tfevents"):
            names.append(str(p.relative_to(run)))
    return names


def test_a_python_run_writes_the_folder_cargo_xtask_train_writes(tmp_path):
    """`qmdrl.train` is one run as the command line does it (drone_run::run_one): the same
    files as `cargo xtask train` — TensorBoard, trajectories.png, replay pages included — and
    byte-identical logs."""
    from conftest import REPO
    import shutil
    import subprocess

    cargo = shutil.which("cargo")
    assert cargo is not None, "cargo is needed to run `cargo xtask train`"
    sets = {"train.epochs": 20, "train.eval_every": 10}
    py_run = tmp_path / "python"
    qmdrl.train("smoke", "quantum", 2, py_run, sets, threads=1)
    cli_run = tmp_path / "cli"
    subprocess.run(
        [cargo, "xtask", "train", "--scenario", str(REPO / "scenarios/smoke.toml"),
         "--policy", "quantum", "--seed", "2", "--threads", "1", "--out", str(cli_run)]
        + [a for k, v in sets.items() for a in ("--set", f"{k}={v}")],
        cwd=REPO,
        check=True,
        env={**os.environ, "CARGO_TERM_COLOR": "never"},
    )
    assert folder_listing(py_run) == folder_listing(cli_run)
    for name in ["trajectories.png", "tensorboard/config.toml"]:
        assert name in folder_listing(py_run), name
    assert any(n.startswith("replay-") for n in folder_listing(py_run))
    assert list((py_run / "tensorboard").glob("events.out.tfevents*"))
    for name in ["metrics.csv", "eval.csv"]:
        assert (py_run / name).read_bytes() == (cli_run / name).read_bytes(), name


def test_a_bare_environment_may_use_a_held_out_layout():
    """A held-out layout is refused for training runs only: a bare environment on it (to
    evaluate one's own agent there) is fine."""
    env = qmdrl.DroneEnv("nominal", overrides={"env.users.seed": 1000})
    obs, _ = env.reset(seed=0)
    assert len(obs) == len(env.possible_agents)
    with pytest.raises(ValueError, match="held-out layouts"):
        qmdrl.train("nominal", "quantum", 0, "/nonexistent/never-written", {"env.users.seed": 1000})
