//! [`sweep`]: a sweep file run from Python through the `sweep` library (the same grid, skips,
//! resumption and summaries as `cargo xtask sweep`), with the GIL released and Ctrl-C honoured
//! (running runs finish their epoch and checkpoint, then `KeyboardInterrupt`).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use pyo3::exceptions::PyKeyboardInterrupt;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::value_error;
use crate::scenario::parse_overrides;

/// Python's pending signals, checked from the calling (main) thread: Python runs signal
/// handlers only there, while the sweep's runs train on worker threads. A `KeyboardInterrupt`
/// sets the sweep's stop flag and is kept to be raised.
struct SignalWatch {
    stop: Arc<AtomicBool>,
    pending: Arc<Mutex<Option<PyErr>>>,
}

impl SignalWatch {
    fn check(&self) {
        if let Err(e) = Python::attach(|py| py.check_signals()) {
            if let Ok(mut slot) = self.pending.lock() {
                slot.get_or_insert(e);
            }
            self.stop.store(true, Ordering::SeqCst);
        }
    }
}

/// Run the sweep file `file` (e.g. `"scenarios/paper.toml"`) into `out` (default
/// `runs/{sweep name}`), with `overrides` (dotted keys, applied to every run after the file's
/// `[set]`), `jobs` runs in parallel (default: one per core) and optionally only `shard`
/// (`"K/N"`). Finished runs are skipped and interrupted ones resumed, exactly as
/// `cargo xtask sweep`; returns `{"runs", "finished", "skipped", "written"}`. Ctrl-C lets the
/// running runs checkpoint, then raises `KeyboardInterrupt`; calling again continues.
#[pyfunction]
#[pyo3(signature = (file, out = None, overrides = None, *, jobs = None, shard = None))]
pub fn sweep<'py>(
    py: Python<'py>,
    file: PathBuf,
    out: Option<PathBuf>,
    overrides: Option<&Bound<'py, PyDict>>,
    jobs: Option<usize>,
    shard: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let sets = match overrides {
        Some(d) => parse_overrides(d)?,
        None => Vec::new(),
    };
    let plan = ::sweep::load_sweep(&file, &sets).map_err(value_error)?;
    let shard = shard
        .map(|s| s.parse::<::sweep::Shard>())
        .transpose()
        .map_err(value_error)?;
    let watch = Arc::new(SignalWatch {
        stop: Arc::new(AtomicBool::new(false)),
        pending: Arc::new(Mutex::new(None)),
    });
    let mut opts = ::sweep::SweepOptions::new(out.unwrap_or_else(|| plan.default_out()));
    opts.shard = shard;
    opts.stop = Arc::clone(&watch.stop);
    if let Some(j) = jobs {
        opts.jobs = j.max(1);
    }
    // the sweep on its own thread; this (main) thread, without the GIL, polls the signals
    let outcome = py.detach(|| {
        std::thread::scope(|scope| {
            let sweep = scope.spawn(|| ::sweep::run_sweep(&plan, opts));
            while !sweep.is_finished() {
                std::thread::sleep(std::time::Duration::from_millis(20));
                watch.check();
            }
            sweep.join()
        })
    });
    let report = outcome
        .map_err(|_| crate::errors::runtime_error("the sweep thread panicked"))?
        .map_err(crate::errors::runtime_error)?;
    let signal = watch.pending.lock().ok().and_then(|mut slot| slot.take());
    if report.interrupted {
        return Err(match signal {
            Some(e) if !e.is_instance_of::<PyKeyboardInterrupt>(py) => e,
            _ => PyKeyboardInterrupt::new_err(
                "sweep interrupted: running runs checkpointed; call sweep(...) again to continue",
            ),
        });
    }
    if let Some(e) = signal {
        return Err(e);
    }
    let d = PyDict::new(py);
    d.set_item("runs", report.runs)?;
    d.set_item("finished", report.finished)?;
    d.set_item("skipped", report.skipped)?;
    let written: Vec<String> = report
        .written
        .iter()
        .map(|p| p.display().to_string())
        .collect();
    d.set_item("written", written)?;
    Ok(d)
}
