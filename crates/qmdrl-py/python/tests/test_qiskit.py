"""A trained run's circuit in Qiskit: ``QuantumPolicy.from_run`` reads the run's actors (their
values and readouts equal the run's own decision records bit for bit), ``to_qasm`` parses in
Qiskit's OpenQASM 3 and 2.0 readers, Aer's state vector of the noiseless export (logical and
native on manila) equals qsim's <Z> within 1e-10, Aer's density matrix with the channels of
``NoiseModel.from_backend`` (FakeManilaV2, FakeBrisbane) equals qsim's device simulation within
1e-9 (Aer's noise-model path, which drops terms of probability <= 1e-10: within those terms,
and on brisbane within 1e-9), on the circuit Qiskit schedules (ALAP, delays relaxed by the
model's own pass) it equals qsim's ``idle="thermal"`` within 1e-9 on manila, brisbane and
torino (20 random instances each), the
errors are Python exceptions naming the cause, and the Aer episode example runs.

Needs qiskit, qiskit-aer, qiskit-ibm-runtime and qiskit-qasm3-import (``qmdrl[qiskit]``;
.ci/run installs them): without them this module fails to import, it is never skipped.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from qiskit import qasm2, qasm3

import qmdrl
from qmdrl.qiskit import (
    AerExpvals,
    bind_observation,
    fake_backend,
    noise_model,
    schedule,
    to_qiskit,
)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "aer_episode.py"
D, A = 10, 5  # the smoke scenario: 3N + 4 = 10 observation entries, 5 actions


@pytest.fixture(scope="session")
def run(tmp_path_factory) -> Path:
    """A finished 3-epoch quantum run on the smoke scenario (2 drones, one actor each)."""
    out = tmp_path_factory.mktemp("qiskit") / "run"
    qmdrl.train("smoke", "quantum", 4, out, {"train.epochs": 3}, threads=1)
    return out


@pytest.fixture(scope="session")
def recorded(run) -> list[dict]:
    """Every decision of the run's final evaluation episode, as the run recorded it."""
    return [d for step in qmdrl.load_decisions(run)["steps"] for d in step]


@pytest.fixture(scope="session")
def observations(recorded) -> np.ndarray:
    """Four observations the trained policy met (drone 1's first decisions)."""
    return np.array([d["obs"] for d in recorded if d["agent"] == 1][:4])


def test_from_run_gives_the_values_and_readouts_the_run_recorded(run, recorded):
    for agent in (0, 1):
        policy = qmdrl.QuantumPolicy.from_run(run, agent=agent)
        mine = [d for d in recorded if d["agent"] == agent]
        obs = np.array([d["obs"] for d in mine])
        assert policy.forward(obs).tolist() == [d["values"] for d in mine]
        z = policy.expvals(obs)
        assert z.tolist() == [d["readout"] for d in mine]
        assert policy.values_from_expval(z).tolist() == [d["values"] for d in mine]
    a0, a1 = (qmdrl.QuantumPolicy.from_run(run, agent=a) for a in (0, 1))
    assert not np.array_equal(a0.params, a1.params), "the agents trained their own actors"


@pytest.mark.parametrize("device", [None, "manila"])
def test_to_qasm_parses_in_qiskits_qasm3_and_qasm2_readers(run, observations, device):
    policy = qmdrl.QuantumPolicy.from_run(run, agent=1)
    with_inputs = qasm3.loads(policy.to_qasm(device))
    assert sorted(p.name for p in with_inputs.parameters) == sorted(f"x{i}" for i in range(D))
    for fmt, reader in [("qasm3", qasm3.loads), ("qasm2", qasm2.loads)]:
        circuit = reader(policy.to_qasm(device, fmt, observations[0]))
        assert not circuit.parameters
        assert circuit.num_qubits == (A if device is None else 5)  # manila has 5 qubits
        assert sum(i.operation.name == "measure" for i in circuit.data) == A


@pytest.mark.parametrize("device", [None, "manila"])
def test_aer_statevector_of_the_noiseless_export_equals_qsim(run, observations, device):
    """Every observation through OpenQASM 3 with the observation bound by Qiskit and through
    OpenQASM 2.0; the first also with it baked into OpenQASM 3 (qasm3.loads takes seconds)."""
    policy = qmdrl.QuantumPolicy.from_run(run, agent=1)
    ideal = AerExpvals()
    qsim = policy.expvals(observations)  # the logical circuit's state vector
    circuit = to_qiskit(policy, device=device)
    bound = ideal([bind_observation(circuit, obs) for obs in observations])
    qasm2_read = ideal([qasm2.loads(policy.to_qasm(device, "qasm2", obs)) for obs in observations])
    baked = ideal([to_qiskit(policy, observations[0], device)])
    np.testing.assert_allclose(bound, qsim, rtol=0, atol=1e-10)
    np.testing.assert_allclose(qasm2_read, qsim, rtol=0, atol=1e-10)
    np.testing.assert_allclose(baked, qsim[:1], rtol=0, atol=1e-10)


