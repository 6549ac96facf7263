//! Moves, clipping, collisions, scheduled failures, the observation and state layouts, records.

use drone_env::{
    DroneEnv, EpisodeRecord, EpisodeRecorder, EpisodeStats, FailureEvent, Greedy, MultiAgentEnv,
    Scenario, run_episode_recorded,
};

fn ok<T, E: std::fmt::Display>(r: Result<T, E>) -> T {
    r.unwrap_or_else(|e| panic!("{e}"))
}

/// The two-drone, three-user layout of `hand_computed.rs`.
fn two_drones() -> Scenario {
    ok(toml::from_str(
        r#"
        [drones]
        count = 2
        start = "explicit"
        positions = [[20.0, 50.0], [80.0, 50.0]]
        [users]
        count = 3
        layout = "explicit"
        positions = [[20.0, 50.0], [35.0, 50.0], [80.0, 80.0]]
        "#,
    ))
}

#[test]
fn depot_start_and_moves() {
    let mut env = ok(DroneEnv::new(Scenario::default(), 0));
    // x = 50 + (i − 1.5)·6, y = 0.1·100
    let start: Vec<[f64; 2]> = env.drone_positions().iter().map(|p| p.to_array()).collect();
    assert_eq!(
        start,
        vec![[41.0, 10.0], [47.0, 10.0], [53.0, 10.0], [59.0, 10.0]]
    );
    let step = ok(env.step(&[0, 1, 3, 4]));
    let now: Vec<[f64; 2]> = env.drone_positions().iter().map(|p| p.to_array()).collect();
    assert_eq!(
        now,
        vec![[41.0, 10.0], [47.0, 18.0], [61.0, 10.0], [51.0, 10.0]]
    );
    assert_eq!(step.info.boundary_hit, vec![false; 4]);
    // south twice from y = 10: 10 → 2 → 0 (clipped: a boundary hit costs c_bnd = 0.05)
    ok(env.step(&[2, 0, 0, 0]));
    let step = ok(env.step(&[2, 0, 0, 0]));
    assert_eq!(env.drone_positions()[0].y, 0.0);
    assert_eq!(step.info.boundary_hit, vec![true, false, false, false]);
    let qos = step.info.metrics.qos;
    assert!((step.rewards[0] - (qos - 0.05)).abs() < 1e-15);
    assert_eq!(step.rewards[1], qos);
}

#[test]
fn collisions_cost_both_drones() {
    let mut sc = two_drones();
    sc.drones.positions = vec![[50.0, 50.0], [54.0, 50.0]]; // 4 m < d_min = 5 m
    let mut env = ok(DroneEnv::new(sc, 0));
    let step = ok(env.step(&[0, 0]));
    assert_eq!(step.info.collision, vec![true, true]);
    let qos = step.info.metrics.qos;
    assert!((step.rewards[0] - (qos - 0.1)).abs() < 1e-15);
    assert_eq!(step.info.metrics.coverage_overlap, 1);
    // moving apart: 50−8 = 42 and 54+8 = 62 → 20 m, no collision
    let step = ok(env.step(&[4, 3]));
    assert_eq!(step.info.collision, vec![false, false]);
    assert_eq!(step.rewards, vec![qos_of(&env); 2]);
}

fn qos_of(env: &DroneEnv) -> f64 {
    env.metrics().qos
}

