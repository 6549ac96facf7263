//! The three behaviours ENVIRONMENT.md requires of the default scenario (seeded, 20 episodes).
//! (Over 21 user layouts: `behaviour_layouts.rs`, run when CI=true or QMDRL_SLOW_TESTS=1.)
//!
//! Episode k is reset with seed k; the random controller is seeded with 0. Measured values of
//! this implementation (`cargo run --release -p drone-env --example baselines -- --episodes 20
//! --seed 0 [--malfunction]`): random 0.419, greedy 0.818, post-failure support 0.746 re-planning
//! vs 0.710 keeping the plan. The spec's independent implementation reports 0.46 / 0.87 /
//! 0.72 vs 0.68 for its own draw of the seed-0 layout.

use drone_env::{
    Controller, DroneEnv, EpisodeStats, Greedy, GreedyReplan, RandomController, Scenario,
    run_episode,
};

const EPISODES: u64 = 20;

fn episodes(scenario: Scenario, ctrl: &mut dyn Controller) -> Vec<EpisodeStats> {
    let mut env = DroneEnv::new(scenario, 0).unwrap_or_else(|e| panic!("{e}"));
    (0..EPISODES)
        .map(|k| run_episode(&mut env, ctrl, Some(k)).unwrap_or_else(|e| panic!("{e}")))
        .collect()
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n as f64
}

#[test]
fn random_policy_supports_less_than_half() {
    let stats = episodes(Scenario::nominal(), &mut RandomController::new(0));
    let support = mean(stats.iter().map(EpisodeStats::mean_support_rate));
    assert!(support < 0.5, "random support rate {support}");
    assert!(
        stats
            .iter()
            .all(|s| s.steps == 40 && s.post_failure_support().is_none())
    );
}

#[test]
fn greedy_supports_at_least_eighty_percent() {
    let stats = episodes(Scenario::nominal(), &mut Greedy::new());
    let support = mean(stats.iter().map(EpisodeStats::mean_support_rate));
    assert!(support >= 0.8, "greedy support rate {support}");
}

#[test]
fn replanning_beats_keeping_the_plan_after_a_failure() {
    let keep = episodes(Scenario::malfunction(), &mut Greedy::new());
    let replan = episodes(Scenario::malfunction(), &mut GreedyReplan::new());
    // one failure in every episode, and the same failure for both controllers
    for (a, b) in keep.iter().zip(&replan) {
        assert!(a.first_failure_step.is_some());
        assert_eq!(a.first_failure_step, b.first_failure_step);
    }
    let post = |v: &[EpisodeStats]| mean(v.iter().filter_map(EpisodeStats::post_failure_support));
    let (k, r) = (post(&keep), post(&replan));
    assert!(r > k, "post-failure support: replan {r} vs keep {k}");
}
