"""``qmdrl.qiskit``: a trained Q-policy in Qiskit (optional: ``pip install 'qmdrl[qiskit]'``).

The program is the Rust export (:meth:`qmdrl.QuantumPolicy.to_qasm`, as ``cargo xtask export``);
this module only reads it with Qiskit's OpenQASM 3 reader and runs it in Qiskit Aer:

- :func:`to_qiskit` -- the policy's circuit as a ``QuantumCircuit`` (logical, or native on a
  device's physical qubits), the observation bound or left as parameters ``x<i>``;
- :func:`bind_observation` -- such a circuit with one observation bound;
- :func:`noise_model` -- Aer's ``NoiseModel.from_backend`` of the qiskit-ibm-runtime fake
  backend a shipped device was converted from (:data:`FAKE_BACKENDS`);
- :class:`AerExpvals` -- ``<Z_k>`` of such circuits in Aer (state vector, or density matrix
  with a noise model and its readout error), logical qubit ``k`` read where the program
  measures it: the numbers :meth:`qmdrl.QuantumPolicy.expvals` gives from qsim;
- :func:`with_explicit_noise` -- a circuit with its noise model's gate errors written into it
  as ``kraus`` instructions (``AerExpvals(model, explicit=True)`` runs those);
- :func:`schedule` -- a native circuit scheduled as qsim's ``idle="thermal"`` schedules it
  (Qiskit's ``ALAPScheduleAnalysis`` and ``PadDelay`` with the fake backend's durations), so
  that the noise model's relaxation on ``Delay`` instructions (``NoiseModel.from_backend`` adds a
  ``RelaxationNoisePass`` for them) is the relaxation of idle qubits
  (``QuantumPolicy.expvals(obs, device, idle="thermal")``).

**Aer drops small error terms.** Given a noise model, qiskit-aer (0.18.4) drops every term of a
``QuantumError`` whose probability is at most 1e-10, without renormalising (measured in
crates/qdevice/tests/oracle.rs), which moves ``<Z_k>`` of a Q-policy circuit by a few 1e-9 from
the noise model's exact channels. The same channels appended to the circuit as ``kraus``
instructions are applied in full by Aer's density-matrix method: that agrees with qsim's device
simulation within 1e-9, Aer's own noise-model path only within those dropped terms.

The export defines ``ecr`` from ``cx`` and rotations (it is in neither include file); it equals
Qiskit's ``ECRGate`` up to a global phase (checked by the device oracle,
crates/qdevice/tests/oracle.rs), and :func:`to_qiskit` puts ``ECRGate`` in its place so that
the noise model's ``ecr`` errors apply.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

_EXTRA = "pip install 'qmdrl[qiskit]'"
try:
    import qiskit_ibm_runtime.fake_provider as _fake_provider
    import qiskit_qasm3_import  # noqa: F401  (qiskit.qasm3.loads needs it)
    from qiskit import qasm2, qasm3
    from qiskit.circuit import QuantumCircuit
    from qiskit.circuit.library import ECRGate
    from qiskit.quantum_info import Kraus
    from qiskit.transpiler import PassManager
    from qiskit.transpiler.passes import ALAPScheduleAnalysis, PadDelay
    from qiskit_aer import AerSimulator
    from qiskit_aer.noise import NoiseModel
except ImportError as e:  # pragma: no cover - exercised without the extra installed
    raise ImportError(
        "qmdrl.qiskit needs the optional packages qiskit, qiskit-aer, qiskit-ibm-runtime and "
        f"qiskit-qasm3-import ({_EXTRA}): {e}"
    ) from e

#: The qiskit-ibm-runtime fake backend each shipped device's calibration was converted from
#: (``devices/NAME.toml``'s provenance).
FAKE_BACKENDS: dict[str, str] = {
    "manila": "FakeManilaV2",
    "brisbane": "FakeBrisbane",
    "torino": "FakeTorino",
}


def to_qiskit(
    policy: Any, obs: Any = None, device: str | None = None, *, format: str = "qasm3"
) -> QuantumCircuit:
    """The policy's circuit read by ``qiskit.qasm3.loads`` from ``policy.to_qasm(device,
    "qasm3", obs)``: the logical circuit (``device=None``) or the native one on the device's
    physical qubits, with a final measurement of logical qubit ``k`` into clbit ``k``.
    ``obs=None`` leaves the observation as parameters ``x<i>`` (:func:`bind_observation`
    binds them), which reads the program once for a whole episode. ``format="qasm2"`` reads
    the OpenQASM 2.0 export instead (``obs`` required) with ``qiskit.qasm2.loads`` and Qiskit's
    standard gates for the ones the program defines (``sx``), in milliseconds where
    ``qasm3.loads`` takes seconds."""
    if format == "qasm2":
        circuit = qasm2.loads(
            policy.to_qasm(device=device, format="qasm2", obs=obs),
            custom_instructions=qasm2.LEGACY_CUSTOM_INSTRUCTIONS,
        )
    elif format == "qasm3":
        circuit = qasm3.loads(policy.to_qasm(device=device, format="qasm3", obs=obs))
    else:
        raise ValueError(f"format {format!r}: expected 'qasm3' or 'qasm2'")
    return _with_standard_ecr(circuit)


def bind_observation(circuit: QuantumCircuit, obs: Any) -> QuantumCircuit:
    """``circuit`` from :func:`to_qiskit` with ``obs=None`` and the observation ``obs`` bound
    (parameter ``x<i>`` to ``obs[i]``)."""
    values = np.asarray(obs, dtype=np.float64)
    return circuit.assign_parameters({p: float(values[int(p.name[1:])]) for p in circuit.parameters})


def fake_backend(device: str) -> Any:
    """A new instance of the fake backend of :data:`FAKE_BACKENDS` for ``device``."""
    try:
        name = FAKE_BACKENDS[device]
    except KeyError:
        raise ValueError(
            f"no fake backend for device {device!r} (shipped: {sorted(FAKE_BACKENDS)})"
        ) from None
    return getattr(_fake_provider, name)()


def noise_model(device: str) -> NoiseModel:
    """``NoiseModel.from_backend`` of the device's fake backend: the model qsim's device
    simulation reproduces channel for channel (docs/devices.md)."""
    return NoiseModel.from_backend(fake_backend(device))


def schedule(circuit: QuantumCircuit, device: str) -> QuantumCircuit:
    """``circuit`` (native, on the device's physical qubits: :func:`to_qiskit` with a device)
    scheduled as qsim's ``idle="thermal"`` schedules it: Qiskit's ``ALAPScheduleAnalysis``
    then ``PadDelay``, both with the device's fake backend ``Target`` (its durations in
    samples ``dt``), every gate as late as possible and the measurements ending together; then
    the delays on qubits no other instruction touches are removed (those qubits stay in
    ``|0>``, on which relaxation with excited population 0 is the identity, and Aer would
    otherwise simulate every qubit of the device). Run under :func:`noise_model`, the model's
    relaxation pass puts thermal relaxation on each remaining delay (docs/devices.md, "Idle
    relaxation")."""
    target = fake_backend(device).target
    scheduled = PassManager([ALAPScheduleAnalysis(target=target), PadDelay(target=target)]).run(
        circuit
    )
    used = {
        scheduled.find_bit(q).index
        for inst in scheduled.data
        if inst.operation.name != "delay"
        for q in inst.qubits
    }
    out = scheduled.copy_empty_like()
    for inst in scheduled.data:
        if inst.operation.name == "delay" and scheduled.find_bit(inst.qubits[0]).index not in used:
            continue
        out.append(inst.operation, inst.qubits, inst.clbits)
    return out


def with_explicit_noise(
    circuit: QuantumCircuit, noise_model: NoiseModel, channels: dict | None = None
) -> QuantumCircuit:
    """``circuit`` with the ``QuantumError`` ``noise_model`` attaches to each of its gates
    (by name and qubits) appended after the gate as a ``kraus`` instruction, so that Aer
    applies it in full (see the module docs). Reads the model's per-qubit gate errors
    (``NoiseModel.from_backend`` adds no all-qubit ones; a model with any is refused). A
    circuit with ``Delay`` instructions (:func:`schedule`) first goes through the model's own
    noise passes (``from_backend``'s relaxation on delays, which Aer runs the same way), and
    the errors they insert become ``kraus`` instructions too. ``channels`` caches the
    instructions between calls with one model."""
    errors = getattr(noise_model, "_local_quantum_errors", None)
    if errors is None or getattr(noise_model, "_default_quantum_errors", {}):
        raise ValueError(
            "with_explicit_noise reads a noise model's per-qubit gate errors "
            "(qiskit-aer's NoiseModel._local_quantum_errors, as from_backend builds them)"
        )
    passes = noise_model._pass_manager()
    if passes is not None and any(i.operation.name == "delay" for i in circuit.data):
        circuit = passes.run(circuit)
    out = circuit.copy_empty_like()
    channels = {} if channels is None else channels
    for inst in circuit.data:
        if inst.operation.name == "quantum_channel":  # a noise pass's QuantumError
            out.append(Kraus(inst.operation).to_instruction(), inst.qubits)
            continue
        out.append(inst.operation, inst.qubits, inst.clbits)
        key = (inst.operation.name, tuple(circuit.find_bit(q).index for q in inst.qubits))
        if key not in channels:
            error = errors.get(key[0], {}).get(key[1])
            channels[key] = None if error is None else Kraus(error).to_instruction()
        if channels[key] is not None:
            out.append(channels[key], inst.qubits)
    return out


class AerExpvals:
    """``<Z_k>`` of exported circuits in Qiskit Aer, exactly (no shots): a state vector
    without ``noise_model``; with one, the density matrix under it and its readout error
    applied per measured qubit, ``P(measured 0) - P(measured 1)``. ``explicit=True`` runs
    the gate errors as ``kraus`` instructions in the circuit (:func:`with_explicit_noise`)
    instead of through Aer's noise-model path, which drops terms of probability <= 1e-10."""

    def __init__(self, noise_model: NoiseModel | None = None, *, explicit: bool = False) -> None:
        self.noise_model = noise_model
        self.explicit = explicit and noise_model is not None
        self._channels: dict[tuple[str, tuple[int, ...]], Any] = {}
        if noise_model is None:
            self._sim = AerSimulator(method="statevector")
            self._readout: dict[int, np.ndarray] = {}
        else:
            model = None if self.explicit else noise_model
            self._sim = AerSimulator(method="density_matrix", noise_model=model)
            self._readout = _readout_matrices(noise_model.to_dict())

    def __call__(self, circuits: Iterable[QuantumCircuit]) -> np.ndarray:
        """One row of ``<Z_k>`` per circuit (``k`` the clbit logical qubit ``k`` is measured
        into), all circuits in one Aer run."""
        circuits = list(circuits)
        if self.explicit:
            circuits = [with_explicit_noise(c, self.noise_model, self._channels) for c in circuits]
        measured = [_measured_qubits(c) for c in circuits]
        runs = [_with_saved_probabilities(c, m) for c, m in zip(circuits, measured)]
        result = self._sim.run(runs).result()
        rows = []
        for i, m in enumerate(measured):
            p = np.asarray(result.data(i)["p"], dtype=np.float64)
            rows.append([self._read_out(_z_of_bit(p, k), q) for k, q in enumerate(m)])
        return np.array(rows, dtype=np.float64)

    def _read_out(self, z: float, qubit: int) -> float:
        r = self._readout.get(qubit)
        if r is None:
            return z
        p0, p1 = (1 + z) / 2, (1 - z) / 2
        return p0 * (r[0, 0] - r[0, 1]) + p1 * (r[1, 0] - r[1, 1])


def _readout_matrices(model: Mapping[str, Any]) -> dict[int, np.ndarray]:
    """Per qubit, the readout error's matrix (rows: prepared 0 / 1; columns: measured 0 / 1)
    from ``NoiseModel.to_dict()``."""
    out = {}
    for error in model["errors"]:
        if error["type"] == "roerror":
            (qubit,) = error["gate_qubits"][0]
            out[int(qubit)] = np.asarray(error["probabilities"], dtype=np.float64)
    return out


def _measured_qubits(circuit: QuantumCircuit) -> list[int]:
    """The qubit measured into clbit ``k``, for every clbit."""
    by_clbit = {}
    for inst in circuit.data:
        if inst.operation.name == "measure":
            by_clbit[circuit.find_bit(inst.clbits[0]).index] = circuit.find_bit(inst.qubits[0]).index
    if sorted(by_clbit) != list(range(len(by_clbit))):
        raise ValueError(f"the circuit does not measure into clbits 0..n-1: {by_clbit}")
    return [by_clbit[k] for k in range(len(by_clbit))]


def _with_saved_probabilities(circuit: QuantumCircuit, measured: list[int]) -> QuantumCircuit:
    c = circuit.remove_final_measurements(inplace=False)
    c.save_probabilities(measured, label="p")
    return c


def _z_of_bit(p: np.ndarray, k: int) -> float:
    """``P(bit k = 0) - P(bit k = 1)`` of probabilities over the saved qubits (qubit ``k`` of
    the list is bit ``k`` of the index, Qiskit's order)."""
    bits = (np.arange(len(p)) >> k) & 1
    return float(np.sum(p * (1 - 2 * bits)))


def _with_standard_ecr(circuit: QuantumCircuit) -> QuantumCircuit:
    """``circuit`` with every ``ecr`` the program defined replaced by ``ECRGate``."""
    if not any(i.operation.name == "ecr" for i in circuit.data):
        return circuit
    out = circuit.copy_empty_like()
    for inst in circuit.data:
        op = inst.operation
        out.append(ECRGate() if op.name == "ecr" else op, inst.qubits, inst.clbits)
    return out
