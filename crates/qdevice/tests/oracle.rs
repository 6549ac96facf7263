//! The oracle: for each shipped device and 50 random Q-policy instances (parameters and
//! observations), the exported OpenQASM run by Qiskit Aer (`AerSimulator(method=
//! "density_matrix")` with `NoiseModel.from_backend` of the matching fake backend; readout
//! applied) against qsim's device simulation, and the export without noise (Aer's state
//! vector: OpenQASM 3 with values, with every angle symbolic and bound, with the observation
//! as `input float[64]`, and OpenQASM 2.0) against qsim's noiseless ⟨Z⟩ of the logical
//! circuit within 1e-10. Every export parses in Qiskit's readers (`qasm3.loads_experimental`,
//! `qasm3.loads`, `qasm2.loads`; see `aer_oracle.py` for which reads which).
//!
//! With noise, two references: the exact channels of Aer's noise model (each gate, then its
//! `QuantumError`'s `SuperOp`, in `qiskit.quantum_info`) must equal qsim within 1e-9 (first
//! `EXACT` instances per device); Aer's simulator itself drops the terms of a `QuantumError`
//! with probability ≤ 1e-10 (measured in qiskit-aer 0.18.4; with them dropped, the exact
//! evolution matches Aer's to 1e-16), which moves its ⟨Z⟩ by up to a few 1e-9 over these
//! circuits, so each instance's |Aer − qsim| must lie within the mass Aer drops on it.
//!
//! Needs a Python with qiskit, qiskit-aer, qiskit-ibm-runtime and qiskit-qasm3-import
//! (`$QMDRL_PYTHON`); skipped without one, failing when `CI=true`.

use std::io::Write;
use std::process::{Command, Stdio};

use qdevice::{
    DeviceCircuit, DeviceSimulator, LayoutChoice, QasmAngles, QasmVersion, ReadoutModel, shipped,
};
use qpolicy::QuantumConfig;
use qpolicy::quantum::build_circuit;
use qsim::{Batch, Simulate, Simulator};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{Value, json};

const INSTANCES: usize = 50;
const DEVICES: [(&str, &str); 3] = [
    ("manila", "FakeManilaV2"),
    ("brisbane", "FakeBrisbane"),
    ("torino", "FakeTorino"),
];

/// Instances whose programs `qiskit.qasm3.loads` also reads (seconds per program).
const READ_BY_LOADS: usize = 1;
/// Instances Python also evolves exactly through the noise model's channels.
const EXACT: usize = 10;

/// One device's entry for Python and qsim's values (noisy, noiseless), each `INSTANCES × q`
/// with logical qubit k's value at `[i·q + k]`.
fn device_cases(
    name: &str,
    backend: &str,
    q: usize,
    obs_dim: usize,
    rng: &mut ChaCha8Rng,
) -> (Value, Vec<f64>, Vec<f64>) {
    let dev = shipped(name).expect(name);
    let logical =
        build_circuit(&QuantumConfig::default(), obs_dim, q).expect("the Q-policy's circuit");
    let noisy = DeviceCircuit::new(&logical, &dev, &LayoutChoice::Auto, Some(ReadoutModel::Aer))
        .expect("compiles");
    let native = noisy.native.clone();
    let (np, ni) = (logical.n_params(), logical.n_inputs());
    let export = |v: QasmVersion, angles: QasmAngles<'_>| {
        native.to_qasm(v, dev.n_qubits(), angles).expect("exports")
    };
    let mut instances = Vec::new();
    let mut all_params = Vec::new();
    let mut inputs = Vec::new();
    for i in 0..INSTANCES {
        let params: Vec<f64> = (0..np)
            .map(|_| rng.random_range(-std::f64::consts::PI..std::f64::consts::PI))
            .collect();
        let obs: Vec<f64> = (0..ni).map(|_| rng.random_range(-1.0..1.0)).collect();
        let mut values: serde_json::Map<String, Value> = native
            .used_inputs()
            .iter()
            .map(|&i| (format!("x{i}"), json!(obs[i])))
            .collect();
        values.extend(
            native
                .used_params()
                .iter()
                .map(|&j| (format!("p{j}"), json!(params[j]))),
        );
        let concrete = QasmAngles::Values {
            params: &params,
            inputs: &obs,
        };
        let mut inst = json!({
            "qasm3": export(QasmVersion::V3, concrete),
            "qasm2": export(QasmVersion::V2, concrete),
            "values": values,
        });
        if i < READ_BY_LOADS {
            inst["qasm3_inputs"] = json!(export(
                QasmVersion::V3,
                QasmAngles::Inputs { params: &params }
            ));
        }
        instances.push(inst);
        all_params.push(params);
        inputs.extend_from_slice(&obs);
    }
    let entry = json!({
        "backend": backend,
        "measured": native.measured_physical(),
        "symbolic": export(QasmVersion::V3, QasmAngles::Symbolic),
        "exact_instances": EXACT,
        "instances": instances,
    });
    // qsim: the device model and the logical circuit without noise
    let mut device_sim = DeviceSimulator::new(noisy, 1).expect("device simulator");
    let mut ideal = Simulator::new(&logical, 1).expect("simulator");
    let (mut z_noisy, mut z_ideal) = (vec![0.0; INSTANCES * q], vec![0.0; INSTANCES * q]);
    for (i, params) in all_params.iter().enumerate() {
        let row = &inputs[i * ni..(i + 1) * ni];
        device_sim
            .forward(params, row, 1, &mut z_noisy[i * q..(i + 1) * q])
            .expect("device forward");
        ideal
            .forward(Batch::new(params, row, 1), &mut z_ideal[i * q..(i + 1) * q])
            .expect("forward");
    }
    (entry, z_noisy, z_ideal)
}

