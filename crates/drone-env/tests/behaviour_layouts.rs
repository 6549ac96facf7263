//! The three behaviours of ENVIRONMENT.md over the default layout and 20 other user layouts
//! (`users.seed = 0..=20`; seeded, 20 episodes each, episode k reset with seed k, the random
//! controller seeded with 0 — as in `behaviour.rs`).
//!
//! Slow (21 layouts × 4 controllers × 20 episodes): it runs only when `CI=true` or
//! `QMDRL_SLOW_TESTS=1`; otherwise it returns at once (and says so on stderr). Run it with
//! `QMDRL_SLOW_TESTS=1 cargo test --release -p drone-env --test behaviour_layouts -- --nocapture`
//! to print the per-layout table of docs/environment.md.

use drone_env::{
    Controller, DroneEnv, EpisodeStats, Greedy, GreedyReplan, RandomController, Scenario,
    run_episode,
};

const EPISODES: u64 = 20;
const LAYOUTS: u64 = 20;

/// Layouts where `random` reaches a support rate ≥ 0.5 (a hotspot lies near the depot).
/// Provenance: measured by this implementation (table in docs/environment.md); the spec's
/// independent implementation claims < 0.5 for all of its 21 layouts, drawn from its own
/// random stream.
const RANDOM_AT_LEAST_HALF: [u64; 5] = [3, 6, 10, 11, 15];

/// The layout where keeping the plan ties re-planning (0.7563 keep vs 0.7562 replan, measured;
/// docs/environment.md).
const REPLAN_TIE: u64 = 15;

fn slow_tests_enabled() -> bool {
    testkit::slow_tests_enabled("QMDRL_SLOW_TESTS")
}

fn episodes(
    mut scenario: Scenario,
    users_seed: u64,
    ctrl: &mut dyn Controller,
) -> Vec<EpisodeStats> {
    scenario.users.seed = users_seed;
    let mut env = DroneEnv::new(scenario, 0).unwrap_or_else(|e| panic!("{e}"));
    (0..EPISODES)
        .map(|k| run_episode(&mut env, ctrl, Some(k)).unwrap_or_else(|e| panic!("{e}")))
        .collect()
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n as f64
}

struct Row {
    seed: u64,
    random: f64,
    greedy: f64,
    replan: f64,
    keep: f64,
}

fn row(seed: u64) -> Row {
    let support = |v: &[EpisodeStats]| mean(v.iter().map(EpisodeStats::mean_support_rate));
    let post = |v: &[EpisodeStats]| mean(v.iter().filter_map(EpisodeStats::post_failure_support));
    Row {
        seed,
        random: support(&episodes(
            Scenario::nominal(),
            seed,
            &mut RandomController::new(0),
        )),
        greedy: support(&episodes(Scenario::nominal(), seed, &mut Greedy::new())),
        replan: post(&episodes(
            Scenario::malfunction(),
            seed,
            &mut GreedyReplan::new(),
        )),
        keep: post(&episodes(Scenario::malfunction(), seed, &mut Greedy::new())),
    }
}

#[test]
fn behaviours_over_21_layouts() {
    if !slow_tests_enabled() {
        eprintln!("behaviours_over_21_layouts skipped: set CI=true or QMDRL_SLOW_TESTS=1");
        return;
    }
    let rows: Vec<Row> = (0..=LAYOUTS).map(row).collect();
    eprintln!("| users.seed | random | greedy | replan | keep |");
    for r in &rows {
        eprintln!(
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} |",
            r.seed, r.random, r.greedy, r.replan, r.keep
        );
    }
    let n = rows.len() as f64;
    eprintln!(
        "| mean | {:.3} | {:.3} | {:.4} | {:.4} |",
        rows.iter().map(|r| r.random).sum::<f64>() / n,
        rows.iter().map(|r| r.greedy).sum::<f64>() / n,
        rows.iter().map(|r| r.replan).sum::<f64>() / n,
        rows.iter().map(|r| r.keep).sum::<f64>() / n,
    );
    // what holds for this implementation, layout by layout (see the constants' provenance)
    for r in &rows {
        assert!(
            r.greedy >= 0.8,
            "layout {}: greedy support {}",
            r.seed,
            r.greedy
        );
        assert_eq!(
            r.random >= 0.5,
            RANDOM_AT_LEAST_HALF.contains(&r.seed),
            "layout {}: random support {}",
            r.seed,
            r.random
        );
        if r.seed == REPLAN_TIE {
            assert!(
                (r.replan - r.keep).abs() < 1e-3,
                "layout {}: replan {} vs keep {}",
                r.seed,
                r.replan,
                r.keep
            );
        } else {
            assert!(
                r.replan > r.keep,
                "layout {}: replan {} vs keep {}",
                r.seed,
                r.replan,
                r.keep
            );
        }
    }
    // and on average over the 21 layouts all three behaviours hold
    let avg = |f: fn(&Row) -> f64| rows.iter().map(f).sum::<f64>() / n;
    assert!(avg(|r| r.random) < 0.5);
    assert!(avg(|r| r.greedy) >= 0.8);
    assert!(avg(|r| r.replan) > avg(|r| r.keep) + 0.02);
}
