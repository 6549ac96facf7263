//! `cargo xtask export` of a trained smoke run: OpenQASM 3 (observation as inputs) and 2.0
//! (with `--obs`), logical and on manila, the trained angles of the checkpoint baked in (the CLI's program
//! equals the library's export of the decoded parameters), the error cases, and — with a
//! Python holding qiskit (`$QMDRL_PYTHON`; required when `CI=true`) — both programs read by
//! Qiskit's parsers and the 2.0 instances' Statevector ⟨Z⟩ on the measured qubits equal to
//! `--expvals`' noiseless numbers within 1e-10 (logical and native).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use qdevice::{DeviceCircuit, LayoutChoice, QasmAngles, QasmVersion, ReadoutModel, shipped};
use serde_json::Value;
use trainer::RunDir;
use trainer::checkpoint::{self, Body};

const OBS: &str = "0.1,-0.2,0.3,0.4,0.5,0.6,0.7,-0.8,0.9,1.0";

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn xtask(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .current_dir(repo())
        .args(args)
        .output()
        .expect("xtask runs")
}

fn stdout_of(args: &[&str]) -> String {
    let out = xtask(args);
    assert!(
        out.status.success(),
        "xtask {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8")
}

/// The error of a failing `xtask args`.
fn error_of(args: &[&str]) -> String {
    let out = xtask(args);
    assert!(!out.status.success(), "xtask {args:?} succeeded");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn train(out: &Path, policy: &str) {
    train_with(out, policy, &[]);
}

/// [`train`] with `--set` overrides.
fn train_with(out: &Path, policy: &str, sets: &[&str]) {
    let dir = out.to_str().expect("utf-8 path");
    let sets: Vec<&str> = sets.iter().flat_map(|s| ["--set", s]).collect();
    let base = [
        "train",
        "--scenario",
        "scenarios/smoke.toml",
        "--policy",
        policy,
        "--seed",
        "5",
        "--threads",
        "1",
        "--epochs",
        "3",
        "--out",
        dir,
    ];
    stdout_of(&[&base[..], &sets].concat());
}

/// Agent `agent`'s gate angles, decoded from the run's final checkpoint.
fn trained_angles(run: &Path, agent: usize, n: usize) -> Vec<f64> {
    let dir = RunDir::new(run);
    let bytes = std::fs::read(dir.checkpoint_path()).expect("checkpoint");
    let Body::Final { policy, .. } = checkpoint::decode(&bytes, None).expect("decodes").1 else {
        panic!("not a final checkpoint");
    };
    let actors: Vec<Vec<f64>> = postcard::from_bytes(&policy).expect("actors");
    actors[agent][..n].to_vec()
}

/// The smoke scenario's quantum circuit (10 observation entries, 5 actions).
fn smoke_circuit() -> qsim::Circuit {
    let cfg = drone_run::RunConfig::load(&repo().join("scenarios/smoke.toml"), &[]).expect("cfg");
    let (d, a) = cfg.dims();
    qpolicy::quantum::build_circuit(&cfg.policy.quantum, d, a).expect("circuit")
}

#[test]
fn exports_the_trained_circuit_and_refuses_bad_requests() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let run = tmp.path().join("q");
    train(&run, "quantum");
    let r = run.to_str().expect("utf-8");
    let qasm3 = stdout_of(&["export", r, "--agent", "1", "--device", "manila"]);
    let with_obs = ["--format", "qasm2", "--obs", OBS, "--expvals"];
    let out2 = stdout_of(
        &[
            &["export", r, "--agent", "1", "--device", "manila"][..],
            &with_obs,
        ]
        .concat(),
    );
    let (qasm2, json_line) = out2.trim_end().rsplit_once('\n').expect("qasm then json");
    assert!(qasm3.starts_with("OPENQASM 3.0;"), "{qasm3}");
    assert!(qasm3.contains("input float[64] x0;"));
    assert!(qasm2.starts_with("OPENQASM 2.0;"), "{qasm2}");
    assert!(!qasm2.contains("input"));
    // manila has 5 qubits (`qreg q[5];` in 2.0): every gate's q[i] lies in 0..5
    for text in [&qasm3[..], qasm2] {
        let gates: String = text.lines().filter(|l| !l.starts_with("qreg")).collect();
        for piece in gates.split("q[").skip(1) {
            let i: usize = piece.split(']').next().expect("]").parse().expect("index");
            assert!(i < 5, "qubit {i} outside manila");
        }
    }
    // the programs are the library's export of agent 1's checkpointed angles
    let logical = smoke_circuit();
    let angles = trained_angles(&run, 1, logical.n_params());
    let dev = shipped("manila").expect("manila");
    let dc = DeviceCircuit::new(&logical, &dev, &LayoutChoice::Auto, Some(ReadoutModel::Aer))
        .expect("compiles");
    let obs: Vec<f64> = OBS.split(',').map(|v| v.parse().expect("number")).collect();
    let values = QasmAngles::Values {
        params: &angles,
        inputs: &obs,
    };
    let inputs = QasmAngles::Inputs { params: &angles };
    assert_eq!(
        qasm3,
        dc.native
            .to_qasm(QasmVersion::V3, 5, inputs)
            .expect("qasm3")
    );
    assert_eq!(
        format!("{qasm2}\n"),
        dc.native
            .to_qasm(QasmVersion::V2, 5, values)
            .expect("qasm2")
    );
    let agent0 = stdout_of(&["export", r, "--device", "manila"]);
    assert_ne!(agent0, qasm3, "agents 0 and 1 trained different angles");
    let z: Value = serde_json::from_str(json_line).expect("json line");
    assert_eq!(z["noiseless"].as_array().expect("noiseless").len(), 5);
    assert_eq!(z["device"].as_array().expect("device").len(), 5);

    // without --device: the paper's gates on q[0..5], the same observation's ⟨Z⟩
    let logical3 = stdout_of(&["export", r, "--agent", "1"]);
    assert!(logical3.starts_with("OPENQASM 3.0;"), "{logical3}");
    assert!(logical3.contains("qubit[5] q;") && logical3.contains("input float[64] x9;"));
    assert_eq!(logical3.matches("\nu3(").count(), 10, "{logical3}");
    assert_eq!(logical3.matches("\ncu(").count(), 10, "{logical3}");
    let logical_out = stdout_of(&[&["export", r, "--agent", "1"][..], &with_obs].concat());
    let (logical2, logical_json) = logical_out
        .trim_end()
        .rsplit_once('\n')
        .expect("qasm, json");
    assert!(logical2.contains("cu3(") && logical2.contains("qreg q[5];"));
    let zl: Value = serde_json::from_str(logical_json).expect("json line");
    assert_eq!(
        zl["noiseless"], z["noiseless"],
        "one logical circuit, one ⟨Z⟩"
    );
    assert!(zl.get("device").is_none(), "{zl}");

    // errors name the thing
    let dev_args = ["--device", "manila"];
    assert!(error_of(&["export", r, "--device", "nowhere"]).contains("nowhere"));
    let agent = error_of(&["export", r, "--agent", "2", "--device", "manila"]);
    assert!(
        agent.contains("agent 2 is out of range: the run has 2 agents"),
        "{agent}"
    );
    assert!(error_of(&["export", r, "--format", "qasm2"]).contains("--obs"));
    assert!(
        error_of(&[&["export", r, "--format", "qasm2"][..], &dev_args].concat()).contains("--obs")
    );
    let short = error_of(&[&["export", r, "--obs", "1,2"][..], &dev_args].concat());
    assert!(
        short.contains("2 entries") && short.contains("has 10"),
        "{short}"
    );
    let random = tmp.path().join("random");
    train(&random, "random");
    let not_quantum = error_of(&[
        "export",
        random.to_str().expect("utf-8"),
        "--device",
        "manila",
    ]);
    assert!(
        not_quantum.contains("trained no quantum actor"),
        "{not_quantum}"
    );
    let nowhere = tmp.path().join("nothing");
    assert!(
        error_of(&[
            "export",
            nowhere.to_str().expect("utf-8"),
            "--device",
            "manila"
        ])
        .contains("nothing")
    );

    qiskit_reads(&qasm3, qasm2, &z);
    qiskit_reads(&logical3, logical2, &zl);
}

