//! The two-qubit depolarizing channel (`Circuit::pair_channel`): the density-matrix kernel
//! against the dense Kraus sum, its order against one-qubit channels, closed forms, the three
//! gradient methods, and the simulators that refuse it.
#![allow(clippy::unwrap_used)]

use std::f64::consts::PI;

use qsim::{
    Angle, Batch, Channel, Circuit, DensitySimulator, GradMethod, PairChannel, QsimError, Simulate,
    Simulator, TransferSimulator, Vjp, reference,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn max_abs(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// A 3-qubit circuit with parameterised and input gates, one-qubit channels and two-qubit
/// depolarizing channels on every pair and orientation, interleaved as a device model places
/// them (a pair channel, then relaxation on its wires).
fn device_like() -> Circuit {
    let mut c = Circuit::new(3).unwrap();
    let mut p = 0;
    for (a, b) in [(0, 1), (1, 2), (2, 0), (1, 0)] {
        c.ry(a, Angle::input(a, PI)).unwrap();
        c.u3(b, Angle::Param(p), Angle::Param(p + 1), Angle::Param(p + 2))
            .unwrap();
        p += 3;
        c.channel(b, Channel::Depolarizing(0.01)).unwrap();
        c.cnot(a, b).unwrap();
        c.pair_channel(a, b, PairChannel::Depolarizing(0.05 + 0.2 * a as f64))
            .unwrap();
        c.channel(a, Channel::AmplitudeDamping(0.03)).unwrap();
        c.channel(a, Channel::PhaseDamping(0.02)).unwrap();
        c.channel(b, Channel::AmplitudeDamping(0.04)).unwrap();
        c.crz(b, a, Angle::Param(p)).unwrap();
        p += 1;
    }
    // λ at its upper end: the fully depolarizing Pauli channel
    c.pair_channel(2, 1, PairChannel::Depolarizing(16.0 / 15.0))
        .unwrap();
    c.ry(1, Angle::Param(p)).unwrap();
    c
}

fn vjp(
    c: &Circuit,
    m: GradMethod,
    params: &[f64],
    inputs: &[f64],
    d: &[f64],
    batch: usize,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut sim = DensitySimulator::new(c, batch).unwrap();
    let (mut z, mut gp, mut gi) = (
        vec![0.0; batch * 3],
        vec![0.0; c.n_params()],
        vec![0.0; inputs.len()],
    );
    let out = Vjp {
        d_expval: d,
        expval: &mut z,
        grad_params: &mut gp,
        grad_inputs: Some(&mut gi),
    };
    sim.vjp(m, Batch::new(params, inputs, batch), out).unwrap();
    (z, gp, gi)
}

#[test]
fn the_kernel_equals_the_dense_kraus_sum_and_gradients_agree_three_ways() {
    let c = device_like();
    let batch = 19; // several blocks of samples at 3 qubits
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let params: Vec<f64> = (0..c.n_params())
        .map(|_| rng.random_range(-PI..PI))
        .collect();
    let inputs: Vec<f64> = (0..batch * c.n_inputs())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let d: Vec<f64> = (0..batch * 3)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let mut sim = DensitySimulator::new(&c, batch).unwrap();
    let mut z = vec![0.0; batch * 3];
    sim.forward(Batch::new(&params, &inputs, batch), &mut z)
        .unwrap();
    let ni = c.n_inputs();
    for b in 0..batch {
        let rho = reference::run_density(&c, &params, &inputs[b * ni..(b + 1) * ni]).unwrap();
        let (re, im) = sim.density(b).unwrap();
        for a in 0..64 {
            assert!((re[a] - rho.get(a / 8, a % 8).re).abs() < 1e-13);
            assert!((im[a] - rho.get(a / 8, a % 8).im).abs() < 1e-13);
        }
        assert!(max_abs(&z[b * 3..b * 3 + 3], &reference::expval_z_density(&rho)) < 1e-13);
    }
    let (za, ga, ia) = vjp(&c, GradMethod::Adjoint, &params, &inputs, &d, batch);
    let (_, gb, ib) = vjp(&c, GradMethod::ParameterShift, &params, &inputs, &d, batch);
    let (_, gc, ic) = vjp(
        &c,
        GradMethod::FiniteDifference { step: 1e-5 },
        &params,
        &inputs,
        &d,
        batch,
    );
    assert!(max_abs(&za, &z) < 1e-14);
    assert!(max_abs(&ga, &gb) < 1e-10, "adjoint vs shift");
    assert!(max_abs(&ga, &gc) < 1e-7, "adjoint vs differences");
    assert!(
        max_abs(&ia, &ib) < 1e-10 && max_abs(&ia, &ic) < 1e-7,
        "inputs"
    );
}

#[test]
fn closed_forms_on_two_qubits() {
    // |00⟩: every ⟨Z_k⟩ is a non-identity Pauli component, scaled by 1 − λ
    for lambda in [0.0, 0.1, 0.5, 16.0 / 15.0] {
        let mut c = Circuit::new(2).unwrap();
        c.rz(0, Angle::Const(0.0)).unwrap();
        c.pair_channel(0, 1, PairChannel::Depolarizing(lambda))
            .unwrap();
        let mut sim = DensitySimulator::new(&c, 1).unwrap();
        let mut z = [0.0; 2];
        sim.forward(Batch::new(&[], &[], 1), &mut z).unwrap();
        assert!(max_abs(&z, &[1.0 - lambda; 2]) < 1e-15, "λ = {lambda}");
    }
    // insertion order matters: a pair channel then amplitude damping (γ) on wire 0 of |00⟩
    // gives ⟨Z_0⟩ = (1 − λ)(1 − γ) + γ; the other order (1 − λ)·1
    let (lambda, gamma) = (0.3, 0.2);
    for pair_first in [true, false] {
        let mut c = Circuit::new(2).unwrap();
        c.rz(0, Angle::Const(0.0)).unwrap();
        if pair_first {
            c.pair_channel(0, 1, PairChannel::Depolarizing(lambda))
                .unwrap();
            c.channel(0, Channel::AmplitudeDamping(gamma)).unwrap();
        } else {
            c.channel(0, Channel::AmplitudeDamping(gamma)).unwrap();
            c.pair_channel(0, 1, PairChannel::Depolarizing(lambda))
                .unwrap();
        }
        let mut sim = DensitySimulator::new(&c, 1).unwrap();
        let mut z = [0.0; 2];
        sim.forward(Batch::new(&[], &[], 1), &mut z).unwrap();
        let want = if pair_first {
            (1.0 - lambda) * (1.0 - gamma) + gamma
        } else {
            1.0 - lambda
        };
        assert!((z[0] - want).abs() < 1e-15, "pair first: {pair_first}");
    }
}

#[test]
fn the_kraus_operators_are_trace_preserving() {
    for lambda in [0.0, 0.37, 16.0 / 15.0] {
        let ks = PairChannel::Depolarizing(lambda).kraus();
        assert_eq!(ks.len(), 16);
        let mut sum = qsim::Matrix::zeros(4);
        for k in &ks {
            let kk = k.adjoint().mul(k);
            for r in 0..4 {
                for col in 0..4 {
                    sum.set(r, col, sum.get(r, col) + kk.get(r, col));
                }
            }
        }
        assert!(
            sum.max_abs_diff(&qsim::Matrix::identity(4)) < 1e-15,
            "λ = {lambda}"
        );
    }
}

#[test]
fn bad_pair_channels_and_simulators_that_refuse_them() {
    let mut c = Circuit::new(2).unwrap();
    c.h(0).unwrap();
    assert!(matches!(
        c.pair_channel(0, 0, PairChannel::Depolarizing(0.1)),
        Err(QsimError::DuplicateWire { .. })
    ));
    assert!(matches!(
        c.pair_channel(0, 2, PairChannel::Depolarizing(0.1)),
        Err(QsimError::WireOutOfRange { wire: 2, .. })
    ));
    for bad in [-0.1, 1.1, f64::NAN] {
        assert!(matches!(
            c.pair_channel(0, 1, PairChannel::Depolarizing(bad)),
            Err(QsimError::InvalidProbability { .. })
        ));
    }
    assert!(c.pair_channels().is_empty() && !c.is_noisy());
    c.pair_channel(0, 1, PairChannel::Depolarizing(0.1))
        .unwrap();
    assert!(c.is_noisy());
    assert_eq!(
        Simulator::new(&c, 1).unwrap_err(),
        QsimError::NeedsDensityMatrix { n_channels: 1 }
    );
    assert_eq!(
        TransferSimulator::new(&c, 1).unwrap_err(),
        QsimError::PairChannelUnsupported { n_pair_channels: 1 }
    );
    assert!(c.without_channels().pair_channels().is_empty());
}
