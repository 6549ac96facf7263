"""The Qiskit side of crates/qdevice/tests/oracle.rs.

Reads {"devices": [...]} on stdin. Each device names a fake backend class of
qiskit_ibm_runtime.fake_provider, the physical qubit each logical qubit is measured on, one
OpenQASM 3 program with every angle symbolic ("symbolic": parameters p<j> and observation x<i>
as `input float[64]`), and its instances: OpenQASM 3 and 2.0 with the values ("qasm3",
"qasm2"), the values by name ("values"), and for some of them the OpenQASM 3 program with the
parameters baked in and the observation as inputs ("qasm3_inputs"). For every instance it
prints <Z_k> at the measured qubits:

- "noisy", "noisy_symbolic": AerSimulator(method="density_matrix") with
  NoiseModel.from_backend of the backend on "qasm3" (read by qiskit.qasm3.loads_experimental,
  Qiskit's native reader) and on the symbolic program (read once by qiskit.qasm3.loads, i.e.
  qiskit-qasm3-import) bound to the values, with the noise model's readout error applied
  (P(m=0) - P(m=1) from its ReadoutError probability matrix);
- "noiseless3", "noiseless_symbolic", "noiseless2" (and "noiseless3_loads",
  "noiseless3_inputs" where "qasm3_inputs" is given: both programs read by qiskit.qasm3.loads):
  AerSimulator(method="statevector") without noise;
- "exact" (the first "exact_instances"): the exact channels of the same noise model
  (qiskit.quantum_info: each gate's Operator, then its QuantumError's SuperOp), readout applied;
- "aer_dropped": the probability mass of the QuantumError terms Aer's simulator drops (at most
  1e-10 each) over the circuit: a bound on |"noisy" - "exact"|;
- "ecr_definition_error": max |U_def - e^{i phi} U_ECRGate| of the exported ecr definitions.

qiskit.qasm3.loads takes seconds per program of this size here, which is why every instance
is also read by the native reader and only a few by loads. Custom `ecr` gates built from a
program's definition are replaced by Qiskit's ECRGate (the definition checked against it), so
the noise model's "ecr" errors apply.
"""

import json
import sys

import numpy as np
from qiskit import qasm2, qasm3
from qiskit.circuit import QuantumCircuit
from qiskit.circuit.library import ECRGate
from qiskit.quantum_info import DensityMatrix, Operator, SuperOp
import qiskit_ibm_runtime.fake_provider as fake_provider
from qiskit_aer import AerSimulator
from qiskit_aer.noise import NoiseModel


def phase_distance(a, b):
    k = np.unravel_index(np.argmax(np.abs(b)), b.shape)
    return float(np.max(np.abs(a - (a[k] / b[k]) * b)))


def with_standard_ecr(circ):
    """The circuit with every custom `ecr` replaced by ECRGate; the largest distance of a
    custom definition from ECRGate up to phase."""
    out = QuantumCircuit(*circ.qregs, *circ.cregs)
    worst = 0.0
    for inst in circ.data:
        op = inst.operation
        if op.name == "ecr" and not isinstance(op, ECRGate):
            worst = max(worst, phase_distance(Operator(op).data, Operator(ECRGate()).data))
            op = ECRGate()
        out.append(op, inst.qubits, inst.clbits)
    return out, worst


# qiskit-aer 0.18.4's simulator drops every term of a QuantumError whose probability is at
# most this (not renormalising): measured, a Pauli term of probability 1e-10 vanishes while one
# of 1e-9 is kept, and with those terms dropped the exact evolution equals Aer's to 1e-16.
AER_DROPPED = 1e-10


def dropped_mass(nm, circ):
    """Sum over the circuit's noisy instructions of the probabilities Aer drops: a bound on
    how far Aer's <Z_k> (readout included) can lie from the exact channels' (a dropped term of
    probability p moves every <Z_k> by at most p)."""
    errors = nm._local_quantum_errors
    cache = {}
    total = 0.0
    for inst in circ.data:
        key = (inst.operation.name, tuple(circ.find_bit(q).index for q in inst.qubits))
        if key not in cache:
            e = errors.get(key[0], {}).get(key[1])
            cache[key] = 0.0 if e is None else sum(p for p in e.probabilities if p <= AER_DROPPED)
        total += cache[key]
    return total


def exact_expectations(circ, measured, nm):
    """<Z_k> of the exact channels of the noise model (qiskit.quantum_info: each gate, then the
    SuperOp of its QuantumError), on the qubits the circuit uses, readout applied."""
    c = circ.copy()
    c.remove_final_measurements()
    used = sorted({c.find_bit(q).index for inst in c.data for q in inst.qubits} | set(measured))
    rho = DensityMatrix.from_label("0" * len(used))
    errors = nm._local_quantum_errors
    cache = {}
    for inst in c.data:
        phys = tuple(c.find_bit(q).index for q in inst.qubits)
        qargs = [used.index(q) for q in phys]
        rho = rho.evolve(Operator(inst.operation), qargs=qargs)
        key = (inst.operation.name, phys)
        if key not in cache:
            e = errors.get(key[0], {}).get(key[1])
            cache[key] = None if e is None else SuperOp(e)
        if cache[key] is not None:
            rho = rho.evolve(cache[key], qargs=qargs)
    probs = rho.probabilities([used.index(q) for q in measured])
    return [readout_applied(float(sum(probs[b] * (1 - 2 * ((b >> k) & 1)) for b in range(len(probs)))), q, nm)
            for k, q in enumerate(measured)]


