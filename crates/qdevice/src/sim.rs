//! A logical circuit simulated on a device: compiled to native gates ([`crate::compile`]),
//! lowered to qsim with Aer's noise after every native gate ([`crate::noise`]), run on qsim's
//! density-matrix simulator, and read out per logical qubit at its measured physical qubit
//! with the asymmetric readout error. Parameters, inputs, `⟨Z⟩` and gradients are the
//! logical circuit's: [`DeviceSimulator::vjp`] runs qsim's gradient methods on the native
//! slots and scatters them back by the chain rule.

use qsim::{Batch, Circuit, DensitySimulator, GradMethod, Simulate, Vjp};

use crate::noise::{ReadoutModel, add_gate_noise, readout_affine};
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
        let readout = native
            .measured_physical()
            .into_iter()
            .map(|q| noise.map_or((1.0, 0.0), |m| readout_affine(device, q, m)))
            .collect();
        Ok(DeviceCircuit {
            native,
            lowered,
            readout,
        })
    }
}

/// Runs a [`DeviceCircuit`] on qsim's density-matrix simulator in logical terms.
#[derive(Debug, Clone)]
pub struct DeviceSimulator {
    circuit: DeviceCircuit,
    sim: DensitySimulator,
    z: Vec<f64>,
    d: Vec<f64>,
    g: Vec<f64>,
}

impl DeviceSimulator {
    /// A simulator for batches of up to `max_batch` samples.
    pub fn new(circuit: DeviceCircuit, max_batch: usize) -> Result<DeviceSimulator, DeviceError> {
        let sim = DensitySimulator::new(&circuit.lowered.circuit, max_batch).map_err(qsim_err)?;
        let n = circuit.native.layout.len();
        let np = circuit.lowered.slots.len();
        Ok(DeviceSimulator {
            circuit,
            sim,
            z: vec![0.0; max_batch * n],
            d: vec![0.0; max_batch * n],
            g: vec![0.0; np],
        })
    }

    /// The compiled circuit.
    pub fn circuit(&self) -> &DeviceCircuit {
        &self.circuit
    }

    /// Checks the parameter count, the batch size and the length of `expval`.
    fn check_call(&self, params: &[f64], batch: usize, expval: usize) -> Result<(), DeviceError> {
        let want = self.circuit.lowered.n_logical_params;
        let n = self.circuit.readout.len();
        if params.len() != want {
            return Err(DeviceError::Simulator(format!(
                "{} parameters given, the circuit has {want}",
                params.len()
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

    /// Measured `⟨Z_k⟩` of every logical qubit `k` (`batch × n`) from the raw positions' values.
    fn read_out(&self, batch: usize, expval: &mut [f64]) {
        let n = self.circuit.readout.len();
        for b in 0..batch {
            for (k, &(s, o)) in self.circuit.readout.iter().enumerate() {
                let p = self.circuit.native.measure[k];
                expval[b * n + k] = s * self.z[b * n + p] + o;
            }
        }
    }

    /// Forward pass: `params` (logical), `inputs` (`batch × n_inputs`), measured `⟨Z⟩` into
    /// `expval` (`batch × n`).
    pub fn forward(
        &mut self,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        expval: &mut [f64],
    ) -> Result<(), DeviceError> {
        self.check_call(params, batch, expval.len())?;
        let native = self.circuit.lowered.native_params(params)?;
        let n = self.circuit.readout.len();
        self.sim
            .forward(Batch::new(&native, inputs, batch), &mut self.z[..batch * n])
            .map_err(qsim_err)?;
        self.read_out(batch, expval);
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
        self.check_call(params, batch, expval.len())?;
        self.check_call(params, batch, d_expval.len())?;
        self.check_call(grad_params, batch, expval.len())?;
        let native = self.circuit.lowered.native_params(params)?;
        let n = self.circuit.readout.len();
        // d⟨Z⟩_measured/d⟨Z⟩ = scale, at the measured position
        for b in 0..batch {
            self.d[b * n..(b + 1) * n].fill(0.0);
            for (k, &(s, _)) in self.circuit.readout.iter().enumerate() {
                self.d[b * n + self.circuit.native.measure[k]] = s * d_expval[b * n + k];
            }
        }
        self.g.fill(0.0);
        let out = Vjp {
            d_expval: &self.d[..batch * n],
            expval: &mut self.z[..batch * n],
            grad_params: &mut self.g,
            grad_inputs,
        };
        self.sim
            .vjp(method, Batch::new(&native, inputs, batch), out)
            .map_err(qsim_err)?;
        self.circuit.lowered.scatter_grad(&self.g, grad_params);
        self.read_out(batch, expval);
        Ok(())
    }
}
