//! The Pauli-transfer density-matrix simulator against the 32 PennyLane `default.mixed`
//! cases (ρ, ⟨Z⟩, readout, three gradient methods) and against the complex density-matrix
//! simulator on circuits with per-sample gates of every kind, batches over several blocks.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

#[path = "../examples/common/reference_file.rs"]
mod reference_file;

use qsim::{
    Angle, Channel, Circuit, DensitySimulator, GateKind, GradMethod, Readout, TransferSimulator,
};
use qsim::{Batch, Simulate, Vjp};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reference_file::{build_noisy, parse_noisy, rel_err, rel_err_known};
use std::f64::consts::PI;

#[test]
fn transfer_form_matches_the_pennylane_noisy_cases() {
    let cases = parse_noisy(include_str!("data/qsim_noise_cases.json"))
        .unwrap()
        .cases;
    for (ci, case) in cases.iter().enumerate() {
        let (c, params) = build_noisy(case).unwrap();
        let n = case.n_qubits;
        let mut sim = TransferSimulator::new(&c, 1).unwrap();
        for (m, tol) in [
            (GradMethod::Adjoint, 1e-9),
            (GradMethod::ParameterShift, 1e-9),
            (GradMethod::FiniteDifference { step: 1e-4 }, 1e-5),
        ] {
            let mut z = vec![0.0; n];
            let mut g = vec![0.0; params.len()];
            sim.vjp(
                m,
                Batch::new(&params, &[], 1),
                Vjp {
                    d_expval: &case.coeffs,
                    expval: &mut z,
                    grad_params: &mut g,
                    grad_inputs: None,
                },
            )
            .unwrap();
            let e = rel_err_known(&g, &case.grad);
            assert!(e < tol, "case {ci} {m:?}: gradient error {e}");
            assert!(g.iter().all(|x| x.is_finite()));
            assert!(
                rel_err(&z, &case.expval_z) < 1e-10,
                "case {ci} {m:?}: expval"
            );
            let (re, im) = sim.density(0).unwrap();
            assert!(rel_err(&re, &case.rho_re) < 1e-10, "case {ci}: rho re");
            assert!(rel_err(&im, &case.rho_im) < 1e-10, "case {ci}: rho im");
        }
        let mut z = vec![0.0; n];
        sim.set_readout(&Readout::uniform(n, case.readout_flip).unwrap())
            .unwrap();
        sim.forward(Batch::new(&params, &[], 1), &mut z).unwrap();
        assert!(
            rel_err(&z, &case.expval_z_readout) < 1e-10,
            "case {ci}: readout"
        );
    }
}

