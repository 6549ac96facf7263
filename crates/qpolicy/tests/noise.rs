//! The quantum policy under noise and shots (NOISE.md): gradients of the noisy policy
//! against central finite differences for adjoint and parameter shift, both placements;
//! the all-zero noise configuration is the noiseless policy bit for bit; readout scales
//! `⟨Z⟩` by `1 − 2r`; with shots the values are seeded estimates, adjoint gives exact
//! gradients at the shot-estimated point, parameter shift with shots is unbiased;
//! validation errors name their key.

mod common;

use common::{Loss, analytic_grad, fd_grad, rel_err, rng, uniform};
use qpolicy::{
    GradientMethod, NoiseAfter, NoiseConfig, Policy, PolicyError, QuantumConfig, QuantumPolicy,
};
use rand::SeedableRng;

fn obs(seed: u64, batch: usize, d: usize) -> Vec<f64> {
    uniform(&mut rng(seed), batch * d, -1.0, 1.0)
}

fn policy(config: QuantumConfig, d: usize, q: usize, seed: u64) -> QuantumPolicy {
    let mut p = QuantumPolicy::new(config, d, q, &mut rng(seed)).expect("build");
    let n = p.params().len();
    let v = uniform(&mut rng(seed + 7), n, -2.0, 2.0);
    p.set_params(&v).expect("set");
    p
}

fn noise(p: f64, after: NoiseAfter) -> NoiseConfig {
    NoiseConfig {
        depolarizing: p,
        amplitude_damping: 0.02,
        phase_damping: 0.03,
        readout: 0.04,
        after,
    }
}

#[test]
fn noisy_policy_gradients_match_finite_differences() {
    for (i, (after, method, d, q)) in [
        (NoiseAfter::EveryGate, GradientMethod::Adjoint, 7, 3),
        (NoiseAfter::EveryGate, GradientMethod::ParameterShift, 7, 3),
        (NoiseAfter::EveryLayer, GradientMethod::Adjoint, 9, 4),
        (NoiseAfter::EveryLayer, GradientMethod::ParameterShift, 5, 2),
    ]
    .into_iter()
    .enumerate()
    {
        let config = QuantumConfig {
            noise: noise(0.05, after),
            gradient: method,
            ..QuantumConfig::default()
        };
        let seed = 40 + i as u64;
        let mut p = policy(config, d, q, seed);
        assert!(p.is_noisy());
        let batch = 3;
        let x = obs(seed, batch, d);
        let loss = Loss::new(&mut rng(seed + 1), batch * q);
        let g = analytic_grad(&mut p, &x, batch, &loss);
        let r = fd_grad(&mut p, &x, batch, &loss, 1e-5);
        let err = rel_err(&g, &r);
        assert!(err < 1e-6, "case {i}: gradient error {err:e}");
        assert!(
            r.iter().any(|v| v.abs() > 1e-3),
            "case {i}: trivial gradient"
        );
    }
}

/// Channels after every gate on each wire it touches: a 3-qubit, 7-input policy has 7
/// encoders (one wire) and, over its 3 re-uploads, 9 U3 (one) and 9 CU3 (two): 34
/// wire-slots × 3 channel kinds.
/// Every layer: 3 re-uploads × 3 wires × 3 kinds.
#[test]
fn channel_counts_follow_the_placement() {
    for (after, want) in [
        (NoiseAfter::EveryGate, 34 * 3),
        (NoiseAfter::EveryLayer, 27),
    ] {
        let config = QuantumConfig {
            noise: noise(0.01, after),
            ..QuantumConfig::default()
        };
        let p = policy(config, 7, 3, 1);
        assert_eq!(p.circuit().channels().len(), want, "{after:?}");
    }
}

