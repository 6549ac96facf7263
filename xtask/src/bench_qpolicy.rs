//! `cargo xtask bench qpolicy`: forward and forward + backward time per sample of every
//! policy kind at batch 1, 32 and 256 (the quantum policy also under depolarizing noise: its
//! training path on the Pauli-transfer simulator), one thread, printed as JSON with the parameter
//! counts beside the times, and the acting path (`acting`: see `bench_acting`). (The divan version, with the faer MLP comparison, is
//! `cargo bench -p qpolicy --bench policies`.)

use std::time::Instant;

use qpolicy::{MlpConfig, MlpPolicy, NoiseConfig, Policy, QuantumConfig, QuantumPolicy};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const D: usize = 16;
const BATCHES: [usize; 3] = [1, 32, 256];
/// Samples processed per timed repetition (so every batch size gets a similar workload).
const SAMPLES_PER_REP: usize = 4096;
/// Repetitions; the fastest is reported (the machine is shared).
const REPS: usize = 5;

/// Best-of-`REPS` µs per sample of `f`, which processes `batch` samples per call.
fn time_per_sample(batch: usize, mut f: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<f64> {
    let calls = SAMPLES_PER_REP.div_ceil(batch).max(4);
    for _ in 0..calls.min(64) {
        f()?; // warm-up, and buffers sized
    }
    let mut best = f64::INFINITY;
    for _ in 0..REPS {
        let start = Instant::now();
        for _ in 0..calls {
            f()?;
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    Ok(best * 1e6 / (calls * batch) as f64)
}

fn measure(name: &str, mut p: impl Policy) -> anyhow::Result<serde_json::Value> {
    let a = p.action_count();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut rows = Vec::new();
    for batch in BATCHES {
        let x: Vec<f64> = (0..batch * D)
            .map(|_| rng.random_range(-1.0..=1.0))
            .collect();
        let dv: Vec<f64> = (0..batch * a)
            .map(|_| rng.random_range(-1.0..=1.0))
            .collect();
        let mut v = vec![0.0; batch * a];
        let fwd = time_per_sample(batch, || {
            p.forward(std::hint::black_box(&x), batch, &mut v)?;
            Ok(())
        })?;
        let fwd_bwd = time_per_sample(batch, || {
            p.forward(std::hint::black_box(&x), batch, &mut v)?;
            p.backward(&dv)?;
            Ok(())
        })?;
        p.zero_grad();
        rows.push(serde_json::json!({
            "batch": batch,
            "forward_us_per_sample": fwd,
            "forward_backward_us_per_sample": fwd_bwd,
        }));
    }
    let c = p.param_count();
    Ok(serde_json::json!({
        "policy": name,
        "obs_dim": D,
        "actions": a,
        "params": { "quantum": c.quantum, "classical": c.classical, "total": c.total() },
        "results": rows,
    }))
}

/// Runs the qpolicy benchmarks and returns their figures as JSON.
pub fn run() -> anyhow::Result<serde_json::Value> {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let q5 = QuantumPolicy::new(QuantumConfig::default(), D, 5, &mut rng)?;
    let q4 = QuantumPolicy::new(QuantumConfig::default(), D, 4, &mut rng)?;
    let mlp = MlpPolicy::new(MlpConfig::default(), D, 5, &mut rng)?;
    let target = q5.param_count().total();
    let matched = MlpPolicy::new(MlpConfig::param_matched(D, 5, target)?, D, 5, &mut rng)?;
    let hidden = matched.config().hidden.clone();
    // the training path under noise (Pauli transfer): after the noiseless ones, so their
    // parameters stay those of earlier runs of this benchmark
    let noisy = QuantumConfig {
        noise: NoiseConfig {
            depolarizing: 0.01,
            ..NoiseConfig::default()
        },
        ..QuantumConfig::default()
    };
    let q5n = QuantumPolicy::new(noisy.clone(), D, 5, &mut rng)?;
    let q4n = QuantumPolicy::new(noisy, D, 4, &mut rng)?;
    Ok(serde_json::json!({
        "threads": 1,
        "repetitions": REPS,
        "note": "best of the repetitions; forward + backward = one forward then one backward (adjoint for the quantum policy)",
        "policies": [
            measure("quantum 5 qubits (default u3cu3, 1 layer)", q5)?,
            measure("quantum 4 qubits (default u3cu3, 1 layer)", q4)?,
            measure("mlp [64, 64]", mlp)?,
            measure(&format!("mlp parameter-matched {hidden:?}"), matched)?,
            measure("quantum 5 qubits, depolarizing 0.01 after every gate", q5n)?,
            measure("quantum 4 qubits, depolarizing 0.01 after every gate", q4n)?,
        ],
        "acting": crate::bench_acting::rows()?,
    }))
}
