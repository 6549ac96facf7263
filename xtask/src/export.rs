//! `cargo xtask export`: the trained circuit of one agent of a finished quantum run (any
//! learner: the paper's loop, QMACN, VDN, QMIX, IPPO, MAPPO) as OpenQASM 3 or 2.0 — logical
//! (the paper's gates) or compiled to a device's native gates, a shipped one or a calibration
//! file (DEVICE.md "OpenQASM and Qiskit"). With a shared network (`train.share_parameters`)
//! the program's inputs are the observation then the agent's one-hot, and `--obs` takes the
//! observation alone (the agent's one-hot is appended). The run is read by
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
    let trained = drone_run::trained_quantum_actor(req.run_dir, req.agent)?;
    let actor = &trained.policy;
    let device = req
        .device
        .map(|name| qdevice::named_or_path(name).with_context(|| format!("--device {name}")))
        .transpose()?;
    if req.expvals && req.obs.is_none() {
        bail!("--expvals needs --obs (the observation to evaluate)");
    }
    if let (Some(obs), Some(n)) = (&req.obs, trained.one_hot) {
        let want = qpolicy::Policy::obs_dim(actor) - n;
        if obs.len() != want {
            bail!(
                "--obs has {} values; the observation has {want} (the shared network's one-hot \
                 of agent {} is appended to it)",
                obs.len(),
                req.agent
            );
        }
    }
    // a shared network's input: the observation, then the agent's one-hot
    let inputs = req.obs.as_deref().map(|obs| trained.inputs(obs));
    let circuit = actor.circuit();
    let mut text = qdevice::export_qasm(
        circuit,
        actor.params(),
        &QasmRequest {
            version: req.version,
            device: device.as_ref(),
            obs: inputs.as_deref(),
        },
    )?;
    if let (true, Some(obs)) = (req.expvals, &inputs) {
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
