//! Helpers the qdevice tests share: small devices, the Q-policy's circuit shape, dense
//! unitaries.
#![allow(dead_code)]

use qdevice::{Device, GateCal, Provenance, QubitCal};
use qsim::{Angle, Circuit, Complex, Matrix, reference};

/// A device on `n` qubits with `basis` calibrated on `pairs` (each orientation listed is
/// calibrated), every error and length distinct so mistakes in lookups show.
pub fn device(n: usize, basis: &str, pairs: &[[usize; 2]]) -> Device {
    let mut gates = Vec::new();
    for q in 0..n {
        for (j, g) in ["rz", "sx", "x"].into_iter().enumerate() {
            let (error, length_ns) = if g == "rz" {
                (0.0, 0.0)
            } else {
                (1e-4 * (q + j + 1) as f64, 35.0 + q as f64)
            };
            gates.push(GateCal {
                name: g.into(),
                qubits: vec![q],
                error: Some(error),
                length_ns,
            });
        }
    }
    for (i, &[a, b]) in pairs.iter().enumerate() {
        gates.push(GateCal {
            name: basis.into(),
            qubits: vec![a, b],
            error: Some(0.01 + 1e-3 * i as f64),
            length_ns: 300.0 + i as f64,
        });
    }
    Device {
        provenance: Provenance {
            backend: "test".into(),
            snapshot: "-".into(),
            source: "test".into(),
            licence: "-".into(),
        },
        basis_gates: vec!["rz".into(), "sx".into(), "x".into(), basis.into()],
        edges: pairs.to_vec(),
        qubits: (0..n)
            .map(|q| QubitCal {
                t1_us: 100.0 + q as f64,
                t2_us: 80.0 + q as f64,
                frequency_ghz: None,
                p1_given_0: 0.01,
                p0_given_1: 0.02 + 1e-3 * q as f64,
                readout_error: 0.015 + 5e-4 * q as f64,
                readout_length_ns: 1000.0,
            })
            .collect(),
        gates,
    }
}

/// The Q-policy's circuit shape (qpolicy's `build_circuit`, `u3cu3`, RY encoder): `reps`
/// re-uploads of `RY(π x)` on each qubit, U3 on each, then the CU3 ring.
pub fn ring_policy(q: usize, reps: usize) -> Circuit {
    let mut c = Circuit::new(q).expect("circuit");
    let mut p = 0;
    let mut next3 = || {
        p += 3;
        [
            Angle::Param(p - 3),
            Angle::Param(p - 2),
            Angle::Param(p - 1),
        ]
    };
    for r in 0..reps {
        for k in 0..q {
            c.ry(k, Angle::input(r * q + k, std::f64::consts::PI))
                .expect("ry");
        }
        for k in 0..q {
            let [t, f, l] = next3();
            c.u3(k, t, f, l).expect("u3");
        }
        for k in 0..q {
            let [t, f, l] = next3();
            c.cu3(k, (k + 1) % q, t, f, l).expect("cu3");
        }
    }
    c
}

/// The dense unitary of `circuit` at one parameter set and input row.
pub fn unitary(circuit: &Circuit, params: &[f64], inputs: &[f64]) -> Matrix {
    let n = circuit.n_qubits();
    circuit
        .gates(params, inputs)
        .expect("gates")
        .iter()
        .fold(Matrix::identity(1 << n), |u, g| {
            reference::expand(g, n).expect("expand").mul(&u)
        })
}

/// `max |a − e^{iφ} b|` for the global phase φ matching the largest entry of `b`.
pub fn phase_distance(a: &Matrix, b: &Matrix) -> f64 {
    let (mut best, mut k) = (0.0, 0);
    for (i, v) in b.as_slice().iter().enumerate() {
        if v.norm_sqr() > best {
            best = v.norm_sqr();
            k = i;
        }
    }
    let (x, y) = (a.as_slice()[k], b.as_slice()[k]);
    // phase = x / y, unit modulus when a and b agree up to phase
    let d = y.norm_sqr();
    let ph = Complex::new(
        (x.re * y.re + x.im * y.im) / d,
        (x.im * y.re - x.re * y.im) / d,
    );
    a.as_slice()
        .iter()
        .zip(b.as_slice())
        .map(|(&u, &v)| {
            let w = ph * v;
            ((u.re - w.re).powi(2) + (u.im - w.im).powi(2)).sqrt()
        })
        .fold(0.0, f64::max)
}

/// The largest entrywise difference of `a` and `b`.
pub fn max_abs(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// `⟨Z⟩`, parameter and input gradients of one `DeviceSimulator::vjp` by each of adjoint,
/// parameter shift and finite differences (step 1e-5), in that order.
#[allow(dead_code)] // not every test binary uses every helper
pub fn vjp_three_ways(
    sim: &mut qdevice::DeviceSimulator,
    params: &[f64],
    inputs: &[f64],
    batch: usize,
    d: &[f64],
) -> [(Vec<f64>, Vec<f64>, Vec<f64>); 3] {
    let methods = [
        qsim::GradMethod::Adjoint,
        qsim::GradMethod::ParameterShift,
        qsim::GradMethod::FiniteDifference { step: 1e-5 },
    ];
    methods.map(|m| {
        let (mut z, mut gp, mut gi) = (
            vec![0.0; d.len()],
            vec![0.0; params.len()],
            vec![0.0; inputs.len()],
        );
        sim.vjp(m, params, inputs, batch, d, &mut z, &mut gp, Some(&mut gi))
            .expect("vjp");
        (z, gp, gi)
    })
}

/// Asserts the gradients of `sim` at `(params, inputs)` against the output weights `d`: the
/// adjoint's ⟨Z⟩ equal to parameter shift's (1e-14), its parameter and input gradients equal to
/// parameter shift's (1e-10) and to finite differences' (1e-7), and every `every`-th parameter
/// gradient equal to central differences of the forward (h = 1e-5, 1e-7). Returns the
/// adjoint's ⟨Z⟩.
#[allow(dead_code)] // not every test binary uses every helper
pub fn check_gradients(
    sim: &mut qdevice::DeviceSimulator,
    (params, inputs, batch): (&[f64], &[f64], usize),
    d: &[f64],
    every: usize,
    name: &str,
) -> Vec<f64> {
    let [(za, ga, ia), (zb, gb, ib), (_, gc, ic)] = vjp_three_ways(sim, params, inputs, batch, d);
    assert!(max_abs(&za, &zb) < 1e-14, "{name}: values");
    assert!(
        max_abs(&ga, &gb) < 1e-10 && max_abs(&ia, &ib) < 1e-10,
        "{name}: adjoint vs shift"
    );
    assert!(
        max_abs(&ga, &gc) < 1e-7 && max_abs(&ia, &ic) < 1e-7,
        "{name}: adjoint vs differences"
    );
    let mut loss = |p: &[f64]| {
        let mut z = vec![0.0; d.len()];
        sim.forward(p, inputs, batch, &mut z).expect("forward");
        z.iter().zip(d).map(|(a, b)| a * b).sum::<f64>()
    };
    for j in (0..params.len()).step_by(every) {
        let h = 1e-5;
        let (mut up, mut dn) = (params.to_vec(), params.to_vec());
        up[j] += h;
        dn[j] -= h;
        let fd = (loss(&up) - loss(&dn)) / (2.0 * h);
        assert!(
            (fd - ga[j]).abs() < 1e-7,
            "{name}: parameter {j}: {fd} vs {}",
            ga[j]
        );
    }
    za
}
