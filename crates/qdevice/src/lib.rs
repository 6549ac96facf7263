//! # qdevice — real devices for qsim circuits
//!
//! **What it is.** Calibrated IBM-style devices and what a circuit becomes on one:
//!
//! - [`Device`]: the project's calibration file (`devices/NAME.toml`; provenance, per-qubit
//!   T1 / T2 / readout errors, per-gate errors and lengths, basis gates, coupling edges),
//!   parsed and validated ([`Device::load`]), and [`import_ibm`], which converts the
//!   `conf_*.json` / `props_*.json` snapshots `qiskit-ibm-runtime` ships for its fake
//!   backends. Three snapshots are embedded ([`shipped`]): `manila` (5-qubit Falcon, CX),
//!   `brisbane` (127-qubit Eagle, ECR), `torino` (133-qubit Heron, CZ).
//!
//! - [`compile`]: a logical qsim circuit as a [`NativeCircuit`] — every gate kind translated
//!   exactly (up to a global phase) into `rz`, `sx`, `x` and the basis's `cx` / `ecr` / `cz`
//!   with affine angles that keep qsim's slots, a noise-aware layout ([`LayoutChoice`]), SWAP
//!   routing with the permutation kept to the measurement, and its cost ([`NativeStats`]).
//! - [`DeviceCircuit`] / [`DeviceSimulator`]: the native circuit with the channels Qiskit
//!   Aer's `NoiseModel.from_backend` builds after each native gate and the readout error, run
//!   on `qsim::TransferSimulator` (or `qsim::DensitySimulator`, [`DeviceEngine`]) with the
//!   logical circuit's parameters, ⟨Z⟩ and gradients; with [`IdleNoise::Thermal`]
//!   ([`DeviceCircuit::with_idle`]) also the relaxation of idle qubits over Qiskit's
//!   as-late-as-possible [`Schedule`] of the native circuit.
//! - [`NativeCircuit::to_qasm`]: OpenQASM 3 / 2.0 on the physical qubits; [`export_qasm`]
//!   (logical or native) and [`expvals`] (qsim's `⟨Z_k⟩` of that program), what
//!   `cargo xtask export` and Python's `QuantumPolicy.to_qasm` call.
//!
//! **What it is not.** No simulator of its own (circuits run on `qsim`), no Python, no
//! network; it knows nothing about drones, RL or policies. It depends on `qsim` only.
//!
//! **Invariants it owns.** Bad calibration data is an error naming the file, the field and
//! the qubit or gate, never a default; a native circuit equals its logical circuit up to a
//! global phase (tested against qsim's dense reference); the noise model is Aer's channel for
//! channel (tested against Aer in `tests/oracle.rs`).

#![warn(missing_docs)]

mod calib;
mod export;
mod idle;
mod import;
mod lower;
mod native;
mod noise;
mod optimal;
mod qasm;
mod route;
mod sim;

pub use calib::{Device, GateCal, KNOWN_GATES, Provenance, QubitCal, arity};
pub use export::{ExportError, QasmRequest, export_qasm, expvals, expvals_with, logical_qasm};
pub use idle::{IdleInterval, IdleNoise, MIN_IDLE_NS, Schedule};
pub use import::{Snapshot, import_ibm};
pub use lower::{LowerStep, Lowered, SlotMap};
pub use native::{NAngle, NativeOp, Source};
pub use noise::{ReadoutModel, depolarizing_lambda, readout_affine, readout_probabilities};
pub use qasm::{QasmAngles, QasmVersion};
pub use route::{EXACT_MAX_QUBITS, LayoutChoice, NativeCircuit, NativeStats, compile};
pub use sim::{DeviceCircuit, DeviceEngine, DeviceSimulator};

/// The devices embedded in the crate: name and calibration TOML (`devices/NAME.toml`).
pub const SHIPPED: [(&str, &str); 3] = [
    ("manila", include_str!("../../../devices/manila.toml")),
    ("brisbane", include_str!("../../../devices/brisbane.toml")),
    ("torino", include_str!("../../../devices/torino.toml")),
];

