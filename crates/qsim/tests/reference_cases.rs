//! The 44 PennyLane reference cases of `tests/data/qsim_cases.json` (see the README there):
//! final state, ⟨Z⟩ and the gradient by each of the three methods.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

#[path = "../examples/common/reference_file.rs"]
mod reference_file;

use qsim::{Batch, Simulate, Vjp};
use qsim::{GradMethod, Simulator, Simulator32};
use reference_file::{Case, File, build, rel_err};

fn load() -> Vec<Case> {
    let text = include_str!("data/qsim_cases.json");
    serde_json::from_str::<File>(text).unwrap().cases
}

#[test]
fn all_44_cases_state_expval_and_three_gradients() {
    let cases = load();
    assert_eq!(cases.len(), 44);
    for (ci, case) in cases.iter().enumerate() {
        let (c, params) = build(case).unwrap();
        let n = case.n_qubits;
        let mut sim = Simulator::new(&c, 1).unwrap();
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
            let e = rel_err(&g, &case.grad);
            assert!(e < tol, "case {ci} {m:?}: gradient error {e}");
            assert!(
                rel_err(&z, &case.expval_z) < 1e-9,
                "case {ci} {m:?}: expval"
            );
            let s = sim.state(0).unwrap();
            assert!(rel_err(&s.re, &case.state_re) < 1e-9, "case {ci}: state re");
            assert!(rel_err(&s.im, &case.state_im) < 1e-9, "case {ci}: state im");
        }
        // The dense reference path agrees too.
        let s = qsim::reference::run(&c, &params, &[]).unwrap();
        assert!(rel_err(&s.re, &case.state_re) < 1e-9 && rel_err(&s.im, &case.state_im) < 1e-9);
        assert!(rel_err(&qsim::reference::expval_z(&s), &case.expval_z) < 1e-9);
    }
}

/// Single-precision kernels on the same cases: ⟨Z⟩ within 1e-5 and gradients within 1e-4 of
/// PennyLane (issue 15's bar; f32 has a 6e-8 unit roundoff, and these circuits run ≤ 40
/// gates), by adjoint and by parameter shift, with the final state within 1e-5.
#[test]
fn all_44_cases_in_single_precision() {
    for (ci, case) in load().iter().enumerate() {
        let (c, params) = build(case).unwrap();
        let n = case.n_qubits;
        let mut sim = Simulator32::new(&c, 1).unwrap();
        for m in [GradMethod::Adjoint, GradMethod::ParameterShift] {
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
            let (ez, eg) = (rel_err(&z, &case.expval_z), rel_err(&g, &case.grad));
            assert!(ez < 1e-5, "case {ci} {m:?}: expval error {ez}");
            assert!(eg < 1e-4, "case {ci} {m:?}: gradient error {eg}");
            let s = sim.state(0).unwrap();
            assert!(rel_err(&s.re, &case.state_re) < 1e-5, "case {ci}: state re");
            assert!(rel_err(&s.im, &case.state_im) < 1e-5, "case {ci}: state im");
        }
        // Not merely the f64 path relabelled: rounding to f32 shows in the state.
        let mut s64 = Simulator::new(&c, 1).unwrap();
        let mut z = vec![0.0; n];
        s64.forward(Batch::new(&params, &[], 1), &mut z).unwrap();
        sim.forward(Batch::new(&params, &[], 1), &mut z).unwrap();
        let (a, b) = (s64.state(0).unwrap(), sim.state(0).unwrap());
        assert!(
            a.re.iter().chain(&a.im).all(|x| (*x as f32) as f64 == *x)
                || a.re != b.re
                || a.im != b.im,
            "case {ci}: the f32 state equals the f64 one although f64 needs more bits"
        );
    }
}
