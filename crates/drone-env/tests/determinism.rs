//! Two environments with one seed give bit-identical episodes; `reset(None)` continues the
//! RNG stream; `reset(Some(s))` restarts it (PettingZoo `seed_test.py` in spirit).

use drone_env::{
    DroneEnv, EpisodeRecord, MultiAgentEnv, RandomController, Scenario, run_episode_recorded,
};

/// A scenario where every RNG use matters: per-episode layout, random start, walking users,
/// random failures.
fn noisy() -> Scenario {
    let mut sc = Scenario::malfunction();
    sc.users.layout = drone_env::UserLayout::PerEpisode;
    sc.users.speed = 1.5;
    sc.drones.start = drone_env::StartLayout::Random;
    sc.malfunction.count = 2;
    sc
}

fn episode(env: &mut DroneEnv, seed: Option<u64>) -> EpisodeRecord {
    let mut ctrl = RandomController::new(7);
    run_episode_recorded(env, &mut ctrl, seed)
        .unwrap_or_else(|e| panic!("{e}"))
        .1
}

fn bits(r: &EpisodeRecord) -> Vec<u64> {
    r.frames
        .iter()
        .flat_map(|f| {
            f.drones
                .iter()
                .chain(&f.users)
                .flatten()
                .copied()
                .chain(f.rewards.iter().copied())
        })
        .map(f64::to_bits)
        .collect()
}

fn new_env(seed: u64) -> DroneEnv {
    DroneEnv::new(noisy(), seed).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn same_seed_same_episode_bit_for_bit() {
    let (mut a, mut b) = (new_env(3), new_env(3));
    for _ in 0..3 {
        let (ra, rb) = (episode(&mut a, None), episode(&mut b, None));
        assert_eq!(ra, rb);
        assert_eq!(bits(&ra), bits(&rb));
    }
}

#[test]
fn reset_none_continues_and_reset_some_restarts() {
    let mut a = new_env(3);
    let first = episode(&mut a, Some(11));
    let second = episode(&mut a, None);
    assert_ne!(
        bits(&first),
        bits(&second),
        "reset(None) must continue the stream, not repeat it"
    );
    let again = episode(&mut a, Some(11));
    assert_eq!(
        bits(&first),
        bits(&again),
        "reset(Some(s)) must restart the stream"
    );
    // a fresh env given the same seed in reset gives the same episode, whatever its own seed
    let mut b = new_env(99);
    assert_eq!(bits(&first), bits(&episode(&mut b, Some(11))));
    // the constructor's seed equals reset(Some(seed))
    let mut c = new_env(11);
    let obs_c = MultiAgentEnv::reset(&mut c, Some(11)).0;
    let d = new_env(11);
    assert_eq!(obs_c, d.observations());
    assert_eq!(c.failure_schedule(), d.failure_schedule());
}

#[test]
fn different_seeds_differ() {
    let (mut a, mut b) = (new_env(1), new_env(2));
    assert_ne!(bits(&episode(&mut a, None)), bits(&episode(&mut b, None)));
}

#[test]
fn fixed_layout_ignores_the_env_seed_and_follows_users_seed() {
    let users = |users_seed: u64, env_seed: u64| {
        let mut sc = Scenario::default();
        sc.users.seed = users_seed;
        DroneEnv::new(sc, env_seed)
            .unwrap_or_else(|e| panic!("{e}"))
            .user_positions()
            .to_vec()
    };
    assert_eq!(users(0, 1), users(0, 2));
    assert_ne!(users(0, 1), users(1, 1));
}

#[test]
fn restored_rng_state_continues_the_stream_bit_for_bit() {
    // k episodes, save, more episodes; a fresh env (other seed) restored to the saved state
    // then replays those later episodes exactly.
    let mut a = new_env(5);
    let mut ctrl = RandomController::new(7);
    fn run(env: &mut DroneEnv, ctrl: &mut RandomController) -> EpisodeRecord {
        run_episode_recorded(env, ctrl, None)
            .unwrap_or_else(|e| panic!("{e}"))
            .1
    }
    for _ in 0..3 {
        run(&mut a, &mut ctrl);
    }
    let saved = a.rng_state();
    // the state survives a serde round trip (a checkpoint stores it as JSON or postcard)
    let json = serde_json::to_string(&saved).unwrap_or_else(|e| panic!("{e}"));
    let restored: rand_chacha::ChaCha8Rng =
        serde_json::from_str(&json).unwrap_or_else(|e| panic!("{e}"));
    let ctrl_saved = ctrl.clone();
    let later: Vec<_> = (0..3).map(|_| run(&mut a, &mut ctrl)).collect();

    let mut b = new_env(1234);
    // b's own stream has moved on: an episode run before restoring must not matter
    run(&mut b, &mut RandomController::new(1));
    b.set_rng_state(restored);
    let mut ctrl_b = ctrl_saved;
    for (i, want) in later.iter().enumerate() {
        let got = run(&mut b, &mut ctrl_b);
        assert_eq!(&got, want, "episode {i} after restoring differs");
        assert_eq!(bits(&got), bits(want), "episode {i} differs in bits");
    }
    // the episodes really did use the stream (they are not all alike)
    assert_ne!(bits(&later[0]), bits(&later[1]));
}

#[test]
fn step_into_equals_step_and_reuses_a_dirty_buffer() {
    use drone_env::{Controller, GreedyReplan, Step};
    let (mut a, mut b) = (new_env(8), new_env(8));
    let (mut ca, mut cb) = (GreedyReplan::new(), GreedyReplan::new());
    ca.reset(&a);
    cb.reset(&b);
    // a buffer left over from another, larger environment
    let mut big = Scenario::default();
    big.drones.count = 6;
    let mut other = DroneEnv::new(big, 0).unwrap_or_else(|e| panic!("{e}"));
    let mut out = other.step(&[1; 6]).unwrap_or_else(|e| panic!("{e}"));
    let mut actions = vec![9; 17];
    while !a.is_truncated() {
        let want_actions = ca.actions(&a);
        cb.actions_into(&b, &mut actions);
        assert_eq!(actions, want_actions);
        let want = a.step(&want_actions).unwrap_or_else(|e| panic!("{e}"));
        b.step_into(&actions, &mut out)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(out, want, "t = {}", a.t());
        // through the trait as well
        let mut via_trait = Step::default();
        let mut c = b.clone();
        c.reset(Some(0));
        MultiAgentEnv::step_into(&mut c, &[0; 4], &mut via_trait).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(via_trait.rewards.len(), 4);
    }
    assert!(!out.info.failed.is_empty(), "the episode had a failure");
    // an error leaves the buffer and the environment unchanged
    let kept = out.clone();
    assert_eq!(
        b.step_into(&[0, 0], &mut out),
        Err(drone_env::EnvError::ActionCount {
            expected: 4,
            got: 2
        })
    );
    assert_eq!(
        b.step_into(&[0; 4], &mut out),
        Err(drone_env::EnvError::EpisodeOver { t: 40 })
    );
    assert_eq!(out, kept);
}
