//! The reference-case file format (`crates/qsim/tests/data/qsim_cases.json`, computed by
//! PennyLane): read by the `check_reference` example and by `tests/reference_cases.rs`, so the
//! two check the same thing the same way.

use qsim::{Angle, Circuit, GateKind};
use serde::Deserialize;

/// The whole file.
#[derive(Deserialize)]
pub struct File {
    /// The cases, in file order.
    pub cases: Vec<Case>,
}

/// One circuit applied to |0…0⟩, with PennyLane's results.
#[derive(Deserialize)]
pub struct Case {
    /// Qubit count.
    pub n_qubits: usize,
    /// Gates in order.
    pub gates: Vec<GateSpec>,
    /// The loss is `Σ_k coeffs[k] · ⟨Z_k⟩`.
    pub coeffs: Vec<f64>,
    /// Final state, real parts (wire 0 = most significant bit).
    pub state_re: Vec<f64>,
    /// Final state, imaginary parts.
    pub state_im: Vec<f64>,
    /// `⟨Z_k⟩` of every qubit.
    pub expval_z: Vec<f64>,
    /// Gradient of the loss with respect to every gate angle, in gate order.
    pub grad: Vec<f64>,
}

/// One gate: lower-case name, wires (control first), angles.
#[derive(Deserialize)]
pub struct GateSpec {
    /// e.g. `"cu3"`.
    pub gate: String,
    /// Wires, control first.
    pub wires: Vec<usize>,
    /// Angles.
    pub params: Vec<f64>,
}

/// `max_i |g_i − r_i| / max(1, max_i |r_i|)` (the tolerance measure of QPOLICY.md); `∞` when the
/// lengths differ.
pub fn rel_err(g: &[f64], r: &[f64]) -> f64 {
    if g.len() != r.len() {
        return f64::INFINITY;
    }
    let scale = r.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    g.iter()
        .zip(r)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale
}

/// The case's circuit, every angle a trainable slot (in gate order), and the angle values.
pub fn build(case: &Case) -> Result<(Circuit, Vec<f64>), String> {
    let mut c = Circuit::new(case.n_qubits).map_err(|e| e.to_string())?;
    let mut params = Vec::new();
    for g in &case.gates {
        let kind =
            GateKind::from_name(&g.gate).ok_or_else(|| format!("unknown gate {:?}", g.gate))?;
        let angles: Vec<Angle> = g
            .params
            .iter()
            .map(|&v| {
                params.push(v);
                Angle::Param(params.len() - 1)
            })
            .collect();
        c.push(kind, &g.wires, &angles).map_err(|e| e.to_string())?;
    }
    Ok((c, params))
}
