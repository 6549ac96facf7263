"""PettingZoo's own API and seed tests, unmodified, on `nominal` and `malfunction`."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

import qmdrl

SCENARIOS = ["nominal", "malfunction"]


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_parallel_api_test(scenario, capsys):
    env = qmdrl.DroneEnv(scenario)
    # parallel_api_test reports some violations only as warnings: make them failures
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(env, num_cycles=1000)
    assert "Passed Parallel API test" in capsys.readouterr().out


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_parallel_seed_test(scenario):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_seed_test(lambda: qmdrl.DroneEnv(scenario))


def test_failed_drone_leaves_agents_and_is_terminated_once():
    # malfunction.toml: one drone fails at a step drawn from [10, 20] in every episode
    env = qmdrl.DroneEnv("malfunction")
    env.reset(seed=5)
    left = []
    for t in range(1, env.episode_steps + 1):
        before = list(env.agents)
        obs, rew, term, trunc, infos = env.step({a: 0 for a in env.agents})
        assert set(obs) == set(rew) == set(term) == set(trunc) == set(infos) == set(before)
        for a in before:
            if term[a]:
                left.append((t, a))
                assert infos[a]["failed"] and rew[a] == 0.0
                assert not np.any(obs[a]), "a failed drone's observation row is zeros"
        if t < env.episode_steps:
            assert env.agents == [a for a in before if not term[a]]
    assert len(left) == 1 and 10 <= left[0][0] <= 20, left
    assert env.agents == [] and all(trunc.values())


def test_spaces_are_stable_and_contain_what_the_env_returns():
    env = qmdrl.DroneEnv("nominal")
    obs, _ = env.reset(seed=1)
    for a in env.possible_agents:
        assert env.observation_space(a) is env.observation_space(a)
        assert env.action_space(a) is env.action_space(a)
        assert env.observation_space(a).contains(obs[a])
        assert obs[a].dtype == np.float64 and obs[a].shape == (16,)  # D = 3N + 4, N = 4
    assert env.state_space.contains(env.state())
    assert env.state().shape == env.state_space.shape


def test_infos_carry_the_step_metrics():
    env = qmdrl.DroneEnv("nominal")
    env.reset(seed=0)
    _, rew, _, _, infos = env.step({a: 3 for a in env.agents})
    info = infos["drone_0"]
    for key in ["support_rate", "qos", "served_qos", "mean_rate_gbps", "coverage_overlap", "t"]:
        assert key in info, key
    assert info["t"] == 1
    assert 0.0 <= info["support_rate"] <= 1.0 and 0.0 <= info["qos"] <= 1.0
    # the team reward is the QoS minus this drone's boundary and collision penalties
    assert rew["drone_0"] <= info["qos"]


def test_render_returns_the_snapshot_as_rgb():
    env = qmdrl.DroneEnv("nominal", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    assert first.dtype == np.uint8 and first.shape == (256, 256, 3)
    assert (first != 255).any(), "the picture is not blank"
    env.step({a: 1 for a in env.agents})
    assert not np.array_equal(env.render(), first), "the picture follows the drones"
    other = qmdrl.DroneEnv("nominal", render_mode="rgb_array")
    other.reset(seed=0)
    other.step({a: 1 for a in other.agents})
    assert np.array_equal(other.render(), env.render()), "deterministic pixels"
