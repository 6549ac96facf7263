//! The device noise model: Aer's depolarizing parameter (closed forms, the average gate
//! fidelity it promises), relaxation and readout closed forms, and gradients through the
//! device simulation three ways.

mod common;

use common::{device, ring_policy};
use qdevice::{
    DeviceCircuit, DeviceSimulator, LayoutChoice, ReadoutModel, depolarizing_lambda, shipped,
};
use qsim::{Circuit, GateKind, GradMethod};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[test]
fn without_relaxation_lambda_is_the_depolarizing_fidelity_inverse() {
    // depolarizing(λ) on d = 2^m has F_avg = 1 − λ (d − 1)/d, hence λ = d e / (d − 1)
    for e in [1e-4, 0.01, 0.3] {
        assert!((depolarizing_lambda(1, e, None).expect("λ") - 2.0 * e).abs() < 1e-15);
        assert!((depolarizing_lambda(2, e, None).expect("λ") - 4.0 * e / 3.0).abs() < 1e-15);
    }
    // no error, no channel; an error of 1 is capped at d/(d + 1), then λ at 4^m/(4^m − 1)
    assert_eq!(depolarizing_lambda(1, 0.0, None), None);
    assert!((depolarizing_lambda(1, 1.0, None).expect("λ") - 4.0 / 3.0).abs() < 1e-15);
    assert!((depolarizing_lambda(2, 1.0, None).expect("λ") - 16.0 / 15.0).abs() < 1e-15);
    // an error below the relaxation's own infidelity adds no depolarizing (PTM trace 3.9 of
    // a relaxation: infidelity (4 − 3.9)/6)
    assert_eq!(depolarizing_lambda(1, 0.01, Some(3.9)), None);
}

/// `1 − F_avg` of depolarizing(λ) then a relaxation with PTM diagonal `diag` (Pauli
/// components I, X, Y, Z per qubit, tensor product for two): the composed PTM's trace is the
/// relaxation's, every non-identity component scaled by `1 − λ`.
fn composed_infidelity(lambda: f64, diags: &[[f64; 4]]) -> f64 {
    let d = f64::from(1u32 << diags.len());
    let mut trace = 0.0;
    let terms: Vec<Vec<(usize, f64)>> = diags
        .iter()
        .map(|g| g.iter().copied().enumerate().collect())
        .collect();
    let mut idx = vec![0usize; diags.len()];
    loop {
        let identity = idx.iter().all(|&i| i == 0);
        let v: f64 = idx.iter().zip(&terms).map(|(&i, t)| t[i].1).product();
        trace += if identity { v } else { (1.0 - lambda) * v };
        let mut k = 0;
        while k < idx.len() {
            idx[k] += 1;
            if idx[k] < 4 {
                break;
            }
            idx[k] = 0;
            k += 1;
        }
        if k == idx.len() {
            break;
        }
    }
    1.0 - (d * trace / (d * d) + 1.0) / (d + 1.0)
}

#[test]
fn the_fitted_channel_has_the_reported_average_gate_fidelity() {
    let dev = shipped("brisbane").expect("brisbane");
    let mut checked = 0;
    for g in dev
        .gates
        .iter()
        .filter(|g| ["sx", "x", "ecr"].contains(&g.name.as_str()))
        .step_by(4)
    {
        let error = g.error.expect("error");
        let t = g.length_ns * 1e-3;
        let diags: Vec<[f64; 4]> = g
            .qubits
            .iter()
            .map(|&q| {
                let c = &dev.qubits[q];
                let (gamma, coh) = (
                    1.0 - (-t / c.t1_us).exp(),
                    (-t / c.t2_us.min(2.0 * c.t1_us)).exp(),
                );
                [1.0, coh, coh, 1.0 - gamma]
            })
            .collect();
        let trace: f64 = diags.iter().map(|p| p.iter().sum::<f64>()).product();
        let relax = composed_infidelity(0.0, &diags);
        match depolarizing_lambda(g.qubits.len() as u32, error, Some(trace)) {
            Some(l) if error < 0.5 => {
                assert!(
                    (composed_infidelity(l, &diags) - error).abs() < 1e-14,
                    "{g:?}"
                );
                checked += 1;
            }
            Some(_) => {}
            None => assert!(
                error <= relax + 1e-15,
                "{g:?}: no channel only below the relaxation's infidelity"
            ),
        }
    }
    assert!(checked > 50, "{checked}");
}

/// ⟨Z⟩ of a one-qubit circuit on `dev` with the given readout model.
fn one_qubit_z(dev: &qdevice::Device, c: &Circuit, readout: ReadoutModel) -> f64 {
    let dc =
        DeviceCircuit::new(c, dev, &LayoutChoice::Fixed(vec![0]), Some(readout)).expect("compiles");
    let mut sim = DeviceSimulator::new(dc, 1).expect("sim");
    let mut z = [0.0];
    sim.forward(&[], &[], 1, &mut z).expect("forward");
    z[0]
}

