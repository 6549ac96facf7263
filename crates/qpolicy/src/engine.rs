//! The simulator a [`crate::QuantumPolicy`] holds, behind one set of calls whichever it is:
//! qsim's state-vector (f64 or f32) or Pauli-transfer density-matrix simulator through
//! `qsim::Simulate`, or a device model (`qdevice::DeviceSimulator`).

use qdevice::DeviceSimulator;
use qsim::{Batch, Circuit, Readout, Simulate, Simulator, Simulator32, TransferSimulator, Vjp};
use rand_chacha::ChaCha8Rng;

use crate::PolicyError;
use crate::config::{Precision, QuantumConfig};

/// The simulator of a policy: state vector without channels (in f64, or f32 with `precision =
/// "f32"`), density matrix (in the Pauli-transfer form, the faster of qsim's two
/// density-matrix simulators) with them, or a device model (`[policy.quantum.device]`:
/// `qdevice`'s simulator of the native circuit on qsim's Pauli-transfer density simulator).
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)]
pub(crate) enum Engine {
    Sv(Simulator),
    Sv32(Simulator32),
    Dm(TransferSimulator),
    Device(Box<DeviceSimulator>),
}

impl Engine {
    /// The engine for `config`'s `circuit` with room for `batch` samples (the device
    /// compiled from the configuration).
    pub(crate) fn new(
        config: &QuantumConfig,
        circuit: &Circuit,
        batch: usize,
    ) -> Result<Engine, PolicyError> {
        if let Some(dev) = config.active_device() {
            let compiled = dev.compile(circuit)?.ok_or(PolicyError::InvalidConfig {
                field: "device.name",
                reason: "names no device",
            })?;
            return Ok(Engine::Device(Box::new(DeviceSimulator::new(
                compiled, batch,
            )?)));
        }
        let ro = Readout::uniform(circuit.n_qubits(), config.noise.readout)?;
        let mut e = if circuit.is_noisy() {
            Engine::Dm(TransferSimulator::new(circuit, batch)?)
        } else if config.precision == Precision::F32 {
            Engine::Sv32(Simulator32::new(circuit, batch)?)
        } else {
            Engine::Sv(Simulator::new(circuit, batch)?)
        };
        if let Some(sim) = e.sim()
            && (circuit.is_noisy() || !ro.is_off())
        {
            sim.set_readout(&ro)?;
        }
        Ok(e)
    }

    /// The same engine with room for `batch` samples (a device is not compiled again).
    pub(crate) fn resized(
        &self,
        config: &QuantumConfig,
        circuit: &Circuit,
        batch: usize,
    ) -> Result<Engine, PolicyError> {
        match self {
            Engine::Device(d) => Ok(Engine::Device(Box::new(DeviceSimulator::new(
                d.circuit().clone(),
                batch,
            )?))),
            _ => Engine::new(config, circuit, batch),
        }
    }

    /// The simulator held: a qsim simulator through qsim's one simulator API, or the device's.
    fn held(&mut self) -> Held<'_> {
        match self {
            Engine::Sv(s) => Held::Qsim(s),
            Engine::Sv32(s) => Held::Qsim(s),
            Engine::Dm(s) => Held::Qsim(s),
            Engine::Device(d) => Held::Device(d),
        }
    }

    /// The qsim simulator held (`None` for a device).
    fn sim(&mut self) -> Option<&mut dyn Simulate> {
        match self.held() {
            Held::Qsim(s) => Some(s),
            Held::Device(_) => None,
        }
    }

    pub(crate) fn max_batch(&self) -> usize {
        match self {
            Engine::Sv(s) => s.max_batch(),
            Engine::Sv32(s) => s.max_batch(),
            Engine::Dm(s) => s.max_batch(),
            Engine::Device(d) => d.max_batch(),
        }
    }

    /// `⟨Z⟩` (readout applied) of `b.batch` samples into `z`.
    pub(crate) fn forward(&mut self, b: Batch<'_>, z: &mut [f64]) -> Result<(), PolicyError> {
        match self.held() {
            Held::Qsim(s) => s.forward(b, z)?,
            Held::Device(d) => d.forward(b.params, b.inputs, b.batch, z)?,
        }
        Ok(())
    }

    /// [`Engine::forward`] with one parameter row per sample; no gradient may follow.
    pub(crate) fn forward_each(&mut self, b: Batch<'_>, z: &mut [f64]) -> Result<(), PolicyError> {
        match self.held() {
            Held::Qsim(s) => s.forward_each(b, z)?,
            Held::Device(d) => d.forward_each(b.params, b.inputs, b.batch, z)?,
        }
        Ok(())
    }

    /// `shots`-shot estimates of every sample of the pass held.
    pub(crate) fn sample(
        &mut self,
        shots: u32,
        rng: &mut ChaCha8Rng,
        z: &mut [f64],
    ) -> Result<(), PolicyError> {
        match self.held() {
            Held::Qsim(s) => s.sample_expval_z(shots, rng, z)?,
            Held::Device(d) => d.sample_expval_z(shots, rng, z)?,
        }
        Ok(())
    }

    /// [`Engine::sample`] of sample `i` alone.
    pub(crate) fn sample_of(
        &mut self,
        i: usize,
        shots: u32,
        rng: &mut ChaCha8Rng,
        row: &mut [f64],
    ) -> Result<(), PolicyError> {
        match self.held() {
            Held::Qsim(s) => s.sample_expval_z_of(i, shots, rng, row)?,
            Held::Device(d) => d.sample_expval_z_of(i, shots, rng, row)?,
        }
        Ok(())
    }

    /// The adjoint sweep after [`Engine::forward`].
    pub(crate) fn backward(
        &mut self,
        dz: &[f64],
        grad: &mut [f64],
        grad_obs: Option<&mut [f64]>,
    ) -> Result<(), PolicyError> {
        match self.held() {
            Held::Qsim(s) => s.backward(dz, grad, grad_obs)?,
            Held::Device(d) => d.backward(dz, grad, grad_obs)?,
        }
        Ok(())
    }

    /// Forward pass and gradient in one call by `method`.
    pub(crate) fn vjp(
        &mut self,
        method: qsim::GradMethod,
        b: Batch<'_>,
        out: Vjp<'_>,
    ) -> Result<(), PolicyError> {
        match self.held() {
            Held::Qsim(s) => s.vjp(method, b, out)?,
            Held::Device(d) => d.vjp(
                method,
                b.params,
                b.inputs,
                b.batch,
                out.d_expval,
                out.expval,
                out.grad_params,
                out.grad_inputs,
            )?,
        }
        Ok(())
    }

    /// Parameter shift with every shifted circuit estimated from its own shots (on a device:
    /// every shifted native circuit, its readout error included).
    pub(crate) fn vjp_shift_shots(
        &mut self,
        shots: u32,
        rng: &mut ChaCha8Rng,
        b: Batch<'_>,
        out: Vjp<'_>,
    ) -> Result<(), PolicyError> {
        match self.held() {
            Held::Qsim(s) => s.vjp_parameter_shift_shots(shots, rng, b, out)?,
            Held::Device(d) => d.vjp_parameter_shift_shots(shots, rng, b, out)?,
        }
        Ok(())
    }
}

/// What [`Engine::held`] hands out.
enum Held<'a> {
    Qsim(&'a mut dyn Simulate),
    Device(&'a mut DeviceSimulator),
}
