//! [`QuantumPolicy`]: `qpolicy::QuantumPolicy` with numpy arrays — batched forward and the
//! vector–Jacobian product (qsim's adjoint), parameters held in a numpy array; a finished
//! run's trained actor (`from_run`), its circuit as OpenQASM (`to_qasm`) and qsim's `⟨Z⟩`
//! of it, noiseless or on a device (`expvals`).

use numpy::{
    AllowTypeChange, PyArray1, PyArray2, PyArrayLike1, PyArrayLikeDyn, PyArrayMethods,
    PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};
use qdevice::{QasmRequest, QasmVersion};
use qpolicy::{Policy, QuantumConfig};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::path::PathBuf;

use crate::errors::{actor_error, export_error, policy_error, value_error};

/// The paper's Q-policy (see the `qpolicy::quantum` docs for the circuit and the parameter
/// order). The parameters live in the numpy array `params`, read at every call, so writing
/// into it (an optimiser step) changes the policy.
#[pyclass(module = "qmdrl._qmdrl")]
pub struct QuantumPolicy {
    policy: qpolicy::QuantumPolicy,
    params: Py<PyArray1<f64>>,
    /// Observations and parameters of the last successful `forward`: a `vjp` at the same bits
    /// (autograd's backward right after its forward) reuses that pass instead of redoing it.
    last_forward: Option<(Vec<f64>, Vec<f64>)>,
}

#[pymethods]
impl QuantumPolicy {
    /// Build the policy of `config` (a dict with the keys of a scenario's `[policy.quantum]`
    /// section; `None`: the defaults) for `obs_dim` inputs and `n_actions` actions (= qubits),
    /// angles drawn from `ChaCha8Rng::seed_from_u64(seed)`.
    #[new]
    #[pyo3(signature = (config = None, *, obs_dim = 16, n_actions = 5, seed = 0))]
    fn new(
        py: Python<'_>,
        config: Option<&Bound<'_, PyDict>>,
        obs_dim: usize,
        n_actions: usize,
        seed: u64,
    ) -> PyResult<Self> {
        let config: QuantumConfig = match config {
            Some(d) => {
                let table: toml::Table = pythonize::depythonize(d.as_any())
                    .map_err(|e| value_error(format!("policy config: {e}")))?;
                toml::Value::Table(table)
                    .try_into()
                    .map_err(|e: toml::de::Error| {
                        value_error(format!("policy config: {}", e.message().trim()))
                    })?
            }
            None => QuantumConfig::default(),
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let policy = qpolicy::QuantumPolicy::new(config, obs_dim, n_actions, &mut rng)
            .map_err(policy_error)?;
        Ok(Self::wrap(py, policy))
    }

    /// Observation dimension `D`.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.policy.obs_dim()
    }

    /// Number of actions `A` (= qubits).
    #[getter]
    fn n_actions(&self) -> usize {
        self.policy.action_count()
    }

    /// Number of re-uploads `ceil(D / A)`.
    #[getter]
    fn reps(&self) -> usize {
        self.policy.reps()
    }

