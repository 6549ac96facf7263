//! Gradients of every policy kind and option against central finite differences of a random
//! nonlinear loss, and the three quantum gradient methods against each other.

mod common;

use common::{Loss, analytic_grad, fd_grad, rel_err, rng, uniform};
use qpolicy::{
    AngleInit, EncoderGate, GradientMethod, Head, LayerKind, MlpConfig, MlpPolicy, Policy,
    QuantumConfig, QuantumPolicy,
};

/// Random observations in `[−1, 1]`, `batch × d`.
fn obs(seed: u64, batch: usize, d: usize) -> Vec<f64> {
    uniform(&mut rng(seed), batch * d, -1.0, 1.0)
}

/// Randomises the head too, so its gradient is not checked only at `w = 1, b = 0`.
fn randomise(p: &mut dyn Policy, seed: u64) {
    let mut r = rng(seed);
    let n = p.params().len();
    let v = uniform(&mut r, n, -2.0, 2.0);
    p.set_params(&v).expect("set");
}

/// Checks the policy's backward against central differences (`h = 1e-5`).
fn check_fd(name: &str, p: &mut dyn Policy, batch: usize, seed: u64) {
    let x = obs(seed, batch, p.obs_dim());
    let loss = Loss::new(&mut rng(seed + 1), batch * p.action_count());
    let g = analytic_grad(p, &x, batch, &loss);
    let r = fd_grad(p, &x, batch, &loss, 1e-5);
    let err = rel_err(&g, &r);
    assert!(err < 1e-6, "{name}: gradient error {err:e}");
    assert!(r.iter().any(|v| v.abs() > 1e-3), "{name}: trivial gradient");
}

fn quantum(config: QuantumConfig, d: usize, q: usize, seed: u64) -> QuantumPolicy {
    let mut p = QuantumPolicy::new(config, d, q, &mut rng(seed)).expect("build");
    if matches!(p.config().head, Head::Trainable) {
        randomise(&mut p, seed + 7);
    }
    p
}

#[test]
fn quantum_options_match_finite_differences() {
    let base = QuantumConfig::default();
    let cases: Vec<(&str, QuantumConfig, usize, usize)> = vec![
        ("default u3cu3 5x16", base.clone(), 16, 5),
        ("u3cu3 4x16", base.clone(), 16, 4),
        ("u3cu3 3x7 short chunk", base.clone(), 7, 3),
        (
            "cu3 5x16",
            QuantumConfig {
                layer: LayerKind::Cu3,
                ..base.clone()
            },
            16,
            5,
        ),
        (
            "cu3 2x3",
            QuantumConfig {
                layer: LayerKind::Cu3,
                ..base.clone()
            },
            3,
            2,
        ),
        (
            "rx encoder",
            QuantumConfig {
                encoder: vec![EncoderGate::Rx],
                ..base.clone()
            },
            10,
            4,
        ),
        (
            "rz encoder",
            QuantumConfig {
                encoder: vec![EncoderGate::Rz],
                ..base.clone()
            },
            10,
            4,
        ),
        (
            "ry,rz,rx encoder list",
            QuantumConfig {
                encoder: vec![EncoderGate::Ry, EncoderGate::Rz, EncoderGate::Rx],
                ..base.clone()
            },
            16,
            5,
        ),
        (
            "fixed head",
            QuantumConfig {
                head: Head::Fixed { scale: 3.5 },
                ..base.clone()
            },
            16,
            5,
        ),
        (
            "2 blocks x 2 layers",
            QuantumConfig {
                n_blocks: 2,
                n_layers_per_block: 2,
                ..base.clone()
            },
            8,
            4,
        ),
        (
            "small-angle init",
            QuantumConfig {
                init: AngleInit::SmallAngle { half_width: 0.1 },
                ..base.clone()
            },
            16,
            5,
        ),
        ("1 qubit", base.clone(), 3, 1),
        (
            "parameter shift",
            QuantumConfig {
                gradient: GradientMethod::ParameterShift,
                ..base.clone()
            },
            7,
            3,
        ),
    ];
    for (i, (name, config, d, q)) in cases.into_iter().enumerate() {
        let seed = 100 + 10 * i as u64;
        let mut p = quantum(config, d, q, seed);
        check_fd(name, &mut p, 3, seed + 3);
    }
}

#[test]
fn mlps_match_finite_differences() {
    let cases: Vec<(&str, MlpConfig, usize, usize)> = vec![
        ("default [64,64]", MlpConfig::default(), 16, 5),
        (
            "param-matched",
            MlpConfig::param_matched(16, 5, 130).expect("matched"),
            16,
            5,
        ),
        (
            "linear",
            MlpConfig {
                hidden: vec![],
                ..MlpConfig::default()
            },
            6,
            3,
        ),
        (
            "three hidden",
            MlpConfig {
                hidden: vec![7, 5, 9],
                ..MlpConfig::default()
            },
            4,
            2,
        ),
    ];
    for (i, (name, config, d, a)) in cases.into_iter().enumerate() {
        let seed = 500 + 10 * i as u64;
        let mut p = MlpPolicy::new(config, d, a, &mut rng(seed)).expect("build");
        // Random biases too, so ReLU units sit on both sides of the kink.
        let mut r = rng(seed + 1);
        let n = p.params().len();
        let noise = uniform(&mut r, n, -0.3, 0.3);
        let v: Vec<f64> = p.params().iter().zip(&noise).map(|(a, b)| a + b).collect();
        p.set_params(&v).expect("set");
        check_fd(name, &mut p, 4, seed + 2);
    }
}

/// Adjoint, parameter shift and finite differences on the same random problem.
#[test]
fn quantum_gradient_methods_agree() {
    let shapes = [
        (16, 5, LayerKind::U3Cu3),
        (7, 3, LayerKind::U3Cu3),
        (9, 4, LayerKind::Cu3),
    ];
    for (si, &(d, q, layer)) in shapes.iter().enumerate() {
        for &batch in &[1usize, 7, 64] {
            let seed = 1000 + 100 * si as u64 + batch as u64;
            let x = obs(seed, batch, d);
            let loss = Loss::new(&mut rng(seed + 1), batch * q);
            let mut grads = Vec::new();
            let mut vals = Vec::new();
            for method in [
                GradientMethod::Adjoint,
                GradientMethod::ParameterShift,
                GradientMethod::FiniteDifference { step: 1e-4 },
            ] {
                let config = QuantumConfig {
                    layer,
                    gradient: method,
                    ..QuantumConfig::default()
                };
                let mut p = quantum(config, d, q, seed + 2);
                vals.push(common::values(&mut p, &x, batch));
                grads.push(analytic_grad(&mut p, &x, batch, &loss));
            }
            assert_eq!(vals[0], vals[1]);
            assert_eq!(vals[0], vals[2]);
            let ps = rel_err(&grads[1], &grads[0]);
            let fd = rel_err(&grads[2], &grads[0]);
            assert!(
                ps < 1e-9,
                "d={d} q={q} B={batch}: parameter shift vs adjoint {ps:e}"
            );
            assert!(
                fd < 1e-5,
                "d={d} q={q} B={batch}: finite difference vs adjoint {fd:e}"
            );
        }
    }
}