/// A network shared by the agents (VDN, `train.share_parameters`): its program takes the
/// observation then the agent's one-hot, `--obs` the observation alone (agent I's one-hot
/// appended, so `--expvals` is the network's readout on it); a calibration file's path serves
/// as `--device`, the same as the shipped name.
#[test]
fn exports_a_shared_network_and_takes_a_device_file() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let run = tmp.path().join("vdn");
    train_with(
        &run,
        "quantum",
        &["train.algorithm=vdn", "train.share_parameters=true"],
    );
    let r = run.to_str().expect("utf-8");
    let qasm3 = stdout_of(&["export", r, "--agent", "1"]);
    assert!(qasm3.contains("input float[64] x11;") && !qasm3.contains("x12"));
    let obs: Vec<f64> = OBS.split(',').map(|v| v.parse().expect("number")).collect();
    let manila = repo().join("devices/manila.toml");
    let by_path = ["--device", manila.to_str().expect("utf-8")];
    let z_of = |agent: &str, device: &[&str]| -> Value {
        let args = [
            &["export", r, "--agent", agent, "--obs", OBS, "--expvals"][..],
            device,
        ];
        let out = stdout_of(&args.concat());
        serde_json::from_str(out.trim_end().rsplit_once('\n').expect("qasm, json").1).expect("json")
    };
    for agent in [0, 1] {
        let mut actor = drone_run::trained_quantum_actor(&run, agent).expect("actor");
        assert_eq!(actor.one_hot, Some(2));
        let mut values = vec![0.0; 5];
        let inputs = actor.inputs(&obs);
        qpolicy::Policy::forward(&mut actor.policy, &inputs, 1, &mut values).expect("forward");
        let readout = qpolicy::Policy::last_readout(&actor.policy).to_vec();
        let z = z_of(&agent.to_string(), &by_path);
        let noiseless: Vec<f64> = serde_json::from_value(z["noiseless"].clone()).expect("f64s");
        for (a, b) in noiseless.iter().zip(&readout) {
            assert!((a - b).abs() < 1e-12, "agent {agent}: {a} vs {b}");
        }
        let shipped = z_of(&agent.to_string(), &["--device", "manila"]);
        assert_eq!(z["device"], shipped["device"], "one calibration, one ⟨Z⟩");
    }
    let long = format!("{OBS},0,1");
    let err = error_of(&["export", r, "--obs", &long]);
    assert!(
        err.contains("--obs has 12 values; the observation has 10"),
        "{err}"
    );
}