#[test]
fn observation_and_state_layout() {
    let env = ok(DroneEnv::new(two_drones(), 0));
    assert_eq!(env.observation_dim(), 10); // 3·2 + 4
    let third = 1.0 / 3.0;
    // drone 0 at (20, 50): own (0.2, 0.5); drone 1 relative (0.6, 0, alive);
    // the unserved user (80, 80) lies at (+60, +30) → NE; drone 0 serves u0, u1 → 2/3
    // drone 1 at (80, 50): relative (−0.6, 0, alive); the unserved user at (0, +30) → NE
    // (dx ≥ 0 counts as east); serves nobody.
    #[rustfmt::skip]
    let expected = [
        0.2, 0.5,  0.6, 0.0, 1.0,  third, 0.0, 0.0, 0.0,  2.0 * third,
        0.8, 0.5, -0.6, 0.0, 1.0,  third, 0.0, 0.0, 0.0,  0.0,
    ];
    let obs = env.observations();
    assert_eq!(obs.len(), expected.len());
    for (k, (a, b)) in obs.iter().zip(expected).enumerate() {
        assert!((a - b).abs() < 1e-15, "obs[{k}] = {a}, expected {b}");
    }
    // the published layout names the same entries (what the replay page reads)
    let layout = drone_env::ObservationLayout::of(2);
    assert_eq!(
        (layout.unserved_quadrants, layout.served),
        ([5, 6, 7, 8], 9)
    );
    assert_eq!(drone_env::ObservationLayout::of(3).served, 3 * 3 + 4 - 1);
    // state: (x/L, y/L, alive) per drone, then a 4×4 grid from the south-west, x fastest:
    // (80, 80) → column 3, row 3 → cell 15
    let state = env.state();
    assert_eq!(state.len(), env.state_dim());
    assert_eq!(&state[..6], &[0.2, 0.5, 1.0, 0.8, 0.5, 1.0]);
    for (c, v) in state[6..].iter().enumerate() {
        assert_eq!(*v, if c == 15 { third } else { 0.0 }, "cell {c}");
    }
}

#[test]
fn a_scheduled_failure_freezes_the_drone_and_frees_its_users() {
    let mut sc = two_drones();
    sc.malfunction.events = vec![FailureEvent { drone: 0, step: 3 }];
    let mut env = ok(DroneEnv::new(sc, 0));
    let mut stats = EpisodeStats::default();
    for t in 1..=40 {
        // drone 0 tries to move east every step; drone 1 hovers
        let step = ok(env.step(&[3, 0]));
        stats.push(&step.info, &step.rewards);
        let frame = env.frame();
        if t < 3 {
            assert!(step.info.failed.is_empty());
            assert_eq!(frame.actions, vec![Some(3), Some(0)]);
        } else {
            assert_eq!(
                step.info.newly_failed,
                if t == 3 { vec![0] } else { vec![] }
            );
            assert_eq!(step.info.failed, vec![0]);
            assert_eq!(frame.alive, vec![false, true]);
            assert_eq!(frame.actions, vec![None, Some(0)]);
            // moved twice before failing: 20 + 2·8 = 36
            assert_eq!(env.drone_positions()[0].to_array(), [36.0, 50.0]);
            assert_eq!(step.rewards[0], 0.0);
            assert!(env.serving().iter().all(|s| *s != Some(0)));
            assert!(step.terminated[0] && !step.terminated[1]);
        }
    }
    assert_eq!(stats.first_failure_step, Some(3));
    assert_eq!(stats.post_failure_steps, 38);
    // After the failure only drone 1 at (80, 50) is alive; u2 at (80, 80) is 30 m away
    // (SNR 10.98 dB < 12) and u0, u1 are ≥ 45 m away: nobody is served.
    assert_eq!(stats.post_failure_support(), Some(0.0));
    // cumulative reward = Σ_t mean reward over the drones alive at t; after the failure
    // that is drone 1's reward (qos = 0), before it both drones get qos.
    assert_eq!(stats.cumulative_reward, stats.qos_sum);
}

#[test]
fn random_failures_follow_the_malfunction_table() {
    let mut env = ok(DroneEnv::new(Scenario::malfunction(), 5));
    for k in 0..50 {
        env.reset(Some(k));
        let sched = env.failure_schedule();
        assert_eq!(sched.len(), 1);
        assert!((10..=20).contains(&sched[0].step) && sched[0].drone < 4);
    }
    let mut env = ok(DroneEnv::new(Scenario::nominal(), 5));
    env.reset(None);
    assert!(env.failure_schedule().is_empty());
}

