//! The project's own calibration file (`devices/NAME.toml`): provenance, then per qubit T1,
//! T2, frequency, readout errors (P(1|0), P(0|1) and the symmetric one) and readout length, per gate its error and length, the
//! basis gates and the coupling edges. Parsed into [`Device`] and validated: a missing field,
//! T1 ≤ 0, an error outside `[0, 1]`, an unknown gate, a qubit out of range or an edge to a
//! missing qubit is a [`DeviceError`] naming the file, the field and the qubit or gate.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::DeviceError;

/// Gate names a calibration file may carry, with their arity. Only `rz`, `sx`, `x` and one
/// of `cx` / `ecr` / `cz` are used by native circuits; the others are kept as data.
pub const KNOWN_GATES: [(&str, usize); 10] = [
    ("id", 1),
    ("rz", 1),
    ("sx", 1),
    ("x", 1),
    ("rx", 1),
    ("reset", 1),
    ("cx", 2),
    ("ecr", 2),
    ("cz", 2),
    ("rzz", 2),
];

/// Where a calibration snapshot came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The backend's own name (`ibmq_manila`).
    pub backend: String,
    /// The snapshot's date (`last_update_date` of the properties file).
    pub snapshot: String,
    /// The package the snapshot was taken from, with its version.
    pub source: String,
    /// The snapshot's licence.
    pub licence: String,
}

/// One qubit's calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct QubitCal {
    /// Energy relaxation time T1 (µs).
    pub t1_us: f64,
    /// Dephasing time T2 (µs), as reported (may exceed 2·T1; the noise model truncates).
    pub t2_us: f64,
    /// Qubit frequency (GHz), when the snapshot gives one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frequency_ghz: Option<f64>,
    /// P(measure 1 | prepared 0).
    pub p1_given_0: f64,
    /// P(measure 0 | prepared 1).
    pub p0_given_1: f64,
    /// The reported symmetric readout error (what Qiskit's `Target` keeps as the measure
    /// error, and so what Aer's `NoiseModel.from_backend` uses for a `BackendV2`).
    pub readout_error: f64,
    /// Readout duration (ns).
    pub readout_length_ns: f64,
}

/// One calibrated gate on its qubits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GateCal {
    /// Gate name (one of [`KNOWN_GATES`]).
    pub name: String,
    /// Its qubits, in the gate's own order.
    pub qubits: Vec<usize>,
    /// Reported gate error in `[0, 1]` (absent for non-gates such as `reset`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<f64>,
    /// Gate duration (ns).
    pub length_ns: f64,
}

/// A device: its calibration snapshot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Device {
    /// Where the numbers came from.
    pub provenance: Provenance,
    /// The backend's basis gates.
    pub basis_gates: Vec<String>,
    /// Directed coupling edges `[a, b]` (a two-qubit gate may act on `(a, b)`).
    pub edges: Vec<[usize; 2]>,
    /// Qubit calibrations, indexed by physical qubit.
    pub qubits: Vec<QubitCal>,
    /// Gate calibrations.
    pub gates: Vec<GateCal>,
}