#[test]
fn zero_noise_is_the_noiseless_policy_bit_for_bit() {
    let base = QuantumConfig::default();
    let zero = QuantumConfig {
        noise: NoiseConfig {
            after: NoiseAfter::EveryLayer,
            ..NoiseConfig::default()
        },
        shots: 0,
        ..QuantumConfig::default()
    };
    let (mut a, mut b) = (policy(base, 16, 5, 3), policy(zero, 16, 5, 3));
    assert!(!b.is_noisy());
    let x = obs(5, 4, 16);
    let loss = Loss::new(&mut rng(6), 4 * 5);
    assert_eq!(common::values(&mut a, &x, 4), common::values(&mut b, &x, 4));
    assert_eq!(
        analytic_grad(&mut a, &x, 4, &loss),
        analytic_grad(&mut b, &x, 4, &loss)
    );
}

/// Readout only (no channels): the state-vector path with ⟨Z⟩ scaled by 1 − 2r; a fixed
/// head of scale 1 makes the values ⟨Z⟩ themselves.
#[test]
fn readout_scales_expectations() {
    let head = qpolicy::Head::Fixed { scale: 1.0 };
    let exact = QuantumConfig {
        head,
        ..QuantumConfig::default()
    };
    let ro = QuantumConfig {
        head,
        noise: NoiseConfig {
            readout: 0.1,
            ..NoiseConfig::default()
        },
        ..QuantumConfig::default()
    };
    let (mut a, mut b) = (policy(exact, 8, 4, 9), policy(ro, 8, 4, 9));
    assert!(!b.is_noisy());
    let x = obs(2, 3, 8);
    let (va, vb) = (common::values(&mut a, &x, 3), common::values(&mut b, &x, 3));
    for (za, zb) in va.iter().zip(&vb) {
        assert!((zb - 0.8 * za).abs() < 1e-15);
    }
}

/// With shots: values are seeded N-shot estimates (same stream, same values), the angle
/// gradients of `adjoint` are the exact ones (∂L/∂⟨Z⟩ = ∂L/∂v · w does not depend on ⟨Z⟩),
/// the head's gradient uses the estimates.
#[test]
fn shots_with_adjoint_give_exact_angle_gradients_at_the_estimated_point() {
    let mk = |shots: u32| QuantumConfig {
        noise: noise(0.02, NoiseAfter::EveryGate),
        shots,
        ..QuantumConfig::default()
    };
    let (mut exact, mut shot) = (policy(mk(0), 7, 3, 11), policy(mk(512), 7, 3, 11));
    let x = obs(12, 5, 7);
    let dv = uniform(&mut rng(13), 15, -1.0, 1.0);
    let ve = common::values(&mut exact, &x, 5);
    let stream = |s: u64| {
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(s);
        r.set_stream(400);
        r
    };
    shot.set_shot_rng(stream(1));
    let vs = common::values(&mut shot, &x, 5);
    shot.set_shot_rng(stream(1));
    assert_eq!(vs, common::values(&mut shot, &x, 5), "seeded");
    assert_ne!(vs, ve, "estimates differ from the exact values");
    // Shot noise of 512 shots: |error| ≤ 5 · 1/√512 · |w| ≤ 0.45 for |w| ≤ 2.
    for (a, b) in vs.iter().zip(&ve) {
        assert!((a - b).abs() < 0.45);
    }
    for p in [&mut exact as &mut dyn Policy, &mut shot] {
        p.zero_grad();
        p.backward(&dv).expect("backward");
    }
    let na = exact.param_count().quantum;
    assert_eq!(&exact.grads()[..na], &shot.grads()[..na]);
    assert_ne!(&exact.grads()[na..], &shot.grads()[na..]);
}

