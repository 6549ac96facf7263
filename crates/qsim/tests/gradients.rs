//! Gradients: closed forms, the three methods against each other and the dense reference,
//! inputs (with the encoder's π scale) against finite differences, batches spanning several
//! cache blocks, and the forward results against the reference per sample.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

use qsim::{Angle, Circuit, GateKind, GradMethod, Simulator, reference};
use qsim::{Batch, Simulate, Vjp};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

fn rel_err(g: &[f64], r: &[f64]) -> f64 {
    assert_eq!(g.len(), r.len());
    let scale = r.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    g.iter()
        .zip(r)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
        / scale
}

/// The Q-policy circuit shape: `reps` re-uploads of RY(π·x) on `q` wires, each followed by
/// U3 on every wire and a CU3 ring.
fn qpolicy_circuit(q: usize, d: usize) -> Circuit {
    let mut c = Circuit::new(q).unwrap();
    let mut p = 0;
    let mut next = || {
        p += 1;
        Angle::Param(p - 1)
    };
    for r in 0..d.div_ceil(q) {
        for k in 0..q {
            let idx = r * q + k;
            if idx < d {
                c.ry(k, Angle::input(idx, PI)).unwrap();
            }
        }
        for k in 0..q {
            c.u3(k, next(), next(), next()).unwrap();
        }
        for k in 0..q {
            c.cu3(k, (k + 1) % q, next(), next(), next()).unwrap();
        }
    }
    c
}

/// A circuit using every gate kind, inputs inside U3/CRX (the general per-sample path),
/// shared parameters, constants and a SWAP.
fn mixed_circuit() -> Circuit {
    let mut c = Circuit::new(3).unwrap();
    c.h(0).unwrap();
    c.rx(1, Angle::input(0, 0.7)).unwrap();
    c.rz(2, Angle::input(1, -1.3)).unwrap();
    c.u3(0, Angle::Param(0), Angle::input(2, PI), Angle::Param(1))
        .unwrap();
    c.crx(0, 2, Angle::input(0, 2.0)).unwrap();
    c.cry(2, 1, Angle::Param(2)).unwrap();
    c.swap(0, 2).unwrap();
    c.crz(1, 0, Angle::Param(3)).unwrap();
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
    c.cnot(1, 2).unwrap();
    c.cz(0, 1).unwrap();
    c.ry(1, Angle::Param(0)).unwrap(); // parameter 0 used twice
    c.u3(2, Angle::Param(5), Angle::Param(6), Angle::Param(7))
        .unwrap();
    c
}

struct Problem {
    params: Vec<f64>,
    inputs: Vec<f64>,
    d: Vec<f64>,
}

fn problem(c: &Circuit, batch: usize, seed: u64) -> Problem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Problem {
        params: (0..c.n_params())
            .map(|_| rng.random_range(-PI..PI))
            .collect(),
        inputs: (0..batch * c.n_inputs())
            .map(|_| rng.random_range(-1.0..1.0))
            .collect(),
        d: (0..batch * c.n_qubits())
            .map(|_| rng.random_range(-1.0..1.0))
            .collect(),
    }
}

fn grads(c: &Circuit, pr: &Problem, batch: usize, m: GradMethod) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut sim = Simulator::new(c, batch).unwrap();
    let mut z = vec![0.0; batch * c.n_qubits()];
    let mut gp = vec![0.0; c.n_params()];
    let mut gi = vec![0.0; batch * c.n_inputs()];
    sim.vjp(
        m,
        Batch::new(&pr.params, &pr.inputs, batch),
        Vjp {
            d_expval: &pr.d,
            expval: &mut z,
            grad_params: &mut gp,
            grad_inputs: Some(&mut gi),
        },
    )
    .unwrap();
    (z, gp, gi)
}

