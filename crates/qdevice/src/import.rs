//! Import of an IBM backend snapshot as `qiskit-ibm-runtime` ships it for its fake backends
//! (`conf_NAME.json`: basis gates, coupling map; `props_NAME.json`: per-qubit and per-gate
//! parameters with units) into a [`Device`]. Units are converted to µs (T1, T2), GHz
//! (frequency) and ns (lengths); an unknown unit, a missing parameter or a value the
//! calibration rules reject is a [`DeviceError`] naming the file, the field and the qubit or
//! gate.

use serde::Deserialize;

use crate::DeviceError;
use crate::calib::{Device, GateCal, Provenance, QubitCal, arity, field_error};

/// One `{name, unit, value}` entry of a properties file.
#[derive(Deserialize)]
struct Param {
    name: String,
    #[serde(default)]
    unit: String,
    value: f64,
}

#[derive(Deserialize)]
struct PropsGate {
    qubits: Vec<usize>,
    gate: String,
    parameters: Vec<Param>,
}

#[derive(Deserialize)]
struct Props {
    backend_name: String,
    last_update_date: String,
    qubits: Vec<Vec<Param>>,
    gates: Vec<PropsGate>,
}

#[derive(Deserialize)]
struct Conf {
    backend_name: String,
    n_qubits: usize,
    basis_gates: Vec<String>,
    coupling_map: Vec<[usize; 2]>,
}

/// The two files of one snapshot, with the names errors will use.
pub struct Snapshot<'a> {
    /// `conf_*.json`'s name and text.
    pub conf: (&'a str, &'a str),
    /// `props_*.json`'s name and text.
    pub props: (&'a str, &'a str),
    /// The package and version the files came from (`qiskit-ibm-runtime 0.52.1`).
    pub source: &'a str,
}

fn parse_json<'de, T: Deserialize<'de>>(file: &str, text: &'de str) -> Result<T, DeviceError> {
    serde_json::from_str(text).map_err(|e| DeviceError::Parse {
        file: file.to_string(),
        message: e.to_string(),
    })
}

/// Converts a snapshot into a validated [`Device`].
pub fn import_ibm(s: &Snapshot<'_>) -> Result<Device, DeviceError> {
    let (conf_file, props_file) = (s.conf.0, s.props.0);
    let conf: Conf = parse_json(conf_file, s.conf.1)?;
    let props: Props = parse_json(props_file, s.props.1)?;
    if props.qubits.len() != conf.n_qubits {
        let msg = format!(
            "{} qubits, but {conf_file} says n_qubits = {}",
            props.qubits.len(),
            conf.n_qubits
        );
        return Err(field_error(props_file, "device", "qubits", &msg));
    }
    if props.backend_name != conf.backend_name {
        let msg = format!(
            "`{}` here, `{}` in {conf_file}",
            props.backend_name, conf.backend_name
        );
        return Err(field_error(props_file, "device", "backend_name", &msg));
    }
    let qubits = props
        .qubits
        .iter()
        .enumerate()
        .map(|(k, params)| import_qubit(params, props_file, k))
        .collect::<Result<Vec<_>, _>>()?;
    let gates = props
        .gates
        .iter()
        .map(|g| import_gate(g, props_file))
        .collect::<Result<Vec<_>, _>>()?;
    let device = Device {
        provenance: Provenance {
            backend: props.backend_name,
            snapshot: props.last_update_date,
            source: s.source.to_string(),
            licence: "Apache-2.0".to_string(),
        },
        basis_gates: conf.basis_gates,
        edges: conf.coupling_map,
        qubits,
        gates,
    };
    let n = device.n_qubits();
    for &[a, b] in &device.edges {
        if a >= n || b >= n {
            let msg = format!("edge [{a}, {b}] names a qubit ≥ {n}");
            return Err(field_error(conf_file, "device", "coupling_map", &msg));
        }
    }
    // the qubits and gates come from the properties file (the edges were checked above)
    device.validate(props_file)?;
    Ok(device)
}

/// Factor from `unit` to the target unit of `field`, or an error naming the unit.
fn scale(unit: &str, field: &str, file: &str, at: &str) -> Result<f64, DeviceError> {
    let time_to_us = |u: &str| match u {
        "s" => Some(1e6),
        "ms" => Some(1e3),
        "us" | "µs" => Some(1.0),
        "ns" => Some(1e-3),
        _ => None,
    };
    let factor = match field {
        "T1" | "T2" => time_to_us(unit),
        "readout_length" | "gate_length" => time_to_us(unit).map(|f| f * 1e3),
        "frequency" => match unit {
            "GHz" => Some(1.0),
            "MHz" => Some(1e-3),
            "Hz" => Some(1e-9),
            _ => None,
        },
        _ => (unit.is_empty()).then_some(1.0),
    };
    factor.ok_or_else(|| field_error(file, at, field, &format!("unknown unit `{unit}`")))
}

fn find(params: &[Param], field: &str, file: &str, at: &str) -> Result<Option<f64>, DeviceError> {
    match params.iter().find(|p| p.name == field) {
        Some(p) => Ok(Some(p.value * scale(&p.unit, field, file, at)?)),
        None => Ok(None),
    }
}

fn need(params: &[Param], field: &str, file: &str, at: &str) -> Result<f64, DeviceError> {
    find(params, field, file, at)?.ok_or_else(|| field_error(file, at, field, "missing"))
}

fn import_qubit(params: &[Param], file: &str, k: usize) -> Result<QubitCal, DeviceError> {
    let at = format!("qubit {k}");
    Ok(QubitCal {
        t1_us: need(params, "T1", file, &at)?,
        t2_us: need(params, "T2", file, &at)?,
        frequency_ghz: find(params, "frequency", file, &at)?,
        p1_given_0: need(params, "prob_meas1_prep0", file, &at)?,
        p0_given_1: need(params, "prob_meas0_prep1", file, &at)?,
        readout_error: need(params, "readout_error", file, &at)?,
        readout_length_ns: need(params, "readout_length", file, &at)?,
    })
}

fn import_gate(g: &PropsGate, file: &str) -> Result<GateCal, DeviceError> {
    let at = format!("gate {} {:?}", g.gate, g.qubits);
    if arity(&g.gate).is_none() {
        return Err(field_error(
            file,
            &at,
            "gate",
            &format!("unknown gate `{}`", g.gate),
        ));
    }
    Ok(GateCal {
        name: g.gate.clone(),
        qubits: g.qubits.clone(),
        error: find(&g.parameters, "gate_error", file, &at)?,
        length_ns: need(&g.parameters, "gate_length", file, &at)?,
    })
}