/// Parameter shift with shots: every shifted circuit from its own shots, so the mean of
/// many gradient estimates approaches the exact gradient (5 standard errors, estimated
/// from the spread).
#[test]
fn parameter_shift_with_shots_is_unbiased() {
    let mk = |shots: u32| QuantumConfig {
        noise: noise(0.02, NoiseAfter::EveryLayer),
        gradient: GradientMethod::ParameterShift,
        shots,
        ..QuantumConfig::default()
    };
    let (mut exact, mut shot) = (policy(mk(0), 4, 2, 21), policy(mk(256), 4, 2, 21));
    let x = obs(22, 2, 4);
    let dv = uniform(&mut rng(23), 4, -1.0, 1.0);
    common::values(&mut exact, &x, 2);
    exact.zero_grad();
    exact.backward(&dv).expect("backward");
    let na = exact.param_count().quantum;
    let g0 = exact.grads()[..na].to_vec();
    let reps = 400;
    let mut sum = vec![0.0; na];
    let mut sum2 = vec![0.0; na];
    for _ in 0..reps {
        common::values(&mut shot, &x, 2);
        shot.zero_grad();
        shot.backward(&dv).expect("backward");
        for j in 0..na {
            let g = shot.grads()[j];
            sum[j] += g;
            sum2[j] += g * g;
        }
    }
    let r = reps as f64;
    for j in 0..na {
        let mean = sum[j] / r;
        let se = ((sum2[j] / r - mean * mean) / r).sqrt();
        assert!(
            (mean - g0[j]).abs() <= 5.0 * se + 1e-12,
            "angle {j}: {mean} vs {}",
            g0[j]
        );
    }
}

#[test]
fn validation_errors_name_the_key() {
    let check = |config: QuantumConfig, key: &str| match config.validate(16, 5) {
        Err(PolicyError::InvalidConfig { field, .. }) => assert_eq!(field, key),
        other => panic!("{key}: {other:?}"),
    };
    for (n, key) in [
        (
            NoiseConfig {
                depolarizing: 1.5,
                ..NoiseConfig::default()
            },
            "noise.depolarizing",
        ),
        (
            NoiseConfig {
                amplitude_damping: -0.1,
                ..NoiseConfig::default()
            },
            "noise.amplitude_damping",
        ),
        (
            NoiseConfig {
                phase_damping: f64::NAN,
                ..NoiseConfig::default()
            },
            "noise.phase_damping",
        ),
        (
            NoiseConfig {
                readout: 2.0,
                ..NoiseConfig::default()
            },
            "noise.readout",
        ),
    ] {
        check(
            QuantumConfig {
                noise: n,
                ..QuantumConfig::default()
            },
            key,
        );
    }
    check(
        QuantumConfig {
            shots: 100,
            gradient: GradientMethod::FiniteDifference { step: 1e-4 },
            ..QuantumConfig::default()
        },
        "shots",
    );
    // Single precision is for the state vector: with a channel it is an error naming the
    // key; with readout error only (still the state vector) it is fine.
    let noisy = NoiseConfig {
        depolarizing: 0.01,
        ..NoiseConfig::default()
    };
    let f32_with = |noise| QuantumConfig {
        precision: qpolicy::Precision::F32,
        noise,
        ..QuantumConfig::default()
    };
    check(f32_with(noisy), "precision");
    let readout_only = NoiseConfig {
        readout: 0.02,
        ..NoiseConfig::default()
    };
    assert!(f32_with(readout_only).validate(16, 5).is_ok());
    let p: QuantumConfig = serde_json::from_str(r#"{"precision": "f32"}"#).expect("parse");
    assert_eq!(p.precision, qpolicy::Precision::F32);
    assert!(serde_json::from_str::<QuantumConfig>(r#"{"precision": "f16"}"#).is_err());
    // Unknown keys inside `noise` are rejected; omitted ones default to 0 / every_gate.
    let bad = r#"{"noise": {"depolarising": 0.01}}"#;
    assert!(serde_json::from_str::<QuantumConfig>(bad).is_err());
    let ok: QuantumConfig = serde_json::from_str(
        r#"{"noise": {"depolarizing": 0.01, "after": "every_layer"}, "shots": 1024}"#,
    )
    .expect("parse");
    assert_eq!(ok.noise.depolarizing, 0.01);
    assert_eq!(ok.noise.after, NoiseAfter::EveryLayer);
    assert_eq!(ok.noise.readout, 0.0);
    assert_eq!(ok.shots, 1024);
    assert!(
        serde_json::from_str::<QuantumConfig>(r#"{"noise": {"after": "every_block"}}"#).is_err()
    );
}
