//! The device noise model Qiskit Aer builds (`NoiseModel.from_backend`, qiskit-aer 0.18's
//! `noise/device/models.py`), channel for channel, placed after each native gate:
//!
//! 1. **Thermal relaxation** for the gate's calibrated duration `t` on each of its qubits
//!    (only when `t > 0`; excited-state population 0): `T2` truncated to `min(T2, 2·T1)`, then
//!    amplitude damping `γ = 1 − e^{−t/T1}` and phase damping `γ_φ = 1 − e^{−2t/T2 + t/T1}`,
//!    whose composition is the map with populations relaxing at `T1` and coherences decaying
//!    as `e^{−t/T2}` — Aer's `thermal_relaxation_error` (the same channel whichever of its two
//!    representations Aer picks). The same channel relaxes idle qubits for each idle interval
//!    of the scheduled circuit when asked (`crate::idle`, [`crate::IdleNoise::Thermal`]).
//! 2. **Depolarizing** on the gate's `m` qubits (`d = 2^m`), only when the reported error
//!    `e > 0` exceeds the relaxation's infidelity `r = 1 − F_avg(relax)`: `e ← min(e, d/(d+1))`,
//!    `λ = d (e − r) / (d F_avg − 1)`, `λ ← min(λ, 4^m/(4^m − 1))`, so the depolarizing
//!    channel followed by the relaxation has average gate fidelity `1 − e`. `F_avg = (d F_pro
//!    + 1)/(d + 1)` with `F_pro = Tr(PTM)/d²`, and a one-qubit relaxation's PTM trace is
//!    `2 + 2e^{−t/T2} − γ` (products for the two-qubit tensor).
//! 3. Composed as Aer composes them (`depol.compose(relax)`): the depolarizing channel
//!    first, then the relaxation. `rz` (length 0, error 0) carries no noise.
//! 4. **Readout** per measured qubit, `⟨Z⟩_measured = (1 − a − b)·⟨Z⟩ + (b − a)` with
//!    `a = P(1|0)`, `b = P(0|1)`. For a `BackendV2` (every fake backend of
//!    qiskit-ibm-runtime) Aer reads the `Target`, whose measure properties keep only the
//!    symmetric `readout_error` `r`, so Aer's model is `a = b = r` ([`ReadoutModel::Aer`]);
//!    the asymmetric pair from the snapshot is [`ReadoutModel::Asymmetric`] (what Aer does
//!    for a `BackendProperties` object).

use qsim::{Channel, Circuit, PairChannel};

use crate::native::NativeOp;
use crate::{Device, DeviceError, QubitCal};

/// One qubit's relaxation over `t_ns`: `(γ, γ_φ, PTM trace)`, or `None` for `t = 0`.
fn relaxation(q: &QubitCal, t_ns: f64) -> Option<(f64, f64, f64)> {
    if t_ns <= 0.0 {
        return None;
    }
    let t_us = t_ns * 1e-3;
    let (t1, t2) = (q.t1_us, q.t2_us.min(2.0 * q.t1_us));
    let decay1 = (-t_us / t1).exp();
    let coherence = (-t_us / t2).exp();
    let gamma = 1.0 - decay1;
    let gamma_phi = 1.0 - (-2.0 * t_us / t2 + t_us / t1).exp();
    Some((gamma, gamma_phi, 2.0 + 2.0 * coherence - gamma))
}

/// Aer's depolarizing parameter λ for a gate of `m` qubits with reported error `e` and a
/// relaxation of process-matrix trace product `ptm_trace` (1-qubit: 2 + 2c − γ), or `None`
/// when Aer adds no depolarizing channel.
pub fn depolarizing_lambda(m: u32, error: f64, ptm_trace: Option<f64>) -> Option<f64> {
    let d = f64::from(1u32 << m);
    let relax_fid = match ptm_trace {
        Some(tr) => (d * (tr / (d * d)) + 1.0) / (d + 1.0),
        None => 1.0,
    };
    let relax_infid = 1.0 - relax_fid;
    if !(error > 0.0 && error > relax_infid) {
        return None;
    }
    let e = error.min(d / (d + 1.0));
    let lambda = d * (e - relax_infid) / (d * relax_fid - 1.0);
    let max = (d * d) / (d * d - 1.0);
    Some(lambda.min(max))
}

