//! A logical circuit simulated on a device: compiled to native gates ([`crate::compile`]),
//! lowered to qsim with Aer's noise after every native gate ([`crate::noise`]), run on one of
//! qsim's density engines ([`DeviceEngine`]: the Pauli-transfer form by default, the complex
//! density matrix for cross-checks — both exact, equal to rounding, shots included), and
//! read out per logical qubit at its measured physical qubit with the readout error. Parameters, inputs, `⟨Z⟩` and gradients are the logical circuit's:
//! [`DeviceSimulator::vjp`] and [`DeviceSimulator::backward`] run qsim's gradient methods on
//! the native slots and scatter them back by the chain rule.
//!
//! Either readout model (Aer's symmetric `a = b`, or the snapshot's asymmetric `a = P(1|0)`,
//! `b = P(0|1)`) is qsim's own [`Readout`] on the measured positions: exact values are
//! `(1 − a − b)·⟨Z⟩ + (b − a)`, gradients carry the factor, and shots flip each measured bit
//! as a device would ([`DeviceSimulator::sample_expval_z`]).

use qsim::{
    Batch, Circuit, DensitySimulator, GradMethod, Readout, Simulate, TransferSimulator, Vjp,
};

use crate::noise::{ReadoutModel, add_gate_noise, readout_affine, readout_probabilities};
use crate::{Device, DeviceError, LayoutChoice, Lowered, NativeCircuit, compile};

/// A circuit compiled for a device, with its noise model.
#[derive(Debug, Clone)]
pub struct DeviceCircuit {
    /// The native circuit (layout, gates, measured positions).
    pub native: NativeCircuit,
    /// Its qsim form with Aer's channels (none when built without noise).
    pub lowered: Lowered,
    /// Per logical qubit: `(scale, offset)` of the readout, `(1, 0)` without noise.
    pub readout: Vec<(f64, f64)>,
    /// Per logical qubit, the readout error probabilities `(P(1|0), P(0|1))` (equal under
    /// [`ReadoutModel::Aer`]; `(0, 0)` without noise): qsim's [`Readout`] on the measured
    /// positions, so exact values, gradients and every shot's bits see the same readout.
    pub readout_error: Vec<(f64, f64)>,
}

fn qsim_err(e: qsim::QsimError) -> DeviceError {
    DeviceError::Simulator(e.to_string())
}

impl DeviceCircuit {
    /// `logical` (gates only) on `device`; with `noise = Some(readout)`, Aer's gate noise
    /// and that readout model; with `None`, the native circuit alone.
    pub fn new(
        logical: &Circuit,
        device: &Device,
        layout: &LayoutChoice,
        noise: Option<ReadoutModel>,
    ) -> Result<DeviceCircuit, DeviceError> {
        let native = compile(logical, device, layout)?;
        let layout_qubits = native.layout.clone();
        let lowered = if noise.is_some() {
            native.lower_with(&mut |op, c| add_gate_noise(c, op, &layout_qubits, device))?
        } else {
            native.lower()?
        };
        let measured = native.measured_physical();
        let readout = measured
            .iter()
            .map(|&q| noise.map_or((1.0, 0.0), |m| readout_affine(device, q, m)))
            .collect();
        let readout_error = measured
            .iter()
            .map(|&q| noise.map_or((0.0, 0.0), |m| readout_probabilities(device, q, m)))
            .collect();
        Ok(DeviceCircuit {
            native,
            lowered,
            readout,
            readout_error,
        })
    }

    /// Number of logical qubits (= measured values per sample).
    pub fn n_qubits(&self) -> usize {
        self.readout.len()
    }
}

/// Which of qsim's density engines a [`DeviceSimulator`] runs. Both simulate the same
/// channels exactly (forward, the three gradient methods, shots); they differ in speed only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeviceEngine {
    /// `qsim::TransferSimulator`, the real Pauli-transfer form (the two-qubit depolarizing
    /// channel folded into the pass of its gate): several times faster; what policies use.
    #[default]
    Transfer,
    /// `qsim::DensitySimulator`, complex density matrices: the cross-check.
    Density,
}

/// The engine itself.
#[derive(Debug, Clone)]
enum Engine {
    Transfer(Box<TransferSimulator>),
    Density(Box<DensitySimulator>),
}

