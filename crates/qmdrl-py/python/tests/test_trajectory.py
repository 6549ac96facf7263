"""Trajectories through Python equal the Rust environment's, as f64 bit patterns.

The reference is `examples/episode_bits.rs`, which runs `drone_env::DroneEnv` directly (no
Python binding) from the repository's scenario file, while `qmdrl.DroneEnv` uses the scenario
embedded in the package: the test also proves the two files are the same scenario.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

import qmdrl
from conftest import REPO


def hexbits(x) -> str:
    return format(int(np.float64(x).view(np.uint64)), "016x")


def rust_episode(binary, scenario: str, seed: int, actions: np.ndarray, tmp_path) -> dict:
    path = tmp_path / "actions.json"
    path.write_text(json.dumps(actions.tolist()))
    out = subprocess.run(
        [str(binary), str(REPO / "scenarios" / f"{scenario}.toml"), str(seed), str(path)],
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout)


def check_state(env, rust: dict, obs: dict, info: dict) -> None:
    n, dim = len(env.possible_agents), env.observation_space("drone_0").shape[0]
    rows = np.array(rust["obs"]).reshape(n, dim)
    for a, o in obs.items():
        i = env.possible_agents.index(a)
        assert [hexbits(v) for v in o] == list(rows[i]), f"observation of {a}"
    assert [hexbits(v) for v in env.state()] == rust["state"], "state()"
    for name, value in rust["metrics"].items():
        got = info[name]
        assert (hexbits(got) if isinstance(value, str) else got) == value, f"metric {name}"
    assert info["t"] == rust["t"]


@pytest.mark.parametrize("scenario,seed", [("nominal", 7), ("malfunction", 11)])
def test_python_episode_equals_rust_bit_for_bit(episode_bits_binary, tmp_path, scenario, seed):
    env = qmdrl.DroneEnv(scenario)
    actions = np.random.default_rng(seed).integers(0, 5, size=(env.episode_steps, 4))
    rust = rust_episode(episode_bits_binary, scenario, seed, actions, tmp_path)
    assert len(rust["steps"]) == env.episode_steps

    obs, infos = env.reset(seed=seed)
    check_state(env, rust["reset"], obs, infos["drone_0"])
    terminated_seen = 0
    for step, ref in zip(actions, rust["steps"]):
        live = list(env.agents)
        obs, rew, term, trunc, infos = env.step({a: int(step[int(a[6:])]) for a in live})
        check_state(env, ref, obs, infos[live[0]])
        for a in live:
            i = int(a[6:])
            assert hexbits(rew[a]) == ref["rewards"][i], f"reward of {a}"
            assert term[a] == ref["terminated"][i] and trunc[a] == ref["truncated"][i]
            terminated_seen += term[a]
    # the malfunction episode exercises a drone leaving; the nominal one keeps all four
    assert terminated_seen == (1 if scenario == "malfunction" else 0)
    assert env.agents == []