/// Appends Aer's channels for native gate `op` (on positions mapped by `layout`) to `c`.
pub(crate) fn add_gate_noise(
    c: &mut Circuit,
    op: &NativeOp,
    layout: &[usize],
    device: &Device,
) -> Result<(), DeviceError> {
    if let NativeOp::Rz { .. } = op {
        return Ok(());
    }
    let wires = op.wires();
    let qubits: Vec<usize> = wires.iter().map(|&p| layout[p]).collect();
    let cal = device
        .gate(op.name(), &qubits)
        .ok_or_else(|| DeviceError::Uncalibrated {
            backend: device.provenance.backend.clone(),
            gate: op.name().to_string(),
            qubits: qubits.clone(),
        })?;
    let relax: Vec<Option<(f64, f64, f64)>> = qubits
        .iter()
        .map(|&q| relaxation(&device.qubits[q], cal.length_ns))
        .collect();
    let trace = relax
        .iter()
        .map(|r| r.map(|(_, _, tr)| tr))
        .try_fold(1.0, |acc, tr| tr.map(|t| acc * t));
    let err = |e: qsim::QsimError| DeviceError::Simulator(e.to_string());
    if let Some(lambda) = depolarizing_lambda(wires.len() as u32, cal.error.unwrap_or(0.0), trace) {
        if let [a, b] = wires[..] {
            c.pair_channel(a, b, PairChannel::Depolarizing(lambda))
                .map_err(err)?;
        } else {
            // qsim's p scales the Pauli components by 1 − 4p/3 = 1 − λ
            c.channel(wires[0], Channel::Depolarizing(0.75 * lambda))
                .map_err(err)?;
        }
    }
    for (&w, r) in wires.iter().zip(&relax) {
        if let Some((gamma, gamma_phi, _)) = *r {
            push_relaxation(c, w, gamma, gamma_phi)?;
        }
    }
    Ok(())
}

/// Amplitude damping `γ` then phase damping `γ_φ` on `wire`: Aer's thermal relaxation.
fn push_relaxation(
    c: &mut Circuit,
    wire: usize,
    gamma: f64,
    gamma_phi: f64,
) -> Result<(), DeviceError> {
    let err = |e: qsim::QsimError| DeviceError::Simulator(e.to_string());
    c.channel(wire, Channel::AmplitudeDamping(gamma))
        .map_err(err)?;
    c.channel(wire, Channel::PhaseDamping(gamma_phi))
        .map_err(err)?;
    Ok(())
}

/// Appends thermal relaxation of qubit `q` for `t_ns` on `wire` (nothing for `t_ns ≤ 0`):
/// the channel of step 1 for an idle interval, as Aer's `RelaxationNoisePass` puts it on a
/// scheduled circuit's delays ([`crate::IdleNoise::Thermal`]).
pub(crate) fn add_idle_relaxation(
    c: &mut Circuit,
    wire: usize,
    q: &QubitCal,
    t_ns: f64,
) -> Result<(), DeviceError> {
    match relaxation(q, t_ns) {
        Some((gamma, gamma_phi, _)) => push_relaxation(c, wire, gamma, gamma_phi),
        None => Ok(()),
    }
}

/// Which readout errors the device model applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReadoutModel {
    /// `a = b = readout_error`, as `NoiseModel.from_backend` builds it for a `BackendV2`.
    Aer,
    /// `a = P(1|0)`, `b = P(0|1)` from the snapshot.
    Asymmetric,
}

/// The readout error probabilities `(a, b) = (P(1|0), P(0|1))` of physical qubit `q`.
pub fn readout_probabilities(device: &Device, q: usize, model: ReadoutModel) -> (f64, f64) {
    let cal = &device.qubits[q];
    match model {
        ReadoutModel::Aer => (cal.readout_error, cal.readout_error),
        ReadoutModel::Asymmetric => (cal.p1_given_0, cal.p0_given_1),
    }
}

/// The affine readout `(1 − a − b, b − a)` of physical qubit `q`.
pub fn readout_affine(device: &Device, q: usize, model: ReadoutModel) -> (f64, f64) {
    let (a, b) = readout_probabilities(device, q, model);
    (1.0 - a - b, b - a)
}
