//! The two-qubit depolarizing channel (`Circuit::pair_channel`): the density-matrix kernel
//! against the dense Kraus sum, its order against one-qubit channels, closed forms, the three
//! gradient methods, the state-vector simulator that refuses it; and the Pauli-transfer
//! simulator's form of it (a scaling of the Pauli strings in the pass of the gate before it,
//! or on the tape when 1 − λ < ½) against both, after CNOT / CZ / CU3 / CRX / SWAP and between
//! gates on other wires.
#![allow(clippy::unwrap_used)]

use std::f64::consts::PI;

use qsim::{
    Angle, Batch, Channel, Circuit, DensitySimulator, GateKind, GradMethod, PairChannel, QsimError,
    Simulate, Simulator, TransferSimulator, Vjp, reference,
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

/// `⟨Z⟩` and the vector–Jacobian product by `m` on `sim` (parameters, then inputs).
fn vjp(
    sim: &mut dyn Simulate,
    m: GradMethod,
    params: &[f64],
    inputs: &[f64],
    d: &[f64],
    batch: usize,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (n, np) = (sim.circuit().n_qubits(), sim.circuit().n_params());
    let (mut z, mut gp, mut gi) = (vec![0.0; batch * n], vec![0.0; np], vec![0.0; inputs.len()]);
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
    let (za, ga, ia) = vjp(&mut sim, GradMethod::Adjoint, &params, &inputs, &d, batch);
    let (_, gb, ib) = vjp(
        &mut sim,
        GradMethod::ParameterShift,
        &params,
        &inputs,
        &d,
        batch,
    );
    let fd = GradMethod::FiniteDifference { step: 1e-5 };
    let (_, gc, ic) = vjp(&mut sim, fd, &params, &inputs, &d, batch);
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
fn bad_pair_channels_and_the_simulator_that_refuses_them() {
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
    assert!(c.without_channels().pair_channels().is_empty());
}

/// Random parameters, inputs and cotangents for `c` at `batch`.
fn random_call(c: &Circuit, batch: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let params = (0..c.n_params())
        .map(|_| rng.random_range(-PI..PI))
        .collect();
    let inputs = (0..batch * c.n_inputs())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let d = (0..batch * c.n_qubits())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    (params, inputs, d)
}

/// The Pauli-transfer simulator on `c` against the complex density-matrix simulator (⟨Z⟩,
/// ρ of some samples, the adjoint's parameter and input gradients) and, with `three_ways`,
/// against the dense Kraus sums and its own parameter shift and finite differences.
fn check_transfer(c: &Circuit, batch: usize, seed: u64, three_ways: bool, what: &str) {
    let (params, inputs, d) = random_call(c, batch, seed);
    let mut dm = DensitySimulator::new(c, batch).unwrap();
    let mut tr = TransferSimulator::new(c, batch).unwrap();
    let m = GradMethod::Adjoint;
    let (za, ga, ia) = vjp(&mut dm, m, &params, &inputs, &d, batch);
    let (zb, gb, ib) = vjp(&mut tr, m, &params, &inputs, &d, batch);
    assert!(max_abs(&za, &zb) < 1e-12, "{what}: ⟨Z⟩");
    assert!(max_abs(&ga, &gb) < 1e-10, "{what}: params");
    assert!(max_abs(&ia, &ib) < 1e-10, "{what}: inputs");
    for s in [0, batch / 2, batch - 1] {
        let (ra, xa) = dm.density(s).unwrap();
        let (rb, xb) = tr.density(s).unwrap();
        assert!(
            max_abs(&ra, &rb) < 1e-12 && max_abs(&xa, &xb) < 1e-12,
            "{what}: ρ"
        );
    }
    if !three_ways {
        return;
    }
    let (n, ni) = (c.n_qubits(), c.n_inputs());
    for b in 0..batch {
        let rho = reference::run_density(c, &params, &inputs[b * ni..(b + 1) * ni]).unwrap();
        let want = reference::expval_z_density(&rho);
        assert!(
            max_abs(&zb[b * n..(b + 1) * n], &want) < 1e-12,
            "{what}: dense"
        );
    }
    let (_, gs, is) = vjp(
        &mut tr,
        GradMethod::ParameterShift,
        &params,
        &inputs,
        &d,
        batch,
    );
    let fd = GradMethod::FiniteDifference { step: 1e-5 };
    let (_, gf, i_f) = vjp(&mut tr, fd, &params, &inputs, &d, batch);
    assert!(max_abs(&gb, &gs) < 1e-10, "{what}: adjoint vs shift");
    assert!(max_abs(&gb, &gf) < 1e-7, "{what}: adjoint vs differences");
    assert!(
        max_abs(&ib, &is) < 1e-10 && max_abs(&ib, &i_f) < 1e-7,
        "{what}: inputs"
    );
}

#[test]
fn transfer_form_equals_both_density_paths_on_the_device_like_circuit() {
    // λ = 16/15 (1 − λ < 0) runs on the tape, the others in the passes
    check_transfer(&device_like(), 19, 3, true, "device-like");
}

/// Four qubits as a native device circuit: per-sample RY encoders, a U3 layer, then `kind`
/// on every ring edge followed by a pair channel on its wires and relaxation on both (Aer's
/// order); a pair channel on wires 0 and 2 between gates on wires 1 and 3, and two pair
/// channels in a row with phase damping and rotations around them.
fn after_gate(kind: GateKind) -> Circuit {
    let mut c = Circuit::new(4).unwrap();
    let mut p = 0;
    let mut param = || {
        p += 1;
        Angle::Param(p - 1)
    };
    for w in 0..4 {
        c.ry(w, Angle::input(w, PI)).unwrap();
        c.u3(w, param(), param(), param()).unwrap();
    }
    for (k, (a, b)) in [(0, 1), (1, 2), (2, 3), (3, 0)].into_iter().enumerate() {
        let angles: Vec<Angle> = (0..kind.n_angles()).map(|_| param()).collect();
        c.push(kind, &[a, b], &angles).unwrap();
        c.pair_channel(a, b, PairChannel::Depolarizing(0.02 + 0.1 * k as f64))
            .unwrap();
        for w in [a, b] {
            c.channel(w, Channel::AmplitudeDamping(0.01)).unwrap();
            c.channel(w, Channel::PhaseDamping(0.02)).unwrap();
        }
        c.rz(b, param()).unwrap();
    }
    c.u3(1, param(), param(), param()).unwrap();
    c.pair_channel(0, 2, PairChannel::Depolarizing(0.07))
        .unwrap();
    c.cnot(1, 3).unwrap();
    c.ry(3, param()).unwrap();
    c.channel(2, Channel::PhaseDamping(0.05)).unwrap();
    c.pair_channel(2, 1, PairChannel::Depolarizing(0.03))
        .unwrap();
    c.pair_channel(3, 2, PairChannel::Depolarizing(0.3))
        .unwrap();
    c.rx(2, param()).unwrap();
    c.ry(0, param()).unwrap();
    c
}

#[test]
fn transfer_form_after_two_qubit_gates_and_between_gates_on_other_wires() {
    use GateKind::*;
    for (i, kind) in [CNOT, CZ, CU3, CRX, SWAP].into_iter().enumerate() {
        check_transfer(&after_gate(kind), 6, 10 + i as u64, true, kind.name());
    }
}

/// A random circuit on `n` qubits: gates of every kind, a one-qubit channel after half of
/// them and a pair channel on two random wires after a third — weak ones (in the passes),
/// now and then one near or past singular (1 − λ ∈ {0.4, 0, −1/15}: on the tape).
fn random_circuit(n: usize, len: usize, rng: &mut ChaCha8Rng) -> Circuit {
    let (mut np, mut ni) = (0, 0);
    let mut c = Circuit::new(n).unwrap();
    for _ in 0..len {
        let kind = GateKind::ALL[rng.random_range(0..GateKind::ALL.len())];
        let w0 = rng.random_range(0..n);
        let wires = [w0, (w0 + rng.random_range(1..n)) % n];
        let angles: Vec<Angle> = (0..kind.n_angles())
            .map(|_| match rng.random_range(0..3) {
                0 => {
                    np += 1;
                    Angle::Param(np - 1)
                }
                1 => {
                    ni += 1;
                    Angle::input(ni - 1, rng.random_range(-2.0..2.0))
                }
                _ => Angle::Const(rng.random_range(-PI..PI)),
            })
            .collect();
        c.push(kind, &wires[..kind.n_wires()], &angles).unwrap();
        if rng.random_bool(0.5) {
            let p = rng.random_range(0.01..0.2);
            let ch = match rng.random_range(0..3) {
                0 => Channel::Depolarizing(p),
                1 => Channel::AmplitudeDamping(p),
                _ => Channel::PhaseDamping(p),
            };
            c.channel(wires[rng.random_range(0..kind.n_wires())], ch)
                .unwrap();
        }
        if rng.random_bool(0.35) {
            let lambda = match rng.random_range(0..20) {
                0 => 0.6,
                1 => 1.0,
                2 => 16.0 / 15.0,
                _ => rng.random_range(0.01..0.3),
            };
            let a = rng.random_range(0..n);
            let b = (a + rng.random_range(1..n)) % n;
            c.pair_channel(a, b, PairChannel::Depolarizing(lambda))
                .unwrap();
        }
    }
    c
}

#[test]
fn transfer_form_equals_the_density_path_on_random_circuits_with_pair_channels() {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    for n in 2..=5 {
        for k in 0..4 {
            let c = random_circuit(n, 10 * n, &mut rng);
            // a 4-lane block and a 3-lane one; three ways on the smaller circuits
            check_transfer(
                &c,
                7,
                100 * n as u64 + k,
                n <= 3,
                &format!("{n} qubits, #{k}"),
            );
        }
    }
}

/// With pair channels, `forward_each` is bit for bit one forward each, and shot estimates
/// from the transfer form's distribution equal the complex density path's draw for draw
/// (same distribution to rounding, same stream, readout flips included).
#[test]
fn transfer_form_forward_each_and_shots_with_pair_channels() {
    let c = after_gate(GateKind::CNOT);
    let (batch, n) = (5, 4);
    let (params, inputs, _) = random_call(&c, batch, 5);
    let mut tr = TransferSimulator::new(&c, batch).unwrap();
    let mut dm = DensitySimulator::new(&c, batch).unwrap();
    let ro = qsim::Readout::per_wire(&[0.01, 0.02, 0.0, 0.05]).unwrap();
    tr.set_readout(&ro).unwrap();
    dm.set_readout(&ro).unwrap();
    let rows: Vec<f64> = (0..batch).flat_map(|_| params.iter().copied()).collect();
    let mut each = vec![0.0; batch * n];
    tr.forward_each(Batch::new(&rows, &inputs, batch), &mut each)
        .unwrap();
    let ni = c.n_inputs();
    for b in 0..batch {
        let mut one = vec![0.0; n];
        tr.forward(
            Batch::new(&params, &inputs[b * ni..(b + 1) * ni], 1),
            &mut one,
        )
        .unwrap();
        assert_eq!(one[..], each[b * n..(b + 1) * n], "sample {b}");
    }
    let (mut zt, mut zd) = (vec![0.0; batch * n], vec![0.0; batch * n]);
    tr.forward(Batch::new(&params, &inputs, batch), &mut zt)
        .unwrap();
    dm.forward(Batch::new(&params, &inputs, batch), &mut zd)
        .unwrap();
    assert!(max_abs(&zt, &zd) < 1e-12);
    let (mut st, mut sd) = (vec![0.0; batch * n], vec![0.0; batch * n]);
    tr.sample_expval_z(1000, &mut ChaCha8Rng::seed_from_u64(9), &mut st)
        .unwrap();
    dm.sample_expval_z(1000, &mut ChaCha8Rng::seed_from_u64(9), &mut sd)
        .unwrap();
    assert_eq!(st, sd);
}
