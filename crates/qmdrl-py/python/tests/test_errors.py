"""Bad input raises the exact Python exception type with the Rust library's message; nothing
panics across the boundary (a Rust panic would surface as pyo3's PanicException, which none
of these `pytest.raises` accept).

Expected messages are the `Display` strings of the Rust error types (drone_env::EnvError,
qpolicy::PolicyError, trainer::ConfigError), written out here from their `#[error]` formats.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import qmdrl


def raises(exc, message):
    return pytest.raises(exc, match="^" + re.escape(message) + "$")


# --- scenarios and overrides -----------------------------------------------------------------


def test_out_of_range_override_names_the_origin_and_the_key():
    # ConfigError: "{origin}: key `{key}`: {message}" (README, "Configuration")
    with raises(ValueError, "overrides: key `env.drones.speed`: -3 is out of range: expected a finite number ≥ 0"):
        qmdrl.DroneEnv("nominal", overrides={"env.drones.speed": -3.0})


def test_unknown_override_key_is_a_value_error():
    with pytest.raises(ValueError, match=r"^overrides: key `env.drones.sped`: unknown field `sped`"):
        qmdrl.DroneEnv("nominal", overrides={"env.drones.sped": 1.0})


def test_unknown_key_in_a_scenario_dict_is_a_value_error():
    with pytest.raises(ValueError, match=r"^scenario dict: key `env.world.colour`: unknown field `colour`"):
        qmdrl.DroneEnv({"env": {"world": {"colour": "blue"}}})


def test_unknown_scenario_name():
    with raises(
        ValueError,
        "unknown scenario `nominall`: expected a built-in name (nominal, malfunction, smoke) or the path of a TOML file",
    ):
        qmdrl.DroneEnv("nominall")


def test_scenario_file_errors_name_file_and_line(tmp_path):
    path = tmp_path / "my.toml"
    path.write_text('name = "my"\n\n[env.drones]\nspeed = -3.0\n')
    with raises(ValueError, f"{path}:4: key `env.drones.speed`: -3 is out of range: expected a finite number ≥ 0"):
        qmdrl.DroneEnv(str(path))


def test_a_scenario_dict_and_overrides_work_together():
    env = qmdrl.DroneEnv({"env": {"drones": {"count": 3}}}, overrides={"env.users.count": 12})
    assert env.possible_agents == ["drone_0", "drone_1", "drone_2"]
    assert "count = 12" in qmdrl.resolve_scenario({"env": {"drones": {"count": 3}}}, {"env.users.count": 12})


# --- actions ---------------------------------------------------------------------------------


@pytest.fixture
def env():
    e = qmdrl.DroneEnv("nominal")
    e.reset(seed=0)
    return e


def test_action_id_out_of_range(env):
    # EnvError::ActionOutOfRange: "action {action} of drone {drone} is out of range: expected an id < {count}"
    with raises(ValueError, "action 7 of drone 2 is out of range: expected an id < 5"):
        env.step({"drone_0": 0, "drone_1": 0, "drone_2": 7, "drone_3": 0})


@pytest.mark.parametrize("bad", ["north", 1.5, None, True, [1]])
def test_action_of_the_wrong_type(env, bad):
    with pytest.raises(ValueError, match=r"^action of drone_1 must be an integer id, got "):
        env.step({"drone_0": 0, "drone_1": bad, "drone_2": 0, "drone_3": 0})


def test_negative_action(env):
    with raises(ValueError, "action -1 of drone_0 is out of range: expected an id in [0, 5)"):
        env.step({"drone_0": -1, "drone_1": 0, "drone_2": 0, "drone_3": 0})


def test_unknown_agent(env):
    with pytest.raises(ValueError, match=r"^unknown agent 'drone_9': expected one of \['drone_0'"):
        env.step({"drone_0": 0, "drone_1": 0, "drone_2": 0, "drone_3": 0, "drone_9": 0})


def test_missing_action(env):
    with raises(ValueError, "no action for the live agent(s) ['drone_3']"):
        env.step({"drone_0": 0, "drone_1": 0, "drone_2": 0})


def test_numpy_integer_actions_are_accepted(env):
    env.step({a: np.int64(1) for a in env.agents})
    env.step({a: np.array(2) for a in env.agents})


def test_step_after_the_time_limit(env):
    for _ in range(env.episode_steps):
        env.step({a: 0 for a in env.agents})
    # EnvError::EpisodeOver
    with raises(RuntimeError, "the episode was truncated at t = 40; call reset before stepping again"):
        env.step({})


def test_negative_seed(env):
    with raises(ValueError, "seed must be a non-negative integer, got -1"):
        env.reset(seed=-1)


# --- policies --------------------------------------------------------------------------------


@pytest.fixture
def policy():
    return qmdrl.QuantumPolicy(obs_dim=16, n_actions=5, seed=0)


def test_observation_width(policy):
    # PolicyError::ObsLength
    with raises(ValueError, "observations have length 45, expected batch × obs_dim = 48"):
        policy.forward(np.zeros((3, 15)))


def test_observation_rank(policy):
    with raises(ValueError, "`obs` must be a 2-D array (batch × features), got shape [16]"):
        policy.forward(np.zeros(16))


def test_empty_batch(policy):
    with raises(ValueError, "batch size must be at least 1"):
        policy.forward(np.zeros((0, 16)))


def test_non_finite_observation(policy):
    obs = np.zeros((2, 16))
    obs[1, 4] = np.nan
    with raises(ValueError, "observation 4 of sample 1 is not finite (NaN)"):
        policy.forward(obs)


def test_upstream_gradient_shape(policy):
    with raises(ValueError, "value gradients have length 4, expected 10 (last forward's batch × actions)"):
        policy.vjp(np.zeros((2, 16)), np.zeros((2, 2)))


def test_parameter_length(policy):
    with raises(ValueError, "parameter vector has length 3, expected 130"):
        policy.params = np.zeros(3)
    with raises(ValueError, "parameter vector has length 3, expected 130"):
        policy.forward(np.zeros((1, 16)), np.zeros(3))


def test_policy_configuration_errors():
    with raises(ValueError, "a quantum policy needs at least one qubit (action)"):
        qmdrl.QuantumPolicy(n_actions=0)
    with pytest.raises(ValueError, match=r'^policy config: unknown layer kind "u4" \(expected "u3cu3" or "cu3"\)'):
        qmdrl.QuantumPolicy({"layer": "u4"})
    with pytest.raises(ValueError, match=r"^policy config: unknown field `n_blockz`"):
        qmdrl.QuantumPolicy({"n_blockz": 2})


def test_unknown_policy_kind_in_train(tmp_path):
    with pytest.raises(ValueError, match=r"quantumm"):
        qmdrl.train("smoke", "quantumm", 0, tmp_path / "run")