def dropped_mass(circuit, model) -> float:
    """Over the circuit's gates, the probability of the error terms Aer's noise-model path
    drops (at most 1e-10 each): a bound on how far its <Z_k> can lie from the exact channels'
    (a dropped term of probability p moves every <Z_k> by at most p)."""
    errors = model._local_quantum_errors
    total = 0.0
    for inst in circuit.data:
        qubits = tuple(circuit.find_bit(q).index for q in inst.qubits)
        error = errors.get(inst.operation.name, {}).get(qubits)
        if error is not None:
            total += sum(p for p in error.probabilities if p <= 1e-10)
    return total


@pytest.mark.parametrize("device", ["manila", "brisbane"])
def test_aer_density_matrix_under_the_device_noise_model_equals_qsim(run, observations, device):
    policy = qmdrl.QuantumPolicy.from_run(run, agent=1)
    model = noise_model(device)
    circuit = to_qiskit(policy, device=device)
    programs = [bind_observation(circuit, obs) for obs in observations]
    qsim = policy.expvals(observations, device)
    # the noise model's channels, applied in full by Aer's density matrix
    exact = AerExpvals(model, explicit=True)(programs)
    np.testing.assert_allclose(exact, qsim, rtol=0, atol=1e-9)
    # Aer's noise-model path: within the terms it drops (on manila's layout some are; on
    # brisbane's none, and Aer itself agrees within 1e-9)
    aer = AerExpvals(model)(programs)
    bound = dropped_mass(circuit, model)
    assert bound < 1e-7
    assert np.max(np.abs(aer - qsim)) <= bound + 1e-9
    if device == "brisbane":
        np.testing.assert_allclose(aer, qsim, rtol=0, atol=1e-9)
    # the noise is there: the device's <Z> is not the noiseless one
    assert np.max(np.abs(qsim - policy.expvals(observations))) > 1e-3


@pytest.mark.parametrize("device", ["manila", "brisbane"])
def test_asymmetric_readout_equals_aer_with_the_snapshots_readout_errors(
    run, observations, device
):
    """``readout="asymmetric"``: Aer's density matrix under ``from_backend``'s gate errors
    (explicit) with each qubit's readout error replaced by the snapshot's own
    ``P(1|0)`` (``prob_meas1_prep0``) and ``P(0|1)`` (``prob_meas0_prep1``)."""
    from qiskit_aer.noise import NoiseModel, ReadoutError

    policy = qmdrl.QuantumPolicy.from_run(run, agent=1)
    backend = fake_backend(device)
    model = NoiseModel.from_backend(backend, readout_error=False)
    props = backend.properties()
    for q in range(backend.num_qubits):
        a = props.qubit_property(q)["prob_meas1_prep0"][0]
        b = props.qubit_property(q)["prob_meas0_prep1"][0]
        model.add_readout_error(ReadoutError([[1 - a, a], [b, 1 - b]]), [q])
    circuit = to_qiskit(policy, device=device)
    programs = [bind_observation(circuit, obs) for obs in observations]
    qsim = policy.expvals(observations, device, readout="asymmetric")
    aer = AerExpvals(model, explicit=True)(programs)
    np.testing.assert_allclose(aer, qsim, rtol=0, atol=1e-9)
    # and it is another model than Aer's symmetric one
    assert np.max(np.abs(qsim - policy.expvals(observations, device))) > 1e-3
    with pytest.raises(ValueError, match=r"readout \"lopsided\": expected \"aer\" or \"asymmetric\""):
        policy.expvals(observations, device, readout="lopsided")


IDLE_INSTANCES = 20


def random_policy(rng: np.random.Generator) -> qmdrl.QuantumPolicy:
    """A Q-policy of the smoke shape with every circuit angle drawn from (-pi, pi)."""
    policy = qmdrl.QuantumPolicy(obs_dim=D, n_actions=A)
    params = np.array(policy.params)
    n = policy.param_count["quantum"]
    params[:n] = rng.uniform(-np.pi, np.pi, n)
    policy.params = params
    return policy


def assert_on_the_dt_grid(circuit, target) -> None:
    """Every gate length and delay of the scheduled circuit is a whole number of samples and
    of the target's granularity (so every start time is aligned and Qiskit's
    ConstrainedReschedule would move nothing), and rounding to dt lost nothing."""
    grid = np.lcm(target.granularity, target.acquire_alignment)
    for inst in circuit.data:
        qubits = tuple(circuit.find_bit(q).index for q in inst.qubits)
        name = inst.operation.name
        if name == "delay":
            samples = inst.operation.duration
        else:
            seconds = target[name][qubits].duration
            samples = seconds / target.dt
            assert abs(samples - round(samples)) < 1e-6, (name, qubits, samples)
        assert round(samples) % grid == 0, (name, qubits, samples)


