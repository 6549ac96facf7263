//! Invariants, property-tested over random seeds, scenarios and action sequences, plus a naive
//! reference recomputation of association and metrics (SNR to every alive drone, argmax).

#![allow(clippy::needless_range_loop)] // per-drone checks index several arrays

use drone_env::{DroneEnv, Scenario, StartLayout, UserLayout};
use proptest::prelude::*;

/// Association and metrics recomputed from scratch with the formulas of ENVIRONMENT.md:
/// returns (serving, support_rate, qos).
fn reference(env: &DroneEnv) -> (Vec<Option<usize>>, f64, f64) {
    let sc = env.scenario();
    let link = &sc.link;
    let h = sc.drones.altitude_m;
    let alive = env.alive();
    let serving: Vec<Option<usize>> = env
        .user_positions()
        .iter()
        .map(|u| {
            let mut best: Option<(usize, f64)> = None;
            for (i, d) in env.drone_positions().iter().enumerate() {
                if !alive[i] {
                    continue;
                }
                let snr = link.snr_db((d.distance_squared(*u) + h * h).sqrt());
                if best.is_none_or(|(_, b)| snr > b) {
                    best = Some((i, snr));
                }
            }
            best.filter(|(_, s)| *s >= link.snr_min_db).map(|(i, _)| i)
        })
        .collect();
    let mut load = vec![0usize; alive.len()];
    for s in serving.iter().flatten() {
        load[*s] += 1;
    }
    let m = serving.len() as f64;
    let mut q_sum = 0.0;
    for (u, s) in serving.iter().enumerate() {
        if let Some(i) = s {
            let d = (env.drone_positions()[*i].distance_squared(env.user_positions()[u]) + h * h)
                .sqrt();
            let snr = 10f64.powf(link.snr_db(d) / 10.0);
            let rate = link.bandwidth_hz / load[*i] as f64 * (1.0 + snr).log2().min(link.eta_max);
            q_sum += (rate / link.rate_req_bps).min(1.0);
        }
    }
    (
        serving.clone(),
        serving.iter().flatten().count() as f64 / m,
        q_sum / m,
    )
}

fn scenario(variant: u8, count: usize, user_speed: f64) -> Scenario {
    let mut sc = Scenario::malfunction();
    sc.malfunction.count = count;
    sc.users.speed = user_speed;
    if variant & 1 == 1 {
        sc.drones.start = StartLayout::Random;
    }
    if variant & 2 == 2 {
        sc.users.layout = UserLayout::PerEpisode;
    }
    sc
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn invariants_hold(
        seed in any::<u64>(),
        variant in 0u8..4,
        count in 0usize..=3,
        user_speed in prop_oneof![Just(0.0), 0.1f64..5.0],
        actions in proptest::collection::vec(0usize..5, 160),
    ) {
        let sc = scenario(variant, count, user_speed);
        let area = sc.world.area_m;
        let h = sc.drones.altitude_m;
        let mut env = DroneEnv::new(sc.clone(), seed).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let dim = env.observation_dim();
        prop_assert_eq!(dim, 16);
        let mut frozen: Vec<Option<glam::DVec2>> = vec![None; 4];
        for t in 0..40 {
            let step = env.step(&actions[4 * t..4 * t + 4]).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(step.info.t, t + 1);
            let m = step.info.metrics;
            for v in [m.support_rate, m.qos, m.served_qos] {
                prop_assert!((0.0..=1.0).contains(&v), "metric {}", v);
            }
            prop_assert!(m.mean_rate_gbps.is_finite() && m.mean_rate_gbps >= 0.0);
            prop_assert!(m.qos <= m.support_rate + 1e-12);
            // the naive reference agrees
            let (serving, support, qos) = reference(&env);
            prop_assert_eq!(env.serving(), &serving[..]);
            prop_assert!((support - m.support_rate).abs() < 1e-12);
            prop_assert!((qos - m.qos).abs() < 1e-12);
            for (i, p) in env.drone_positions().iter().enumerate() {
                prop_assert!((0.0..=area).contains(&p.x) && (0.0..=area).contains(&p.y), "drone {} at {}", i, p);
            }
            for (u, s) in env.serving().iter().enumerate() {
                if let Some(i) = s {
                    prop_assert!(env.alive()[*i]);
                    let d = (env.drone_positions()[*i].distance_squared(env.user_positions()[u]) + h * h).sqrt();
                    prop_assert!(sc.link.snr_db(d) >= sc.link.snr_min_db);
                    // bit-exact, whether or not the env re-used a memoised SNR (hovering drone)
                    prop_assert_eq!(env.user_snr_db()[u].to_bits(), sc.link.snr_db(d).to_bits());
                }
            }
            for i in 0..4 {
                prop_assert!(step.rewards[i].is_finite());
                prop_assert_eq!(step.terminated[i], !env.alive()[i]);
                let row = &step.observations[i * dim..(i + 1) * dim];
                if env.alive()[i] {
                    prop_assert!(frozen[i].is_none(), "drone {} came back", i);
                    prop_assert!(row[..2].iter().all(|v| (0.0..=1.0).contains(v)));
                    prop_assert!(row[11..].iter().all(|v| (0.0..=1.0).contains(v)));
                    prop_assert!(row[11..15].iter().sum::<f64>() <= 1.0 - m.support_rate + 1e-12);
                } else {
                    let p = env.drone_positions()[i];
                    match frozen[i] {
                        None => frozen[i] = Some(p),
                        Some(q) => prop_assert_eq!(p, q, "failed drone {} moved", i),
                    }
                    prop_assert_eq!(step.rewards[i], 0.0);
                    prop_assert!(row.iter().all(|v| *v == 0.0));
                    prop_assert_eq!(env.drone_load()[i], 0);
                    prop_assert!(step.info.failed.contains(&i));
                }
            }
            let state = env.state();
            prop_assert_eq!(state.len(), env.state_dim());
            prop_assert!((state[12..].iter().sum::<f64>() - (1.0 - m.support_rate)).abs() < 1e-9);
        }
        let failed = env.alive().iter().filter(|a| !**a).count();
        prop_assert_eq!(failed, count);
    }
}