fn check_methods(c: &Circuit, batch: usize, seed: u64) {
    let pr = problem(c, batch, seed);
    let (za, gpa, gia) = grads(c, &pr, batch, GradMethod::Adjoint);
    let (zs, gps, gis) = grads(c, &pr, batch, GradMethod::ParameterShift);
    let (zf, gpf, gif) = grads(c, &pr, batch, GradMethod::FiniteDifference { step: 1e-4 });
    assert!(rel_err(&za, &zs) < 1e-12 && rel_err(&za, &zf) < 1e-12);
    assert!(
        rel_err(&gpa, &gps) < 1e-9,
        "params adjoint vs shift {}",
        rel_err(&gpa, &gps)
    );
    assert!(
        rel_err(&gia, &gis) < 1e-9,
        "inputs adjoint vs shift {}",
        rel_err(&gia, &gis)
    );
    assert!(
        rel_err(&gpa, &gpf) < 1e-5,
        "params adjoint vs fd {}",
        rel_err(&gpa, &gpf)
    );
    assert!(
        rel_err(&gia, &gif) < 1e-5,
        "inputs adjoint vs fd {}",
        rel_err(&gia, &gif)
    );
    // Forward against the dense reference, sample by sample.
    let (n, ni) = (c.n_qubits(), c.n_inputs());
    let mut sim = Simulator::new(c, batch).unwrap();
    let mut z = vec![0.0; batch * n];
    sim.forward(Batch::new(&pr.params, &pr.inputs, batch), &mut z)
        .unwrap();
    for b in 0..batch {
        let s = reference::run(c, &pr.params, &pr.inputs[b * ni..(b + 1) * ni]).unwrap();
        let got = sim.state(b).unwrap();
        assert!(
            rel_err(&got.re, &s.re) < 1e-12 && rel_err(&got.im, &s.im) < 1e-12,
            "sample {b}"
        );
        assert!(rel_err(&z[b * n..(b + 1) * n], &reference::expval_z(&s)) < 1e-12);
    }
}

#[test]
fn methods_agree_on_qpolicy_circuits() {
    // Batches 1, 5 and 70 (more than one 64-sample block at 4 qubits, and a partial block).
    for (q, d, batch) in [(4, 16, 1), (4, 16, 70), (5, 16, 5), (5, 13, 37), (3, 7, 9)] {
        check_methods(&qpolicy_circuit(q, d), batch, (q * 100 + d) as u64);
    }
}

#[test]
fn methods_agree_on_a_circuit_with_every_gate() {
    check_methods(&mixed_circuit(), 6, 7);
}

#[test]
fn input_gradient_includes_the_encoder_scale() {
    // RY(π·x)|0⟩: ⟨Z⟩ = cos(πx), so d⟨Z⟩/dx = −π sin(πx).
    let mut c = Circuit::new(1).unwrap();
    c.ry(0, Angle::input(0, PI)).unwrap();
    let xs = [0.1, -0.35, 0.8];
    for m in [GradMethod::Adjoint, GradMethod::ParameterShift] {
        let mut sim = Simulator::new(&c, 3).unwrap();
        let (mut z, mut gi) = ([0.0; 3], [0.0; 3]);
        sim.vjp(
            m,
            Batch::new(&[], &xs, 3),
            Vjp {
                d_expval: &[1.0; 3],
                expval: &mut z,
                grad_params: &mut [],
                grad_inputs: Some(&mut gi),
            },
        )
        .unwrap();
        for b in 0..3 {
            assert!((z[b] - (PI * xs[b]).cos()).abs() < 1e-15);
            assert!((gi[b] + PI * (PI * xs[b]).sin()).abs() < 1e-14, "{m:?}");
        }
    }
}

