//! Env steps per second on the default scenario with random actions, one thread.
//!
//! `cargo bench -p drone-env --bench env_step`

use drone_env::{DroneEnv, Scenario};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() {
    divan::main();
}

/// One `step` of the default scenario (N = 4, M = 40) with uniformly random actions; resets
/// (not timed separately) when the episode is truncated.
#[divan::bench]
fn step_default_random(bencher: divan::Bencher) {
    let mut env = match DroneEnv::new(Scenario::default(), 0) {
        Ok(e) => e,
        Err(e) => panic!("{e}"),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut actions = vec![0usize; env.n_agents()];
    bencher
        .counter(divan::counter::ItemsCount::new(1usize))
        .bench_local(|| {
            if env.is_truncated() {
                env.reset(None);
            }
            for a in &mut actions {
                *a = rng.random_range(0..drone_env::ACTION_COUNT);
            }
            divan::black_box(env.step(&actions).is_ok())
        });
}

/// [`step_default_random`] through the allocation-free `step_into` (one reused `Step`).
#[divan::bench]
fn step_into_default_random(bencher: divan::Bencher) {
    let mut env = match DroneEnv::new(Scenario::default(), 0) {
        Ok(e) => e,
        Err(e) => panic!("{e}"),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut actions = vec![0usize; env.n_agents()];
    let mut out = drone_env::Step::default();
    bencher
        .counter(divan::counter::ItemsCount::new(1usize))
        .bench_local(|| {
            if env.is_truncated() {
                env.reset(None);
            }
            for a in &mut actions {
                *a = rng.random_range(0..drone_env::ACTION_COUNT);
            }
            divan::black_box(env.step_into(&actions, &mut out).is_ok())
        });
}

/// A whole 40-step episode of the malfunction scenario with the greedy re-planning controller.
#[divan::bench]
fn episode_malfunction_greedy_replan(bencher: divan::Bencher) {
    let mut env = match DroneEnv::new(Scenario::malfunction(), 0) {
        Ok(e) => e,
        Err(e) => panic!("{e}"),
    };
    let mut ctrl = drone_env::GreedyReplan::new();
    bencher.bench_local(|| {
        divan::black_box(drone_env::run_episode(&mut env, &mut ctrl, None).is_ok())
    });
}
