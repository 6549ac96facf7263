//! Prints, for each shipped device, the Q-policy circuit's layout and native cost per forward
//! pass (one JSON line per device): `cargo run --release -p qdevice --example device_report
//! [QUBITS] [OBS_DIM]` (default 5 qubits, 16 inputs: the default Q-policy's shape).

use qdevice::{LayoutChoice, compile, shipped};
use qsim::{Angle, Circuit};

/// qpolicy's default circuit shape: RY(πx) encoders, U3 on each qubit, the CU3 ring, per
/// re-upload.
fn policy_circuit(q: usize, obs: usize) -> Result<Circuit, qsim::QsimError> {
    let mut c = Circuit::new(q)?;
    let mut p = 0;
    for r in 0..obs.div_ceil(q) {
        for k in 0..q.min(obs - r * q) {
            c.ry(k, Angle::input(r * q + k, std::f64::consts::PI))?;
        }
        for k in 0..q {
            c.u3(k, Angle::Param(p), Angle::Param(p + 1), Angle::Param(p + 2))?;
            p += 3;
        }
        for k in 0..q {
            let t = (k + 1) % q;
            c.cu3(
                k,
                t,
                Angle::Param(p),
                Angle::Param(p + 1),
                Angle::Param(p + 2),
            )?;
            p += 3;
        }
    }
    Ok(c)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let (q, obs) = (
        args.first().copied().unwrap_or(5),
        args.get(1).copied().unwrap_or(16),
    );
    let circuit = policy_circuit(q, obs)?;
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
