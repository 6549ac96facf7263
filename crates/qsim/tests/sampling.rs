//! Finite-shot sampling (state vector and density matrix, readout error, parameter shift
//! with shots): over many seeded repetitions the estimate's mean and variance agree with
//! ⟨Z⟩ and (1 − ⟨Z⟩²)/shots.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

use qsim::{Angle, Circuit, Simulator};
use qsim::{Batch, Simulate, Vjp};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn shot_estimates_are_unbiased_with_binomial_variance() {
    let mut c = Circuit::new(3).unwrap();
    c.ry(0, Angle::input(0, 1.0)).unwrap();
    c.rx(1, Angle::Param(0)).unwrap();
    c.cnot(0, 2).unwrap();
    c.u3(2, Angle::Param(1), Angle::Param(2), Angle::Param(3))
        .unwrap();
    let params = [0.9, 2.1, -0.3, 0.5];
    let inputs = [0.4, 2.6];
    let (batch, n, shots, reps) = (2, 3, 100u32, 2000);
    let mut sim = Simulator::new(&c, batch).unwrap();
    let mut z = vec![0.0; batch * n];
    sim.forward(Batch::new(&params, &inputs, batch), &mut z)
        .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut est = vec![0.0; batch * n];
    let (mut sum, mut sum2) = (vec![0.0; batch * n], vec![0.0; batch * n]);
    for _ in 0..reps {
        sim.sample_expval_z(shots, &mut rng, &mut est).unwrap();
        for i in 0..batch * n {
            sum[i] += est[i];
            sum2[i] += est[i] * est[i];
        }
    }
    let r = reps as f64;
    for i in 0..batch * n {
        let var_true = (1.0 - z[i] * z[i]) / shots as f64;
        let mean = sum[i] / r;
        let var = sum2[i] / r - mean * mean;
        // The mean of `reps` estimates has standard error sqrt(var_true / reps): allow 5σ.
        let se = (var_true / r).sqrt();
        assert!(
            (mean - z[i]).abs() <= 5.0 * se + 1e-12,
            "mean {mean} vs {} (se {se})",
            z[i]
        );
        // The sample variance has relative standard error about sqrt(2 / reps) ≈ 3.2%:
        // allow 5σ, plus a small absolute slack for ⟨Z⟩ = ±1 (variance 0).
        assert!(
            (var - var_true).abs() <= 5.0 * (2.0 / r).sqrt() * var_true + 1e-12,
            "var {var} vs {var_true}"
        );
    }
    // Same seed, same estimates.
    let mut a = vec![0.0; batch * n];
    let mut b = vec![0.0; batch * n];
    sim.sample_expval_z(shots, &mut ChaCha8Rng::seed_from_u64(9), &mut a)
        .unwrap();
    sim.sample_expval_z(shots, &mut ChaCha8Rng::seed_from_u64(9), &mut b)
        .unwrap();
    assert_eq!(a, b);
}

/// Mean and variance of `reps` estimates against the mean `mu` and the per-estimate
/// variance `var_true` (5 standard errors).
fn check_moments(est: &[Vec<f64>], mu: &[f64], var_true: &[f64]) {
    let r = est.len() as f64;
    for i in 0..mu.len() {
        let mean = est.iter().map(|e| e[i]).sum::<f64>() / r;
        let var = est.iter().map(|e| (e[i] - mean).powi(2)).sum::<f64>() / r;
        let se = (var_true[i] / r).sqrt();
        assert!(
            (mean - mu[i]).abs() <= 5.0 * se + 1e-12,
            "mean {mean} vs {}",
            mu[i]
        );
        assert!(
            (var - var_true[i]).abs() <= 5.0 * (2.0 / r).sqrt() * var_true[i] + 1e-12,
            "var {var} vs {}",
            var_true[i]
        );
    }
}

/// 3 000 `shots`-shot estimates of the pass `sim` holds (seeded by `seed`) checked against the
/// exact measured values `z`: each shot's `Z_k` is ±1 with mean `z`, so an estimate has
/// variance `(1 − z²)/shots`.
fn check_shot_moments<S: Simulate + ?Sized>(sim: &mut S, shots: u32, seed: u64, z: &[f64]) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let est: Vec<Vec<f64>> = (0..3000)
        .map(|_| {
            let mut e = vec![0.0; z.len()];
            sim.sample_expval_z(shots, &mut rng, &mut e).unwrap();
            e
        })
        .collect();
    let var: Vec<f64> = z.iter().map(|m| (1.0 - m * m) / shots as f64).collect();
    check_moments(&est, z, &var);
}

