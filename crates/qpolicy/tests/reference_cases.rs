//! The quantum policy against PennyLane: the Q-policy-shaped cases of the shared reference
//! file (copied to `tests/data/qpolicy_cases.json`, see `tests/data/README.md`).

mod common;

use qpolicy::{Policy, Precision, QuantumConfig, QuantumPolicy};
use serde::Deserialize;

#[derive(Deserialize)]
struct File {
    cases: Vec<Case>,
}

#[derive(Deserialize)]
struct Case {
    n_qubits: usize,
    gates: Vec<GateRec>,
    coeffs: Vec<f64>,
    expval_z: Vec<f64>,
    grad: Vec<f64>,
}

#[derive(Deserialize)]
struct GateRec {
    gate: String,
    wires: Vec<usize>,
    params: Vec<f64>,
}

fn load() -> Vec<Case> {
    let text = include_str!("data/qpolicy_cases.json");
    let file: File = serde_json::from_str(text).expect("test data parses");
    file.cases
}

/// Splits a case into the observation (RY angle / π), the trainable angles in gate order,
/// and the reference gradient restricted to those angles.
fn split(case: &Case) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut x, mut angles, mut grad) = (Vec::new(), Vec::new(), Vec::new());
    let mut gi = 0;
    for g in &case.gates {
        match g.gate.as_str() {
            "ry" => {
                // Encoder of input x[r*q + k] sits on wire k.
                assert_eq!(g.wires[0], x.len() % case.n_qubits);
                x.push(g.params[0] / std::f64::consts::PI);
            }
            "u3" | "cu3" => {
                angles.extend_from_slice(&g.params);
                grad.extend_from_slice(&case.grad[gi..gi + 3]);
            }
            other => panic!("unexpected gate {other} in a Q-policy case"),
        }
        gi += g.params.len();
    }
    assert_eq!(gi, case.grad.len());
    (x, angles, grad)
}

#[test]
fn policy_reproduces_pennylane_expvals_and_gradients() {
    check_against_pennylane(Precision::F64, 1e-10, 1e-9);
}

/// `precision = "f32"`: ⟨Z⟩ within 1e-5 and gradients within 1e-4 (issue 15's bar).
#[test]
fn single_precision_policy_reproduces_pennylane_to_single_precision() {
    check_against_pennylane(Precision::F32, 1e-5, 1e-4);
}

fn check_against_pennylane(precision: Precision, tol_z: f64, tol_grad: f64) {
    let config = QuantumConfig {
        precision,
        ..QuantumConfig::default()
    };
    let cases = load();
    assert_eq!(cases.len(), 4);
    let shapes: Vec<(usize, usize)> = cases
        .iter()
        .map(|c| (c.n_qubits, split(c).0.len()))
        .collect();
    // The shapes the reference README states.
    assert_eq!(shapes, vec![(4, 16), (5, 16), (5, 13), (3, 7)]);
    for case in &cases {
        let (x, angles, ref_grad) = split(case);
        let q = case.n_qubits;
        let mut p = QuantumPolicy::with_params_zero(config.clone(), x.len(), q).expect("policy");
        // The policy's circuit has the reference's gate sequence (kinds and wires).
        let ops = p.circuit().ops();
        assert_eq!(ops.len(), case.gates.len());
        for (op, g) in ops.iter().zip(&case.gates) {
            assert_eq!(op.kind().name().to_lowercase(), g.gate);
            assert_eq!(op.wires(), &g.wires[..]);
        }
        let mut params = angles.clone();
        params.extend(std::iter::repeat_n(1.0, q)); // w = 1
        params.extend(std::iter::repeat_n(0.0, q)); // b = 0
        p.set_params(&params).expect("set params");
        assert_eq!(p.param_count().quantum, angles.len());
        let mut v = vec![0.0; q];
        p.forward(&x, 1, &mut v).expect("forward");
        let err = common::rel_err(&v, &case.expval_z);
        assert!(err < tol_z, "(q={q}, D={}) expval error {err:e}", x.len());
        // d(Σ coeffs·Q)/dθ with w = 1 is PennyLane's d(Σ coeffs·⟨Z⟩)/dθ.
        p.zero_grad();
        p.backward(&case.coeffs).expect("backward");
        let err = common::rel_err(&p.grads()[..angles.len()], &ref_grad);
        assert!(
            err < tol_grad,
            "(q={q}, D={}) gradient error {err:e}",
            x.len()
        );
        // Head gradients: ∂/∂w_a = coeffs_a ⟨Z_a⟩, ∂/∂b_a = coeffs_a.
        let gw: Vec<f64> = case
            .coeffs
            .iter()
            .zip(&case.expval_z)
            .map(|(c, z)| c * z)
            .collect();
        let err = common::rel_err(&p.grads()[angles.len()..angles.len() + q], &gw);
        assert!(err < tol_z);
        assert_eq!(&p.grads()[angles.len() + q..], &case.coeffs[..]);
    }
}