/// The file as written, every per-entry field optional so a missing one is named with its
/// qubit or gate.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawDevice {
    provenance: Option<Provenance>,
    basis_gates: Option<Vec<String>>,
    edges: Option<Vec<[usize; 2]>>,
    qubits: Option<Vec<RawQubit>>,
    gates: Option<Vec<RawGate>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawQubit {
    t1_us: Option<f64>,
    t2_us: Option<f64>,
    frequency_ghz: Option<f64>,
    p1_given_0: Option<f64>,
    p0_given_1: Option<f64>,
    readout_error: Option<f64>,
    readout_length_ns: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGate {
    name: Option<String>,
    qubits: Option<Vec<usize>>,
    error: Option<f64>,
    length_ns: Option<f64>,
}

/// A field error at `at` (`"qubit 3"`, `"gate cx [0, 1]"`, `"device"`) of `file`.
pub(crate) fn field_error(file: &str, at: &str, field: &str, message: &str) -> DeviceError {
    DeviceError::Field {
        file: file.to_string(),
        at: at.to_string(),
        field: field.to_string(),
        message: message.to_string(),
    }
}

fn required<T>(v: Option<T>, file: &str, at: &str, field: &str) -> Result<T, DeviceError> {
    v.ok_or_else(|| field_error(file, at, field, "missing"))
}

impl Device {
    /// Reads and validates a calibration file.
    pub fn load(path: &Path) -> Result<Device, DeviceError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| DeviceError::Io {
            file: file.clone(),
            message: e.to_string(),
        })?;
        Device::parse(&text, &file)
    }

    /// Parses and validates calibration TOML; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Device, DeviceError> {
        let raw: RawDevice = toml::from_str(text).map_err(|e| DeviceError::Parse {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        let dev = "device";
        let qubits = required(raw.qubits, file, dev, "qubits")?
            .into_iter()
            .enumerate()
            .map(|(k, q)| raw_qubit(q, file, k))
            .collect::<Result<Vec<_>, _>>()?;
        let gates = required(raw.gates, file, dev, "gates")?
            .into_iter()
            .enumerate()
            .map(|(i, g)| raw_gate(g, file, i))
            .collect::<Result<Vec<_>, _>>()?;
        let device = Device {
            provenance: required(raw.provenance, file, dev, "provenance")?,
            basis_gates: required(raw.basis_gates, file, dev, "basis_gates")?,
            edges: required(raw.edges, file, dev, "edges")?,
            qubits,
            gates,
        };
        device.validate(file)?;
        Ok(device)
    }

    /// The file's TOML text (what `cargo xtask device import` writes).
    pub fn to_toml(&self) -> Result<String, DeviceError> {
        toml::to_string(self).map_err(|e| DeviceError::Parse {
            file: "(serialising)".to_string(),
            message: e.to_string(),
        })
    }

    /// Number of physical qubits.
    pub fn n_qubits(&self) -> usize {
        self.qubits.len()
    }

    /// The calibration of gate `name` on exactly `qubits`, if the device has it.
    pub fn gate(&self, name: &str, qubits: &[usize]) -> Option<&GateCal> {
        self.gates
            .iter()
            .find(|g| g.name == name && g.qubits == qubits)
    }

    /// The native two-qubit gate of the basis (`cx`, `ecr` or `cz`), or an error naming the
    /// basis when it has none or several.
    pub fn two_qubit_basis(&self) -> Result<crate::TwoQubitBasis, DeviceError> {
        let found: Vec<crate::TwoQubitBasis> = self
            .basis_gates
            .iter()
            .filter_map(|g| crate::TwoQubitBasis::from_name(g))
            .collect();
        match found.as_slice() {
            [one] => Ok(*one),
            _ => Err(DeviceError::Basis {
                backend: self.provenance.backend.clone(),
                basis: self.basis_gates.clone(),
            }),
        }
    }

    /// Checks every rule of the module docs; `file` names the file in errors.
    pub fn validate(&self, file: &str) -> Result<(), DeviceError> {
        let n = self.qubits.len();
        if n == 0 {
            return Err(field_error(file, "device", "qubits", "no qubits"));
        }
        for (k, q) in self.qubits.iter().enumerate() {
            check_qubit(q, file, &format!("qubit {k}"))?;
        }
        for g in &self.gates {
            check_gate(g, n, file)?;
        }
        for name in &self.basis_gates {
            if arity(name).is_none() {
                return Err(field_error(
                    file,
                    "device",
                    "basis_gates",
                    &unknown_gate(name),
                ));
            }
        }
        for &[a, b] in &self.edges {
            let at = format!("edge [{a}, {b}]");
            for q in [a, b] {
                if q >= n {
                    let msg = format!("qubit {q} does not exist (the device has {n} qubits)");
                    return Err(field_error(file, &at, "edges", &msg));
                }
            }
            if a == b {
                return Err(field_error(file, &at, "edges", "an edge joins two qubits"));
            }
        }
        Ok(())
    }
}