@pytest.mark.parametrize("device", ["manila", "brisbane", "torino"])
def test_idle_thermal_equals_aer_on_qiskits_alap_schedule(device):
    """qsim's ``idle="thermal"`` against Qiskit's own schedule and Aer's relaxation: each random
    instance's native export scheduled by ALAPScheduleAnalysis + PadDelay with the fake
    backend's durations, run under NoiseModel.from_backend (whose RelaxationNoisePass relaxes
    every delay), the explicit channels within 1e-9 and Aer's noise-model path within the mass
    it drops."""
    rng = np.random.default_rng(22)
    model = noise_model(device)
    target = fake_backend(device).target
    programs, plain, thermal, none = [], [], [], []
    for _ in range(IDLE_INSTANCES):
        policy = random_policy(rng)
        obs = rng.uniform(-1, 1, (1, D))
        circuit = to_qiskit(policy, obs[0], device, format="qasm2")
        scheduled = schedule(circuit, device)
        assert_on_the_dt_grid(scheduled, target)
        assert any(i.operation.name == "delay" for i in scheduled.data)
        programs.append(scheduled)
        plain.append(circuit)
        thermal.append(policy.expvals(obs, device, idle="thermal")[0])
        none.append(policy.expvals(obs, device)[0])
    thermal, none = np.array(thermal), np.array(none)
    exact = AerExpvals(model, explicit=True)(programs)
    np.testing.assert_allclose(exact, thermal, rtol=0, atol=1e-9)
    aer = AerExpvals(model)(programs)
    for row, program in zip(np.abs(aer - thermal), programs):
        assert np.max(row) <= dropped_mass(program, model) + 1e-9
    # the idle relaxation is visible, and without the schedule Aer's model is idle="none"
    assert np.max(np.abs(thermal - none)) > 1e-4
    np.testing.assert_allclose(AerExpvals(model, explicit=True)(plain[:3]), none[:3], rtol=0, atol=1e-9)


def test_bad_requests_raise_python_exceptions_naming_the_cause(run, observations, tmp_path):
    policy = qmdrl.QuantumPolicy.from_run(run)
    cases = [
        (lambda: policy.to_qasm(format="qasm4"), ValueError, r'format "qasm4"'),
        (lambda: policy.to_qasm(format="qasm2"), ValueError, r"OpenQASM 2\.0 has no inputs"),
        (lambda: policy.to_qasm("nowhere"), ValueError, r"no shipped device `nowhere`"),
        (lambda: policy.to_qasm(obs=[0.1, 0.2]), ValueError, r"has 2 entries, the policy's has 10"),
        (lambda: policy.expvals(observations[:, :3], "manila"), ValueError, r"has 3 entries"),
        (lambda: policy.values_from_expval(np.zeros((2, 3))), ValueError, r"values have length 6"),
        (lambda: qmdrl.QuantumPolicy.from_run(run, agent=2), ValueError, r"agent 2 is out of range: the run has 2 agents"),
        (lambda: qmdrl.QuantumPolicy.from_run(tmp_path / "none"), RuntimeError, r"not a run folder"),
        (lambda: noise_model("nowhere"), ValueError, r"no fake backend for device 'nowhere'"),
        (lambda: policy.expvals(observations, "manila", idle="hot"), ValueError, r'idle "hot": expected "none" or "thermal"'),
        (lambda: to_qiskit(policy, observations[0], "manila", format="qasm4"), ValueError, r"format 'qasm4'"),
    ]
    # one depolarizing channel per wire after every gate: 2 re-uploads x (5 encoder RY + 5 U3
    # on one wire, 5 CU3 on two) = 40
    noisy = qmdrl.QuantumPolicy({"noise": {"depolarizing": 0.01}}, obs_dim=D, n_actions=A)
    cases.append((lambda: noisy.to_qasm(), ValueError, r"carries 40 noise channels"))
    for call, kind, message in cases:
        with pytest.raises(kind, match=message):
            call()
    qmdrl.train("smoke", "random", 0, tmp_path / "random", {"train.epochs": 1})
    with pytest.raises(ValueError, match=r"trained no quantum actor \(policy random"):
        qmdrl.QuantumPolicy.from_run(tmp_path / "random")


def test_without_qiskit_the_module_names_the_extra():
    blocked = "import sys; sys.modules['qiskit'] = None; import qmdrl.qiskit"
    out = subprocess.run([sys.executable, "-c", blocked], capture_output=True, text=True)
    assert out.returncode != 0
    assert "ImportError: qmdrl.qiskit needs the optional packages" in out.stderr, out.stderr
    assert "pip install 'qmdrl[qiskit]'" in out.stderr


def test_the_aer_episode_example_agrees_with_qsim(run):
    out = subprocess.run(
        [sys.executable, str(EXAMPLE), str(run), "--device", "manila", "--steps", "3"],
        check=True,
        capture_output=True,
        text=True,
        timeout=600,
    )
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    steps, total = rows[:-1], rows[-1]
    assert [r["t"] for r in steps] == [0, 1, 2]
    assert total["decisions"] == 6 and total["device"] == "manila"  # 3 steps x 2 drones
    # Aer's noise-model path: within the terms it drops (see the test above)
    assert 0 < total["max_abs_dz"] < 1e-7
    assert total["agreement"] == 1.0