    /// `{"quantum": angles, "classical": head weights}`.
    #[getter]
    fn param_count<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let c = self.policy.param_count();
        let d = PyDict::new(py);
        d.set_item("quantum", c.quantum)?;
        d.set_item("classical", c.classical)?;
        Ok(d)
    }

    /// The parameter vector (angles in circuit order, then the head): the array itself, not
    /// a copy.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.params.bind(py).clone()
    }

    /// Overwrite the parameters (copied into the existing array).
    #[setter]
    fn set_params(
        &self,
        py: Python<'_>,
        values: PyArrayLike1<'_, f64, AllowTypeChange>,
    ) -> PyResult<()> {
        let src = values.as_array();
        let dst = self.params.bind(py);
        if src.len() != dst.len() {
            return Err(policy_error(qpolicy::PolicyError::ParamLength {
                expected: dst.len(),
                got: src.len(),
            }));
        }
        let mut dst = dst.readwrite();
        dst.as_array_mut().assign(&src);
        Ok(())
    }

    /// `Q(obs)`: `obs` is `B × D`, the result `B × A`. `params` (default: this policy's)
    /// evaluates other parameters of the same shape.
    #[pyo3(signature = (obs, params = None))]
    fn forward<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
        params: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.load_params(py, params)?;
        let (obs, batch) = flat_rows(&obs, "obs")?;
        let a = self.policy.action_count();
        let mut values = vec![0.0; batch * a];
        let policy = &mut self.policy;
        self.last_forward = None;
        py.detach(|| policy.forward(&obs, batch, &mut values))
            .map_err(policy_error)?;
        self.last_forward = Some((obs, self.policy.params().to_vec()));
        PyArray1::from_vec(py, values)
            .reshape([batch, a])
            .map_err(value_error)
    }

    /// The vector–Jacobian product of [`forward`](Self::forward) at `obs` for the upstream
    /// gradient `grad_out` (`B × A`): returns `(∂L/∂params, ∂L/∂obs)` for
    /// `L = Σ grad_out · Q(obs)`, by qsim's adjoint method.
    #[pyo3(signature = (obs, grad_out, params = None))]
    #[allow(clippy::type_complexity)]
    fn vjp<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
        grad_out: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
        params: Option<PyArrayLike1<'py, f64, AllowTypeChange>>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>)> {
        self.load_params(py, params)?;
        let (obs, batch) = flat_rows(&obs, "obs")?;
        let (grad_out, _) = flat_rows(&grad_out, "grad_out")?;
        let (d, a) = (self.policy.obs_dim(), self.policy.action_count());
        let mut values = vec![0.0; batch * a];
        let mut grad_obs = vec![0.0; batch * d];
        let reuse = self
            .last_forward
            .as_ref()
            .is_some_and(|(o, p)| same_bits(o, &obs) && same_bits(p, self.policy.params()));
        self.last_forward = None;
        let policy = &mut self.policy;
        py.detach(|| {
            if !reuse {
                policy.forward(&obs, batch, &mut values)?;
            }
            policy.zero_grad();
            policy.backward_with_obs_grad(&grad_out, &mut grad_obs)
        })
        .map_err(policy_error)?;
        self.last_forward = Some((obs, self.policy.params().to_vec()));
        let grad_params = PyArray1::from_slice(py, self.policy.grads());
        let grad_obs = PyArray1::from_vec(py, grad_obs)
            .reshape([batch, d])
            .map_err(value_error)?;
        Ok((grad_params, grad_obs))
    }

    /// The policy (configuration, shape and parameters) as bytes (postcard, as the trainer's
    /// checkpoints): exact `f64` bits.
    fn to_bytes<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = postcard::to_stdvec(&self.synced(py)?).map_err(value_error)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// A policy from [`to_bytes`](Self::to_bytes)'s output.
    #[staticmethod]
    fn from_bytes(py: Python<'_>, data: &[u8]) -> PyResult<Self> {
        let policy: qpolicy::QuantumPolicy = postcard::from_bytes(data).map_err(value_error)?;
        Ok(Self::wrap(py, policy))
    }

    /// Agent `agent`'s trained quantum network of the finished run in `run_dir`, whichever
    /// learner trained it (the paper's loop, QMACN, VDN, QMIX, IPPO, MAPPO): its configuration,
    /// input size and final parameters (`drone_run::trained_quantum_actor`). A network shared
    /// by the agents (`train.share_parameters`) takes the observation followed by the agent's
    /// one-hot.
    #[staticmethod]
    #[pyo3(signature = (run_dir, agent = 0))]
    fn from_run(py: Python<'_>, run_dir: PathBuf, agent: usize) -> PyResult<Self> {
        let policy = py
            .detach(|| drone_run::trained_quantum_actor(&run_dir, agent))
            .map_err(actor_error)?
            .policy;
        Ok(Self::wrap(py, policy))
    }

    /// The circuit with this policy's angles as OpenQASM (`qdevice::export_qasm`, as
    /// `cargo xtask export`): `device` `None` for the logical circuit (the paper's gates on
    /// `q[0…A−1]`), or a device (a shipped name or a calibration file's path) for its native
    /// gates on the physical qubits; `format` `"qasm3"` or `"qasm2"`; `obs` one observation (length `D`) baked in as
    /// concrete angles, or `None` for OpenQASM 3's `input float[64] x<i>` (OpenQASM 2.0 needs
    /// it). Logical qubit `k` is measured into `c[k]`.
    #[pyo3(signature = (device = None, format = "qasm3", obs = None))]
    fn to_qasm(
        &self,
        py: Python<'_>,
        device: Option<&str>,
        format: &str,
        obs: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
    ) -> PyResult<String> {
        let version = match format {
            "qasm3" => QasmVersion::V3,
            "qasm2" => QasmVersion::V2,
            other => {
                return Err(value_error(format!(
                    "format {other:?}: expected \"qasm3\" or \"qasm2\""
                )));
            }
        };
        let device = device.map(named_device).transpose()?;
        let obs: Option<Vec<f64>> = obs.map(|o| o.as_array().to_vec());
        let policy = self.synced(py)?;
        let request = QasmRequest {
            version,
            device: device.as_ref(),
            obs: obs.as_deref(),
        };
        py.detach(|| qdevice::export_qasm(policy.circuit(), policy.params(), &request))
            .map_err(export_error)
    }

    /// qsim's `⟨Z_k⟩` of the circuit at `obs` (`B × D`; the result `B × A`, logical qubit
    /// `k` in column `k`): the state vector when `device` is `None`, else the native circuit
    /// on the device (a shipped name or a calibration path) under Qiskit Aer's noise model
    /// with its readout error, at the physical qubit [`to_qasm`](Self::to_qasm) measures
    /// qubit `k` on (`qdevice::expvals`); `idle` `"thermal"` adds the relaxation of idle
    /// qubits over the native circuit's as-late-as-possible schedule
    /// (`qdevice::IdleNoise::Thermal`; default `"none"`); `readout` `"asymmetric"` reads out
    /// with the calibration's `P(1|0)`, `P(0|1)` per qubit instead of Aer's symmetric
    /// `readout_error` (`qdevice::ReadoutModel::Asymmetric`; default `"aer"`).
    #[pyo3(signature = (obs, device = None, idle = "none", readout = "aer"))]
    fn expvals<'py>(
        &self,
        py: Python<'py>,
        obs: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
        device: Option<&str>,
        idle: &str,
        readout: &str,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (obs, batch) = flat_rows(&obs, "obs")?;
        let idle = match idle {
            "none" => qdevice::IdleNoise::None,
            "thermal" => qdevice::IdleNoise::Thermal,
            other => {
                return Err(value_error(format!(
                    "idle {other:?}: expected \"none\" or \"thermal\""
                )));
            }
        };
        let readout = match readout {
            "aer" => qdevice::ReadoutModel::Aer,
            "asymmetric" => qdevice::ReadoutModel::Asymmetric,
            other => {
                return Err(value_error(format!(
                    "readout {other:?}: expected \"aer\" or \"asymmetric\""
                )));
            }
        };
        let device = device.map(named_device).transpose()?;
        let policy = self.synced(py)?;
        let z = py
            .detach(|| {
                qdevice::expvals_with(
                    policy.circuit(),
                    policy.params(),
                    &obs,
                    batch,
                    device.as_ref(),
                    (idle, readout),
                )
            })
            .map_err(export_error)?;
        PyArray1::from_vec(py, z)
            .reshape([batch, policy.action_count()])
            .map_err(value_error)
    }

    /// The values `forward` gives for the readouts `z` (`B × A`, e.g. `⟨Z⟩` from another
    /// simulator): the head applied to them.
    fn values_from_expval<'py>(
        &self,
        py: Python<'py>,
        z: PyArrayLikeDyn<'py, f64, AllowTypeChange>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (z, batch) = flat_rows(&z, "z")?;
        let policy = self.synced(py)?;
        let values = policy.values_from_expval(&z, batch).map_err(policy_error)?;
        PyArray1::from_vec(py, values)
            .reshape([batch, policy.action_count()])
            .map_err(value_error)
    }

    /// Pickling (and so `copy.deepcopy`, `torch.save`) goes through
    /// [`to_bytes`](Self::to_bytes).
    fn __reduce__<'py>(
        slf: &Bound<'py, Self>,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyAny>, (Bound<'py, PyBytes>,))> {
        let bytes = slf.borrow().to_bytes(py)?;
        Ok((slf.get_type().getattr("from_bytes")?, (bytes,)))
    }
}