#[test]
fn closed_forms() {
    // d⟨Z⟩/dθ for one-qubit rotations on |0⟩: RX, RY → −sin θ; RZ → 0 (⟨Z⟩ = 1).
    // On |+⟩ = H|0⟩, RZ(θ) then H: ⟨Z⟩ = cos θ, so the derivative is −sin θ again.
    for theta in [-2.5, -0.4, 0.0, 0.9, 3.0] {
        for (kind, with_h, want_z, want_g) in [
            (GateKind::RX, false, f64::cos(theta), -f64::sin(theta)),
            (GateKind::RY, false, f64::cos(theta), -f64::sin(theta)),
            (GateKind::RZ, false, 1.0, 0.0),
            (GateKind::RZ, true, f64::cos(theta), -f64::sin(theta)),
        ] {
            let mut c = Circuit::new(1).unwrap();
            if with_h {
                c.h(0).unwrap();
            }
            c.push(kind, &[0], &[Angle::Param(0)]).unwrap();
            if with_h {
                c.h(0).unwrap();
            }
            for m in [GradMethod::Adjoint, GradMethod::ParameterShift] {
                let mut sim = Simulator::new(&c, 1).unwrap();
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
                assert!((z[0] - want_z).abs() < 1e-15, "{kind:?}");
                assert!((g[0] - want_g).abs() < 1e-14, "{kind:?} {m:?}");
            }
        }
    }
    // CRY(θ) with control |1⟩ (X first): ⟨Z_target⟩ = cos θ, derivative −sin θ (four-term rule).
    let mut c = Circuit::new(2).unwrap();
    c.fixed(GateKind::X, 0)
        .unwrap()
        .cry(0, 1, Angle::Param(0))
        .unwrap();
    let theta = 1.1;
    let mut sim = Simulator::new(&c, 1).unwrap();
    let (mut z, mut g) = ([0.0; 2], [0.0]);
    sim.vjp(
        GradMethod::ParameterShift,
        Batch::new(&[theta], &[], 1),
        Vjp {
            d_expval: &[0.0, 1.0],
            expval: &mut z,
            grad_params: &mut g,
            grad_inputs: None,
        },
    )
    .unwrap();
    assert!((z[1] - theta.cos()).abs() < 1e-15 && (g[0] + theta.sin()).abs() < 1e-14);
}

#[test]
fn backward_accumulates_params_and_overwrites_inputs() {
    let c = qpolicy_circuit(4, 16);
    let batch = 3;
    let pr = problem(&c, batch, 5);
    let mut sim = Simulator::new(&c, 8).unwrap();
    let mut z = vec![0.0; batch * 4];
    sim.forward(Batch::new(&pr.params, &pr.inputs, batch), &mut z)
        .unwrap();
    let mut g1 = vec![0.0; c.n_params()];
    let mut gi = vec![7.0; batch * 16];
    sim.backward(&pr.d, &mut g1, Some(&mut gi)).unwrap();
    let gi_first = gi.clone();
    // Calling again (the forward pass is kept) adds the same gradient once more.
    let mut g2 = g1.clone();
    sim.backward(&pr.d, &mut g2, Some(&mut gi)).unwrap();
    for (a, b) in g1.iter().zip(&g2) {
        assert!((2.0 * a - b).abs() < 1e-14);
    }
    assert_eq!(gi, gi_first);
    // Linearity in d_expval: the sum over the batch equals the sum of single-sample runs.
    let mut total = vec![0.0; c.n_params()];
    for b in 0..batch {
        let mut zb = vec![0.0; 4];
        sim.forward(
            Batch::new(&pr.params, &pr.inputs[b * 16..(b + 1) * 16], 1),
            &mut zb,
        )
        .unwrap();
        sim.backward(&pr.d[b * 4..(b + 1) * 4], &mut total, None)
            .unwrap();
        assert_eq!(&zb[..], &z[b * 4..(b + 1) * 4]);
    }
    assert!(rel_err(&total, &g1) < 1e-13);
}

/// Forward + adjoint on a fresh simulator, as bit patterns.
fn fresh_bits(c: &Circuit, pr: &Problem, batch: usize) -> Vec<u64> {
    let (z, gp, gi) = grads(c, pr, batch, GradMethod::Adjoint);
    z.iter()
        .chain(&gp)
        .chain(&gi)
        .map(|x| x.to_bits())
        .collect()
}

