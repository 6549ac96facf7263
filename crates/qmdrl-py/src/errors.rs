//! Library errors as Python exceptions: `ValueError` for bad input (configuration, actions,
//! array shapes, parameters), `RuntimeError` for everything else; the message is the library
//! error's `Display`.

use pyo3::PyErr;
use pyo3::exceptions::{PyRuntimeError, PyValueError};

/// A `ValueError` with `e`'s message.
pub fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A `RuntimeError` with `e`'s message.
pub fn runtime_error(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

/// `drone_env::EnvError`: a step after the time limit is a state error, the rest bad input.
pub fn env_error(e: drone_env::EnvError) -> PyErr {
    match e {
        drone_env::EnvError::EpisodeOver { .. } => runtime_error(e),
        _ => value_error(e),
    }
}

/// `qpolicy::PolicyError`: all of them are bad input except a simulator failure.
pub fn policy_error(e: qpolicy::PolicyError) -> PyErr {
    match e {
        qpolicy::PolicyError::Sim(_) => runtime_error(e),
        _ => value_error(e),
    }
}

/// `trainer::TrainError`: configuration and argument errors are bad input, the rest (files,
/// locks, non-finite values) runtime errors.
pub fn train_error(e: trainer::TrainError) -> PyErr {
    use trainer::TrainError as E;
    match e {
        E::Config(_) | E::InvalidArgument { .. } | E::OtherRun { .. } | E::RunExists { .. } => {
            value_error(e)
        }
        E::Environment(inner) => match inner.downcast::<drone_env::EnvError>() {
            Ok(env) => env_error(*env),
            Err(other) => runtime_error(E::Environment(other)),
        },
        E::Policy(p) => policy_error(p),
        _ => runtime_error(e),
    }
}

/// `drone_run::RunError`: the run's own error as [`train_error`] says, a picture that could
/// not be drawn a runtime error.
pub fn run_error(e: drone_run::RunError) -> PyErr {
    match e {
        drone_run::RunError::Train { cause, .. } => train_error(*cause),
        other @ drone_run::RunError::Draw { .. } => runtime_error(other),
    }
}

/// `qdevice::ExportError`: bad input (device, layout, observation, format, a circuit with
/// channels) except a simulator failure.
pub fn export_error(e: qdevice::ExportError) -> PyErr {
    match e {
        qdevice::ExportError::Simulator(_) => runtime_error(e),
        _ => value_error(e),
    }
}

/// `drone_run::ActorError`: the folder's own errors as [`train_error`] says, an unfinished run
/// a runtime error, the rest bad input.
pub fn actor_error(e: drone_run::ActorError) -> PyErr {
    use drone_run::ActorError as E;
    match e {
        E::Run(cause) => train_error(cause),
        E::NotFinished { .. } => runtime_error(e),
        E::NotQuantum { .. } | E::Agent { .. } => value_error(e),
    }
}
