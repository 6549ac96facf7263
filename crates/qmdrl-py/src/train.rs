//! [`train`]: one run as the command line does it (`drone_run::run_one`: the run folder,
//! TensorBoard, `trajectories.png` and the replay pages — the same folder `cargo xtask train`
//! writes) from Python, with the GIL released and Ctrl-C honoured between epochs
//! (checkpoint, then `KeyboardInterrupt`).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use drone_run::PolicyKind;
use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use trainer::RunOutcome;

use crate::errors::{run_error, runtime_error, value_error};
use crate::scenario::run_config;

/// Train `policy` on `scenario` with `seed`, writing the run folder `out` exactly as
/// `cargo xtask train` does (logs, checkpoints, TensorBoard, `trajectories.png`, replay
/// pages); returns `summary.json` as a dict. `policy`: a network trained by `train.algorithm`
/// (`"quantum"`, `"mlp"`, `"mlp-small"`), a scripted controller (`"random"`, `"greedy"`,
/// `"greedy_replan"`), or `"qmacn-quantum"` / `"qmacn-mlp"`.
///
/// The GIL is released while training. After every epoch the training thread briefly takes
/// it back to run Python's pending signal handlers; a `KeyboardInterrupt` (Ctrl-C) makes the
/// run write its checkpoint and stop, and is then raised. `resume=True` continues such a run
/// (or returns the summary of a finished one). `threads`: worker threads for the drones'
/// updates (`None`: all cores); results do not depend on it.
#[pyfunction]
#[pyo3(signature = (scenario, policy, seed, out, overrides = None, *, resume = false, threads = None))]
#[allow(clippy::too_many_arguments)]
pub fn train<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    policy: &str,
    seed: u64,
    out: PathBuf,
    overrides: Option<&Bound<'py, PyDict>>,
    resume: bool,
    threads: Option<usize>,
) -> PyResult<Bound<'py, PyAny>> {
    let cfg = run_config(scenario, overrides)?;
    let kind: PolicyKind = policy.parse().map_err(value_error)?;
    let stop = Arc::new(AtomicBool::new(false));
    let pending: Arc<Mutex<Option<PyErr>>> = Arc::new(Mutex::new(None));
    let progress = {
        let (stop, pending) = (Arc::clone(&stop), Arc::clone(&pending));
        Box::new(move |_: &trainer::Progress| {
            if let Err(e) = Python::attach(|py| py.check_signals()) {
                if let Ok(mut slot) = pending.lock() {
                    slot.get_or_insert(e);
                }
                stop.store(true, Ordering::SeqCst);
            }
        })
    };
    let request = drone_run::RunRequest {
        config: &cfg,
        policy: kind,
        seed,
        dir: out,
        resume,
        stop,
        threads,
        cell: String::new(),
        grid: Vec::new(),
        progress: Some(progress),
    };
    let outcome = py
        .detach(|| drone_run::run_one(request))
        .map_err(run_error)?;
    let signal = pending.lock().ok().and_then(|mut slot| slot.take());
    match outcome {
        RunOutcome::Finished(summary) => match signal {
            // the signal came with the last epoch: the run is complete, the interrupt stands
            Some(e) => Err(e),
            None => pythonize::pythonize(py, &summary).map_err(runtime_error),
        },
        RunOutcome::Interrupted { epoch, checkpoint } => {
            let resume_hint = match checkpoint {
                Some(p) => format!(
                    "checkpoint {}; call train(..., resume=True) to continue",
                    p.display()
                ),
                None => "a scripted controller keeps no checkpoint; it restarts".into(),
            };
            let message = format!("training interrupted after epoch {epoch}: {resume_hint}");
            match signal {
                Some(e) if !e.is_instance_of::<PyKeyboardInterrupt>(py) => Err(e),
                _ => Err(PyKeyboardInterrupt::new_err(message)),
            }
        }
    }
}