/// The simulator reuses uniform gate matrices while the parameters are unchanged: a
/// simulator run on other parameters, or after a parameter-shift sweep (shifted passes),
/// must give exactly the bits of a fresh one.
#[test]
fn reused_gate_matrices_give_the_bits_of_a_fresh_simulator() {
    for c in [qpolicy_circuit(3, 7), mixed_circuit()] {
        let batch = 5;
        let a = problem(&c, batch, 11);
        let b = problem(&c, batch, 12);
        let mut sim = Simulator::new(&c, batch).unwrap();
        let mut z = vec![0.0; batch * c.n_qubits()];
        let mut gi = vec![0.0; batch * c.n_inputs()];
        let mut run = |sim: &mut Simulator, pr: &Problem, m: GradMethod| {
            let mut gp = vec![0.0; c.n_params()];
            sim.vjp(
                m,
                Batch::new(&pr.params, &pr.inputs, batch),
                Vjp {
                    d_expval: &pr.d,
                    expval: &mut z,
                    grad_params: &mut gp,
                    grad_inputs: Some(&mut gi),
                },
            )
            .unwrap();
            let bits: Vec<u64> = z
                .iter()
                .chain(&gp)
                .chain(&gi)
                .map(|x| x.to_bits())
                .collect();
            bits
        };
        let (fa, fb) = (fresh_bits(&c, &a, batch), fresh_bits(&c, &b, batch));
        assert_eq!(run(&mut sim, &a, GradMethod::Adjoint), fa);
        assert_eq!(run(&mut sim, &a, GradMethod::Adjoint), fa);
        assert_eq!(run(&mut sim, &b, GradMethod::Adjoint), fb);
        run(&mut sim, &b, GradMethod::ParameterShift);
        assert_eq!(run(&mut sim, &b, GradMethod::Adjoint), fb);
        run(&mut sim, &a, GradMethod::FiniteDifference { step: 1e-4 });
        assert_eq!(run(&mut sim, &a, GradMethod::Adjoint), fa);
        assert_ne!(fa, fb, "the two problems differ");
    }
}

/// `Simulator32` against the f64 simulator: ⟨Z⟩ within 1e-5, parameter and input gradients
/// within 1e-4 (relative to the largest), on the Q-policy shape and the every-gate circuit,
/// for one sample (the run-as-lanes paths) and batches spanning several cache blocks.
#[test]
fn single_precision_tracks_double_precision() {
    for (c, batches) in [
        (qpolicy_circuit(5, 20), [1, 37, 150]),
        (qpolicy_circuit(8, 32), [1, 5, 40]),
        (mixed_circuit(), [1, 3, 130]),
    ] {
        for (bi, batch) in batches.into_iter().enumerate() {
            let pr = problem(&c, batch, 40 + bi as u64);
            let (z, gp, gi) = grads(&c, &pr, batch, GradMethod::Adjoint);
            let mut sim = qsim::Simulator32::new(&c, batch).unwrap();
            let mut z32 = vec![0.0; z.len()];
            let (mut gp32, mut gi32) = (vec![0.0; gp.len()], vec![0.0; gi.len()]);
            let (p, x) = (&pr.params, &pr.inputs);
            sim.vjp(
                GradMethod::Adjoint,
                Batch::new(p, x, batch),
                Vjp {
                    d_expval: &pr.d,
                    expval: &mut z32,
                    grad_params: &mut gp32,
                    grad_inputs: Some(&mut gi32),
                },
            )
            .unwrap();
            let q = c.n_qubits();
            let ez = z
                .iter()
                .zip(&z32)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(ez < 1e-5, "{q} qubits, batch {batch}: ⟨Z⟩ differs by {ez}");
            assert!(ez > 0.0, "{q} qubits, batch {batch}: f32 gave the f64 bits");
            let (ep, ei) = (rel_err(&gp32, &gp), rel_err(&gi32, &gi));
            assert!(
                ep < 1e-4 && ei < 1e-4,
                "{q} qubits, batch {batch}: gradients {ep} {ei}"
            );
        }
    }
}