#[test]
fn relaxation_and_readout_closed_forms() {
    // a one-qubit device with no gate error: only relaxation (for the gate's length) and readout
    let mut dev = device(1, "cx", &[]);
    let (t1, t2, t) = (50.0, 150.0, 1000.0); // µs, µs (> 2·T1: truncated to 100), ns
    dev.qubits[0].t1_us = t1;
    dev.qubits[0].t2_us = t2;
    for g in &mut dev.gates {
        g.error = Some(0.0);
        g.length_ns = if g.name == "rz" { 0.0 } else { t };
    }
    let (a, b, r) = (0.01, 0.07, 0.04);
    (
        dev.qubits[0].p1_given_0,
        dev.qubits[0].p0_given_1,
        dev.qubits[0].readout_error,
    ) = (a, b, r);
    let gamma = 1.0 - (-t * 1e-3 / t1).exp();
    let coh = (-t * 1e-3 / (2.0 * t1)).exp();
    // X then relaxation: ⟨Z⟩ = −(1 − γ) + γ; read out: P(0|1) = b
    let mut x = Circuit::new(1).expect("c");
    x.fixed(GateKind::X, 0).expect("x");
    let z = -(1.0 - gamma) + gamma;
    let p0 = (1.0 + z) / 2.0;
    let asym = p0 * (1.0 - 2.0 * a) - (1.0 - p0) * (1.0 - 2.0 * b);
    assert!((one_qubit_z(&dev, &x, ReadoutModel::Asymmetric) - asym).abs() < 1e-15);
    assert!((one_qubit_z(&dev, &x, ReadoutModel::Aer) - (1.0 - 2.0 * r) * z).abs() < 1e-15);
    // U3(−π, 0, 0) is sx, sx, rz(π) natively (the zero rz angles dropped). Each sx relaxing:
    // the Bloch vector (0, −1, 0) after the first decays to (0, −c, γ), the second maps
    // (x, y, z) → (x, −z, y): ⟨Z⟩ = 1 − (1 − γ)(1 + c) with c = e^{−t/min(T2, 2T1)}
    let mut sx2 = Circuit::new(1).expect("c");
    let k = qsim::Angle::Const;
    sx2.u3(0, k(-std::f64::consts::PI), k(0.0), k(0.0))
        .expect("u3");
    let dc = DeviceCircuit::new(
        &sx2,
        &dev,
        &LayoutChoice::Fixed(vec![0]),
        Some(ReadoutModel::Aer),
    )
    .expect("compiles");
    let names: Vec<&str> = dc.native.ops.iter().map(|o| o.name()).collect();
    assert_eq!(names, ["sx", "sx", "rz"]);
    let z = 1.0 - (1.0 - gamma) * (1.0 + coh);
    assert!((one_qubit_z(&dev, &sx2, ReadoutModel::Aer) - (1.0 - 2.0 * r) * z).abs() < 1e-14);
}

#[test]
fn gradients_through_the_device_model_agree_three_ways_and_with_differences_of_the_forward() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for name in ["manila", "brisbane", "torino"] {
        let dev = shipped(name).expect(name);
        let logical = ring_policy(3, 2);
        let dc = DeviceCircuit::new(&logical, &dev, &LayoutChoice::Auto, Some(ReadoutModel::Aer))
            .expect("compiles");
        let mut sim = DeviceSimulator::new(dc, 4).expect("sim");
        let batch = 4;
        let (np, ni, q) = (logical.n_params(), logical.n_inputs(), 3);
        let params: Vec<f64> = (0..np).map(|_| rng.random_range(-3.0..3.0)).collect();
        let inputs: Vec<f64> = (0..batch * ni)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let d: Vec<f64> = (0..batch * q)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        common::check_gradients(&mut sim, (&params, &inputs, batch), &d, 5, name);
    }
}

#[test]
fn bad_calls_are_errors_not_panics() {
    let dev = shipped("manila").expect("manila");
    let logical = ring_policy(2, 1);
    let dc = DeviceCircuit::new(&logical, &dev, &LayoutChoice::Auto, Some(ReadoutModel::Aer))
        .expect("compiles");
    let mut sim = DeviceSimulator::new(dc, 2).expect("sim");
    let (np, ni) = (logical.n_params(), logical.n_inputs());
    let (params, inputs) = (vec![0.1; np], vec![0.2; 3 * ni]);
    let mut z = [0.0; 6];
    for (p, batch, zl) in [(np - 1, 1, 2), (np, 3, 6), (np, 1, 3)] {
        let err = sim.forward(&params[..p], &inputs[..batch * ni], batch, &mut z[..zl]);
        assert!(
            matches!(err, Err(qdevice::DeviceError::Simulator(_))),
            "{p} {batch} {zl}: {err:?}"
        );
    }
    let mut g = vec![0.0; np];
    let err = sim.vjp(
        GradMethod::Adjoint,
        &params,
        &inputs[..ni],
        1,
        &[1.0],
        &mut z[..2],
        &mut g,
        None,
    );
    assert!(
        matches!(err, Err(qdevice::DeviceError::Simulator(_))),
        "{err:?}"
    );
}
