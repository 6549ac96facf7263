//! `cargo xtask bench qsim`: timing loops printed as JSON (owned by the qsim crate's author).
//!
//! The Q-policy-shaped circuit (RY(π·x) encoders re-uploaded over 16 inputs, each chunk
//! followed by U3 on every wire and a CU3 ring) on 4 and 5 qubits; forward alone and
//! forward + adjoint gradient (inputs included); batches 1, 32, 256, 1024; one thread.
//! Each figure is the best of several timed repeats, in µs per sample. `noisy_results`: the
//! same circuit with a depolarizing channel (p = 0.01) after every gate on every wire it
//! touches, on the density-matrix simulators (`TransferSimulator`, the Pauli-transfer form the
//! Q-policy uses, and the complex `DensitySimulator`), batches 1, 32, 256.

use qsim::{
    Angle, Batch, Channel, Circuit, DensitySimulator, Simulate, Simulator, TransferSimulator,
};
use std::time::Instant;

fn qpolicy_circuit(q: usize, d: usize) -> anyhow::Result<Circuit> {
    qpolicy_circuit_with(q, d, None)
}

/// The Q-policy circuit, with `noise` (when given) after every gate on each wire it touches.
pub(crate) fn qpolicy_circuit_with(
    q: usize,
    d: usize,
    noise: Option<Channel>,
) -> anyhow::Result<Circuit> {
    let mut c = Circuit::new(q)?;
    let noisy = |c: &mut Circuit, wires: &[usize]| -> anyhow::Result<()> {
        if let Some(ch) = noise {
            for &w in wires {
                c.channel(w, ch)?;
            }
        }
        Ok(())
    };
    let mut p = 0;
    for r in 0..d.div_ceil(q) {
        for k in 0..q {
            if r * q + k < d {
                c.ry(k, Angle::input(r * q + k, std::f64::consts::PI))?;
                noisy(&mut c, &[k])?;
            }
        }
        for k in 0..q {
            c.u3(k, Angle::Param(p), Angle::Param(p + 1), Angle::Param(p + 2))?;
            noisy(&mut c, &[k])?;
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
            noisy(&mut c, &[k, t])?;
            p += 3;
        }
    }
    Ok(c)
}

/// Best-of-`repeats` µs per call of `f`, each repeat running for about `budget_s` seconds.
pub(crate) fn time_us(
    mut f: impl FnMut() -> anyhow::Result<()>,
    budget_s: f64,
) -> anyhow::Result<f64> {
    f()?; // warm-up
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let start = Instant::now();
        let mut iters = 0u64;
        while start.elapsed().as_secs_f64() < budget_s / 5.0 {
            f()?;
            iters += 1;
        }
        best = best.min(start.elapsed().as_secs_f64() * 1e6 / iters as f64);
    }
    Ok(best)
}

/// Best-of-repeats µs per call of `sim`'s forward on `b`, and of forward + adjoint (inputs
/// included), each timed for about `budget` seconds.
pub(crate) fn passes(
    sim: &mut impl Simulate,
    b: Batch<'_>,
    budget: f64,
) -> anyhow::Result<(f64, f64)> {
    let c = sim.circuit();
    let (nz, np, ni) = (b.batch * c.n_qubits(), c.n_params(), b.batch * c.n_inputs());
    let dz = vec![0.25; nz];
    let (mut z, mut gp, mut gi) = (vec![0.0; nz], vec![0.0; np], vec![0.0; ni]);
    let fwd = time_us(|| Ok(sim.forward(b, &mut z)?), budget)?;
    let both = time_us(
        || {
            sim.forward(b, &mut z)?;
            Ok(sim.backward(&dz, &mut gp, Some(&mut gi))?)
        },
        budget,
    )?;
    Ok((fwd, both))
}

/// The parameters and `batch` input rows every benchmark of this file uses.
pub(crate) fn bench_data(c: &Circuit, d: usize, batch: usize) -> (Vec<f64>, Vec<f64>) {
    let params = (0..c.n_params()).map(|i| 0.1 + 0.013 * i as f64).collect();
    let inputs = (0..batch * d)
        .map(|i| ((i * 37) % 101) as f64 / 50.0 - 1.0)
        .collect();
    (params, inputs)
}

/// Runs the qsim benchmarks and returns their figures as JSON.
pub fn run() -> anyhow::Result<serde_json::Value> {
    let d = 16;
    let mut rows = Vec::new();
    for q in [4usize, 5] {
        let c = qpolicy_circuit(q, d)?;
        for batch in [1usize, 32, 256, 1024] {
            let (params, inputs) = bench_data(&c, d, batch);
            let b = Batch::new(&params, &inputs, batch);
            let (fwd, both) = passes(&mut Simulator::new(&c, batch)?, b, 0.5)?;
            rows.push(serde_json::json!({
                "qubits": q,
                "inputs": d,
                "gates": c.len(),
                "params": c.n_params(),
                "batch": batch,
                "forward_us_per_sample": fwd / batch as f64,
                "forward_adjoint_us_per_sample": both / batch as f64,
                "forward_us_per_call": fwd,
                "forward_adjoint_us_per_call": both,
            }));
        }
    }
    Ok(serde_json::json!({
        "circuit": "RY(pi*x) re-uploads + U3 layer + CU3 ring, 16 inputs",
        "threads": 1,
        "results": rows,
        "noisy_results": noisy_rows(d)?,
    }))
}

/// Forward and forward + adjoint of the noisy circuit on both density-matrix simulators.
fn noisy_rows(d: usize) -> anyhow::Result<Vec<serde_json::Value>> {
    let mut rows = Vec::new();
    for q in [4usize, 5] {
        let c = qpolicy_circuit_with(q, d, Some(Channel::Depolarizing(0.01)))?;
        for batch in [1usize, 32, 256] {
            let (params, inputs) = bench_data(&c, d, batch);
            let b = Batch::new(&params, &inputs, batch);
            let (t_fwd, t_both) = passes(&mut TransferSimulator::new(&c, batch)?, b, 0.5)?;
            let (c_fwd, c_both) = passes(&mut DensitySimulator::new(&c, batch)?, b, 0.5)?;
            let per = |us: f64| us / batch as f64;
            rows.push(serde_json::json!({
                "qubits": q,
                "batch": batch,
                "noise": "depolarizing 0.01 after every gate",
                "channels": c.channels().len(),
                "transfer_forward_us_per_sample": per(t_fwd),
                "transfer_forward_adjoint_us_per_sample": per(t_both),
                "complex_forward_us_per_sample": per(c_fwd),
                "complex_forward_adjoint_us_per_sample": per(c_both),
            }));
        }
    }
    Ok(rows)
}
