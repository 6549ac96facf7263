//! Finite-shot sampling: over many seeded repetitions the estimate's mean and variance
//! agree with ⟨Z⟩ and (1 − ⟨Z⟩²)/shots.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

use qsim::{Angle, Circuit, Simulator};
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
    sim.forward(&params, &inputs, batch, &mut z).unwrap();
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