fn mixed(noisy: bool) -> Circuit {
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

#[test]
fn transfer_form_equals_complex_density_path() {
    for noisy in [false, true] {
        let c = mixed(noisy);
        let batch = 45; // several blocks at 3 qubits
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
        let mut a = DensitySimulator::new(&c, batch).unwrap();
        let mut b = TransferSimulator::new(&c, batch).unwrap();
        for m in [GradMethod::Adjoint, GradMethod::ParameterShift] {
            let (mut za, mut ga, mut ia) = (
                vec![0.0; batch * 3],
                vec![0.0; c.n_params()],
                vec![0.0; batch * c.n_inputs()],
            );
            let (mut zb, mut gb, mut ib) = (za.clone(), ga.clone(), ia.clone());
            a.vjp(
                m,
                Batch::new(&params, &inputs, batch),
                Vjp {
                    d_expval: &d,
                    expval: &mut za,
                    grad_params: &mut ga,
                    grad_inputs: Some(&mut ia),
                },
            )
            .unwrap();
            b.vjp(
                m,
                Batch::new(&params, &inputs, batch),
                Vjp {
                    d_expval: &d,
                    expval: &mut zb,
                    grad_params: &mut gb,
                    grad_inputs: Some(&mut ib),
                },
            )
            .unwrap();
            assert!(rel_err(&za, &zb) < 1e-12, "{noisy} {m:?}: expval");
            assert!(rel_err(&ga, &gb) < 1e-11, "{noisy} {m:?}: params");
            assert!(rel_err(&ia, &ib) < 1e-11, "{noisy} {m:?}: inputs");
        }
        for s in [0, 17, 44] {
            let (ra, ia) = a.density(s).unwrap();
            let (rb, ib) = b.density(s).unwrap();
            assert!(rel_err(&ra, &rb) < 1e-12 && rel_err(&ia, &ib) < 1e-12);
        }
        // backward after forward = vjp.
        let (mut z, mut g1, mut g2) = (
            vec![0.0; batch * 3],
            vec![0.0; c.n_params()],
            vec![0.0; c.n_params()],
        );
        b.forward(Batch::new(&params, &inputs, batch), &mut z)
            .unwrap();
        b.backward(&d, &mut g1, None).unwrap();
        a.forward(Batch::new(&params, &inputs, batch), &mut z)
            .unwrap();
        a.backward(&d, &mut g2, None).unwrap();
        assert!(rel_err(&g1, &g2) < 1e-11);
        // Shots: the same distribution, so the same seeded draws up to rounding of ρ's diagonal.
        let (mut sa, mut sb) = (vec![0.0; batch * 3], vec![0.0; batch * 3]);
        a.sample_expval_z(4096, &mut ChaCha8Rng::seed_from_u64(1), &mut sa)
            .unwrap();
        b.sample_expval_z(4096, &mut ChaCha8Rng::seed_from_u64(1), &mut sb)
            .unwrap();
        let same = sa.iter().zip(&sb).filter(|(x, y)| x == y).count();
        assert!(
            same >= sa.len() * 9 / 10,
            "{same} of {} estimates equal",
            sa.len()
        );
    }
}

/// Channels too close to singular to invert (factors below ½: depolarizing 0.7, amplitude
/// damping 0.9, bit flip 0.4, and the fully depolarizing p = 3/4) keep their input on the
/// tape: the gradients still equal the complex density path's.
#[test]
fn near_singular_channels_use_the_tape() {
    let c = near_singular();
    let batch = 5;
    let params = [0.3, -1.1, 0.7, 2.0, 0.9, -0.4, 1.5, 0.2];
    let inputs = [0.1, -0.5, 0.9, 0.3, -0.8];
    let d = [0.4, -0.7, 1.0, 0.2, -0.3, 0.8, 0.5, 0.5, -1.0, 0.1];
    let mut a = DensitySimulator::new(&c, batch).unwrap();
    let mut b = TransferSimulator::new(&c, batch).unwrap();
    let (mut za, mut ga, mut ia) = (vec![0.0; 10], vec![0.0; 8], vec![0.0; 5]);
    let (mut zb, mut gb, mut ib) = (za.clone(), ga.clone(), ia.clone());
    a.vjp(
        GradMethod::Adjoint,
        Batch::new(&params, &inputs, batch),
        Vjp {
            d_expval: &d,
            expval: &mut za,
            grad_params: &mut ga,
            grad_inputs: Some(&mut ia),
        },
    )
    .unwrap();
    b.vjp(
        GradMethod::Adjoint,
        Batch::new(&params, &inputs, batch),
        Vjp {
            d_expval: &d,
            expval: &mut zb,
            grad_params: &mut gb,
            grad_inputs: Some(&mut ib),
        },
    )
    .unwrap();
    assert!(rel_err(&za, &zb) < 1e-13);
    assert!(rel_err(&ga, &gb) < 1e-12, "{ga:?} vs {gb:?}");
    assert!(rel_err(&ia, &ib) < 1e-12);
    assert!(gb.iter().any(|g| g.abs() > 1e-3), "non-trivial gradient");
}

/// The tape circuit of [`near_singular_channels_use_the_tape`].
fn near_singular() -> Circuit {
    let mut c = Circuit::new(2).unwrap();
    c.ry(0, Angle::Param(0)).unwrap();
    c.channel(0, Channel::Depolarizing(0.7)).unwrap();
    c.cu3(0, 1, Angle::Param(1), Angle::Param(2), Angle::Param(3))
        .unwrap();
    c.channel(1, Channel::AmplitudeDamping(0.9)).unwrap();
    c.rx(1, Angle::input(0, 1.3)).unwrap();
    c.channel(1, Channel::BitFlip(0.4)).unwrap();
    c.crz(1, 0, Angle::Param(4)).unwrap();
    c.channel(0, Channel::Depolarizing(0.75)).unwrap();
    c.u3(0, Angle::Param(5), Angle::Param(6), Angle::Param(7))
        .unwrap();
    c.channel(0, Channel::PhaseDamping(0.3)).unwrap();
    c
}

/// `backward` sweeps the pass the simulator holds — the last forward's, whichever call made
/// it — bit for bit as `vjp` computes the gradient at that point: after `forward` (the states
/// it kept, over several blocks), after two forwards (the second's), after a
/// parameter-shift `vjp` (its unshifted pass), after shots were drawn, twice in a row; on a
/// circuit without tape channels (no forward re-run) and one with them (re-run to record).
#[test]
fn backward_sweeps_the_pass_held_bit_for_bit() {
    for (label, c) in [("no tape", mixed(true)), ("tape", near_singular())] {
        let (n, batch) = (c.n_qubits(), 45);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut draw = |len: usize, r: f64| -> Vec<f64> {
            (0..len).map(|_| rng.random_range(-r..r)).collect()
        };
        let (pa, pb) = (draw(c.n_params(), PI), draw(c.n_params(), PI));
        let (xa, xb) = (
            draw(batch * c.n_inputs(), 1.0),
            draw(batch * c.n_inputs(), 1.0),
        );
        let d = draw(batch * n, 1.0);
        let mut sim = TransferSimulator::new(&c, batch).unwrap();
        let bits = |g: &[f64]| g.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        // the reference: vjp with the adjoint at (pb, xb)
        let mut z = vec![0.0; batch * n];
        let (mut gw, mut iw) = (vec![0.0; c.n_params()], vec![0.0; batch * c.n_inputs()]);
        let mut vjp = |sim: &mut TransferSimulator, m: GradMethod, g: &mut [f64], i: &mut [f64]| {
            let out = Vjp {
                d_expval: &d,
                expval: &mut z,
                grad_params: g,
                grad_inputs: Some(i),
            };
            sim.vjp(m, Batch::new(&pb, &xb, batch), out).unwrap();
        };
        vjp(&mut sim, GradMethod::Adjoint, &mut gw, &mut iw);
        let backward = |sim: &mut TransferSimulator, when: &str| {
            let (mut g, mut i) = (vec![0.0; c.n_params()], vec![0.0; batch * c.n_inputs()]);
            sim.backward(&d, &mut g, Some(&mut i)).unwrap();
            assert_eq!(bits(&g), bits(&gw), "{label}, {when}: parameters");
            assert_eq!(bits(&i), bits(&iw), "{label}, {when}: inputs");
        };
        let mut e = vec![0.0; batch * n];
        sim.forward(Batch::new(&pb, &xb, batch), &mut e).unwrap();
        backward(&mut sim, "after forward");
        backward(&mut sim, "again");
        sim.forward(Batch::new(&pa, &xa, batch), &mut e).unwrap();
        sim.forward(Batch::new(&pb, &xb, batch), &mut e).unwrap();
        backward(&mut sim, "after two forwards");
        let (mut gs, mut is) = (vec![0.0; c.n_params()], vec![0.0; batch * c.n_inputs()]);
        let mut z = vec![0.0; batch * n];
        sim.vjp(
            GradMethod::ParameterShift,
            Batch::new(&pb, &xb, batch),
            Vjp {
                d_expval: &d,
                expval: &mut z,
                grad_params: &mut gs,
                grad_inputs: Some(&mut is),
            },
        )
        .unwrap();
        backward(&mut sim, "after a parameter-shift vjp");
        sim.sample_expval_z(64, &mut ChaCha8Rng::seed_from_u64(2), &mut e)
            .unwrap();
        backward(&mut sim, "after shots");
        assert!(gw.iter().any(|g| g.abs() > 1e-3), "{label}: a gradient");
    }
}

/// A 5-qubit circuit of the policy's shape (per-sample RY encoders, U3 layer, CU3 ring)
/// with a channel of every kind after the gates — diagonal ones after a uniform rotation
/// folded into it (several in a row on one wire included), amplitude damping affine, two
/// near-singular ones on the tape — plus CRX, CZ, SWAP and CNOT.
fn policy_like() -> Circuit {
    let mut c = Circuit::new(5).unwrap();
    let chans = [
        Channel::Depolarizing(0.02),
        Channel::PhaseDamping(0.05),
        Channel::BitFlip(0.03),
        Channel::PhaseFlip(0.04),
        Channel::AmplitudeDamping(0.06),
    ];
    let mut p = 0;
    for r in 0..2 {
        for k in 0..5 {
            c.ry(k, Angle::input(r * 5 + k, PI)).unwrap();
            c.channel(k, chans[(k + r) % 5]).unwrap();
        }
        for k in 0..5 {
            c.u3(k, Angle::Param(p), Angle::Param(p + 1), Angle::Param(p + 2))
                .unwrap();
            c.channel(k, Channel::Depolarizing(0.01)).unwrap();
            c.channel(k, chans[(k + 2) % 5]).unwrap();
            p += 3;
        }
        for (k, &ch) in chans.iter().enumerate() {
            let t = (k + 1) % 5;
            c.cu3(
                k,
                t,
                Angle::Param(p),
                Angle::Param(p + 1),
                Angle::Param(p + 2),
            )
            .unwrap();
            c.channel(k, ch).unwrap();
            c.channel(t, Channel::Depolarizing(0.01)).unwrap();
            p += 3;
        }
    }
    c.crx(4, 1, Angle::input(3, 0.8)).unwrap();
    c.channel(1, Channel::Depolarizing(0.7)).unwrap(); // on the tape
    c.cz(0, 3).unwrap();
    c.swap(2, 4).unwrap();
    c.channel(4, Channel::BitFlip(0.4)).unwrap(); // on the tape
    c.cnot(3, 2).unwrap();
    c.rx(2, Angle::Param(p)).unwrap();
    c.channel(2, Channel::AmplitudeDamping(0.1)).unwrap();
    c
}

#[test]
fn folded_channels_equal_the_complex_density_path_at_five_qubits() {
    let c = policy_like();
    let batch = 37; // several blocks of lanes, the last one partial
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let params: Vec<f64> = (0..c.n_params())
        .map(|_| rng.random_range(-PI..PI))
        .collect();
    let inputs: Vec<f64> = (0..batch * c.n_inputs())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let d: Vec<f64> = (0..batch * 5)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let mut a = DensitySimulator::new(&c, batch).unwrap();
    let mut b = TransferSimulator::new(&c, batch).unwrap();
    let (mut za, mut ga, mut ia) = (
        vec![0.0; batch * 5],
        vec![0.0; c.n_params()],
        vec![0.0; batch * c.n_inputs()],
    );
    let (mut zb, mut gb, mut ib) = (za.clone(), ga.clone(), ia.clone());
    let m = GradMethod::Adjoint;
    a.vjp(
        m,
        Batch::new(&params, &inputs, batch),
        Vjp {
            d_expval: &d,
            expval: &mut za,
            grad_params: &mut ga,
            grad_inputs: Some(&mut ia),
        },
    )
    .unwrap();
    b.vjp(
        m,
        Batch::new(&params, &inputs, batch),
        Vjp {
            d_expval: &d,
            expval: &mut zb,
            grad_params: &mut gb,
            grad_inputs: Some(&mut ib),
        },
    )
    .unwrap();
    assert!(rel_err(&za, &zb) < 1e-12, "expval");
    assert!(rel_err(&ga, &gb) < 1e-11, "params");
    assert!(rel_err(&ia, &ib) < 1e-11, "inputs");
    assert!(gb.iter().any(|g| g.abs() > 1e-3), "non-trivial gradient");
    for s in [0, 16, 36] {
        let (ra, xa) = a.density(s).unwrap();
        let (rb, xb) = b.density(s).unwrap();
        assert!(
            rel_err(&ra, &rb) < 1e-12 && rel_err(&xa, &xb) < 1e-12,
            "rho {s}"
        );
    }
    // One sample at a time gives every sample's ⟨Z⟩ bit for bit (lanes are independent).
    let mut one = TransferSimulator::new(&c, 1).unwrap();
    let ni = c.n_inputs();
    for s in [0, 20, 36] {
        let mut z1 = [0.0; 5];
        one.forward(
            Batch::new(&params, &inputs[s * ni..(s + 1) * ni], 1),
            &mut z1,
        )
        .unwrap();
        assert_eq!(z1[..], zb[s * 5..(s + 1) * 5], "sample {s}");
    }
}

/// A random circuit on `n` qubits: `len` gates of every kind on random wires with parameter,
/// input and constant angles, each followed (half the time) by a random channel of a random
/// kind on one of its wires — weak ones (folded or inverted) and, rarely, one close to
/// singular (on the tape).
fn random_circuit(n: usize, len: usize, rng: &mut ChaCha8Rng) -> Circuit {
    let (mut np, mut ni) = (0, 0);
    let mut c = Circuit::new(n).unwrap();
    for _ in 0..len {
        let kind = GateKind::ALL[rng.random_range(0..GateKind::ALL.len())];
        let w0 = rng.random_range(0..n);
        let w1 = (w0 + rng.random_range(1..n)) % n;
        let wires = [w0, w1];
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
            let p = if rng.random_bool(0.05) {
                0.7
            } else {
                rng.random_range(0.01..0.2)
            };
            let ch = match rng.random_range(0..5) {
                0 => Channel::Depolarizing(p),
                1 => Channel::AmplitudeDamping(p),
                2 => Channel::PhaseDamping(p),
                3 => Channel::BitFlip(p.min(0.45)),
                _ => Channel::PhaseFlip(p.min(0.45)),
            };
            c.channel(wires[rng.random_range(0..kind.n_wires())], ch)
                .unwrap();
        }
    }
    c
}