def readout_applied(zk, q, nm):
    r = nm._local_readout_errors[(q,)].probabilities  # rows: prepared 0 / 1; columns: measured 0 / 1
    p0, p1 = (1 + zk) / 2, (1 - zk) / 2
    return p0 * (r[0][0] - r[0][1]) + p1 * (r[1][0] - r[1][1])


def with_saves(circ, measured):
    """The circuit without its final measurements, saving the probabilities of the measured
    qubits. (save_expectation_value on single qubits of a 127-qubit circuit, truncated to the
    qubits it uses, returned one value for all of them with qiskit-aer 0.18.4; the
    probabilities are right.)"""
    c = circ.copy()
    c.remove_final_measurements()
    c.save_probabilities(measured, label="p")
    return c


def expectations(circs, measured, sim, readout=None):
    """<Z_k> at each measured qubit of every circuit (one batched run), readout applied."""
    data = sim.run([with_saves(c, measured) for c in circs]).result()
    n = len(measured)
    out = []
    for i in range(len(circs)):
        p = np.asarray(data.data(i)["p"])
        z = [float(sum(p[b] * (1 - 2 * ((b >> k) & 1)) for b in range(2**n))) for k in range(n)]
        if readout is not None:
            z = [readout_applied(zk, q, readout) for zk, q in zip(z, measured)]
        out.append(z)
    return out


def main():
    devices = json.load(sys.stdin)["devices"]
    ideal = AerSimulator(method="statevector")
    custom = list(qasm3.STDGATES_INC_GATES) + [qasm3.CustomGate(ECRGate, "ecr", 0, 2)]
    results = []
    for device in devices:
        nm = NoiseModel.from_backend(getattr(fake_provider, device["backend"])())
        noisy_sim = AerSimulator(method="density_matrix", noise_model=nm)
        ro = nm
        m = device["measured"]
        symbolic, d_sym = with_standard_ecr(qasm3.loads(device["symbolic"]))
        by_name = {p.name: p for p in symbolic.parameters}
        programs = {key: [] for key in ["c3", "cs", "c2", "cl", "ci"]}
        worst = d_sym
        for inst in device["instances"]:
            c3, d3 = with_standard_ecr(qasm3.loads_experimental(inst["qasm3"], custom_gates=custom))
            if set(by_name) != set(inst["values"]):
                raise SystemExit(f"parameters {sorted(by_name)} vs values {sorted(inst['values'])}")
            cs = symbolic.assign_parameters({by_name[k]: v for k, v in inst["values"].items()})
            c2, d2 = with_standard_ecr(qasm2.loads(inst["qasm2"]))
            programs["c3"].append(c3)
            programs["cs"].append(cs)
            programs["c2"].append(c2)
            worst = max(worst, d3, d2)
            if "qasm3_inputs" in inst:
                cl, dl = with_standard_ecr(qasm3.loads(inst["qasm3"]))
                ci, di = with_standard_ecr(qasm3.loads(inst["qasm3_inputs"]))
                names = {p.name: p for p in ci.parameters}
                programs["cl"].append(cl)
                programs["ci"].append(ci.assign_parameters({p: inst["values"][n] for n, p in names.items()}))
                worst = max(worst, dl, di)
        columns = {
            "noisy": expectations(programs["c3"], m, noisy_sim, ro),
            "noisy_symbolic": expectations(programs["cs"], m, noisy_sim, ro),
            "noiseless3": expectations(programs["c3"], m, ideal),
            "noiseless_symbolic": expectations(programs["cs"], m, ideal),
            "noiseless2": expectations(programs["c2"], m, ideal),
            "noiseless3_loads": expectations(programs["cl"], m, ideal) if programs["cl"] else [],
            "noiseless3_inputs": expectations(programs["ci"], m, ideal) if programs["ci"] else [],
            "exact": [exact_expectations(c, m, nm) for c in programs["c3"][: device["exact_instances"]]],
            "aer_dropped": [dropped_mass(nm, c) for c in programs["c3"]],
        }
        for i in range(len(device["instances"])):
            r = {key: col[i] for key, col in columns.items() if i < len(col)}
            r["ecr_definition_error"] = worst
            results.append(r)
    import qiskit, qiskit_aer, qiskit_ibm_runtime

    versions = {
        "qiskit": qiskit.__version__,
        "qiskit-aer": qiskit_aer.__version__,
        "qiskit-ibm-runtime": qiskit_ibm_runtime.__version__,
    }
    json.dump({"results": results, "versions": versions}, sys.stdout)


if __name__ == "__main__":
    main()