fn raw_qubit(q: RawQubit, file: &str, k: usize) -> Result<QubitCal, DeviceError> {
    let at = format!("qubit {k}");
    Ok(QubitCal {
        t1_us: required(q.t1_us, file, &at, "t1_us")?,
        t2_us: required(q.t2_us, file, &at, "t2_us")?,
        frequency_ghz: q.frequency_ghz,
        p1_given_0: required(q.p1_given_0, file, &at, "p1_given_0")?,
        p0_given_1: required(q.p0_given_1, file, &at, "p0_given_1")?,
        readout_error: required(q.readout_error, file, &at, "readout_error")?,
        readout_length_ns: required(q.readout_length_ns, file, &at, "readout_length_ns")?,
    })
}

fn raw_gate(g: RawGate, file: &str, i: usize) -> Result<GateCal, DeviceError> {
    let at = format!("gate entry {i}");
    let name = required(g.name, file, &at, "name")?;
    let at = format!("gate {name} (entry {i})");
    Ok(GateCal {
        qubits: required(g.qubits, file, &at, "qubits")?,
        error: g.error,
        length_ns: required(g.length_ns, file, &at, "length_ns")?,
        name,
    })
}

/// The arity of a known gate name.
pub fn arity(name: &str) -> Option<usize> {
    KNOWN_GATES
        .iter()
        .find(|(g, _)| *g == name)
        .map(|&(_, a)| a)
}

fn unknown_gate(name: &str) -> String {
    let known: Vec<&str> = KNOWN_GATES.iter().map(|(g, _)| *g).collect();
    format!("unknown gate `{name}` (known: {})", known.join(", "))
}

fn check_positive(v: f64, file: &str, at: &str, field: &str) -> Result<(), DeviceError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(field_error(file, at, field, &format!("{v} is not > 0")))
    }
}

fn check_non_negative(v: f64, file: &str, at: &str, field: &str) -> Result<(), DeviceError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(field_error(file, at, field, &format!("{v} is not ≥ 0")))
    }
}

fn check_probability(v: f64, file: &str, at: &str, field: &str) -> Result<(), DeviceError> {
    if (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(field_error(
            file,
            at,
            field,
            &format!("{v} is outside [0, 1]"),
        ))
    }
}

fn check_qubit(q: &QubitCal, file: &str, at: &str) -> Result<(), DeviceError> {
    check_positive(q.t1_us, file, at, "t1_us")?;
    check_positive(q.t2_us, file, at, "t2_us")?;
    if let Some(f) = q.frequency_ghz {
        check_positive(f, file, at, "frequency_ghz")?;
    }
    check_probability(q.p1_given_0, file, at, "p1_given_0")?;
    check_probability(q.p0_given_1, file, at, "p0_given_1")?;
    check_probability(q.readout_error, file, at, "readout_error")?;
    check_non_negative(q.readout_length_ns, file, at, "readout_length_ns")
}

fn check_gate(g: &GateCal, n: usize, file: &str) -> Result<(), DeviceError> {
    let at = format!("gate {} {:?}", g.name, g.qubits);
    let Some(a) = arity(&g.name) else {
        return Err(field_error(file, &at, "name", &unknown_gate(&g.name)));
    };
    if g.qubits.len() != a {
        let msg = format!("{} qubits for a {a}-qubit gate", g.qubits.len());
        return Err(field_error(file, &at, "qubits", &msg));
    }
    for &q in &g.qubits {
        if q >= n {
            let msg = format!("qubit {q} does not exist (the device has {n} qubits)");
            return Err(field_error(file, &at, "qubits", &msg));
        }
    }
    if a == 2 && g.qubits[0] == g.qubits[1] {
        return Err(field_error(
            file,
            &at,
            "qubits",
            "a two-qubit gate on one qubit",
        ));
    }
    if let Some(e) = g.error {
        check_probability(e, file, &at, "error")?;
    }
    check_non_negative(g.length_ns, file, &at, "length_ns")
}
