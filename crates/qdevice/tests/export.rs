//! `qdevice::export_qasm` / `logical_qasm`: the logical program of a circuit holding every
//! qsim gate kind — angles from parameter slots, input slots with a scale, and constants —
//! read by Qiskit (`qasm3.loads` with values, with the observation as inputs bound by Qiskit,
//! with every slot symbolic and bound; `qasm2.loads`), its `Statevector` ⟨Z_k⟩ equal to qsim's
//! within 1e-10; and the refusals (channels, OpenQASM 2.0 without an observation, slices of
//! the wrong length), each error value asserted. The Qiskit half needs a Python with qiskit
//! and qiskit-qasm3-import (`$QMDRL_PYTHON`); skipped without one, failing when `CI=true`.

use qdevice::{ExportError, QasmAngles, QasmRequest, QasmVersion, export_qasm, logical_qasm};
use qsim::{Angle, Batch, Channel, Circuit, GateKind, Simulate, Simulator};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::json;

const N: usize = 3;

/// Every gate kind on 3 qubits, twice (on wire 0 and pairs (1, 0), then on wire 1 and pairs
/// (2, 1)), after a layer of Hadamards each time, its angles taken in
/// turn from a parameter slot, an input slot scaled by 0.7 and a constant; the slot values.
fn every_gate_circuit(rng: &mut ChaCha8Rng) -> (Circuit, Vec<f64>, Vec<f64>) {
    let mut c = Circuit::new(N).expect("3 qubits");
    let (mut np, mut ni, mut turn) = (0, 0, 0);
    let mut angle = || {
        turn += 1;
        match turn % 3 {
            0 => {
                np += 1;
                Angle::Param(np - 1)
            }
            1 => {
                ni += 1;
                Angle::input(ni - 1, 0.7)
            }
            _ => Angle::Const(0.3 * turn as f64),
        }
    };
    for round in 0..2 {
        for w in 0..N {
            c.h(w).expect("h");
        }
        for kind in GateKind::ALL {
            let wires: Vec<usize> = match kind.n_wires() {
                1 => vec![round],
                _ => vec![round + 1, round],
            };
            let angles: Vec<Angle> = (0..kind.n_angles()).map(|_| angle()).collect();
            c.push(kind, &wires, &angles).expect("push");
        }
    }
    let params = (0..c.n_params())
        .map(|_| rng.random_range(-3.0..3.0))
        .collect();
    let inputs = (0..c.n_inputs())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    (c, params, inputs)
}

#[test]
fn every_gate_kind_reads_back_in_qiskit_with_qsims_expectations() {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let mut cases = Vec::new();
    for _ in 0..3 {
        let (c, params, inputs) = every_gate_circuit(&mut rng);
        let mut z = vec![0.0; N];
        Simulator::new(&c, 1)
            .expect("sim")
            .forward(Batch::new(&params, &inputs, 1), &mut z)
            .expect("forward");
        let program = |v, angles| logical_qasm(&c, v, angles).expect("exports");
        let values = QasmAngles::Values {
            params: &params,
            inputs: &inputs,
        };
        let bound: serde_json::Map<_, _> = (0..params.len())
            .map(|j| (format!("p{j}"), json!(params[j])))
            .chain((0..inputs.len()).map(|i| (format!("x{i}"), json!(inputs[i]))))
            .collect();
        cases.push(json!({
            "qasm3": program(QasmVersion::V3, values),
            "qasm2": program(QasmVersion::V2, values),
            "inputs": program(QasmVersion::V3, QasmAngles::Inputs { params: &params }),
            "symbolic": program(QasmVersion::V3, QasmAngles::Symbolic),
            "values": bound,
            "qsim": z,
        }));
    }
    let text = cases[0]["qasm3"].as_str().expect("text");
    for name in [
        "cu(", "crx(", "cry(", "crz(", "u3(", "swap ", "cx ", "cz ", "s q", "t q",
    ] {
        assert!(text.contains(name), "{name} missing from\n{text}");
    }
    let text2 = cases[0]["qasm2"].as_str().expect("text");
    assert!(text2.contains("cu3(") && !text2.contains("crx(") && !text2.contains("cry("));
    qiskit_agrees(&cases);
}