/// Shots from a noisy density matrix with readout error: unbiased for the measured
/// `(1 − 2r)⟨Z⟩` with variance `(1 − ⟨Z⟩_measured²)/shots` (each shot's Z_k is ±1 with
/// that mean); the same seed gives the same estimates.
#[test]
fn noisy_shots_with_readout_are_unbiased() {
    use qsim::{Channel, DensitySimulator, Readout};
    let mut c = Circuit::new(3).unwrap();
    c.ry(0, Angle::input(0, 1.0)).unwrap();
    c.channel(0, Channel::Depolarizing(0.1)).unwrap();
    c.rx(1, Angle::Param(0)).unwrap();
    c.channel(1, Channel::AmplitudeDamping(0.2)).unwrap();
    c.cnot(0, 2).unwrap();
    c.channel(2, Channel::BitFlip(0.05)).unwrap();
    let (batch, n, shots) = (2, 3, 256u32);
    let mut sim = DensitySimulator::new(&c, batch).unwrap();
    sim.set_readout(&Readout::per_wire(&[0.02, 0.1, 0.0]).unwrap())
        .unwrap();
    let mut z = vec![0.0; batch * n];
    sim.forward(Batch::new(&[0.8], &[0.4, 2.6], batch), &mut z)
        .unwrap();
    check_shot_moments(&mut sim, shots, 7, &z);
    let (mut a, mut b) = (vec![0.0; batch * n], vec![0.0; batch * n]);
    sim.sample_expval_z(shots, &mut ChaCha8Rng::seed_from_u64(9), &mut a)
        .unwrap();
    sim.sample_expval_z(shots, &mut ChaCha8Rng::seed_from_u64(9), &mut b)
        .unwrap();
    assert_eq!(a, b);
}

