//! `cargo xtask bench device`: the default Q-policy's circuit compiled for each shipped device
//! (`qdevice`), µs per sample at B = 32, forward and forward + adjoint (inputs included), under
//! the device model (Aer's channels after every native gate, including the two-qubit
//! depolarizing channel) on `TransferSimulator` — the engine `DeviceSimulator` runs, the two-
//! qubit channel folded into its gate's pass — and on `DensitySimulator` (the engine before
//! issue 22's speed step), beside the same native circuit with a uniform depolarizing channel
//! (p = 0.01) after every native gate on each wire it touches (one-qubit channels:
//! `TransferSimulator`, the uniform-noise path the Q-policy uses, and `DensitySimulator`).
//! Same native gate count on each row; the transfer rows also give their flop counts
//! (`TransferSimulator::flop_count`, per sample: forward, forward + adjoint), which a loaded
//! machine does not move. DEVICE.md's requirement: `device_transfer` no slower than
//! `uniform_transfer`.

use qdevice::{DeviceCircuit, LayoutChoice, NativeOp, ReadoutModel, SHIPPED, shipped};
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
    for &(name, _) in &SHIPPED {
        let dev = shipped(name)?;
        let dc = DeviceCircuit::new(&logical, &dev, &LayoutChoice::Auto, Some(ReadoutModel::Aer))?;
        let device_circuit = dc.lowered.circuit.clone();
        let uniform = uniform_noise(&dc)?;
        let (params, inputs) = bench_data(&device_circuit, d, BATCH);
        let b = Batch::new(&params, &inputs, BATCH);
        let per = |(f, fb): (f64, f64)| {
            let n = BATCH as f64;
            serde_json::json!({"forward": f / n, "forward_adjoint": fb / n})
        };
        let mut dev_tr = TransferSimulator::new(&device_circuit, BATCH)?;
        let mut uni_tr = TransferSimulator::new(&uniform, BATCH)?;
        let (dev_flops, uni_flops) = (dev_tr.flop_count(), uni_tr.flop_count());
        let dev_t = passes(&mut dev_tr, b, BUDGET_S)?;
        let uni_t = passes(&mut uni_tr, b, BUDGET_S)?;
        let dev_d = passes(
            &mut DensitySimulator::new(&device_circuit, BATCH)?,
            b,
            BUDGET_S,
        )?;
        let uni_d = passes(&mut DensitySimulator::new(&uniform, BATCH)?, b, BUDGET_S)?;
        rows.push(serde_json::json!({
            "device": name,
            "stats": dc.native.stats(&dev),
            "device_channels": device_circuit.channels().len() + device_circuit.pair_channels().len(),
            "uniform_channels": uniform.channels().len(),
            "us_per_sample": {
                "device_transfer": per(dev_t),
                "uniform_transfer": per(uni_t),
                "device_density": per(dev_d),
                "uniform_density": per(uni_d),
            },
            "device_over_uniform_transfer": dev_t.1 / uni_t.1,
            "flops_per_sample": {
                "device_transfer": [dev_flops.0, dev_flops.1],
                "uniform_transfer": [uni_flops.0, uni_flops.1],
            },
        }));
    }
    Ok(serde_json::json!({ "batch": BATCH, "devices": rows }))
}
