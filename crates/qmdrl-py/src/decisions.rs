//! [`load_decisions`]: a run folder's decision records (`episodes/decisions/{episode}.json`)
//! as Python values, read by `trainer::load_decisions`.

use std::path::PathBuf;

use pyo3::prelude::*;

use crate::errors::{runtime_error, train_error};

/// The decisions recorded beside evaluation episode `episode` of the run folder `run_dir`
/// (`"final_eval_0"`, or `"final_eval_K_malfunction"`), as a dict
/// `{"values": "q_values" | "probabilities", "steps": [[{"agent", "obs", "values", "action",
/// "greedy", "readout"?}, ...], ...]}` — `steps[t - 1]` the decisions of step `t`, one per
/// drone alive before it; `readout` (the quantum policy's ⟨Z_k⟩) only for a network with one.
/// Every number is the `f64` the run recorded. `None` when the run recorded none (a scripted
/// controller, or a folder from before decisions were recorded); `RuntimeError` naming the
/// file when it is not a decision record.
#[pyfunction]
#[pyo3(signature = (run_dir, episode = "final_eval_0"))]
pub fn load_decisions<'py>(
    py: Python<'py>,
    run_dir: PathBuf,
    episode: &str,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    let record = trainer::load_decisions(&run_dir, episode).map_err(train_error)?;
    record
        .map(|r| pythonize::pythonize(py, &r).map_err(runtime_error))
        .transpose()
}
