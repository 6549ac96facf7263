//! [`RawDroneEnv`]: `drone_env::DroneEnv` with numpy arrays in and out, indexed by drone id.
//! `qmdrl.DroneEnv` (Python) keys it by agent name for PettingZoo.

use drone_env::{DroneEnv, EpisodeRecorder, Step};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::{env_error, runtime_error, value_error};
use crate::scenario::run_config;

/// Side of the square picture `render` draws, pixels.
const RENDER_PX: u32 = 256;

/// The drone environment, indexed by drone id (see the module docs).
#[pyclass(module = "qmdrl._qmdrl", unsendable)]
pub struct RawDroneEnv {
    env: DroneEnv,
    /// Reused by every step (the environment's allocation-free `step_into`).
    step: Step,
    /// The frames of the current episode, for `render` (the title's step and the trails).
    recorder: EpisodeRecorder,
    scenario_name: String,
    episode_steps: usize,
}

#[pymethods]
impl RawDroneEnv {
    /// Build the environment of `scenario` (name, path or dict; default `"nominal"`) with
    /// `overrides`, reset with `seed`.
    #[new]
    #[pyo3(signature = (scenario = None, overrides = None, seed = 0))]
    fn new(
        py: Python<'_>,
        scenario: Option<&Bound<'_, PyAny>>,
        overrides: Option<&Bound<'_, PyDict>>,
        seed: u64,
    ) -> PyResult<Self> {
        let default = pyo3::types::PyString::new(py, "nominal");
        let cfg = run_config(scenario.unwrap_or(default.as_any()), overrides)?;
        let episode_steps = cfg.env.world.episode_steps;
        let env = DroneEnv::new(cfg.env, seed).map_err(env_error)?;
        let recorder = EpisodeRecorder::new(&env, Some(seed));
        Ok(RawDroneEnv {
            env,
            step: Step::default(),
            recorder,
            scenario_name: cfg.name,
            episode_steps,
        })
    }

    /// Number of drones `N`.
    #[getter]
    fn n_agents(&self) -> usize {
        self.env.n_agents()
    }

    /// Observation dimension `D` of one drone.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.env.observation_dim()
    }

    /// Number of discrete actions of one drone.
    #[getter]
    fn action_count(&self) -> usize {
        drone_env::ACTION_COUNT
    }

    /// Dimension of `state()`.
    #[getter]
    fn state_dim(&self) -> usize {
        self.env.state_dim()
    }

    /// Steps per episode `T`.
    #[getter]
    fn episode_steps(&self) -> usize {
        self.episode_steps
    }

    /// The scenario's name.
    #[getter]
    fn scenario_name(&self) -> &str {
        &self.scenario_name
    }

    /// Step counter (0 after reset).
    #[getter]
    fn t(&self) -> usize {
        self.env.t()
    }

    /// Start an episode; `seed` restarts the environment's RNG stream, `None` continues it.
    /// Returns `(observations N × D, info)`.
    #[pyo3(signature = (seed = None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyAny>)> {
        let (obs, info) = self.env.reset(seed);
        self.recorder = EpisodeRecorder::new(&self.env, seed);
        let obs = rows(py, obs, self.env.observation_dim())?;
        Ok((obs, to_py(py, &info)?))
    }

    /// One step with one action id per drone (a failed drone's action is checked, then
    /// ignored). Returns `(observations N × D, rewards N, terminated, truncated, info)`.
    #[allow(clippy::type_complexity)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: Vec<usize>,
    ) -> PyResult<(
        Bound<'py, PyArray2<f64>>,
        Bound<'py, PyArray1<f64>>,
        Vec<bool>,
        Vec<bool>,
        Bound<'py, PyAny>,
    )> {
        self.env
            .step_into(&actions, &mut self.step)
            .map_err(env_error)?;
        self.recorder.push(&self.env);
        let s = &self.step;
        let obs = rows(py, s.observations.clone(), self.env.observation_dim())?;
        Ok((
            obs,
            PyArray1::from_slice(py, &s.rewards),
            s.terminated.clone(),
            s.truncated.clone(),
            to_py(py, &s.info)?,
        ))
    }

    /// The observations of the current state (`N × D`).
    fn observations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        rows(py, self.env.observations(), self.env.observation_dim())
    }

    /// The global state (length `state_dim`).
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_vec(py, self.env.state())
    }

    /// Alive flags in id order.
    fn alive(&self) -> Vec<bool> {
        self.env.alive().to_vec()
    }

    /// The current state as an episode-record frame (a dict).
    fn frame<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        to_py(py, &self.env.frame())
    }

    /// The current state drawn by the project's snapshot renderer (`viz::render_snapshot`) as
    /// an `H × W × 3` `uint8` array, with the drones' trails of this episode.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let record = self.recorder.record();
        let t = record.frames.len().saturating_sub(1);
        let image = viz::render_snapshot(record, t, RENDER_PX).map_err(runtime_error)?;
        let (h, w) = (image.height as usize, image.width as usize);
        PyArray1::from_vec(py, image.pixels)
            .reshape([h, w, 3])
            .map_err(value_error)
    }
}

/// A row-major `n × dim` vector as an `n × dim` numpy array (the same `f64` bits).
fn rows<'py>(py: Python<'py>, flat: Vec<f64>, dim: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let n = flat.len() / dim.max(1);
    PyArray1::from_vec(py, flat)
        .reshape([n, dim])
        .map_err(value_error)
}

/// A serde value (step info, frame) as Python dicts, lists and numbers.
fn to_py<'py, T: serde::Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    pythonize::pythonize(py, value).map_err(runtime_error)
}
