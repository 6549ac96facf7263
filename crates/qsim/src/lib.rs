//! # qsim — a batched state-vector and density-matrix simulator for small parametrised circuits
//!
//! **What it is.** A simulator of `n`-qubit pure states (1 ≤ n ≤ [`MAX_QUBITS`]) under the
//! gates RX RY RZ U3 H X Y Z S T CNOT CZ CRX CRY CRZ CU3 SWAP, run on a whole batch of
//! samples at once, with Pauli-Z readout, finite-shot sampling and three ways to
//! differentiate (adjoint, parameter shift, finite difference) in vector–Jacobian form; and
//! of mixed states ([`DensitySimulator`], and [`TransferSimulator`] in the real
//! Pauli-transfer form, two to three times faster) under the same gates plus one-qubit noise
//! channels ([`Channel`]: depolarizing, amplitude and phase damping, bit and phase flip,
//! PennyLane's conventions) and the two-qubit depolarizing channel ([`PairChannel`], Qiskit
//! Aer's `depolarizing_error(λ, 2)`) placed in the circuit,
//! with readout error ([`Readout`]), shots
//! from the noisy distribution and the same three gradient methods (the adjoint in the
//! Heisenberg picture). It is the engine behind `qpolicy`'s quantum policy.
//!
//! **What it is not.** Not a general quantum SDK: no mid-circuit measurement, no noise on
//! more than two qubits, no observables other than `Z_k`. It knows nothing about
//! drones, reinforcement learning or files, and depends on no other workspace crate.
//!
//! **Qubit order.** Qubit 0 is the **most significant** bit of the basis index, as in
//! TorchQuantum and PennyLane: `|q0 q1 … q_{n−1}⟩` has index `Σ_k q_k 2^{n−1−k}`, and a
//! one-qubit gate `U` on wire `k` acts as `I^{⊗k} ⊗ U ⊗ I^{⊗(n−k−1)}` (tested with a
//! Kronecker-product assertion). Two-qubit gate matrices list their first wire (the
//! control, for controlled gates) as the more significant bit.
//!
//! **Gate conventions** (Qiskit / TorchQuantum): see [`GateKind`]; in particular
//! `U3(θ, φ, λ) = [[cos θ/2, −e^{iλ} sin θ/2], [e^{iφ} sin θ/2, e^{i(φ+λ)} cos θ/2]]`.
//!
//! **Invariants it owns.** Every fast kernel agrees with the dense reference path
//! ([`mod@reference`]) on random states; the three gradient methods agree with each other and
//! with PennyLane's reference cases; after [`Simulator::new`] no call allocates; results
//! are bit-identical on every x86-64 (no runtime CPU dispatch; every fused multiply-add is an
//! explicit, correctly rounded `mul_add`, never a compiler contraction); bad input is a
//! [`QsimError`], never a panic.
//!
//! **Precision.** [`Simulator`] computes in `f64`; [`Simulator32`] (= `SimulatorIn<f32>`) runs
//! the same kernels in `f32` — about twice the lanes per instruction — with parameters, inputs,
//! `⟨Z⟩` and gradients still `f64` at the API (see [`Real`]). The density-matrix simulators are
//! `f64` only.
//!
//! ## API summary
//!
//! ```text
//! Circuit::new(n_qubits) -> Result<Circuit>            // slot counts derived from use
//! Circuit::with_slots(n_qubits, n_params, n_inputs)    // slot counts declared, checked
//! circuit.push(kind, &wires, &angles)? / .rx(w, a)? .ry .rz .u3(w, θ, φ, λ)? .h .fixed
//!        .cnot(c, t)? .cz .crx(c, t, a)? .cry .crz .cu3(c, t, θ, φ, λ)? .swap(a, b)?
//! Angle::Param(i) | Angle::Input { index, scale } | Angle::Const(v)
//! circuit.n_qubits() / n_params() / n_inputs() / ops() / gates(params, input_row)
//!
//! Simulator::new(&circuit, max_batch) -> Result<Simulator>   // all buffers allocated here
//! Simulator32::new(&circuit, max_batch)                  // the same, f32 kernels
//! // every simulator implements the one trait `Simulate` (use qsim::Simulate):
//! let b = Batch::new(params, inputs /*batch×n_inputs*/, batch);
//! sim.forward(b, expval /*batch×n_qubits*/)?
//! sim.backward(d_expval, grad_params /* += */, Some(grad_inputs) /* = */)?  // adjoint
//! sim.vjp(GradMethod::{Adjoint | ParameterShift | FiniteDifference{step}}, b,
//!         Vjp { d_expval, expval, grad_params /* += */, grad_inputs /* = */ })?
//! sim.forward_each(Batch::new(params /*batch×n_params*/, inputs, batch), expval)?
//!                                                        // one parameter set per sample
//! sim.sample_expval_z(shots, &mut rng, out)?             // after forward (multinomial)
//! sim.sample_expval_z_of(sample, shots, &mut rng, row)?  // one sample, its own stream
//! sim.vjp_parameter_shift_shots(shots, &mut rng, b, Vjp { … })?  // every shifted circuit sampled
//! sim.set_readout(&Readout::uniform(n, r)?)?             // measured ⟨Z⟩ = (1 − 2r)⟨Z⟩
//! sim.state(sample)? / sim.state_into(sample, re, im)?   // after forward
//!
//! circuit.channel(wire, Channel::Depolarizing(p))?       // noise after the gates so far
//! circuit.pair_channel(a, b, PairChannel::Depolarizing(λ))? // two-qubit (both density simulators)
//! DensitySimulator::new(&circuit, max_batch)?            // same calls as Simulator, plus
//! TransferSimulator::new(&circuit, max_batch)?           // the same, Pauli-transfer form
//! dm.density(sample)? / dm.density_into(sample, re, im)? // ρ, row-major 2^n × 2^n
//!
//! Gate::new(kind, &wires, &angles)?.matrix()             // dense gate matrix
//! StateBatch::new(n, batch)?.apply(&gate)?               // one fast kernel at a time
//! reference::{expand, apply, run, run_gates, expval_z, kron_all}   // dense oracle
//! reference::{run_density, expval_z_density}            // dense Kraus-sum oracle
//! ```
//!
//! ## How it is fast
//!
//! Samples are processed in blocks of up to 64 that fit in L1 cache (16 KiB of state per
//! block); inside a block amplitude `a` of sample `l` sits at `a·w + l` in separate real and
//! imaginary arrays, so every gate's inner loop runs over the block's samples with unit
//! stride and vectorises (SSE2, the x86-64 baseline, or whatever `target-cpu` the build
//! fixes: no runtime CPU dispatch). Gate matrices that do not depend on the sample are
//! computed once per call, and not at all when the parameters are bit-for-bit those of the
//! previous unshifted call (a policy's acting step, its training step on the same weights,
//! a target network between syncs); encoder rotations store
//! per-sample `cos, sin` of the half angle, computed with a branch-free vectorisable
//! `sin_cos`, read through a lane transform that checks the coefficient arrays' length once per
//! lane loop (a per-lane bounds check in a closure costs ~20 % of a Q-policy pass). The
//! forward pass keeps the final states and all gate coefficients; the adjoint
//! sweep (one pass per gate: un-apply to ψ and λ and accumulate) reuses them. Rotations use
//! their generator (`∂R/∂θ = −(i/2) G R`: one accumulator) and U3 its decomposition
//! `P(φ)·RY(θ)·P(λ)` (four accumulators instead of a full 2×2 overlap). An encoder rotation
//! followed on its wire by a trainable U3 is applied in the same pass as the U3. With a
//! single sample, runs of consecutive amplitudes play the role of the batch lanes so the
//! loops still vectorise. `⟨Z_k⟩` for all `k` takes one pass over the amplitudes.
//!
//! The density-matrix simulator stores ρ vectorised as a `2n`-qubit state (row index the
//! high bits) and runs the same kernels on it: `U` on the row wire, `Ū` on the column wire;
//! channels act in closed form on their wire's 2×2 blocks; its adjoint keeps the state after
//! every parameterised gate on a tape per block of samples (see the `density` module of
//! `simulator`). Cost: `4^n` entries per sample, about 50× the state vector at 4 qubits.
//!
//! Examples: `bell_state`, `gradient`, `shots`, and `check_reference FILE.json` (checks a
//! file of PennyLane reference cases, noiseless or noisy, and prints one JSON line).
//!
//! ```
//! use qsim::{Angle, Batch, Circuit, GradMethod, Simulate, Simulator, Vjp};
//! // RX(θ) on |0⟩: ⟨Z⟩ = cos θ, d⟨Z⟩/dθ = −sin θ.
//! let mut c = Circuit::new(1)?;
//! c.rx(0, Angle::Param(0))?;
//! let mut sim = Simulator::new(&c, 1)?;
//! let (theta, mut z, mut g) = (0.3, [0.0], [0.0]);
//! let out = Vjp { d_expval: &[1.0], expval: &mut z, grad_params: &mut g, grad_inputs: None };
//! sim.vjp(GradMethod::Adjoint, Batch::new(&[theta], &[], 1), out)?;
//! assert!((z[0] - theta.cos()).abs() < 1e-15);
//! assert!((g[0] + theta.sin()).abs() < 1e-15);
//! # Ok::<(), qsim::QsimError>(())
//! ```

#![warn(missing_docs)]
#![allow(clippy::needless_range_loop)]

mod channel;
mod circuit;
mod complex;
mod error;
mod fastmath;
mod gate;
mod kernels;
mod real;
pub mod reference;
mod shots;
mod simulator;
mod state;

pub use channel::{Channel, PairChannel, PlacedChannel, PlacedPairChannel, Readout};
pub use circuit::{Angle, Circuit, Op};
pub use complex::{Complex, Matrix};
pub use error::QsimError;
pub use gate::{Gate, GateKind};
pub use real::Real;
pub use simulator::{
    Batch, DensitySimulator, GradMethod, Simulate, Simulator, Simulator32, SimulatorIn,
    TransferSimulator, Vjp,
};
pub use state::{StateBatch, StateVector};

/// The largest supported qubit count (one 24-qubit state takes 256 MiB).
pub const MAX_QUBITS: usize = 24;

/// The largest qubit count of the density-matrix simulators (one 12-qubit density matrix
/// takes 256 MiB complex, 128 MiB as a Pauli vector).
pub const MAX_DENSITY_QUBITS: usize = 12;
