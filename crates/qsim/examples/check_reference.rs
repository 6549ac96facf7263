//! Checks qsim against a file of reference cases (the format of
//! `crates/qsim/tests/data/qsim_cases.json`, computed by PennyLane) and prints one JSON line:
//! `{"cases":N,"max_state_err":…,"max_expval_err":…,"max_grad_err":{…}}`.
//! Exits non-zero when a tolerance is exceeded (states / ⟨Z⟩ / adjoint / parameter shift
//! 1e-9, finite difference 1e-5, all relative to `max(1, max|reference|)`).
//!
//! `cargo run --release -p qsim --example check_reference -- FILE.json`

#[path = "common/reference_file.rs"]
mod reference_file;

use qsim::{GradMethod, Simulator};
use reference_file::{File, build, rel_err};

fn main() {
    if let Err(e) = run() {
        eprintln!("check_reference: {e}");
        std::process::exit(2);
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: check_reference FILE.json")?;
    let file: File = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
    let (mut st, mut ev) = (0.0f64, 0.0f64);
    let mut ge = [0.0f64; 3];
    for (ci, case) in file.cases.iter().enumerate() {
        let (c, params) = build(case).map_err(|e| format!("case {ci}: {e}"))?;
        let n = case.n_qubits;
        let mut sim = Simulator::new(&c, 1)?;
        let methods = [
            GradMethod::Adjoint,
            GradMethod::ParameterShift,
            GradMethod::FiniteDifference { step: 1e-4 },
        ];
        for (mi, m) in methods.into_iter().enumerate() {
            let mut z = vec![0.0; n];
            let mut g = vec![0.0; params.len()];
            sim.vjp(m, &params, &[], 1, &case.coeffs, &mut z, &mut g, None)?;
            ge[mi] = ge[mi].max(rel_err(&g, &case.grad));
            if mi == 0 {
                ev = ev.max(rel_err(&z, &case.expval_z));
                let s = sim.state(0)?;
                let mut got = s.re.clone();
                got.extend_from_slice(&s.im);
                let mut want = case.state_re.clone();
                want.extend_from_slice(&case.state_im);
                st = st.max(rel_err(&got, &want));
            }
        }
    }
    println!(
        "{}",
        serde_json::json!({
            "cases": file.cases.len(),
            "max_state_err": st,
            "max_expval_err": ev,
            "max_grad_err": {
                "adjoint": ge[0],
                "parameter_shift": ge[1],
                "finite_difference": ge[2],
            }
        })
    );
    let ok = st <= 1e-9 && ev <= 1e-9 && ge[0] <= 1e-9 && ge[1] <= 1e-9 && ge[2] <= 1e-5;
    if !ok {
        eprintln!("check_reference: tolerance exceeded");
        std::process::exit(1);
    }
    Ok(())
}