impl Engine {
    fn new(kind: DeviceEngine, c: &Circuit, max_batch: usize) -> Result<Engine, qsim::QsimError> {
        Ok(match kind {
            DeviceEngine::Transfer => {
                Engine::Transfer(Box::new(TransferSimulator::new(c, max_batch)?))
            }
            DeviceEngine::Density => {
                Engine::Density(Box::new(DensitySimulator::new(c, max_batch)?))
            }
        })
    }

    fn sim(&mut self) -> &mut dyn Simulate {
        match self {
            Engine::Transfer(s) => s.as_mut(),
            Engine::Density(s) => s.as_mut(),
        }
    }

    fn max_batch(&self) -> usize {
        match self {
            Engine::Transfer(s) => s.max_batch(),
            Engine::Density(s) => s.max_batch(),
        }
    }
}

/// Runs a [`DeviceCircuit`] on one of qsim's density engines in logical terms.
#[derive(Debug, Clone)]
pub struct DeviceSimulator {
    circuit: DeviceCircuit,
    sim: Engine,
    engine: DeviceEngine,
    z: Vec<f64>,
    d: Vec<f64>,
    g: Vec<f64>,
    /// Native parameter rows of [`DeviceSimulator::forward_each`].
    lanes: Vec<f64>,
    /// Batch of the last forward pass (0: none).
    last_batch: usize,
}

impl DeviceSimulator {
    /// A simulator for batches of up to `max_batch` samples on the default engine
    /// ([`DeviceEngine::Transfer`]).
    pub fn new(circuit: DeviceCircuit, max_batch: usize) -> Result<DeviceSimulator, DeviceError> {
        DeviceSimulator::with_engine(circuit, max_batch, DeviceEngine::default())
    }

    /// A simulator for batches of up to `max_batch` samples on `engine`.
    pub fn with_engine(
        circuit: DeviceCircuit,
        max_batch: usize,
        engine: DeviceEngine,
    ) -> Result<DeviceSimulator, DeviceError> {
        let mut sim = Engine::new(engine, &circuit.lowered.circuit, max_batch).map_err(qsim_err)?;
        let n = circuit.native.layout.len();
        let np = circuit.lowered.slots.len();
        let (mut up, mut down) = (vec![0.0; n], vec![0.0; n]);
        for (k, &(a, b)) in circuit.readout_error.iter().enumerate() {
            up[circuit.native.measure[k]] = a;
            down[circuit.native.measure[k]] = b;
        }
        sim.sim()
            .set_readout(&Readout::asymmetric(&up, &down).map_err(qsim_err)?)
            .map_err(qsim_err)?;
        Ok(DeviceSimulator {
            circuit,
            sim,
            engine,
            z: vec![0.0; max_batch * n],
            d: vec![0.0; max_batch * n],
            g: vec![0.0; np],
            lanes: Vec::new(),
            last_batch: 0,
        })
    }

    /// The compiled circuit.
    pub fn circuit(&self) -> &DeviceCircuit {
        &self.circuit
    }

    /// The engine it runs on.
    pub fn engine(&self) -> DeviceEngine {
        self.engine
    }

    /// The largest batch a call may hold.
    pub fn max_batch(&self) -> usize {
        self.sim.max_batch()
    }

    /// Checks the parameter count, the batch size and the length of `expval`.
    fn check_call(&self, params: usize, batch: usize, expval: usize) -> Result<(), DeviceError> {
        let want = self.circuit.lowered.n_logical_params;
        let n = self.circuit.n_qubits();
        if params != want {
            return Err(DeviceError::Simulator(format!(
                "{params} parameters given, the circuit has {want}"
            )));
        }
        if batch * n > self.z.len() || expval != batch * n {
            return Err(DeviceError::Simulator(format!(
                "batch {batch} (at most {}) needs {} values, {expval} given",
                self.sim.max_batch(),
                batch * n
            )));
        }
        Ok(())
    }

    /// Measured `⟨Z_k⟩` of every logical qubit `k` from one sample's values at the positions.
    fn read_row(&self, at_positions: &[f64], out: &mut [f64]) {
        for (o, &at) in out.iter_mut().zip(&self.circuit.native.measure) {
            *o = at_positions[at];
        }
    }

