//! One trained circuit handed to other tools: [`export_qasm`] writes it as OpenQASM — logical
//! (the circuit's own gates on `q[0…n−1]`, [`logical_qasm`]) or native on a device (after
//! translation, layout and routing, on the physical qubits, [`NativeCircuit::to_qasm`]) — and
//! [`expvals`] gives qsim's `⟨Z_k⟩` of the same instance, noiseless or under the device's
//! model with readout, so an export can be checked against another simulator. This is what
//! `cargo xtask export` and Python's `QuantumPolicy.to_qasm` / `expvals` call.
//!
//! OpenQASM carries gates, not channels: a circuit with noise channels is refused
//! ([`ExportError::Channels`]) rather than written without them.

use std::fmt::Write;

use qsim::{Angle, Batch, Circuit, GateKind, Simulate, Simulator};

use crate::qasm::num;
use crate::{
    Device, DeviceCircuit, DeviceError, DeviceSimulator, IdleNoise, LayoutChoice, QasmAngles,
    QasmVersion, ReadoutModel, compile,
};

/// What [`export_qasm`] writes.
#[derive(Debug, Clone, Copy)]
pub struct QasmRequest<'a> {
    /// OpenQASM 3 or 2.0.
    pub version: QasmVersion,
    /// The device (native gates on its physical qubits, automatic layout); `None`: the
    /// logical circuit.
    pub device: Option<&'a Device>,
    /// One observation, baked in as concrete angles; `None`: the observation as
    /// `input float[64] x<i>` (OpenQASM 3 only).
    pub obs: Option<&'a [f64]>,
}

/// Why a circuit could not be exported or evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    /// The device refused the circuit (layout, calibration, basis).
    #[error(transparent)]
    Device(#[from] DeviceError),
    /// The circuit carries noise channels, which OpenQASM cannot express.
    #[error(
        "the circuit carries {count} noise channels (a policy configured with `noise`): \
         OpenQASM holds gates only, so export a policy without `noise` (a device's noise model \
         comes from the device's calibration, not from the program)"
    )]
    Channels {
        /// How many channels.
        count: usize,
    },
    /// OpenQASM 2.0 was asked for without an observation.
    #[error(
        "OpenQASM 2.0 has no inputs: give one observation (`obs`; `--obs` on the command line) \
         to export a concrete instance, or use OpenQASM 3"
    )]
    Qasm2NeedsObservation,
    /// An observation of the wrong length.
    #[error("the observation has {got} entries, the policy's has {expected}")]
    ObservationLength {
        /// Entries given.
        got: usize,
        /// Entries the circuit reads.
        expected: usize,
    },
    /// Fewer parameters than the circuit's slots.
    #[error("{got} parameters given, the circuit has {expected} angle slots")]
    ParamLength {
        /// Parameters given.
        got: usize,
        /// Slots.
        expected: usize,
    },
    /// qsim refused the circuit or the call.
    #[error("qsim: {0}")]
    Simulator(String),
}

/// Checks that `circuit` has no channels and that `params` covers its slots; the first
/// `n_params` parameters (a policy's flat vector may carry a classical head after them).
fn gate_params<'p>(circuit: &Circuit, params: &'p [f64]) -> Result<&'p [f64], ExportError> {
    let count = circuit.channels().len() + circuit.pair_channels().len();
    if count > 0 {
        return Err(ExportError::Channels { count });
    }
    let n = circuit.n_params();
    params.get(..n).ok_or(ExportError::ParamLength {
        got: params.len(),
        expected: n,
    })
}

/// `obs` (`batch` rows) has the circuit's input count per row.
fn check_obs(circuit: &Circuit, obs: &[f64], batch: usize) -> Result<(), ExportError> {
    let expected = circuit.n_inputs();
    if obs.len() != batch * expected {
        return Err(ExportError::ObservationLength {
            got: obs.len().checked_div(batch).unwrap_or(obs.len()),
            expected,
        });
    }
    Ok(())
}

