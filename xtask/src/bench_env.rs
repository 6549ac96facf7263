//! `cargo xtask bench env`: env steps per second (default scenario, random actions, one
//! thread), printed as JSON.

use drone_env::{ACTION_COUNT, DroneEnv, Scenario, Step};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Runs the env benchmarks and returns their figures as JSON.
pub fn run() -> anyhow::Result<serde_json::Value> {
    let scenario = Scenario::default();
    let mut env = DroneEnv::new(scenario.clone(), 0)?;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut actions = vec![0usize; env.n_agents()];
    let mut step = Step::default();
    let mut run_steps = |steps: usize| -> anyhow::Result<f64> {
        let start = Instant::now();
        for _ in 0..steps {
            if env.is_truncated() {
                env.reset(None);
            }
            for a in &mut actions {
                *a = rng.random_range(0..ACTION_COUNT);
            }
            env.step_into(&actions, &mut step)?;
            std::hint::black_box(&step);
        }
        Ok(start.elapsed().as_secs_f64())
    };
    run_steps(20_000)?; // warm-up
    let steps = 400_000;
    // best of 3 repetitions (the machine is shared)
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        best = best.min(run_steps(steps)?);
    }
    Ok(serde_json::json!({
        "steps_per_second": steps as f64 / best,
        "ns_per_step": best * 1e9 / steps as f64,
        "steps": steps,
        "repetitions": 3,
        "scenario": "default (N = 4, M = 40, T = 40), random actions, resets included, allocation-free step_into",
        "n_drones": scenario.drones.count,
        "n_users": scenario.users.count,
        "threads": 1,
    }))
}