    /// [`Self::read_row`] for the first `batch` samples of `z` into `expval`.
    fn read_out(&self, batch: usize, expval: &mut [f64]) {
        let n = self.circuit.n_qubits();
        for b in 0..batch {
            let row = &self.z[b * n..(b + 1) * n];
            self.read_row(row, &mut expval[b * n..(b + 1) * n]);
        }
    }

    /// `∂L/∂⟨Z⟩` at the positions (`self.d`) from `∂L/∂⟨Z_k⟩_measured`.
    fn scatter_d(&mut self, batch: usize, d_expval: &[f64]) {
        let n = self.circuit.n_qubits();
        for b in 0..batch {
            self.d[b * n..(b + 1) * n].fill(0.0);
            for (k, &at) in self.circuit.native.measure.iter().enumerate() {
                self.d[b * n + at] = d_expval[b * n + k];
            }
        }
    }

    /// Forward pass: `params` (logical), `inputs` (`batch × n_inputs`), measured `⟨Z⟩` into
    /// `expval` (`batch × n`). Kept for [`Self::backward`] and the shot estimates.
    pub fn forward(
        &mut self,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        expval: &mut [f64],
    ) -> Result<(), DeviceError> {
        self.last_batch = 0;
        self.check_call(params.len(), batch, expval.len())?;
        let native = self.circuit.lowered.native_params(params)?;
        let n = self.circuit.n_qubits();
        self.sim
            .sim()
            .forward(Batch::new(&native, inputs, batch), &mut self.z[..batch * n])
            .map_err(qsim_err)?;
        self.read_out(batch, expval);
        self.last_batch = batch;
        Ok(())
    }

    /// [`Self::forward`] with one logical parameter row per sample (`params`: `batch ×
    /// n_params`), bit for bit one `forward` of batch 1 each (qsim's `forward_each`); no
    /// gradient may follow, shot estimates may.
    pub fn forward_each(
        &mut self,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        expval: &mut [f64],
    ) -> Result<(), DeviceError> {
        self.last_batch = 0;
        let np = self.circuit.lowered.n_logical_params;
        if params.len() != batch * np {
            return Err(DeviceError::Simulator(format!(
                "{} parameters given for {batch} rows of {np}",
                params.len()
            )));
        }
        self.check_call(np, batch, expval.len())?;
        self.lanes.clear();
        for row in params.chunks_exact(np.max(1)).take(batch) {
            let native = self.circuit.lowered.native_params(&row[..np])?;
            self.lanes.extend_from_slice(&native);
        }
        let n = self.circuit.n_qubits();
        self.sim
            .sim()
            .forward_each(
                Batch::new(&self.lanes, inputs, batch),
                &mut self.z[..batch * n],
            )
            .map_err(qsim_err)?;
        self.read_out(batch, expval);
        self.last_batch = batch;
        Ok(())
    }

    /// The adjoint sweep after [`Self::forward`] (its batch): **adds** `∂L/∂params` into
    /// `grad_params` (logical) and, when given, **overwrites** `grad_inputs` with `∂L/∂x`.
    pub fn backward(
        &mut self,
        d_expval: &[f64],
        grad_params: &mut [f64],
        grad_inputs: Option<&mut [f64]>,
    ) -> Result<(), DeviceError> {
        let batch = self.last_batch;
        if batch == 0 {
            return Err(DeviceError::Simulator("backward without a forward".into()));
        }
        self.check_call(grad_params.len(), batch, d_expval.len())?;
        self.scatter_d(batch, d_expval);
        self.g.fill(0.0);
        let n = self.circuit.n_qubits();
        self.sim
            .sim()
            .backward(&self.d[..batch * n], &mut self.g, grad_inputs)
            .map_err(qsim_err)?;
        self.circuit.lowered.scatter_grad(&self.g, grad_params);
        Ok(())
    }

