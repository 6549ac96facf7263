//! Prints, for each shipped device, the Q-policy circuit's layout and native cost per forward
//! pass (one JSON line per device): `cargo run --release -p qdevice --example device_report
//! [QUBITS] [OBS_DIM]` (default 5 qubits, 16 inputs: the default Q-policy's circuit, built by
//! `qpolicy`).

use qdevice::{LayoutChoice, compile, shipped};
use qpolicy::QuantumConfig;
use qpolicy::quantum::build_circuit;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let (q, obs) = (
        args.first().copied().unwrap_or(5),
        args.get(1).copied().unwrap_or(16),
    );
    // the Q-policy's own circuit (default configuration) for `obs` inputs on `q` qubits
    let circuit = build_circuit(&QuantumConfig::default(), obs, q)?;
    for name in ["manila", "brisbane", "torino"] {
        let dev = shipped(name)?;
        let native = compile(&circuit, &dev, &LayoutChoice::Auto)?;
        let line = serde_json::json!({
            "device": name,
            "backend": dev.provenance.backend,
            "basis": native.basis.name(),
            "layout": native.layout,
            "measured_on": native.measured_physical(),
            "stats": native.stats(&dev),
        });
        println!("{line}");
    }
    Ok(())
}
