//! A hand-computed case: two drones, three users at known positions.
//!
//! Link budget with the defaults (ENVIRONMENT.md, "Radio link and association"):
//!   N0 = −174 + 10·log10(2.16e9) + 10 = −70.655462 dBm
//!   SNR(d) = 20 + 10 + 10 − PL(d) − N0 = 110.655462 − PL(d),  PL(d) = 68 + 20·log10(d) + 0.015·d
//! Drones (h = 20 m) at (20, 50) and (80, 50); users at
//!   u0 = (20, 50): 0 m horizontal from drone 0 → d = 20        → PL = 94.320600 → SNR = 16.334863 dB
//!   u1 = (35, 50): 15 m from drone 0 (45 m from drone 1) → d = 25 → PL = 96.333800 → SNR = 14.321662 dB
//!   u2 = (80, 80): 30 m from drone 1 (67 m from drone 0) → d = √1300 = 36.0555
//!                  → PL = 99.680266 → SNR = 10.975196 dB < 12 → unserved
//! So drone 0 serves u0 and u1 (n0 = 2), drone 1 nobody; support rate = 2/3.

use drone_env::{DroneEnv, Scenario};

fn scenario(eta_max: f64, rate_req_bps: f64) -> Scenario {
    let text = format!(
        r#"
        [drones]
        count = 2
        start = "explicit"
        positions = [[20.0, 50.0], [80.0, 50.0]]
        [users]
        count = 3
        layout = "explicit"
        positions = [[20.0, 50.0], [35.0, 50.0], [80.0, 80.0]]
        [link]
        eta_max = {eta_max}
        rate_req_bps = {rate_req_bps}
        "#
    );
    match toml::from_str(&text) {
        Ok(s) => s,
        Err(e) => panic!("test scenario does not parse: {e}"),
    }
}

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-9 * b.abs().max(1.0),
        "{what}: got {a}, expected {b}"
    );
}

/// Checks SNRs, association, rates, support and QoS, at reset and after one hover step.
fn check(env: &mut DroneEnv, rates: [f64; 2], q: [f64; 2]) {
    for stepped in [false, true] {
        if stepped {
            let step = env.step(&[0, 0]).unwrap_or_else(|e| panic!("{e}"));
            // reward = qos (hover: no bound hit; drones 60 m apart: no collision)
            let qos = (q[0] + q[1]) / 3.0;
            close(step.rewards[0], qos, "reward 0");
            close(step.rewards[1], qos, "reward 1");
        }
        let snr = env.user_snr_db();
        close(snr[0], 16.334862575211062, "SNR u0");
        close(snr[1], 14.321662315049934, "SNR u1");
        close(snr[2], 10.975196274102728, "SNR u2");
        assert_eq!(env.serving(), &[Some(0), Some(0), None]);
        assert_eq!(env.drone_load(), &[2, 0]);
        close(env.user_rate_bps()[0], rates[0], "R u0");
        close(env.user_rate_bps()[1], rates[1], "R u1");
        assert_eq!(env.user_rate_bps()[2], 0.0);
        let m = env.metrics();
        close(m.support_rate, 2.0 / 3.0, "support rate");
        close(m.qos, (q[0] + q[1]) / 3.0, "qos");
        close(m.served_qos, (q[0] + q[1]) / 2.0, "served qos");
        close(
            m.mean_rate_gbps,
            (rates[0] + rates[1]) / 2.0 / 1e9,
            "mean rate",
        );
        // drones 60 m apart, coverage radius ≈ 25.3 m: 60 ≥ 2·25.3 → no overlap
        assert_eq!(m.coverage_overlap, 0);
    }
}

#[test]
fn capped_rates_with_default_eta_max() {
    // log2(1 + SNR) = 5.459 and 4.810 > η_max = 2.14, so both are capped:
    //   R = (2.16e9 / 2) · 2.14 = 2.3112e9 bit/s.
    // R_req raised to 3e9 so q is not clipped to 1: q = 2.3112 / 3 = 0.7704 → QoS = 2·0.7704/3.
    let mut env = DroneEnv::new(scenario(2.14, 3e9), 0).unwrap_or_else(|e| panic!("{e}"));
    check(&mut env, [2.3112e9, 2.3112e9], [0.7704, 0.7704]);
    close(env.metrics().qos, 0.5136, "qos closed form");
}

#[test]
fn shannon_rates_with_raised_eta_max() {
    // η_max = 10 > log2(1 + SNR), so the Shannon branch decides:
    //   u0: log2(1 + 10^1.6334863) = 5.459489 → R = 1.08e9 · 5.459489 = 5.896249e9
    //   u1: log2(1 + 10^1.4321662) = 4.809926 → R = 1.08e9 · 4.809926 = 5.194720e9
    // R_req = 5.5e9: q0 = min(1, 5.896/5.5) = 1, q1 = 5.194720/5.5 = 0.944494
    //   → QoS = (1 + 0.944494)/3 = 0.648165, mean rate = 5.545484 Gbit/s.
    let mut env = DroneEnv::new(scenario(10.0, 5.5e9), 0).unwrap_or_else(|e| panic!("{e}"));
    check(
        &mut env,
        [5896248564.329714, 5194719583.944366],
        [1.0, 0.9444944698080666],
    );
    close(env.metrics().qos, 0.6481648232693555, "qos closed form");
    close(
        env.metrics().mean_rate_gbps,
        5.54548407413704,
        "mean rate closed form",
    );
}

#[test]
fn coverage_radius_matches_threshold() {
    // The radius solves SNR(√(r² + h²)) = 12 dB; check by evaluating the link at it.
    let sc = Scenario::default();
    let r = sc.link.coverage_radius_m(20.0);
    let d = (r * r + 400.0).sqrt();
    close(sc.link.snr_db(d), 12.0, "SNR at the coverage radius");
    // "about a 25 m horizontal radius at h = 20 m" (ENVIRONMENT.md)
    assert!((24.0..27.0).contains(&r), "radius {r}");
}

#[test]
fn ties_go_to_the_lower_drone_id() {
    // A user at (50, 50) is 30 m from both drones (20, 50) and (80, 50); with a low threshold
    // it is served, by drone 0.
    let mut sc = scenario(2.14, 0.5e9);
    sc.users.positions = vec![[50.0, 50.0], [50.0, 50.0], [50.0, 50.0]];
    sc.link.snr_min_db = 0.0;
    let env = DroneEnv::new(sc, 0).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(env.serving(), &[Some(0), Some(0), Some(0)]);
}