    /// `⟨Z⟩` and the vector–Jacobian product `d_expval · ∂⟨Z⟩/∂(params, inputs)` by `method`
    /// (`grad_params` `+=`, `grad_inputs` `=`).
    #[allow(clippy::too_many_arguments)]
    pub fn vjp(
        &mut self,
        method: GradMethod,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        d_expval: &[f64],
        expval: &mut [f64],
        grad_params: &mut [f64],
        grad_inputs: Option<&mut [f64]>,
    ) -> Result<(), DeviceError> {
        self.last_batch = 0;
        self.check_call(params.len(), batch, expval.len())?;
        self.check_call(params.len(), batch, d_expval.len())?;
        self.check_call(grad_params.len(), batch, expval.len())?;
        let native = self.circuit.lowered.native_params(params)?;
        let n = self.circuit.n_qubits();
        self.scatter_d(batch, d_expval);
        self.g.fill(0.0);
        let out = Vjp {
            d_expval: &self.d[..batch * n],
            expval: &mut self.z[..batch * n],
            grad_params: &mut self.g,
            grad_inputs,
        };
        self.sim
            .sim()
            .vjp(method, Batch::new(&native, inputs, batch), out)
            .map_err(qsim_err)?;
        self.circuit.lowered.scatter_grad(&self.g, grad_params);
        self.read_out(batch, expval);
        self.last_batch = batch;
        Ok(())
    }

    /// Parameter shift with every shifted native circuit estimated from its own `shots`
    /// (qsim's `vjp_parameter_shift_shots` on the native slots, scattered back to the logical
    /// parameters by the chain rule), as a device would compute the gradient: `b` holds the
    /// logical parameters and inputs, `out` is filled as by [`DeviceSimulator::vjp`], with
    /// `out.expval` the unshifted circuit's `shots`-shot estimate.
    pub fn vjp_parameter_shift_shots(
        &mut self,
        shots: u32,
        rng: &mut dyn rand::RngCore,
        b: Batch<'_>,
        out: Vjp<'_>,
    ) -> Result<(), DeviceError> {
        self.last_batch = 0;
        let batch = b.batch;
        self.check_call(b.params.len(), batch, out.expval.len())?;
        self.check_call(b.params.len(), batch, out.d_expval.len())?;
        self.check_call(out.grad_params.len(), batch, out.expval.len())?;
        let native = self.circuit.lowered.native_params(b.params)?;
        let n = self.circuit.n_qubits();
        self.scatter_d(batch, out.d_expval);
        self.g.fill(0.0);
        let native_out = Vjp {
            d_expval: &self.d[..batch * n],
            expval: &mut self.z[..batch * n],
            grad_params: &mut self.g,
            grad_inputs: out.grad_inputs,
        };
        self.sim
            .sim()
            .vjp_parameter_shift_shots(shots, rng, Batch::new(&native, b.inputs, batch), native_out)
            .map_err(qsim_err)?;
        self.circuit.lowered.scatter_grad(&self.g, out.grad_params);
        self.read_out(batch, out.expval);
        self.last_batch = batch;
        Ok(())
    }

    /// `shots`-shot estimates of the measured `⟨Z_k⟩` of every sample of the last forward
    /// pass (`expval`: `batch × n`), drawn in sample order from `rng` (qsim's
    /// `sample_expval_z`: the joint outcome distribution, each measured bit flipped by its
    /// readout error).
    pub fn sample_expval_z(
        &mut self,
        shots: u32,
        rng: &mut dyn rand::RngCore,
        expval: &mut [f64],
    ) -> Result<(), DeviceError> {
        let batch = self.last_batch;
        let n = self.circuit.n_qubits();
        if batch == 0 || expval.len() != batch * n {
            return Err(DeviceError::Simulator(format!(
                "shots after a forward of batch {batch}: {} values given",
                expval.len()
            )));
        }
        for (b, row) in expval.chunks_exact_mut(n).enumerate() {
            self.sample_expval_z_of(b, shots, rng, row)?;
        }
        Ok(())
    }

    /// [`Self::sample_expval_z`] for sample `sample` alone (`out`: `n`), so the samples of
    /// one [`Self::forward_each`] can draw from generators of their own.
    pub fn sample_expval_z_of(
        &mut self,
        sample: usize,
        shots: u32,
        rng: &mut dyn rand::RngCore,
        out: &mut [f64],
    ) -> Result<(), DeviceError> {
        let n = self.circuit.n_qubits();
        if sample >= self.last_batch || out.len() != n {
            return Err(DeviceError::Simulator(format!(
                "shots of sample {sample} after a forward of batch {} ({} values given)",
                self.last_batch,
                out.len()
            )));
        }
        let mut at = vec![0.0; n];
        self.sim
            .sim()
            .sample_expval_z_of(sample, shots, rng, &mut at)
            .map_err(qsim_err)?;
        self.read_row(&at, out);
        Ok(())
    }
}
