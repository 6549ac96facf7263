//! The reference-case file format (`crates/qsim/tests/data/qsim_cases.json`, computed by
//! PennyLane): read by the `check_reference` example and by `tests/reference_cases.rs`, so the
//! two check the same thing the same way.

#![allow(dead_code)] // each user (test, example) reads part of the format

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
    if g.iter().chain(r).any(|x| !x.is_finite()) {
        return f64::INFINITY; // `f64::max` would skip a NaN silently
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

/// The noisy case file (`crates/qsim/tests/data/qsim_noise_cases.json`, computed by
/// PennyLane `default.mixed`).
#[derive(Deserialize)]
pub struct NoisyFile {
    /// The cases, in file order.
    pub cases: Vec<NoisyCase>,
}

/// One noisy circuit applied to |0…0⟩⟨0…0|, with PennyLane's results.
#[derive(Deserialize)]
pub struct NoisyCase {
    /// Qubit count.
    pub n_qubits: usize,
    /// Gates and channels in order.
    pub ops: Vec<OpSpec>,
    /// The loss is `Σ_k coeffs[k] · ⟨Z_k⟩`.
    pub coeffs: Vec<f64>,
    /// Symmetric readout flip probability on every wire.
    pub readout_flip: f64,
    /// Final density matrix, real parts, row-major.
    pub rho_re: Vec<f64>,
    /// Final density matrix, imaginary parts.
    pub rho_im: Vec<f64>,
    /// `⟨Z_k⟩` without readout error.
    pub expval_z: Vec<f64>,
    /// `(1 − 2 readout_flip) ⟨Z_k⟩`.
    pub expval_z_readout: Vec<f64>,
    /// Gradient of the loss (no readout error) with respect to every gate angle, in order;
    /// `None` where the file holds `NaN` (PennyLane's backprop returned NaN there: 11 of the
    /// 32 cases have NaN entries, so those are checked against the other methods and the
    /// dense path instead).
    pub grad: Vec<Option<f64>>,
}

/// Parses a noisy case file; the bare `NaN` tokens PennyLane's export wrote (not JSON) are
/// read as missing values.
pub fn parse_noisy(text: &str) -> Result<NoisyFile, String> {
    serde_json::from_str(&text.replace("NaN", "null")).map_err(|e| e.to_string())
}

/// [`rel_err`] over the entries where the reference is known (`Some`).
pub fn rel_err_known(g: &[f64], r: &[Option<f64>]) -> f64 {
    if g.len() != r.len() {
        return f64::INFINITY;
    }
    let (g, r): (Vec<f64>, Vec<f64>) = g
        .iter()
        .zip(r)
        .filter_map(|(a, b)| b.map(|b| (*a, b)))
        .unzip();
    rel_err(&g, &r)
}

/// A gate (as in [`GateSpec`]) or a channel `{channel, wires, p}`.
#[derive(Deserialize)]
#[serde(untagged)]
pub enum OpSpec {
    /// A gate.
    Gate(GateSpec),
    /// A one-qubit channel.
    Channel {
        /// e.g. `"depolarizing"`.
        channel: String,
        /// One wire.
        wires: Vec<usize>,
        /// Probability.
        p: f64,
    },
}

/// Whether a case file holds noisy cases (`ops` instead of `gates`).
pub fn is_noisy(text: &str) -> Result<bool, String> {
    let v: serde_json::Value =
        serde_json::from_str(&text.replace("NaN", "null")).map_err(|e| e.to_string())?;
    Ok(v["cases"][0].get("ops").is_some())
}

/// The noisy case's circuit (channels included), every angle a trainable slot (in gate
/// order), and the angle values.
pub fn build_noisy(case: &NoisyCase) -> Result<(Circuit, Vec<f64>), String> {
    let mut c = Circuit::new(case.n_qubits).map_err(|e| e.to_string())?;
    let mut params = Vec::new();
    for op in &case.ops {
        match op {
            OpSpec::Gate(g) => {
                let kind = GateKind::from_name(&g.gate)
                    .ok_or_else(|| format!("unknown gate {:?}", g.gate))?;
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
            OpSpec::Channel { channel, wires, p } => {
                let ch = qsim::Channel::from_name(channel, *p).map_err(|e| e.to_string())?;
                let &[w] = wires.as_slice() else {
                    return Err(format!("channel {channel} on {} wires", wires.len()));
                };
                c.channel(w, ch).map_err(|e| e.to_string())?;
            }
        }
    }
    Ok((c, params))
}
