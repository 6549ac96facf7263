//! The 32 PennyLane `default.mixed` reference cases of `tests/data/qsim_noise_cases.json`
//! (see the README there): final density matrix, ⟨Z⟩ with and without readout error, and
//! the gradient by each of the three methods, within NOISE.md's tolerances; the dense
//! Kraus-sum reference path agrees too.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

#[path = "../examples/common/reference_file.rs"]
mod reference_file;

use qsim::{Batch, Simulate, Vjp};
use qsim::{DensitySimulator, GradMethod, Readout};
use reference_file::{NoisyCase, build_noisy, parse_noisy, rel_err, rel_err_known};

fn load() -> Vec<NoisyCase> {
    parse_noisy(include_str!("data/qsim_noise_cases.json"))
        .unwrap()
        .cases
}

/// `d(Σ_k c_k ⟨Z_k⟩)/dθ_j` by central differences (step 1e-5) of the dense Kraus-sum path:
/// an oracle independent of the fast kernels, for the cases whose file gradient is NaN.
fn dense_gradient(c: &qsim::Circuit, params: &[f64], coeffs: &[f64]) -> Vec<f64> {
    let f = |p: &[f64]| -> f64 {
        let rho = qsim::reference::run_density(c, p, &[]).unwrap();
        let z = qsim::reference::expval_z_density(&rho);
        z.iter().zip(coeffs).map(|(a, b)| a * b).sum()
    };
    let h = 1e-5;
    (0..params.len())
        .map(|j| {
            let (mut a, mut b) = (params.to_vec(), params.to_vec());
            a[j] += h;
            b[j] -= h;
            (f(&a) - f(&b)) / (2.0 * h)
        })
        .collect()
}

#[test]
fn all_32_noisy_cases_rho_expval_readout_and_three_gradients() {
    let cases = load();
    assert_eq!(cases.len(), 32);
    let with_nan = cases.iter().filter(|c| c.grad.iter().any(Option::is_none));
    assert_eq!(
        with_nan.count(),
        11,
        "the file's NaN gradients (see the data README)"
    );
    for (ci, case) in cases.iter().enumerate() {
        let (c, params) = build_noisy(case).unwrap();
        let n = case.n_qubits;
        let mut sim = DensitySimulator::new(&c, 1).unwrap();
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
            let dense = dense_gradient(&c, &params, &case.coeffs);
            let e = rel_err(&g, &dense);
            assert!(e < 1e-8, "case {ci} {m:?}: vs dense differences {e}");
            assert!(
                rel_err(&z, &case.expval_z) < 1e-10,
                "case {ci} {m:?}: expval"
            );
            let (re, im) = sim.density(0).unwrap();
            assert!(rel_err(&re, &case.rho_re) < 1e-10, "case {ci}: rho re");
            assert!(rel_err(&im, &case.rho_im) < 1e-10, "case {ci}: rho im");
        }
        // forward + backward (the tape recomputed) gives the adjoint gradient as well.
        let mut z = vec![0.0; n];
        let mut g = vec![0.0; params.len()];
        sim.forward(Batch::new(&params, &[], 1), &mut z).unwrap();
        sim.backward(&case.coeffs, &mut g, None).unwrap();
        assert!(rel_err_known(&g, &case.grad) < 1e-9, "case {ci}: backward");
        let mut ga = vec![0.0; params.len()];
        sim.vjp(
            GradMethod::Adjoint,
            Batch::new(&params, &[], 1),
            Vjp {
                d_expval: &case.coeffs,
                expval: &mut z,
                grad_params: &mut ga,
                grad_inputs: None,
            },
        )
        .unwrap();
        assert!(rel_err(&g, &ga) < 1e-12, "case {ci}: backward = vjp");
        // Readout error: (1 − 2r) ⟨Z⟩.
        sim.set_readout(&Readout::uniform(n, case.readout_flip).unwrap())
            .unwrap();
        sim.forward(Batch::new(&params, &[], 1), &mut z).unwrap();
        assert!(
            rel_err(&z, &case.expval_z_readout) < 1e-10,
            "case {ci}: readout"
        );
        // The dense Kraus-sum path.
        let rho = qsim::reference::run_density(&c, &params, &[]).unwrap();
        let dim = 1 << n;
        let dre: Vec<f64> = (0..dim * dim)
            .map(|a| rho.get(a / dim, a % dim).re)
            .collect();
        let dim_: Vec<f64> = (0..dim * dim)
            .map(|a| rho.get(a / dim, a % dim).im)
            .collect();
        assert!(rel_err(&dre, &case.rho_re) < 1e-10, "case {ci}: dense re");
        assert!(rel_err(&dim_, &case.rho_im) < 1e-10, "case {ci}: dense im");
        let dz = qsim::reference::expval_z_density(&rho);
        assert!(
            rel_err(&dz, &case.expval_z) < 1e-10,
            "case {ci}: dense expval"
        );
    }
}
