//! `qmdrl-py`: the native half of the `qmdrl` Python package (module `qmdrl._qmdrl`).
//!
//! What it is: a thin PyO3 layer that converts Python values (dicts, numpy arrays, ints) into
//! the workspace crates' types, calls them, and converts the results back:
//! - [`env::RawDroneEnv`] wraps `drone_env::DroneEnv` (reset, step, state, render); the
//!   PettingZoo `ParallelEnv` keyed by agent names is `python/qmdrl/env.py`;
//! - [`policy::QuantumPolicy`] wraps `qpolicy::QuantumPolicy` (batched forward and the
//!   vector–Jacobian product by qsim's adjoint); `qmdrl.torch.QuantumLayer` builds on it;
//! - [`train::train`] calls `drone_run::run_one` (the run as `cargo xtask train` writes it) with the GIL released; [`sweep::sweep`]
//!   calls the `sweep` library the same way; [`decisions::load_decisions`] reads a run's
//!   decision records.
//!
//! What it is not: it holds no numerics, no environment rules and no training logic; every
//! number it returns was computed by a library crate. Scenario files are resolved by
//! `drone_run::RunConfig` (the project's scenarios are embedded, [`scenario`]).
//!
//! Invariants it owns:
//! - bad input becomes a Python exception carrying the library's error message
//!   (`ValueError` for bad input, `RuntimeError` otherwise, [`errors`]); nothing panics across
//!   the boundary (no `unwrap` on anything a caller controls);
//! - observations, rewards and metrics cross as the same `f64` bits the Rust environment
//!   produced;
//! - long computations release the GIL; no process-wide signal handler is installed (Python
//!   owns SIGINT; `train` polls it between epochs).
#![warn(missing_docs)]

pub mod decisions;
pub mod env;
pub mod errors;
pub mod policy;
pub mod scenario;
pub mod sweep;
pub mod train;

use pyo3::prelude::*;

/// The extension module `qmdrl._qmdrl`.
#[pymodule]
fn _qmdrl(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<env::RawDroneEnv>()?;
    m.add_class::<policy::QuantumPolicy>()?;
    m.add_function(wrap_pyfunction!(train::train, m)?)?;
    m.add_function(wrap_pyfunction!(sweep::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::builtin_scenarios, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::resolve_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(decisions::load_decisions, m)?)?;
    Ok(())
}
