//! The 44 PennyLane reference cases of `tests/data/qsim_cases.json` (see the README there):
//! final state, ⟨Z⟩ and the gradient by each of the three methods.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

#[path = "../examples/common/reference_file.rs"]
mod reference_file;

use qsim::{GradMethod, Simulator};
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
            sim.vjp(m, &params, &[], 1, &case.coeffs, &mut z, &mut g, None)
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
