//! `cargo xtask export`: the trained circuit of one agent of a finished quantum run, compiled
//! to a shipped device's native gates and written as OpenQASM 3 or 2.0 (DEVICE.md "OpenQASM
//! and Qiskit"). The logical (non-native) circuit has no writer yet, so `--device` is needed.

use anyhow::{Context, Result, bail};
use drone_run::{Network, RunConfig, RunWhat};
use qdevice::{
    DeviceCircuit, DeviceSimulator, LayoutChoice, QasmAngles, QasmVersion, ReadoutModel,
};
use qsim::{Batch, Circuit, Simulate, Simulator};
use std::path::Path;
use trainer::checkpoint::{self, Body};
use trainer::{AlgorithmKind, RunDir};

/// What `export` writes and how.
pub struct ExportRequest<'a> {
    /// The run folder.
    pub run_dir: &'a Path,
    /// The agent whose actor is exported.
    pub agent: usize,
    /// OpenQASM 3 or 2.0.
    pub version: QasmVersion,
    /// A shipped device's name.
    pub device: Option<&'a str>,
    /// One observation (baked in as concrete angles).
    pub obs: Option<Vec<f64>>,
    /// Also print ⟨Z_k⟩ noiseless and under the device model, as one JSON line.
    pub expvals: bool,
}

/// One agent's trained circuit: the logical circuit and its gate angles.
struct TrainedCircuit {
    circuit: Circuit,
    angles: Vec<f64>,
    obs_dim: usize,
}

/// The checkpointed actor parameters of a finished QMDRL quantum run in `run_dir`.
fn trained_circuit(run_dir: &Path, agent: usize) -> Result<TrainedCircuit> {
    let dir = RunDir::new(run_dir);
    let id = dir
        .read_identity()?
        .with_context(|| format!("{} is not a run folder (no config.toml)", run_dir.display()))?;
    let cfg = RunConfig::load(&dir.config_path(), &[])?;
    let policy: drone_run::PolicyKind = id.policy.parse()?;
    let spec = cfg.resolve(policy)?;
    match spec.what {
        RunWhat::Learned {
            network: Network::Quantum,
            algorithm: AlgorithmKind::Qmdrl,
        } => {}
        _ => bail!(
            "{} is not a quantum QMDRL run (policy {}); export reads the quantum actors of \
             QMDRL runs only",
            run_dir.display(),
            id.policy
        ),
    }
    let bytes = dir
        .read_optional(&dir.checkpoint_path())?
        .with_context(|| format!("{}: no checkpoint", run_dir.display()))?;
    let Body::Final { policy, .. } = checkpoint::decode(&bytes, Some(&id))?.1 else {
        bail!(
            "{} has not finished training (no final policy)",
            run_dir.display()
        );
    };
    let actors: Vec<Vec<f64>> = postcard::from_bytes(&policy)
        .with_context(|| format!("{}: decoding the final policy", run_dir.display()))?;
    let Some(params) = actors.get(agent) else {
        bail!(
            "--agent {agent} is out of range: the run has {} agents",
            actors.len()
        );
    };
    let qc = cfg.policy.quantum.clone();
    let (obs_dim, actions) = cfg.dims();
    let circuit = qpolicy::quantum::build_circuit(&qc, obs_dim, actions)?;
    let n = circuit.n_params();
    if params.len() < n {
        bail!(
            "{}: agent {agent} has {} parameters, the circuit {n}",
            run_dir.display(),
            params.len()
        );
    }
    Ok(TrainedCircuit {
        circuit,
        angles: params[..n].to_vec(),
        obs_dim,
    })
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
    let t = trained_circuit(req.run_dir, req.agent)?;
    let Some(name) = req.device else {
        bail!("--device NAME is required: logical export (the paper's gates) is not built yet");
    };
    let dev = qdevice::shipped(name).with_context(|| format!("unknown device {name:?}"))?;
    if let Some(obs) = &req.obs
        && obs.len() != t.obs_dim
    {
        bail!(
            "--obs has {} entries, the policy's observation has {}",
            obs.len(),
            t.obs_dim
        );
    }
    if req.expvals && req.obs.is_none() {
        bail!("--expvals needs --obs (the observation to evaluate)");
    }
    let noisy = DeviceCircuit::new(
        &t.circuit,
        &dev,
        &LayoutChoice::Auto,
        Some(ReadoutModel::Aer),
    )?;
    let angles = match (&req.obs, req.version) {
        (Some(obs), _) => QasmAngles::Values {
            params: &t.angles,
            inputs: obs,
        },
        (None, QasmVersion::V3) => QasmAngles::Inputs { params: &t.angles },
        (None, _) => bail!("--format qasm2 needs --obs (OpenQASM 2.0 has no inputs)"),
    };
    let mut text = noisy
        .native
        .to_qasm(req.version, dev.n_qubits(), angles)
        .context("OpenQASM 2.0 needs concrete angles (--obs)")?;
    if req.expvals {
        let obs = req.obs.as_deref().unwrap_or_default();
        let q = t.circuit.n_qubits();
        let mut ideal = vec![0.0; q];
        Simulator::new(&t.circuit, 1)?.forward(Batch::new(&t.angles, obs, 1), &mut ideal)?;
        let mut device = vec![0.0; q];
        DeviceSimulator::new(noisy, 1)?.forward(&t.angles, obs, 1, &mut device)?;
        let line = serde_json::json!({ "noiseless": ideal, "device": device });
        if !text.ends_with('\n') {
            text.push('\n');
        }
        text.push_str(&line.to_string());
        text.push('\n');
    }
    Ok(text)
}
