//! `cargo xtask bench device`: the default Q-policy's circuit compiled for each shipped device
//! (`qdevice`), µs per sample at B = 32, forward and forward + adjoint (inputs included), under
//! the device model (Aer's channels after every native gate, including the two-qubit
//! depolarizing channel: `DensitySimulator` only) beside the same native circuit with a
//! uniform depolarizing channel (p = 0.01) after every native gate on each wire it touches
//! (one-qubit channels: `TransferSimulator`, the uniform-noise path the Q-policy uses, and
//! `DensitySimulator`). Same native gate count on each row.

use qdevice::{DeviceCircuit, LayoutChoice, NativeOp, ReadoutModel, shipped};
use qpolicy::QuantumConfig;
use qpolicy::quantum::build_circuit;
use qsim::{Batch, Channel, Circuit, DensitySimulator, TransferSimulator};

use crate::bench_qsim::{bench_data, passes};

const BATCH: usize = 32;
const BUDGET_S: f64 = 1.0;

/// The native circuit with `Depolarizing(0.01)` after every non-virtual gate on its wires.
fn uniform_noise(dc: &DeviceCircuit) -> anyhow::Result<Circuit> {
    let noise = Channel::Depolarizing(0.01);
    let lowered = dc.native.lower_with(&mut |op, c| {
        if !matches!(op, NativeOp::Rz { .. }) {
            for w in op.wires() {
                c.channel(w, noise)
                    .map_err(|e| qdevice::DeviceError::Simulator(e.to_string()))?;
            }
        }
        Ok(())
    })?;
    Ok(lowered.circuit)
}

/// Runs the device benchmarks and returns their figures as JSON.
pub fn run() -> anyhow::Result<serde_json::Value> {
    let (q, d) = (5, 16);
    let logical = build_circuit(&QuantumConfig::default(), d, q)?;
    let mut rows = Vec::new();
    for name in ["manila", "brisbane", "torino"] {
        let dev = shipped(name)?;
        let dc = DeviceCircuit::new(&logical, &dev, &LayoutChoice::Auto, Some(ReadoutModel::Aer))?;
        let device_circuit = dc.lowered.circuit.clone();
        let uniform = uniform_noise(&dc)?;
        let (params, inputs) = bench_data(&device_circuit, d, BATCH);
        let b = Batch::new(&params, &inputs, BATCH);
        let per = |us: f64| us / BATCH as f64;
        let (dev_f, dev_b) = passes(
            &mut DensitySimulator::new(&device_circuit, BATCH)?,
            b,
            BUDGET_S,
        )?;
        let (tr_f, tr_b) = passes(&mut TransferSimulator::new(&uniform, BATCH)?, b, BUDGET_S)?;
        let (dm_f, dm_b) = passes(&mut DensitySimulator::new(&uniform, BATCH)?, b, BUDGET_S)?;
        rows.push(serde_json::json!({
            "device": name,
            "stats": dc.native.stats(&dev),
            "device_channels": device_circuit.channels().len() + device_circuit.pair_channels().len(),
            "uniform_channels": uniform.channels().len(),
            "us_per_sample": {
                "device_density": {"forward": per(dev_f), "forward_adjoint": per(dev_b)},
                "uniform_transfer": {"forward": per(tr_f), "forward_adjoint": per(tr_b)},
                "uniform_density": {"forward": per(dm_f), "forward_adjoint": per(dm_b)},
            },
        }));
    }
    Ok(serde_json::json!({ "batch": BATCH, "devices": rows }))
}