/// Random circuits at 2–5 qubits (every gate and channel kind, one-wire and two-wire passes,
/// Cliffords whose relabelling a pass undoes, channels folded into per-sample and uniform
/// pieces, tape channels) against the complex density path: ⟨Z⟩ and the adjoint's
/// parameter and input gradients, over a batch of 4-lane and one-lane blocks.
#[test]
fn random_circuits_equal_the_complex_density_path() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for n in 2..=5 {
        for _ in 0..4 {
            let c = random_circuit(n, 12 * n, &mut rng);
            let batch = 7; // a 4-lane block and a 3-lane one
            let params: Vec<f64> = (0..c.n_params())
                .map(|_| rng.random_range(-PI..PI))
                .collect();
            let inputs: Vec<f64> = (0..batch * c.n_inputs())
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let d: Vec<f64> = (0..batch * n)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            let mut a = DensitySimulator::new(&c, batch).unwrap();
            let mut b = TransferSimulator::new(&c, batch).unwrap();
            let (mut za, mut ga, mut ia) = (
                vec![0.0; batch * n],
                vec![0.0; c.n_params()],
                vec![0.0; batch * c.n_inputs()],
            );
            let (mut zb, mut gb, mut ib) = (za.clone(), ga.clone(), ia.clone());
            let m = GradMethod::Adjoint;
            a.vjp(
                m,
                Batch::new(&params, &inputs, batch),
                Vjp {
                    d_expval: &d,
                    expval: &mut za,
                    grad_params: &mut ga,
                    grad_inputs: Some(&mut ia),
                },
            )
            .unwrap();
            b.vjp(
                m,
                Batch::new(&params, &inputs, batch),
                Vjp {
                    d_expval: &d,
                    expval: &mut zb,
                    grad_params: &mut gb,
                    grad_inputs: Some(&mut ib),
                },
            )
            .unwrap();
            assert!(rel_err(&za, &zb) < 1e-12, "{n} qubits: expval");
            assert!(
                rel_err(&ga, &gb) < 1e-10,
                "{n} qubits: params {ga:?} {gb:?}"
            );
            assert!(rel_err(&ia, &ib) < 1e-10, "{n} qubits: inputs");
            for s in [0, 4, 6] {
                let (ra, xa) = a.density(s).unwrap();
                let (rb, xb) = b.density(s).unwrap();
                assert!(rel_err(&ra, &rb) < 1e-12 && rel_err(&xa, &xb) < 1e-12);
            }
        }
    }
}
