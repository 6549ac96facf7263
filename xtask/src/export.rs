//! `cargo xtask export`: the trained circuit of one agent of a finished quantum run as
//! OpenQASM 3 or 2.0 — logical (the paper's gates) or compiled to a shipped device's native
//! gates (DEVICE.md "OpenQASM and Qiskit"). The run is read by
//! `drone_run::trained_quantum_actor`, the program written by `qdevice::export_qasm` and the
//! ⟨Z⟩ line computed by `qdevice::expvals` (the calls Python's `QuantumPolicy.to_qasm` and
//! `expvals` make).

use anyhow::{Context, Result, bail};
use qdevice::{QasmRequest, QasmVersion};
use qpolicy::Policy;
use std::path::Path;

/// What `export` writes and how.
pub struct ExportRequest<'a> {
    /// The run folder.
    pub run_dir: &'a Path,
    /// The agent whose actor is exported.
    pub agent: usize,
    /// OpenQASM 3 or 2.0.
    pub version: QasmVersion,
    /// A shipped device's name; `None`: the logical circuit.
    pub device: Option<&'a str>,
    /// One observation (baked in as concrete angles).
    pub obs: Option<Vec<f64>>,
    /// Also print ⟨Z_k⟩ noiseless (and under the device model), as one JSON line.
    pub expvals: bool,
}

/// Parses `--obs v1,v2,...`.
pub fn parse_obs(s: &str) -> Result<Vec<f64>> {
    s.split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .with_context(|| format!("--obs entry {v:?} is not a number"))
        })
        .collect()
}

/// The export's text (QASM, then the ⟨Z⟩ JSON line with `expvals`).
pub fn export(req: &ExportRequest<'_>) -> Result<String> {
    let actor = drone_run::trained_quantum_actor(req.run_dir, req.agent)?;
    let device = req
        .device
        .map(|name| qdevice::shipped(name).with_context(|| format!("--device {name}")))
        .transpose()?;
    if req.expvals && req.obs.is_none() {
        bail!("--expvals needs --obs (the observation to evaluate)");
    }
    let circuit = actor.circuit();
    let mut text = qdevice::export_qasm(
        circuit,
        actor.params(),
        &QasmRequest {
            version: req.version,
            device: device.as_ref(),
            obs: req.obs.as_deref(),
        },
    )?;
    if let (true, Some(obs)) = (req.expvals, &req.obs) {
        let z = |dev| qdevice::expvals(circuit, actor.params(), obs, 1, dev);
        let mut line = serde_json::json!({ "noiseless": z(None)? });
        if let Some(dev) = &device {
            line["device"] = z(Some(dev))?.into();
        }
        if !text.ends_with('\n') {
            text.push('\n');
        }
        text.push_str(&line.to_string());
        text.push('\n');
    }
    Ok(text)
}