/// Qiskit's parsers read both programs; the 2.0 instance's ⟨Z⟩ matches `--expvals`.
fn qiskit_reads(qasm3: &str, qasm2: &str, z: &Value) {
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
d = json.load(sys.stdin)
qasm3.loads(d["qasm3"])
c = qasm2.loads(d["qasm2"])
measured = {}
for inst in c.data:
    if inst.operation.name == "measure":
        measured[c.find_bit(inst.clbits[0]).index] = c.find_bit(inst.qubits[0]).index
sv = Statevector(c.remove_final_measurements(inplace=False))
n = c.num_qubits
z = [sv.expectation_value(SparsePauliOp.from_sparse_list([("Z", [measured[k]], 1)], n)).real
     for k in range(len(measured))]
print(json.dumps(z))
"#;
    let input = serde_json::json!({ "qasm3": qasm3, "qasm2": qasm2 }).to_string();
    let stdout = testkit::run_python(&python, script, &input);
    let aer: Vec<f64> = serde_json::from_slice(&stdout).expect("json");
    let ours = z["noiseless"].as_array().expect("noiseless");
    assert_eq!(aer.len(), ours.len());
    for (k, (a, b)) in aer.iter().zip(ours).enumerate() {
        let b = b.as_f64().expect("number");
        assert!((a - b).abs() < 1e-10, "qubit {k}: qiskit {a}, qsim {b}");
    }
}
