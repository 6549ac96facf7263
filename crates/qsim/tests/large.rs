//! Large registers: a 20-qubit single state and a batch of 16-qubit states, checked against
//! closed forms (product states: ⟨Z_k⟩ = cos θ_k, d⟨Z_k⟩/dθ_k = −sin θ_k) and against the
//! parameter-shift gradient where entangling gates are present.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

use qsim::{Angle, Circuit, GradMethod, Simulator};
use qsim::{Batch, Simulate, Vjp};
use std::f64::consts::PI;

#[test]
fn twenty_qubit_product_state_and_gradient() {
    let n = 20;
    let mut c = Circuit::new(n).unwrap();
    for k in 0..n {
        c.rx(k, Angle::Param(k)).unwrap();
    }
    let theta: Vec<f64> = (0..n).map(|k| 0.1 + 0.29 * k as f64).collect();
    let mut sim = Simulator::new(&c, 1).unwrap();
    let mut z = vec![0.0; n];
    let mut g = vec![0.0; n];
    // L = Σ_k ⟨Z_k⟩, so ∂L/∂θ_k = −sin θ_k.
    sim.vjp(
        GradMethod::Adjoint,
        Batch::new(&theta, &[], 1),
        Vjp {
            d_expval: &vec![1.0; n],
            expval: &mut z,
            grad_params: &mut g,
            grad_inputs: None,
        },
    )
    .unwrap();
    for k in 0..n {
        assert!((z[k] - theta[k].cos()).abs() < 1e-12, "qubit {k}");
        assert!((g[k] + theta[k].sin()).abs() < 1e-12, "qubit {k}");
    }
    assert!((sim.state(0).unwrap().norm_sqr() - 1.0).abs() < 1e-12);
}

#[test]
fn sixteen_qubit_batch_encoders_and_entanglers() {
    let (n, batch) = (16, 3);
    let mut c = Circuit::new(n).unwrap();
    for k in 0..n {
        c.ry(k, Angle::input(k, PI)).unwrap();
    }
    let x: Vec<f64> = (0..batch * n)
        .map(|i| ((i * 7) % 11) as f64 / 11.0 - 0.5)
        .collect();
    let mut sim = Simulator::new(&c, batch).unwrap();
    let mut z = vec![0.0; batch * n];
    let mut gi = vec![0.0; batch * n];
    let d = vec![1.0; batch * n];
    sim.vjp(
        GradMethod::Adjoint,
        Batch::new(&[], &x, batch),
        Vjp {
            d_expval: &d,
            expval: &mut z,
            grad_params: &mut [],
            grad_inputs: Some(&mut gi),
        },
    )
    .unwrap();
    for i in 0..batch * n {
        // ⟨Z⟩ = cos(πx), ∂/∂x = −π sin(πx).
        assert!((z[i] - (PI * x[i]).cos()).abs() < 1e-12);
        assert!((gi[i] + PI * (PI * x[i]).sin()).abs() < 1e-12);
    }
    // Add entangling trainable gates and compare adjoint with parameter shift.
    let mut c2 = c.clone();
    for k in 0..n {
        c2.cu3(
            k,
            (k + 5) % n,
            Angle::Param(3 * k),
            Angle::Param(3 * k + 1),
            Angle::Param(3 * k + 2),
        )
        .unwrap();
    }
    let params: Vec<f64> = (0..3 * n).map(|i| 0.05 * i as f64 - 1.0).collect();
    let d: Vec<f64> = (0..batch * n)
        .map(|i| ((i * 5) % 7) as f64 / 7.0 - 0.4)
        .collect();
    let run = |m| {
        let mut sim = Simulator::new(&c2, batch).unwrap();
        let (mut z, mut gp, mut gi) =
            (vec![0.0; batch * n], vec![0.0; 3 * n], vec![0.0; batch * n]);
        sim.vjp(
            m,
            Batch::new(&params, &x, batch),
            Vjp {
                d_expval: &d,
                expval: &mut z,
                grad_params: &mut gp,
                grad_inputs: Some(&mut gi),
            },
        )
        .unwrap();
        (gp, gi)
    };
    let (gpa, gia) = run(GradMethod::Adjoint);
    let (gps, gis) = run(GradMethod::ParameterShift);
    let err = |a: &[f64], b: &[f64]| {
        let s = b.iter().fold(1.0f64, |m, v| m.max(v.abs()));
        a.iter()
            .zip(b)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max)
            / s
    };
    assert!(err(&gpa, &gps) < 1e-9, "params {}", err(&gpa, &gps));
    assert!(err(&gia, &gis) < 1e-9, "inputs {}", err(&gia, &gis));
}