/// A shipped device by name (`"manila"`, `"brisbane"`, `"torino"`).
pub fn shipped(name: &str) -> Result<Device, DeviceError> {
    let Some((_, text)) = SHIPPED.iter().find(|(n, _)| *n == name) else {
        return Err(DeviceError::UnknownDevice {
            name: name.to_string(),
            shipped: SHIPPED.iter().map(|(n, _)| n.to_string()).collect(),
        });
    };
    Device::parse(text, &format!("devices/{name}.toml"))
}

/// A device named as the configuration and the CLI take it: a shipped name, or a path to a
/// calibration file (anything with a `/` or ending in `.toml`).
pub fn named_or_path(name: &str) -> Result<Device, DeviceError> {
    if name.contains('/') || name.ends_with(".toml") {
        Device::load(std::path::Path::new(name))
    } else {
        shipped(name)
    }
}

/// The native two-qubit gate of a basis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TwoQubitBasis {
    /// Controlled X (Falcon).
    Cx,
    /// Echoed cross-resonance (Eagle).
    Ecr,
    /// Controlled Z (Heron).
    Cz,
}

impl TwoQubitBasis {
    /// Every two-qubit basis.
    pub const ALL: [TwoQubitBasis; 3] = [TwoQubitBasis::Cx, TwoQubitBasis::Ecr, TwoQubitBasis::Cz];

    /// The gate's name in calibration files and OpenQASM (`cx`, `ecr`, `cz`).
    pub fn name(self) -> &'static str {
        match self {
            TwoQubitBasis::Cx => "cx",
            TwoQubitBasis::Ecr => "ecr",
            TwoQubitBasis::Cz => "cz",
        }
    }

    /// Parses a name (the inverse of [`TwoQubitBasis::name`]).
    pub fn from_name(name: &str) -> Option<TwoQubitBasis> {
        TwoQubitBasis::ALL.into_iter().find(|b| b.name() == name)
    }
}

/// What can go wrong with device data or with a circuit on a device.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DeviceError {
    /// A field of a calibration file is missing or invalid.
    #[error("{file}: {at}: field `{field}`: {message}")]
    Field {
        /// The file.
        file: String,
        /// The qubit, gate or edge (`qubit 3`, `gate cx [0, 1]`), or `device`.
        at: String,
        /// The field.
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A file is not valid TOML / JSON (the message carries the line).
    #[error("{file}: {message}")]
    Parse {
        /// The file.
        file: String,
        /// The parser's message.
        message: String,
    },
    /// A file could not be read.
    #[error("{file}: {message}")]
    Io {
        /// The file.
        file: String,
        /// The OS error.
        message: String,
    },
    /// No shipped device has this name.
    #[error("no shipped device `{name}` (shipped: {shipped:?}; or give a path to a .toml file)")]
    UnknownDevice {
        /// The name asked for.
        name: String,
        /// The shipped names.
        shipped: Vec<String>,
    },
    /// A layout that cannot hold the circuit.
    #[error("device {backend}: layout: {message}")]
    Layout {
        /// The backend.
        backend: String,
        /// What is wrong.
        message: String,
    },
    /// A two-qubit gate of the circuit joins qubits with no path between them in the layout.
    #[error(
        "device {backend}: the layout lacks the edge {edge:?} (no path between these qubits inside the layout)"
    )]
    MissingEdge {
        /// The backend.
        backend: String,
        /// The physical qubits the gate needs joined.
        edge: [usize; 2],
    },
    /// A native gate the circuit needs has no calibration on its qubits.
    #[error("device {backend}: no calibrated `{gate}` on qubits {qubits:?}")]
    Uncalibrated {
        /// The backend.
        backend: String,
        /// The gate.
        gate: String,
        /// Its physical qubits.
        qubits: Vec<usize>,
    },
    /// qsim refused a circuit or a call.
    #[error("qsim: {0}")]
    Simulator(String),
    /// The basis has no (or more than one) of `cx`, `ecr`, `cz`.
    #[error("device {backend}: basis {basis:?} has not exactly one of cx, ecr, cz")]
    Basis {
        /// The backend.
        backend: String,
        /// Its basis gates.
        basis: Vec<String>,
    },
}