/// The largest |Aer − qsim| over the instances that carry `key`.
fn max_diff(aer: &[Value], key: &str, qsim: &[f64], q: usize) -> f64 {
    let mut worst = 0.0f64;
    for (i, r) in aer.iter().enumerate() {
        let Some(z) = r.get(key).and_then(Value::as_array) else {
            let optional = if key == "exact" { EXACT } else { READ_BY_LOADS };
            assert!(i >= optional, "instance {i} lacks {key}");
            continue;
        };
        assert_eq!(z.len(), q);
        for (k, v) in z.iter().enumerate() {
            worst = worst.max((v.as_f64().expect("number") - qsim[i * q + k]).abs());
        }
    }
    worst
}

#[test]
fn aer_runs_the_exports_as_qsim_simulates_them() {
    let setup =
        "pip install qiskit qiskit-aer qiskit-ibm-runtime qiskit-qasm3-import into $QMDRL_PYTHON";
    let Some(python) =
        testkit::python_with("qiskit_aer, qiskit_ibm_runtime, qiskit_qasm3_import", setup)
    else {
        return;
    };
    let mut rng = ChaCha8Rng::seed_from_u64(2022);
    // the default Q-policy (qpolicy's own circuit): 5 qubits, 16 observation entries
    let (q, obs_dim) = (5, 16);
    let mut devices = Vec::new();
    let mut qsim_values = Vec::new();
    for (name, backend) in DEVICES {
        let (entry, noisy, ideal) = device_cases(name, backend, q, obs_dim, &mut rng);
        devices.push(entry);
        qsim_values.push((name, noisy, ideal));
    }
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/aer_oracle.py");
    let mut child = Command::new(&python)
        .arg(script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python starts");
    let input = json!({ "devices": devices }).to_string();
    // `QDEVICE_ORACLE_DUMP=FILE` keeps the cases, to rerun the script by hand
    if let Some(path) = std::env::var_os("QDEVICE_ORACLE_DUMP") {
        std::fs::write(path, &input).expect("writes the dump");
    }
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(input.as_bytes())
        .expect("writes the cases");
    let out = child.wait_with_output().expect("python runs");
    assert!(
        out.status.success(),
        "aer_oracle.py failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let answer: Value = serde_json::from_slice(&out.stdout).expect("json");
    let results = answer["results"].as_array().expect("results");
    assert_eq!(results.len(), DEVICES.len() * INSTANCES);
    for (d, (name, noisy, ideal)) in qsim_values.iter().enumerate() {
        let r = &results[d * INSTANCES..(d + 1) * INSTANCES];
        let e_exact = max_diff(r, "exact", noisy, q);
        // Aer's simulator drops error terms of probability ≤ 1e-10: its ⟨Z⟩ lies within the
        // dropped mass of the exact channels', so qsim must too
        let mut e_noisy = 0.0f64;
        for (i, x) in r.iter().enumerate() {
            let bound = x["aer_dropped"].as_f64().expect("number") + 1e-12;
            for key in ["noisy", "noisy_symbolic"] {
                let e = max_diff(std::slice::from_ref(x), key, &noisy[i * q..(i + 1) * q], q);
                assert!(
                    e <= bound,
                    "{name} instance {i} ({key}): |Aer − qsim| = {e:e} > dropped mass {bound:e}"
                );
                e_noisy = e_noisy.max(e);
            }
        }
        let dropped = r
            .iter()
            .map(|x| x["aer_dropped"].as_f64().expect("number"))
            .fold(0.0, f64::max);
        let e_ideal = [
            "noiseless3",
            "noiseless_symbolic",
            "noiseless2",
            "noiseless3_loads",
            "noiseless3_inputs",
        ]
        .map(|key| max_diff(r, key, ideal, q))
        .into_iter()
        .fold(0.0, f64::max);
        let ecr = r
            .iter()
            .map(|x| x["ecr_definition_error"].as_f64().expect("number"))
            .fold(0.0, f64::max);
        eprintln!(
            "ORACLE {name}: max |qsim − exact channels| {e_exact:.3e}, max |qsim − AerSimulator| {e_noisy:.3e} \
             (Aer's dropped mass ≤ {dropped:.3e}), noiseless {e_ideal:.3e}, ecr definition {ecr:.1e} ({})",
            answer["versions"]
        );
        assert!(
            e_exact < 1e-9,
            "{name}: qsim vs the exact channels of Aer's noise model {e_exact:e}"
        );
        assert!(e_ideal < 1e-10, "{name}: noiseless {e_ideal:e}");
        assert!(
            ecr < 1e-12,
            "{name}: the exported ecr definition is not ECRGate ({ecr:e})"
        );
        // the noise is not negligible: the device model moves ⟨Z⟩ well beyond the tolerance
        let shift = noisy
            .iter()
            .zip(ideal.iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(shift > 1e-2, "{name}: noise moved ⟨Z⟩ by only {shift:e}");
    }
}
