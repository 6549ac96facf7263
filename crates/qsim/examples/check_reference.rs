//! Checks qsim against a file of reference cases (the format of
//! `crates/qsim/tests/data/qsim_cases.json`, computed by PennyLane) and prints one JSON line:
//! `{"cases":N,"max_state_err":…,"max_expval_err":…,"max_grad_err":{…}}`.
//! Exits non-zero when a tolerance is exceeded (states / ⟨Z⟩ / adjoint / parameter shift
//! 1e-9, finite difference 1e-5, all relative to `max(1, max|reference|)`).
//!
//!
//! A noisy file (the format of `crates/qsim/tests/data/qsim_noise_cases.json`, computed by
//! PennyLane `default.mixed`: `ops` with channels) runs through both density-matrix
//! simulators (`DensitySimulator`, `TransferSimulator`; the maxima cover both) and prints
//! `{"cases":N,"max_rho_err":…,"max_expval_err":…,"max_readout_err":…,"max_grad_err":{…}}`,
//! exiting non-zero above NOISE.md's tolerances (ρ, ⟨Z⟩ and readout ⟨Z⟩ 1e-10, adjoint and
//! parameter shift 1e-9, finite difference 1e-5). Reference gradients stored as NaN are
//! skipped (their count is printed as `"nan_reference_grads"`); the simulator's own
//! gradients must all be finite.
//!
//! `cargo run --release -p qsim --example check_reference -- FILE.json`

#[path = "common/reference_file.rs"]
mod reference_file;

use qsim::{Batch, Simulate, Vjp};
use qsim::{DensitySimulator, GradMethod, Readout, Simulator, TransferSimulator};
use reference_file::{File, build, build_noisy, is_noisy, parse_noisy, rel_err, rel_err_known};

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
    let text = std::fs::read_to_string(&path)?;
    if is_noisy(&text)? {
        return run_noisy(&text);
    }
    let file: File = serde_json::from_str(&text)?;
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
            sim.vjp(
                m,
                Batch::new(&params, &[], 1),
                Vjp {
                    d_expval: &case.coeffs,
                    expval: &mut z,
                    grad_params: &mut g,
                    grad_inputs: None,
                },
            )?;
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

const METHODS: [GradMethod; 3] = [
    GradMethod::Adjoint,
    GradMethod::ParameterShift,
    GradMethod::FiniteDifference { step: 1e-4 },
];

/// The noisy format through [`DensitySimulator`].
fn run_noisy(text: &str) -> Result<(), Box<dyn std::error::Error>> {
    let file = parse_noisy(text)?;
    let (mut rho_e, mut ev, mut ro) = (0.0f64, 0.0f64, 0.0f64);
    let mut ge = [0.0f64; 3];
    let mut nan_ref = 0;
    for (ci, case) in file.cases.iter().enumerate() {
        let (c, params) = build_noisy(case).map_err(|e| format!("case {ci}: {e}"))?;
        let n = case.n_qubits;
        nan_ref += case.grad.iter().filter(|g| g.is_none()).count();
        // Both density-matrix simulators (complex and Pauli-transfer form); the maxima
        // cover both.
        macro_rules! check {
            ($sim:expr) => {{
                let mut sim = $sim;
                let mut z = vec![0.0; n];
                for (mi, m) in METHODS.into_iter().enumerate() {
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
                    )?;
                    let e = if g.iter().all(|x| x.is_finite()) {
                        rel_err_known(&g, &case.grad)
                    } else {
                        f64::INFINITY
                    };
                    ge[mi] = ge[mi].max(e);
                    if mi == 0 {
                        ev = ev.max(rel_err(&z, &case.expval_z));
                        let (mut got, im) = sim.density(0)?;
                        got.extend_from_slice(&im);
                        let mut want = case.rho_re.clone();
                        want.extend_from_slice(&case.rho_im);
                        rho_e = rho_e.max(rel_err(&got, &want));
                    }
                }
                sim.set_readout(&Readout::uniform(n, case.readout_flip)?)?;
                sim.forward(Batch::new(&params, &[], 1), &mut z)?;
                ro = ro.max(rel_err(&z, &case.expval_z_readout));
            }};
        }
        check!(DensitySimulator::new(&c, 1)?);
        check!(TransferSimulator::new(&c, 1)?);
    }
    println!(
        "{}",
        serde_json::json!({
            "cases": file.cases.len(),
            "max_rho_err": rho_e,
            "max_expval_err": ev,
            "max_readout_err": ro,
            "max_grad_err": {
                "adjoint": ge[0],
                "parameter_shift": ge[1],
                "finite_difference": ge[2],
            },
            "nan_reference_grads": nan_ref,
        })
    );
    let ok = rho_e <= 1e-10
        && ev <= 1e-10
        && ro <= 1e-10
        && ge[0] <= 1e-9
        && ge[1] <= 1e-9
        && ge[2] <= 1e-5;
    if !ok {
        eprintln!("check_reference: tolerance exceeded");
        std::process::exit(1);
    }
    Ok(())
}