/// Asymmetric readout (`P(1|0) = a`, `P(0|1) = b` per wire) on both density simulators: the
/// exact values are `(1 − a − b)⟨Z⟩ + (b − a)` of the readout-free ones (closed form), the
/// adjoint gradient is the readout-free one times `1 − a − b` and equals central differences
/// of the measured forward, and shot estimates are unbiased for the measured values.
#[test]
fn asymmetric_readout_closed_form_gradient_and_shots() {
    use qsim::{Channel, DensitySimulator, GradMethod, Readout, TransferSimulator};
    let mut c = Circuit::new(3).unwrap();
    c.ry(0, Angle::input(0, 1.0)).unwrap();
    c.channel(0, Channel::Depolarizing(0.05)).unwrap();
    c.rx(1, Angle::Param(0)).unwrap();
    c.channel(1, Channel::AmplitudeDamping(0.2)).unwrap();
    c.cnot(0, 2).unwrap();
    c.ry(2, Angle::Param(1)).unwrap();
    let (a, b) = ([0.03, 0.12, 0.0], [0.08, 0.02, 0.25]);
    let ro = Readout::asymmetric(&a, &b).unwrap();
    let (batch, n, shots) = (2, 3, 256u32);
    let (params, inputs) = ([0.8, -1.1], [0.4, 2.6]);
    let sims: [Box<dyn Simulate>; 2] = [
        Box::new(DensitySimulator::new(&c, batch).unwrap()),
        Box::new(TransferSimulator::new(&c, batch).unwrap()),
    ];
    for mut sim in sims {
        let mut free = vec![0.0; batch * n];
        sim.forward(Batch::new(&params, &inputs, batch), &mut free)
            .unwrap();
        let d: Vec<f64> = (0..batch * n).map(|i| 0.3 + 0.1 * i as f64).collect();
        let mut g_free = vec![0.0; 2];
        sim.backward(&d, &mut g_free, None).unwrap();
        sim.set_readout(&ro).unwrap();
        let mut z = vec![0.0; batch * n];
        sim.forward(Batch::new(&params, &inputs, batch), &mut z)
            .unwrap();
        for i in 0..batch * n {
            let k = i % n;
            let want = (1.0 - a[k] - b[k]) * free[i] + (b[k] - a[k]);
            assert!((z[i] - want).abs() < 1e-14, "{i}: {} vs {want}", z[i]);
        }
        // d/dθ of Σ d_i z_i = Σ d_i (1 − a_k − b_k) ∂free_i/∂θ.
        let d_scaled: Vec<f64> = (0..batch * n)
            .map(|i| d[i] * (1.0 - a[i % n] - b[i % n]))
            .collect();
        let mut g = vec![0.0; 2];
        sim.backward(&d, &mut g, None).unwrap();
        let mut g_want = vec![0.0; 2];
        sim.set_readout(&Readout::none(n)).unwrap();
        sim.forward(Batch::new(&params, &inputs, batch), &mut free)
            .unwrap();
        sim.backward(&d_scaled, &mut g_want, None).unwrap();
        sim.set_readout(&ro).unwrap();
        let h = 1e-6;
        for j in 0..2 {
            assert!(
                (g[j] - g_want[j]).abs() < 1e-13,
                "{j}: {} vs {}",
                g[j],
                g_want[j]
            );
            let mut fd = 0.0;
            for sign in [1.0, -1.0] {
                let mut p = params;
                p[j] += sign * h;
                let mut zs = vec![0.0; batch * n];
                sim.forward(Batch::new(&p, &inputs, batch), &mut zs)
                    .unwrap();
                fd += sign * zs.iter().zip(&d).map(|(x, y)| x * y).sum::<f64>() / (2.0 * h);
            }
            assert!(
                (g[j] - fd).abs() < 1e-7,
                "{j}: adjoint {} vs differences {fd}",
                g[j]
            );
        }
        assert_ne!(g, g_free, "the readout scales the gradient");
        // Parameter shift through the trait agrees with the adjoint under this readout.
        let mut g_ps = vec![0.0; 2];
        let mut e = vec![0.0; batch * n];
        let v = Vjp {
            d_expval: &d,
            expval: &mut e,
            grad_params: &mut g_ps,
            grad_inputs: None,
        };
        sim.vjp(
            GradMethod::ParameterShift,
            Batch::new(&params, &inputs, batch),
            v,
        )
        .unwrap();
        for j in 0..2 {
            assert!(
                (g_ps[j] - g[j]).abs() < 1e-12,
                "{j}: shift {} vs adjoint {}",
                g_ps[j],
                g[j]
            );
        }
        sim.forward(Batch::new(&params, &inputs, batch), &mut z)
            .unwrap();
        check_shot_moments(sim.as_mut(), shots, 11, &z);
    }
}

/// Parameter shift with shots: every shifted circuit estimated from its own shots, so the
/// gradient estimate is unbiased — its mean over many seeds approaches the exact gradient
/// with the variance of two independent estimates. RX(θ) on |0⟩: d⟨Z⟩/dθ = −sin θ,
/// estimated as ½(⟨Z⟩(θ+π/2) − ⟨Z⟩(θ−π/2)) with ⟨Z⟩(θ ± π/2) = ∓sin θ, each of variance
/// (1 − sin²θ)/N: the estimate's variance is ¼ · 2 cos²θ/N = cos²θ/(2N).
#[test]
fn parameter_shift_with_shots_is_unbiased() {
    let mut c = Circuit::new(1).unwrap();
    c.rx(0, Angle::Param(0)).unwrap();
    let theta = 0.6f64;
    let shots = 200u32;
    let mut sim = Simulator::new(&c, 1).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let est: Vec<Vec<f64>> = (0..4000)
        .map(|_| {
            let (mut z, mut g) = ([0.0], [0.0]);
            sim.vjp_parameter_shift_shots(
                shots,
                &mut rng,
                Batch::new(&[theta], &[], 1),
                Vjp {
                    d_expval: &[1.0],
                    expval: &mut z,
                    grad_params: &mut g,
                    grad_inputs: None,
                },
            )
            .unwrap();
            vec![g[0]]
        })
        .collect();
    let var = theta.cos().powi(2) / (2.0 * shots as f64);
    check_moments(&est, &[-theta.sin()], &[var]);
}
