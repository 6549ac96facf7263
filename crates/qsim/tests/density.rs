//! The density-matrix simulator: noiseless circuits agree with the state-vector path to
//! 1e-12 (⟨Z⟩, ρ = |ψ⟩⟨ψ|, parameter and input gradients, batches spanning several blocks);
//! noisy circuits with per-sample gates agree with the dense Kraus-sum path; the three
//! gradient methods agree with each other with inputs too; closed forms of the channels.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

use qsim::{Angle, Channel, Circuit, DensitySimulator, GateKind, GradMethod, Readout, Simulator};
use qsim::{Batch, Simulate, Vjp};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

fn max_abs(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The Q-policy shape: RY(π·x) encoders re-uploaded, U3 on every wire, CU3 ring; with
/// `noise`, a channel on every wire each gate touches, after the gate.
fn qpolicy_circuit(q: usize, d: usize, noise: Option<Channel>) -> Circuit {
    let mut c = Circuit::new(q).unwrap();
    let mut p = 0;
    let mut next = || {
        p += 1;
        Angle::Param(p - 1)
    };
    let after = |c: &mut Circuit, wires: &[usize]| {
        if let Some(ch) = noise {
            for &w in wires {
                c.channel(w, ch).unwrap();
            }
        }
    };
    for r in 0..d.div_ceil(q) {
        for k in 0..q.min(d - r * q) {
            c.ry(k, Angle::input(r * q + k, PI)).unwrap();
            after(&mut c, &[k]);
        }
        for k in 0..q {
            c.u3(k, next(), next(), next()).unwrap();
            after(&mut c, &[k]);
        }
        for k in 0..q {
            c.cu3(k, (k + 1) % q, next(), next(), next()).unwrap();
            after(&mut c, &[k, (k + 1) % q]);
        }
    }
    c
}

/// Every gate kind, inputs in rotations and inside U3 / CRX / CU3 (the general per-sample
/// path), shared parameters, constants, a SWAP; channels of every kind when `noisy`.
fn mixed_circuit(noisy: bool) -> Circuit {
    let mut c = Circuit::new(3).unwrap();
    let ch = |c: &mut Circuit, w: usize, x: Channel| {
        if noisy {
            c.channel(w, x).unwrap();
        }
    };
    c.h(0).unwrap();
    c.rx(1, Angle::input(0, 0.7)).unwrap();
    ch(&mut c, 1, Channel::Depolarizing(0.05));
    c.rz(2, Angle::input(1, -1.3)).unwrap();
    c.u3(0, Angle::Param(0), Angle::input(2, PI), Angle::Param(1))
        .unwrap();
    ch(&mut c, 0, Channel::AmplitudeDamping(0.1));
    c.crx(0, 2, Angle::input(0, 2.0)).unwrap();
    c.cry(2, 1, Angle::Param(2)).unwrap();
    ch(&mut c, 2, Channel::PhaseDamping(0.2));
    c.swap(0, 2).unwrap();
    c.crz(1, 0, Angle::Param(3)).unwrap();
    ch(&mut c, 1, Channel::BitFlip(0.07));
    c.cu3(
        2,
        0,
        Angle::Param(4),
        Angle::Const(0.4),
        Angle::input(1, 1.0),
    )
    .unwrap();
    for k in [
        GateKind::X,
        GateKind::Y,
        GateKind::Z,
        GateKind::S,
        GateKind::T,
    ] {
        c.fixed(k, 1).unwrap();
    }
    ch(&mut c, 0, Channel::PhaseFlip(0.03));
    c.cnot(1, 2).unwrap();
    c.cz(0, 1).unwrap();
    c.ry(1, Angle::Param(0)).unwrap();
    c.u3(2, Angle::Param(5), Angle::Param(6), Angle::Param(7))
        .unwrap();
    ch(&mut c, 2, Channel::Depolarizing(0.02));
    c
}

fn random(c: &Circuit, batch: usize, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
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

/// ⟨Z⟩, ∂L/∂θ and ∂L/∂x of one simulator call.
type Out = (Vec<f64>, Vec<f64>, Vec<f64>);

fn sv_vjp(c: &Circuit, m: GradMethod, batch: usize, seed: u64) -> Out {
    let (params, inputs, d) = random(c, batch, seed);
    let mut sim = Simulator::new(c, batch).unwrap();
    let (mut z, mut gp, mut gi) = (
        vec![0.0; batch * c.n_qubits()],
        vec![0.0; c.n_params()],
        vec![0.0; batch * c.n_inputs()],
    );
    sim.vjp(
        m,
        Batch::new(&params, &inputs, batch),
        Vjp {
            d_expval: &d,
            expval: &mut z,
            grad_params: &mut gp,
            grad_inputs: Some(&mut gi),
        },
    )
    .unwrap();
    (z, gp, gi)
}

fn dm_vjp(c: &Circuit, m: GradMethod, batch: usize, seed: u64) -> Out {
    let (params, inputs, d) = random(c, batch, seed);
    let mut sim = DensitySimulator::new(c, batch).unwrap();
    let (mut z, mut gp, mut gi) = (
        vec![0.0; batch * c.n_qubits()],
        vec![0.0; c.n_params()],
        vec![0.0; batch * c.n_inputs()],
    );
    sim.vjp(
        m,
        Batch::new(&params, &inputs, batch),
        Vjp {
            d_expval: &d,
            expval: &mut z,
            grad_params: &mut gp,
            grad_inputs: Some(&mut gi),
        },
    )
    .unwrap();
    (z, gp, gi)
}

#[test]
fn noiseless_density_path_equals_state_vector_path() {
    let cases = [
        (qpolicy_circuit(4, 16, None), 37),
        (qpolicy_circuit(5, 13, None), 5),
        (qpolicy_circuit(2, 5, None), 70),
        (mixed_circuit(false), 9),
    ];
    for (ci, (c, batch)) in cases.iter().enumerate() {
        for m in [GradMethod::Adjoint, GradMethod::ParameterShift] {
            let (za, ga, ia) = sv_vjp(c, m, *batch, ci as u64);
            let (zb, gb, ib) = dm_vjp(c, m, *batch, ci as u64);
            assert!(max_abs(&za, &zb) < 1e-12, "case {ci} {m:?}: expval");
            let scale = ga.iter().fold(1.0f64, |s, x| s.max(x.abs()));
            assert!(max_abs(&ga, &gb) < 1e-12 * scale, "case {ci} {m:?}: params");
            assert!(max_abs(&ia, &ib) < 1e-12, "case {ci} {m:?}: inputs");
        }
    }
    // ρ = |ψ⟩⟨ψ| sample by sample.
    let c = mixed_circuit(false);
    let batch = 9;
    let (params, inputs, _) = random(&c, batch, 4);
    let mut sv = Simulator::new(&c, batch).unwrap();
    let mut dm = DensitySimulator::new(&c, batch).unwrap();
    let mut z = vec![0.0; batch * 3];
    sv.forward(Batch::new(&params, &inputs, batch), &mut z)
        .unwrap();
    dm.forward(Batch::new(&params, &inputs, batch), &mut z)
        .unwrap();
    for b in 0..batch {
        let psi = sv.state(b).unwrap();
        let (re, im) = dm.density(b).unwrap();
        for r in 0..8 {
            for col in 0..8 {
                let (ar, ai, br, bi) = (psi.re[r], psi.im[r], psi.re[col], psi.im[col]);
                // ψ_r conj(ψ_c)
                let (er, ei) = (ar * br + ai * bi, ai * br - ar * bi);
                assert!((re[r * 8 + col] - er).abs() < 1e-12);
                assert!((im[r * 8 + col] - ei).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn noisy_per_sample_gates_match_dense_path_and_methods_agree() {
    for (ci, c) in [
        mixed_circuit(true),
        qpolicy_circuit(3, 7, Some(Channel::Depolarizing(0.03))),
    ]
    .iter()
    .enumerate()
    {
        let batch = 21; // several blocks at 3 qubits
        let (params, inputs, _) = random(c, batch, 11);
        let mut sim = DensitySimulator::new(c, batch).unwrap();
        let mut z = vec![0.0; batch * 3];
        sim.forward(Batch::new(&params, &inputs, batch), &mut z)
            .unwrap();
        let ni = c.n_inputs();
        for b in 0..batch {
            let rho =
                qsim::reference::run_density(c, &params, &inputs[b * ni..(b + 1) * ni]).unwrap();
            let (re, im) = sim.density(b).unwrap();
            for a in 0..64 {
                assert!(
                    (re[a] - rho.get(a / 8, a % 8).re).abs() < 1e-12,
                    "case {ci}"
                );
                assert!(
                    (im[a] - rho.get(a / 8, a % 8).im).abs() < 1e-12,
                    "case {ci}"
                );
            }
            let zr = qsim::reference::expval_z_density(&rho);
            assert!(max_abs(&z[b * 3..b * 3 + 3], &zr) < 1e-12);
        }
        let (za, ga, ia) = dm_vjp(c, GradMethod::Adjoint, batch, ci as u64);
        let (zb, gb, ib) = dm_vjp(c, GradMethod::ParameterShift, batch, ci as u64);
        let (zc, gc, ic) = dm_vjp(
            c,
            GradMethod::FiniteDifference { step: 1e-5 },
            batch,
            ci as u64,
        );
        assert!(max_abs(&za, &zb) < 1e-14 && max_abs(&za, &zc) < 1e-14);
        let scale = ga.iter().fold(1.0f64, |s, x| s.max(x.abs()));
        assert!(
            max_abs(&ga, &gb) < 1e-10 * scale,
            "case {ci}: adjoint vs shift"
        );
        assert!(
            max_abs(&ga, &gc) < 1e-7 * scale,
            "case {ci}: adjoint vs differences"
        );
        assert!(
            max_abs(&ia, &ib) < 1e-10,
            "case {ci}: inputs, adjoint vs shift"
        );
        assert!(
            max_abs(&ia, &ic) < 1e-7,
            "case {ci}: inputs, adjoint vs differences"
        );
    }
}

/// Closed forms on one qubit prepared by RY(θ): ⟨Z⟩ = cos θ without noise, so
/// depolarizing gives (1 − 4p/3) cos θ; amplitude damping (1 − γ) cos θ + γ;
/// phase damping and phase flip leave ⟨Z⟩; bit flip gives (1 − 2p) cos θ. With RY(θ) then
/// the channel then RY(π/2): ⟨Z⟩ = −(coherence factor)·sin θ, i.e. (1 − 4p/3), √(1 − γ),
/// √(1 − γ), (1 − 2p) for phase flip and 1 for bit flip (its coherence map on a real ρ01 = ρ10).
#[test]
fn one_qubit_closed_forms() {
    let (theta, p) = (0.9f64, 0.2f64);
    let check = |ch: Channel, pop: f64, coh: f64| {
        let mut c = Circuit::new(1).unwrap();
        c.ry(0, Angle::Param(0)).unwrap();
        c.channel(0, ch).unwrap();
        let mut sim = DensitySimulator::new(&c, 1).unwrap();
        let mut z = [0.0];
        sim.forward(Batch::new(&[theta], &[], 1), &mut z).unwrap();
        assert!((z[0] - pop).abs() < 1e-14, "{ch:?}: {} vs {pop}", z[0]);
        c.ry(0, Angle::Const(PI / 2.0)).unwrap();
        let mut sim = DensitySimulator::new(&c, 1).unwrap();
        sim.forward(Batch::new(&[theta], &[], 1), &mut z).unwrap();
        assert!(
            (z[0] + coh * theta.sin()).abs() < 1e-14,
            "{ch:?}: coherence"
        );
    };
    let c = theta.cos();
    check(
        Channel::Depolarizing(p),
        (1.0 - 4.0 * p / 3.0) * c,
        1.0 - 4.0 * p / 3.0,
    );
    check(
        Channel::AmplitudeDamping(p),
        (1.0 - p) * c + p,
        (1.0 - p).sqrt(),
    );
    check(Channel::PhaseDamping(p), c, (1.0 - p).sqrt());
    check(Channel::BitFlip(p), (1.0 - 2.0 * p) * c, 1.0);
    check(Channel::PhaseFlip(p), c, 1.0 - 2.0 * p);
}

/// d⟨Z⟩/dθ for RY(θ) then depolarizing(p) = −(1 − 4p/3) sin θ; readout multiplies ⟨Z⟩ and
/// its gradient by (1 − 2r).
#[test]
fn closed_form_gradient_with_readout() {
    let (theta, p, r) = (0.7f64, 0.1f64, 0.05f64);
    let mut c = Circuit::new(1).unwrap();
    c.ry(0, Angle::Param(0)).unwrap();
    c.channel(0, Channel::Depolarizing(p)).unwrap();
    let mut sim = DensitySimulator::new(&c, 1).unwrap();
    sim.set_readout(&Readout::uniform(1, r).unwrap()).unwrap();
    let f = (1.0 - 4.0 * p / 3.0) * (1.0 - 2.0 * r);
    for m in [
        GradMethod::Adjoint,
        GradMethod::ParameterShift,
        GradMethod::FiniteDifference { step: 1e-6 },
    ] {
        let (mut z, mut g) = ([0.0], [0.0]);
        sim.vjp(
            m,
            Batch::new(&[theta], &[], 1),
            Vjp {
                d_expval: &[1.0],
                expval: &mut z,
                grad_params: &mut g,
                grad_inputs: None,
            },
        )
        .unwrap();
        assert!((z[0] - f * theta.cos()).abs() < 1e-14);
        let tol = if matches!(m, GradMethod::FiniteDifference { .. }) {
            1e-9
        } else {
            1e-14
        };
        assert!((g[0] + f * theta.sin()).abs() < tol, "{m:?}");
    }
    // The state-vector path applies the same readout factor.
    let mut c = Circuit::new(1).unwrap();
    c.ry(0, Angle::Param(0)).unwrap();
    let mut sv = Simulator::new(&c, 1).unwrap();
    sv.set_readout(&Readout::uniform(1, r).unwrap()).unwrap();
    let (mut z, mut g) = ([0.0], [0.0]);
    sv.vjp(
        GradMethod::Adjoint,
        Batch::new(&[theta], &[], 1),
        Vjp {
            d_expval: &[1.0],
            expval: &mut z,
            grad_params: &mut g,
            grad_inputs: None,
        },
    )
    .unwrap();
    assert!((z[0] - (1.0 - 2.0 * r) * theta.cos()).abs() < 1e-15);
    assert!((g[0] + (1.0 - 2.0 * r) * theta.sin()).abs() < 1e-15);
}

/// A trace-one, Hermitian, positive ρ after heavy noise (diagonal ≥ 0, trace 1).
#[test]
fn density_matrices_stay_physical() {
    let c = qpolicy_circuit(4, 16, Some(Channel::AmplitudeDamping(0.3)));
    let batch = 6;
    let (params, inputs, _) = random(&c, batch, 2);
    let mut sim = DensitySimulator::new(&c, batch).unwrap();
    let mut z = vec![0.0; batch * 4];
    sim.forward(Batch::new(&params, &inputs, batch), &mut z)
        .unwrap();
    for b in 0..batch {
        let (re, im) = sim.density(b).unwrap();
        let tr: f64 = (0..16).map(|r| re[r * 17]).sum();
        assert!((tr - 1.0).abs() < 1e-13);
        for r in 0..16 {
            assert!(re[r * 17] >= -1e-15);
            for col in 0..16 {
                assert!((re[r * 16 + col] - re[col * 16 + r]).abs() < 1e-14);
                assert!((im[r * 16 + col] + im[col * 16 + r]).abs() < 1e-14);
            }
        }
    }
}