/// The program for `circuit` with the gate angles `params` (a policy's flat vector: its
/// first `n_params` entries), as `req` says.
pub fn export_qasm(
    circuit: &Circuit,
    params: &[f64],
    req: &QasmRequest<'_>,
) -> Result<String, ExportError> {
    let params = gate_params(circuit, params)?;
    if let Some(obs) = req.obs {
        check_obs(circuit, obs, 1)?;
    }
    let angles = match (req.obs, req.version) {
        (Some(inputs), _) => QasmAngles::Values { params, inputs },
        (None, QasmVersion::V3) => QasmAngles::Inputs { params },
        (None, QasmVersion::V2) => return Err(ExportError::Qasm2NeedsObservation),
    };
    match req.device {
        None => logical_qasm(circuit, req.version, angles),
        Some(device) => compile(circuit, device, &LayoutChoice::Auto)?
            .to_qasm(req.version, device.n_qubits(), angles)
            .ok_or(ExportError::Qasm2NeedsObservation),
    }
}

/// qsim's `⟨Z_k⟩` of `circuit` at `params` for `batch` observation rows `obs`
/// (`batch × n`, logical qubit `k` at `[b·n + k]`): the state vector without a device; with
/// one, the native circuit under Aer's noise model with the readout error, read at the
/// physical qubit each logical qubit is measured on (what [`export_qasm`] writes for it).
pub fn expvals(
    circuit: &Circuit,
    params: &[f64],
    obs: &[f64],
    batch: usize,
    device: Option<&Device>,
) -> Result<Vec<f64>, ExportError> {
    let aer = (IdleNoise::None, ReadoutModel::Aer);
    expvals_with(circuit, params, obs, batch, device, aer)
}

/// [`expvals`] with the idle and readout models `(idle, readout)` on the device (ignored
/// without one): [`IdleNoise::Thermal`] adds the relaxation of idle qubits over the native
/// circuit's schedule ([`DeviceCircuit::with_idle`]); [`ReadoutModel::Asymmetric`] reads out
/// with the calibration's `P(1|0)`, `P(0|1)` instead of Aer's symmetric error.
pub fn expvals_with(
    circuit: &Circuit,
    params: &[f64],
    obs: &[f64],
    batch: usize,
    device: Option<&Device>,
    (idle, readout): (IdleNoise, ReadoutModel),
) -> Result<Vec<f64>, ExportError> {
    let params = gate_params(circuit, params)?;
    check_obs(circuit, obs, batch)?;
    let mut z = vec![0.0; batch * circuit.n_qubits()];
    if batch == 0 {
        return Ok(z);
    }
    let sim_err = |e: qsim::QsimError| ExportError::Simulator(e.to_string());
    match device {
        None => Simulator::new(circuit, batch)
            .map_err(sim_err)?
            .forward(Batch::new(params, obs, batch), &mut z)
            .map_err(sim_err)?,
        Some(device) => {
            let noisy =
                DeviceCircuit::with_idle(circuit, device, &LayoutChoice::Auto, readout, idle)?;
            DeviceSimulator::new(noisy, batch)?.forward(params, obs, batch, &mut z)?
        }
    }
    Ok(z)
}

/// The logical program: `circuit`'s own gates on `q[0…n−1]` (qubit `k` measured into
/// `c[k]`), angles as `angles` says (their slices checked against the circuit's slots;
/// OpenQASM 2.0 needs [`QasmAngles::Values`]). Gate
/// names are `stdgates.inc`'s (OpenQASM 3: CU3 as `cu(θ, φ, λ, 0)`) or `qelib1.inc`'s
/// (OpenQASM 2.0: CRX as `cu3(θ, −π/2, π/2)`, CRY as `cu3(θ, 0, 0)`, equal to them
/// exactly; `swap` defined by three `cx`, which that file lacks). Channels are not written (callers check, see [`export_qasm`]).
pub fn logical_qasm(
    circuit: &Circuit,
    version: QasmVersion,
    angles: QasmAngles<'_>,
) -> Result<String, ExportError> {
    check_angles(circuit, angles)?;
    if version == QasmVersion::V2 && !matches!(angles, QasmAngles::Values { .. }) {
        return Err(ExportError::Qasm2NeedsObservation);
    }
    let n = circuit.n_qubits();
    let mut s = String::new();
    match version {
        QasmVersion::V3 => {
            s.push_str("OPENQASM 3.0;\ninclude \"stdgates.inc\";\n");
            declare_inputs(&mut s, circuit, angles);
            let _ = writeln!(s, "qubit[{n}] q;\nbit[{n}] c;");
        }
        QasmVersion::V2 => {
            s.push_str("OPENQASM 2.0;\ninclude \"qelib1.inc\";\n");
            if circuit.ops().iter().any(|op| op.kind() == GateKind::SWAP) {
                // the original qelib1.inc (the one Qiskit reads) has no swap
                s.push_str("gate swap a,b { cx a,b; cx b,a; cx a,b; }\n");
            }
            let _ = writeln!(s, "qreg q[{n}];\ncreg c[{n}];");
        }
    }
    for op in circuit.ops() {
        let args: Vec<String> = op.angles().iter().map(|a| angle_text(a, angles)).collect();
        let wires: Vec<String> = op.wires().iter().map(|w| format!("q[{w}]")).collect();
        let (name, args) = gate_call(op.kind(), version, args);
        let args = if args.is_empty() {
            String::new()
        } else {
            format!("({})", args.join(", "))
        };
        let _ = writeln!(s, "{name}{args} {};", wires.join(", "));
    }
    for k in 0..n {
        let _ = match version {
            QasmVersion::V3 => writeln!(s, "c[{k}] = measure q[{k}];"),
            QasmVersion::V2 => writeln!(s, "measure q[{k}] -> c[{k}];"),
        };
    }
    Ok(s)
}