#[test]
fn records_have_every_frame_and_roundtrip_as_json() {
    let mut env = ok(DroneEnv::new(Scenario::malfunction(), 1));
    let (stats, record) = ok(run_episode_recorded(&mut env, &mut Greedy::new(), Some(4)));
    assert_eq!(record.frames.len(), 41);
    assert_eq!(record.seed, Some(4));
    assert_eq!(record.world.hotspots.len(), 4);
    assert_eq!(record.frames[0].t, 0);
    assert_eq!(record.frames[0].actions, vec![None; 4]);
    let failed: Vec<usize> = record
        .frames
        .iter()
        .flat_map(|f| f.newly_failed.clone())
        .collect();
    assert_eq!(failed.len(), 1);
    let support: f64 = record.frames[1..]
        .iter()
        .map(|f| f.metrics.support_rate)
        .sum::<f64>()
        / 40.0;
    assert!((support - stats.mean_support_rate()).abs() < 1e-12);
    let json = ok(serde_json::to_string(&record));
    let back: EpisodeRecord = ok(serde_json::from_str(&json));
    // serde_json without `float_roundtrip` may parse a float 1 ulp off: compare the discrete
    // fields exactly and the floats to 1e-12.
    assert_eq!(back.world.hotspots.len(), record.world.hotspots.len());
    assert_eq!(back.frames.len(), record.frames.len());
    for (a, b) in back.frames.iter().zip(&record.frames) {
        assert_eq!(
            (a.t, &a.actions, &a.serving, &a.alive),
            (b.t, &b.actions, &b.serving, &b.alive)
        );
        assert_eq!(a.newly_failed, b.newly_failed);
        let floats = |f: &drone_env::Frame| -> Vec<f64> {
            let mut v: Vec<f64> = f.drones.iter().chain(&f.users).flatten().copied().collect();
            v.extend(&f.rewards);
            v.extend([
                f.metrics.support_rate,
                f.metrics.qos,
                f.metrics.served_qos,
                f.metrics.mean_rate_gbps,
            ]);
            v
        };
        for (x, y) in floats(a).iter().zip(floats(b)) {
            assert!((x - y).abs() <= 1e-12 * y.abs().max(1.0), "{x} vs {y}");
        }
    }
    // the manual recorder gives the same frames
    MultiAgentEnv::reset(&mut env, Some(4));
    let mut rec = EpisodeRecorder::new(&env, Some(4));
    let mut g = Greedy::new();
    drone_env::Controller::reset(&mut g, &env);
    while !env.is_truncated() {
        let a = drone_env::Controller::actions(&mut g, &env);
        ok(env.step(&a));
        rec.push(&env);
    }
    assert_eq!(rec.finish(), record);
}

#[test]
fn hotspots_follow_the_layout_rules() {
    for seed in 0..20 {
        let mut sc = Scenario::default();
        sc.users.seed = seed;
        let env = ok(DroneEnv::new(sc, 0));
        let h = env.hotspots();
        // floor(share · 40) for 30 %, 20 %, 15 %, 15 %
        assert_eq!(
            h.iter().map(|h| h.users).collect::<Vec<_>>(),
            vec![12, 8, 6, 6]
        );
        for (a, ha) in h.iter().enumerate() {
            assert!((15.0..=85.0).contains(&ha.centre.x) && (15.0..=85.0).contains(&ha.centre.y));
            for hb in &h[a + 1..] {
                assert!(ha.centre.distance(hb.centre) >= 30.0);
            }
        }
        assert_eq!(env.user_positions().len(), 40);
    }
}

#[test]
fn coverage_overlap_uses_the_scenario_distance_not_twice_the_radius() {
    let overlap_at = |gap: f64, distance: Option<f64>| {
        let mut sc = two_drones();
        sc.drones.positions = vec![[20.0, 50.0], [20.0 + gap, 50.0]];
        if let Some(d) = distance {
            sc.link.overlap_distance_m = d;
        }
        ok(DroneEnv::new(sc, 0)).metrics().coverage_overlap
    };
    // default 50 m (the spec's 2 · 25 m); twice the computed radius would be 50.6 m
    assert_eq!(Scenario::default().link.overlap_distance_m, 50.0);
    let env = ok(DroneEnv::new(two_drones(), 0));
    assert!(2.0 * env.coverage_radius_m() > 50.3);
    assert_eq!(overlap_at(49.9, None), 1);
    assert_eq!(overlap_at(50.0, None), 0); // "closer than": strict
    assert_eq!(overlap_at(50.3, None), 0);
    // a scenario value moves the threshold
    assert_eq!(overlap_at(55.0, Some(60.0)), 1);
    assert_eq!(overlap_at(55.0, Some(54.0)), 0);
}