impl QuantumPolicy {
    /// The Python object of `policy`, its parameters copied into a new numpy array.
    fn wrap(py: Python<'_>, policy: qpolicy::QuantumPolicy) -> Self {
        let params = PyArray1::from_slice(py, policy.params()).unbind();
        QuantumPolicy {
            policy,
            params,
            last_forward: None,
        }
    }

    /// The Rust policy with this object's current parameters.
    fn synced(&self, py: Python<'_>) -> PyResult<qpolicy::QuantumPolicy> {
        let mut policy = self.policy.clone();
        let own = self.params.bind(py).readonly();
        let values = own.as_array().to_vec();
        policy.set_params(&values).map_err(policy_error)?;
        Ok(policy)
    }

    /// Copy `params` (or this policy's array) into the Rust policy before a call.
    fn load_params(
        &mut self,
        py: Python<'_>,
        params: Option<PyArrayLike1<'_, f64, AllowTypeChange>>,
    ) -> PyResult<()> {
        let result = match &params {
            Some(p) => match p.as_slice() {
                Ok(s) => self.policy.set_params(s),
                Err(_) => self.policy.set_params(&p.as_array().to_vec()),
            },
            None => {
                let own = self.params.bind(py).readonly();
                match own.as_slice() {
                    Ok(s) => self.policy.set_params(s),
                    Err(_) => self.policy.set_params(&own.as_array().to_vec()),
                }
            }
        };
        result.map_err(policy_error)
    }
}

/// A `B × n` array as a row-major vector and `B` (a copy, so the GIL can be released while
/// the policy reads it). The policy checks `n` against its dimensions.
fn flat_rows(
    a: &PyArrayLikeDyn<'_, f64, AllowTypeChange>,
    name: &str,
) -> PyResult<(Vec<f64>, usize)> {
    let shape = a.shape();
    if shape.len() != 2 {
        return Err(value_error(format!(
            "`{name}` must be a 2-D array (batch × features), got shape {shape:?}"
        )));
    }
    Ok((a.as_array().iter().copied().collect(), shape[0]))
}

/// A shipped device by name or a calibration file by path (`ValueError` naming the shipped
/// ones otherwise).
fn named_device(name: &str) -> PyResult<qdevice::Device> {
    qdevice::named_or_path(name).map_err(value_error)
}

/// Whether two slices hold the same `f64` bit patterns.
fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}