/// The slices of `angles` cover the circuit's parameter slots and (for values) its inputs.
fn check_angles(circuit: &Circuit, angles: QasmAngles<'_>) -> Result<(), ExportError> {
    let params = match angles {
        QasmAngles::Values { params, inputs } => {
            check_obs(circuit, inputs, 1)?;
            params
        }
        QasmAngles::Inputs { params } => params,
        QasmAngles::Symbolic => return Ok(()),
    };
    gate_params(circuit, params).map(|_| ())
}

/// `input float[64]` declarations of the slots the program leaves symbolic.
fn declare_inputs(s: &mut String, circuit: &Circuit, angles: QasmAngles<'_>) {
    let mut params = Vec::new();
    let mut inputs = Vec::new();
    for a in circuit.ops().iter().flat_map(|op| op.angles()) {
        match *a {
            Angle::Param(j) if angles == QasmAngles::Symbolic => params.push(j),
            Angle::Input { index, .. } if !matches!(angles, QasmAngles::Values { .. }) => {
                inputs.push(index)
            }
            _ => {}
        }
    }
    for (prefix, mut slots) in [("p", params), ("x", inputs)] {
        slots.sort_unstable();
        slots.dedup();
        for j in slots {
            let _ = writeln!(s, "input float[64] {prefix}{j};");
        }
    }
}

/// The gate's name in `version`'s include file and its argument list.
fn gate_call(
    kind: GateKind,
    version: QasmVersion,
    mut args: Vec<String>,
) -> (&'static str, Vec<String>) {
    use GateKind::*;
    let v3 = version == QasmVersion::V3;
    let name = match kind {
        CNOT => "cx",
        CU3 if v3 => {
            args.push("0.0".into());
            "cu"
        }
        CRX if !v3 => {
            args.extend(["-pi/2".into(), "pi/2".into()]);
            "cu3"
        }
        CRY if !v3 => {
            args.extend(["0.0".into(), "0.0".into()]);
            "cu3"
        }
        k => k.name(),
    };
    (name, args)
}

/// An angle's text: its value, or `p<j>` / `scale*x<i>` for a slot left symbolic.
fn angle_text(a: &Angle, angles: QasmAngles<'_>) -> String {
    match (*a, angles) {
        (Angle::Param(j), QasmAngles::Symbolic) => format!("p{j}"),
        (Angle::Input { index, scale }, QasmAngles::Inputs { .. } | QasmAngles::Symbolic) => {
            format!("{}*x{index}", num(scale))
        }
        (_, QasmAngles::Values { params, inputs }) => value_text(a, params, inputs),
        (_, QasmAngles::Inputs { params }) => value_text(a, params, &[]),
        (_, QasmAngles::Symbolic) => value_text(a, &[], &[]),
    }
}

/// The angle's value as qsim computes it (`scale · x` for an input); the slices were
/// checked against the slots ([`check_angles`]), so every slot is found.
fn value_text(a: &Angle, params: &[f64], inputs: &[f64]) -> String {
    num(a.value(params, inputs).unwrap_or(f64::NAN))
}