/// Each case's four programs in Qiskit: ⟨Z_k⟩ of `q[k]` within 1e-10 of qsim's.
fn qiskit_agrees(cases: &[serde_json::Value]) {
    let Some(python) = testkit::python_with(
        "qiskit, qiskit_qasm3_import",
        "pip install qiskit qiskit-qasm3-import into $QMDRL_PYTHON",
    ) else {
        return;
    };
    let script = r#"
import json, sys
from qiskit import qasm2, qasm3
from qiskit.quantum_info import Statevector, SparsePauliOp
def z(c):
    c = c.remove_final_measurements(inplace=False)
    sv = Statevector(c)
    n = c.num_qubits
    return [sv.expectation_value(SparsePauliOp.from_sparse_list([("Z", [k], 1)], n)).real for k in range(n)]
def bind(c, values):
    return c.assign_parameters({p: values[p.name] for p in c.parameters})
out = []
for case in json.load(sys.stdin):
    out.append([z(qasm3.loads(case["qasm3"])), z(qasm2.loads(case["qasm2"])),
                z(bind(qasm3.loads(case["inputs"]), case["values"])),
                z(bind(qasm3.loads(case["symbolic"]), case["values"]))])
print(json.dumps(out))
"#;
    let input = serde_json::Value::from(cases.to_vec()).to_string();
    let stdout = testkit::run_python(&python, script, &input);
    let got: Vec<Vec<Vec<f64>>> = serde_json::from_slice(&stdout).expect("json");
    for (case, programs) in cases.iter().zip(&got) {
        let qsim: Vec<f64> = serde_json::from_value(case["qsim"].clone()).expect("qsim");
        for (which, z) in ["qasm3", "qasm2", "inputs", "symbolic"]
            .iter()
            .zip(programs)
        {
            for k in 0..N {
                assert!(
                    (z[k] - qsim[k]).abs() < 1e-10,
                    "{which}, qubit {k}: qiskit {}, qsim {}",
                    z[k],
                    qsim[k]
                );
            }
        }
    }
}

#[test]
fn refusals_are_error_values() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (c, params, inputs) = every_gate_circuit(&mut rng);
    let logical = |version, obs| QasmRequest {
        version,
        device: None,
        obs,
    };
    let check = |circuit: &Circuit, params: &[f64], req: QasmRequest<'_>, want: ExportError| {
        assert_eq!(export_qasm(circuit, params, &req), Err(want));
    };
    check(
        &c,
        &params,
        logical(QasmVersion::V2, None),
        ExportError::Qasm2NeedsObservation,
    );
    check(
        &c,
        &params,
        logical(QasmVersion::V3, Some(&inputs[1..])),
        ExportError::ObservationLength {
            got: inputs.len() - 1,
            expected: inputs.len(),
        },
    );
    check(
        &c,
        &params[1..],
        logical(QasmVersion::V3, None),
        ExportError::ParamLength {
            got: params.len() - 1,
            expected: params.len(),
        },
    );
    let mut noisy = c.clone();
    noisy
        .channel(0, Channel::Depolarizing(0.01))
        .expect("channel");
    noisy.channel(2, Channel::BitFlip(0.02)).expect("channel");
    check(
        &noisy,
        &params,
        logical(QasmVersion::V3, None),
        ExportError::Channels { count: 2 },
    );
    assert_eq!(
        logical_qasm(&c, QasmVersion::V2, QasmAngles::Symbolic),
        Err(ExportError::Qasm2NeedsObservation)
    );
    // a longer vector is a policy's (angles, then its head): the first n_params are the angles
    let mut with_head = params.clone();
    with_head.extend([9.0, 9.0]);
    let req = logical(QasmVersion::V3, Some(&inputs));
    assert_eq!(
        export_qasm(&c, &with_head, &req),
        export_qasm(&c, &params, &req)
    );
}
