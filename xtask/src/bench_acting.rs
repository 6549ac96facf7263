//! The acting path of `cargo xtask bench qpolicy`: µs per environment step of
//! `mdrl::Team::act` — every drone's forward pass and action choice — for 5 drones on the
//! 5-qubit Q-policy (one network per drone, observation 3N + 4 = 19), noiseless (state vector)
//! and noisy (depolarizing 0.01 after every gate: the Pauli-transfer simulator), ε-greedy
//! exploration, one thread; best of several repeats.

use mdrl::{Exploration, Team};
use qpolicy::{NoiseConfig, QuantumConfig, QuantumPolicy};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

const DRONES: usize = 5;
const ACTIONS: usize = 5;
const OBS: usize = 3 * DRONES + 4;
const REPS: usize = 5;

/// µs per `act` of a team of `DRONES` drones built with `config` (best of `REPS`, each of
/// `steps` steps on fresh random observations).
fn act_us(config: &QuantumConfig, sharing: bool, steps: usize) -> anyhow::Result<f64> {
    let mut team = Team::new(DRONES, sharing, 10, 0, |rng: &mut ChaCha8Rng| {
        QuantumPolicy::new(config.clone(), OBS, ACTIONS, rng).map_err(anyhow::Error::from)
    })?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let obs: Vec<Vec<f64>> = (0..16)
        .map(|_| {
            (0..DRONES * OBS)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect()
        })
        .collect();
    let (alive, x, mut actions) = ([true; DRONES], Exploration::default(), [0; DRONES]);
    let mut best = f64::INFINITY;
    for rep in 0..=REPS {
        let start = Instant::now();
        for s in 0..steps {
            team.act(
                &obs[s % obs.len()],
                &alive,
                Some((&x, 0.1)),
                &mut actions,
                None,
            )?;
        }
        if rep > 0 {
            best = best.min(start.elapsed().as_secs_f64() * 1e6 / steps as f64);
        }
    }
    std::hint::black_box(&actions);
    Ok(best)
}

/// The acting-path rows: noiseless and noisy, one network per drone and one shared.
pub fn rows() -> anyhow::Result<Vec<serde_json::Value>> {
    let noisy = QuantumConfig {
        noise: NoiseConfig {
            depolarizing: 0.01,
            ..NoiseConfig::default()
        },
        ..QuantumConfig::default()
    };
    let mut rows = Vec::new();
    for (name, config, steps) in [
        ("noiseless (state vector)", QuantumConfig::default(), 2000),
        ("noisy, depolarizing 0.01 (Pauli transfer)", noisy, 100),
    ] {
        for sharing in [false, true] {
            let us = act_us(&config, sharing, steps)?;
            rows.push(serde_json::json!({
                "policy": name,
                "drones": DRONES,
                "qubits": ACTIONS,
                "observation": OBS,
                "sharing": sharing,
                "us_per_step": us,
                "us_per_drone": us / DRONES as f64,
            }));
        }
    }
    Ok(rows)
}
