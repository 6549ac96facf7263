//! The one API of every simulator: [`Simulate`], its argument structs [`Batch`] and [`Vjp`],
//! and what every simulator shares behind it — argument checks, readout error, the
//! parameter-shift and finite-difference drivers, shot sampling — written once over the
//! private [`Engine`] hooks each simulator implements.

use super::COp;
use crate::channel::Readout;
use crate::circuit::{Angle, Circuit};
use crate::error::QsimError;
use crate::gate::GateKind;
use crate::shots;
use crate::simulator::GradMethod;

/// `(gate, angle, delta)`: `delta` added to one angle occurrence of one gate (parameter
/// shift), or `None`.
pub(crate) type Shift = Option<(usize, usize, f64)>;

/// The inputs of one batched call: parameters, inputs (row-major `batch × n_inputs`) and the
/// batch size.
///
/// For [`Simulate::forward`] and the gradients `params` has length `n_params` (one set for the
/// whole batch); for [`Simulate::forward_each`] it has `batch × n_params` (row `b` for
/// sample `b`).
#[derive(Debug, Clone, Copy)]
pub struct Batch<'a> {
    /// The circuit's parameters (see above for the length).
    pub params: &'a [f64],
    /// The inputs, row-major `batch × n_inputs`.
    pub inputs: &'a [f64],
    /// The number of samples.
    pub batch: usize,
}

impl<'a> Batch<'a> {
    /// A batch of `batch` samples.
    pub fn new(params: &'a [f64], inputs: &'a [f64], batch: usize) -> Batch<'a> {
        Batch {
            params,
            inputs,
            batch,
        }
    }
}

/// The slices of a vector–Jacobian product `L = Σ_b Σ_k d_expval[b·n+k] ⟨Z_k⟩_b`: what comes
/// in (`d_expval`, `batch × n_qubits`) and what goes out — `expval` (`batch × n_qubits`,
/// overwritten), `grad_params` (`n_params`, **added into**) and, when given, `grad_inputs`
/// (`batch × n_inputs`, **overwritten**).
#[derive(Debug)]
pub struct Vjp<'a> {
    /// `∂L/∂⟨Z⟩`, `batch × n_qubits`.
    pub d_expval: &'a [f64],
    /// `⟨Z⟩` of the call, `batch × n_qubits`.
    pub expval: &'a mut [f64],
    /// `∂L/∂θ` summed over the batch, added into.
    pub grad_params: &'a mut [f64],
    /// `∂L/∂x` per sample, overwritten (`None`: not computed).
    pub grad_inputs: Option<&'a mut [f64]>,
}

/// Work buffers of the parameter-shift and finite-difference drivers.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    e_tmp: Vec<f64>,
    f_a: Vec<f64>,
    f_b: Vec<f64>,
    g_tmp: Vec<f64>,
    pbuf: Vec<f64>,
    ibuf: Vec<f64>,
}

impl Scratch {
    /// Sized for `nb = max_batch · n_qubits` values and `nib = max_batch · n_inputs` inputs.
    pub(crate) fn new(nb: usize, max_batch: usize, n_params: usize, nib: usize) -> Scratch {
        Scratch {
            e_tmp: vec![0.0; nb],
            f_a: vec![0.0; max_batch],
            f_b: vec![0.0; max_batch],
            g_tmp: vec![0.0; max_batch],
            pbuf: vec![0.0; n_params],
            ibuf: vec![0.0; nib],
        }
    }
}

/// The parameter set each lane of `forward_each` last ran with, so a lane whose parameters
/// are bit-for-bit unchanged (a network between its training steps) keeps its uniform-gate
/// coefficients instead of recomputing them.
#[derive(Debug, Clone, Default)]
pub struct LaneCache {
    params: Vec<f64>,
    known: Vec<bool>,
}

impl LaneCache {
    /// Room for `max_batch` lanes of `n_params` parameters.
    pub(crate) fn new(max_batch: usize, n_params: usize) -> LaneCache {
        LaneCache {
            params: vec![0.0; max_batch * n_params],
            known: vec![false; max_batch],
        }
    }

    /// Whether lane `s` last ran with exactly `row`; if not, remembers `row` for it.
    pub(crate) fn hit(&mut self, s: usize, row: &[f64]) -> bool {
        let np = row.len();
        let mine = &mut self.params[s * np..(s + 1) * np];
        let same = mine
            .iter()
            .zip(row)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        if self.known[s] && same {
            return true;
        }
        mine.copy_from_slice(row);
        self.known[s] = true;
        false
    }
}

/// What each simulator supplies to [`Simulate`]'s shared methods (not nameable outside
/// `qsim`, so only `qsim`'s simulators implement [`Simulate`]).
pub trait Engine {
    /// The compiled gates (angle slots, kinds) the drivers shift.
    fn gates(&self) -> &[COp];
    /// The drivers' work buffers.
    fn scratch(&mut self) -> &mut Scratch;
    /// The readout error, writable.
    fn readout_mut(&mut self) -> &mut Readout;
    /// Scratch for `∂L/∂⟨Z⟩` scaled by the readout factors (`max_batch × n_qubits`).
    fn d_ro(&mut self) -> &mut Vec<f64>;
    /// Exact `⟨Z⟩` (no readout error) of `b` with `shift` applied; the simulator then holds
    /// this pass.
    fn run(&mut self, b: &Batch<'_>, shift: Shift, expval: &mut [f64]);
    /// [`Engine::run`] with one parameter set per sample (`b.params` is `batch × n_params`),
    /// unshifted, bit for bit what `run` gives each sample alone.
    fn run_each(&mut self, b: &Batch<'_>, expval: &mut [f64]);
    /// Whether the pass the simulator holds came from [`Engine::run_each`] (no adjoint).
    fn holds_each(&self) -> bool;
    /// Computes the gate coefficients of the unshifted `b` for [`Engine::adjoint`].
    fn prepare(&mut self, b: &Batch<'_>);
    /// The adjoint sweep with `d` (readout already applied): **adds** into `gp`,
    /// **overwrites** `gi`. With `expval`, first runs the forward pass prepared by
    /// [`Engine::prepare`] and writes its exact `⟨Z⟩` there; without, sweeps the pass held.
    fn adjoint(
        &mut self,
        batch: usize,
        d: &[f64],
        gp: &mut [f64],
        gi: Option<&mut [f64]>,
        expval: Option<&mut [f64]>,
    );
    /// The outcome distribution of `sample` of the pass held (in a buffer of the simulator's,
    /// to be consumed), and the readout error.
    fn distribution(&mut self, sample: usize) -> Result<(&mut [f64], &Readout), QsimError>;
}

/// The calls every `qsim` simulator answers — [`crate::Simulator`] and
/// [`crate::Simulator32`] (state vector), [`crate::DensitySimulator`] and
/// [`crate::TransferSimulator`] (density matrix, complex and Pauli-transfer form) — so that
/// code written once runs on any of them (`&mut dyn Simulate` or generic `S: Simulate`).
///
/// Results are bit-identical whichever way a simulator is called (through the trait object or
/// not), and every call checks its slices ([`QsimError`], never a panic).
pub trait Simulate: Engine {
    /// The circuit this simulator runs (channels included).
    fn circuit(&self) -> &Circuit;
    /// The largest batch a call may use.
    fn max_batch(&self) -> usize;
    /// The batch of the pass the simulator holds, if any.
    fn last_batch(&self) -> Option<usize>;
    /// The readout error applied to every `⟨Z⟩` this simulator returns (and to shots).
    fn readout(&self) -> &Readout;

    /// Number of qubits.
    fn n_qubits(&self) -> usize {
        self.circuit().n_qubits()
    }

    /// Sets the readout error: measured `⟨Z_k⟩ = (1 − a_k − b_k) ⟨Z_k⟩ + (b_k − a_k)` (`a_k =
    /// P(1|0)`, `b_k = P(0|1)`; `(1 − 2 r_k) ⟨Z_k⟩` when symmetric), shots flipped per bit.
    fn set_readout(&mut self, readout: &Readout) -> Result<(), QsimError> {
        let n = self.n_qubits();
        if readout.n_wires() != n {
            return Err(QsimError::ReadoutWires {
                got: readout.n_wires(),
                n_qubits: n,
            });
        }
        *self.readout_mut() = readout.clone();
        Ok(())
    }

    /// Runs the circuit on `b.batch` samples from `|0…0⟩` and writes `⟨Z_k⟩` of sample `i`
    /// into `expval[i * n_qubits + k]` (readout error applied). The final states and every
    /// gate coefficient are kept, so a following [`Simulate::backward`] does not redo this
    /// pass.
    fn forward(&mut self, b: Batch<'_>, expval: &mut [f64]) -> Result<(), QsimError> {
        check_inputs(self.circuit(), self.max_batch(), &b, 1)?;
        check_len("expval", expval.len(), b.batch * self.n_qubits())?;
        self.run(&b, None, expval);
        self.readout().apply(expval);
        Ok(())
    }

    /// [`Simulate::forward`] with one parameter set per sample: `b.params` is row-major
    /// `batch × n_params`, and sample `i` runs with row `i` — bit for bit what
    /// `forward(Batch::new(row_i, input_row_i, 1), …)` gives, in one call that fills the
    /// batch lanes (several networks of one architecture acting at once). The states are kept
    /// for [`Simulate::sample_expval_z`]; a gradient call after it is
    /// [`QsimError::NoAdjointAfterForwardEach`].
    fn forward_each(&mut self, b: Batch<'_>, expval: &mut [f64]) -> Result<(), QsimError> {
        check_inputs(self.circuit(), self.max_batch(), &b, b.batch)?;
        check_len("expval", expval.len(), b.batch * self.n_qubits())?;
        self.run_each(&b, expval);
        self.readout().apply(expval);
        Ok(())
    }

    /// The adjoint backward sweep after [`Simulate::forward`] (same batch): given
    /// `d_expval[b * n_qubits + k] = ∂L/∂⟨Z_k⟩_b`, **adds** `∂L/∂θ` summed over the batch
    /// into `grad_params` (length `n_params`) and, when given, **overwrites** `grad_inputs`
    /// (row-major `batch × n_inputs`) with `∂L/∂x`. The pass held is left intact, so
    /// backward may be called again with another `d_expval`.
    fn backward(
        &mut self,
        d_expval: &[f64],
        grad_params: &mut [f64],
        grad_inputs: Option<&mut [f64]>,
    ) -> Result<(), QsimError> {
        let batch = self.last_batch().ok_or(QsimError::NoForward)?;
        if self.holds_each() {
            return Err(QsimError::NoAdjointAfterForwardEach);
        }
        let c = self.circuit();
        check_len("d_expval", d_expval.len(), batch * c.n_qubits())?;
        check_len("grad_params", grad_params.len(), c.n_params())?;
        if let Some(gi) = &grad_inputs {
            check_len("grad_inputs", gi.len(), batch * c.n_inputs())?;
        }
        let mut d_ro = std::mem::take(self.d_ro());
        let d = readout_scaled(self.readout(), d_expval, &mut d_ro);
        self.adjoint(batch, d, grad_params, grad_inputs, None);
        *self.d_ro() = d_ro;
        Ok(())
    }

    /// Forward pass plus gradient in one call, by any [`GradMethod`] (see [`Vjp`] for what is
    /// read and written). Afterwards the simulator holds the unshifted forward pass.
    fn vjp(&mut self, method: GradMethod, b: Batch<'_>, out: Vjp<'_>) -> Result<(), QsimError> {
        check_inputs(self.circuit(), self.max_batch(), &b, 1)?;
        check_vjp(self.circuit(), b.batch, &out)?;
        if let GradMethod::FiniteDifference { step } = method
            && !(step.is_finite() && step > 0.0)
        {
            return Err(QsimError::InvalidStep { step });
        }
        let Vjp {
            d_expval,
            expval,
            grad_params,
            grad_inputs,
        } = out;
        let mut d_ro = std::mem::take(self.d_ro());
        let d = readout_scaled(self.readout(), d_expval, &mut d_ro);
        let v = Vjp {
            d_expval: d,
            expval: &mut *expval,
            grad_params,
            grad_inputs,
        };
        let ran = match method {
            GradMethod::Adjoint => {
                self.prepare(&b);
                self.adjoint(b.batch, d, v.grad_params, v.grad_inputs, Some(v.expval));
                Ok(())
            }
            GradMethod::ParameterShift => numeric_vjp(self, None, &b, v),
            GradMethod::FiniteDifference { step } => numeric_vjp(self, Some(step), &b, v),
        };
        *self.d_ro() = d_ro;
        ran?;
        self.readout().apply(expval);
        Ok(())
    }

    /// [`GradMethod::ParameterShift`] as a device would run it: every shifted circuit is
    /// estimated from `shots` shots of its own (readout error included), and `out.expval` is a
    /// `shots`-shot estimate at the unshifted point. Deterministic for a given `rng` state.
    fn vjp_parameter_shift_shots(
        &mut self,
        shots: u32,
        rng: &mut dyn rand::RngCore,
        b: Batch<'_>,
        out: Vjp<'_>,
    ) -> Result<(), QsimError> {
        check_inputs(self.circuit(), self.max_batch(), &b, 1)?;
        check_vjp(self.circuit(), b.batch, &out)?;
        if shots == 0 {
            return Err(QsimError::ZeroShots);
        }
        let draw: Draw<'_> = Some((shots, &mut *rng));
        let Vjp {
            d_expval,
            expval,
            grad_params,
            grad_inputs,
        } = out;
        shift_vjp(self, &b, d_expval, grad_params, grad_inputs, draw)?;
        self.run(&b, None, expval);
        self.sample_expval_z(shots, rng, expval)
    }

    /// Finite-shot estimate of `⟨Z_k⟩` for every sample of the pass held: `shots` outcomes
    /// per sample drawn from its outcome distribution (joint over all qubits, as a device
    /// would return them; a multinomial by successive binomials, so the cost does not grow
    /// with `shots`), each shot's bits flipped by the readout error, the mean of `Z_k` written
    /// into `out[b * n_qubits + k]`. Deterministic for a given `rng` state; the samples draw
    /// in order, each as [`Simulate::sample_expval_z_of`].
    fn sample_expval_z(
        &mut self,
        shots: u32,
        rng: &mut dyn rand::RngCore,
        out: &mut [f64],
    ) -> Result<(), QsimError> {
        let batch = self.last_batch().ok_or(QsimError::NoForward)?;
        if shots == 0 {
            return Err(QsimError::ZeroShots);
        }
        let n = self.n_qubits();
        check_len("out", out.len(), batch * n)?;
        for (b, row) in out.chunks_exact_mut(n).enumerate() {
            self.sample_expval_z_of(b, shots, rng, row)?;
        }
        Ok(())
    }

    /// [`Simulate::sample_expval_z`] for one sample of the pass held (`out`: `n_qubits`), so
    /// the samples of one [`Simulate::forward_each`] can draw from generators of their own.
    fn sample_expval_z_of(
        &mut self,
        sample: usize,
        shots: u32,
        rng: &mut dyn rand::RngCore,
        out: &mut [f64],
    ) -> Result<(), QsimError> {
        if shots == 0 {
            return Err(QsimError::ZeroShots);
        }
        let n = self.n_qubits();
        check_len("out", out.len(), n)?;
        let (dist, readout) = self.distribution(sample)?;
        shots::sample_expval(dist, n, shots, readout, rng, out);
        Ok(())
    }
}

/// `Err(LengthMismatch)` unless `got == expected`.
pub(crate) fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), QsimError> {
    if got != expected {
        return Err(QsimError::LengthMismatch {
            what,
            expected,
            got,
        });
    }
    Ok(())
}

/// Checks `b` against `circuit` and `max_batch`: `sets` parameter sets (1, or `batch` for
/// [`Simulate::forward_each`]), inputs `batch × n_inputs`, every value finite.
fn check_inputs(
    circuit: &Circuit,
    max_batch: usize,
    b: &Batch<'_>,
    sets: usize,
) -> Result<(), QsimError> {
    if b.batch > max_batch {
        return Err(QsimError::BatchTooLarge {
            batch: b.batch,
            max_batch,
        });
    }
    let np = circuit.n_params();
    check_len("params", b.params.len(), sets * np)?;
    circuit.check_lengths(&b.params[..np.min(b.params.len())], b.inputs, b.batch)?;
    if b.params.iter().any(|x| !x.is_finite()) {
        return Err(QsimError::NonFinite { what: "params" });
    }
    if b.inputs.iter().any(|x| !x.is_finite()) {
        return Err(QsimError::NonFinite { what: "inputs" });
    }
    Ok(())
}

/// Checks the slices of a `vjp` call.
fn check_vjp(c: &Circuit, batch: usize, v: &Vjp<'_>) -> Result<(), QsimError> {
    let n = c.n_qubits();
    check_len("expval", v.expval.len(), batch * n)?;
    check_len("d_expval", v.d_expval.len(), batch * n)?;
    check_len("grad_params", v.grad_params.len(), c.n_params())?;
    if let Some(gi) = &v.grad_inputs {
        check_len("grad_inputs", gi.len(), batch * c.n_inputs())?;
    }
    Ok(())
}

/// `(batch, lanes per block, entries per sample)` of the pass held and `sample`: the offset of
/// its block, the block's width and its lane — or why there is none.
pub(crate) fn locate(
    last_batch: Option<usize>,
    lanes: usize,
    per_sample: usize,
    sample: usize,
) -> Result<(usize, usize, usize), QsimError> {
    let batch = last_batch.ok_or(QsimError::NoForward)?;
    if sample >= batch {
        return Err(QsimError::SampleOutOfRange { sample, batch });
    }
    let b0 = sample / lanes * lanes;
    let w = lanes.min(batch - b0);
    Ok((b0 * per_sample, w, sample - b0))
}

/// `d` scaled by the readout factors into `out` (the chain rule through `(1 − a − b) ⟨Z⟩ +
/// (b − a)`), or `d` itself when there is no readout error.
pub(crate) fn readout_scaled<'a>(ro: &Readout, d: &'a [f64], out: &'a mut [f64]) -> &'a [f64] {
    if ro.is_off() {
        return d;
    }
    let out = &mut out[..d.len()];
    out.copy_from_slice(d);
    ro.scale_derivatives(out);
    out
}

/// Optional shot estimation of every circuit a driver runs.
type Draw<'a> = Option<(u32, &'a mut dyn rand::RngCore)>;

/// `f_b = Σ_k d[b·n+k] e[b·n+k]`.
fn weighted(e: &[f64], d: &[f64], n: usize, f: &mut [f64]) {
    for (b, fb) in f.iter_mut().enumerate() {
        *fb = (0..n).map(|k| d[b * n + k] * e[b * n + k]).sum();
    }
}

/// Runs `b` (shifted) and returns `f_b = Σ_k d[b·n+k] ⟨Z_k⟩_b` in `f`, the values exact or,
/// with `draw`, shot estimates (`e_tmp`: scratch for `⟨Z⟩`).
fn weighted_run<S: Simulate + ?Sized>(
    s: &mut S,
    b: &Batch<'_>,
    shift: Shift,
    d: &[f64],
    draw: &mut Draw<'_>,
    e_tmp: &mut [f64],
    f: &mut [f64],
) -> Result<(), QsimError> {
    let nb = b.batch * s.n_qubits();
    s.run(b, shift, &mut e_tmp[..nb]);
    if let Some((shots, rng)) = draw.as_mut() {
        s.sample_expval_z(*shots, &mut **rng, &mut e_tmp[..nb])?;
    }
    weighted(&e_tmp[..nb], d, s.n_qubits(), &mut f[..b.batch]);
    Ok(())
}

/// [`weighted_run`] unshifted and without shots (finite differences): exact, so infallible.
fn weighted_exact<S: Simulate + ?Sized>(
    s: &mut S,
    b: &Batch<'_>,
    d: &[f64],
    e_tmp: &mut [f64],
    f: &mut [f64],
) {
    let nb = b.batch * s.n_qubits();
    s.run(b, None, &mut e_tmp[..nb]);
    weighted(&e_tmp[..nb], d, s.n_qubits(), &mut f[..b.batch]);
}

/// The numerical arms of `vjp`: parameter shift (`step = None`) or finite differences
/// (`Some(step)`), then the unshifted forward pass into `v.expval` (exact, before readout), so
/// the simulator holds it afterwards. `v.d_expval` has the readout applied.
fn numeric_vjp<S: Simulate + ?Sized>(
    s: &mut S,
    step: Option<f64>,
    b: &Batch<'_>,
    v: Vjp<'_>,
) -> Result<(), QsimError> {
    let (d, gp, gi) = (v.d_expval, v.grad_params, v.grad_inputs);
    match step {
        None => shift_vjp(s, b, d, gp, gi, None)?,
        Some(h) => difference_vjp(s, h, b, d, gp, gi),
    }
    s.run(b, None, v.expval);
    Ok(())
}

/// The shift terms `(shift, coefficient)` of angle `j` of a `kind` gate (see
/// [`GradMethod::ParameterShift`]).
fn shift_terms(kind: GateKind, j: usize) -> &'static [(f64, f64)] {
    use std::f64::consts::{FRAC_PI_2, SQRT_2};
    const TWO: [(f64, f64); 1] = [(FRAC_PI_2, 0.5)];
    const FOUR: [(f64, f64); 2] = [
        (FRAC_PI_2, (SQRT_2 + 1.0) / (4.0 * SQRT_2)),
        (3.0 * FRAC_PI_2, -((SQRT_2 - 1.0) / (4.0 * SQRT_2))),
    ];
    let four_term = matches!(kind, GateKind::CRX | GateKind::CRY | GateKind::CRZ)
        || (kind == GateKind::CU3 && j == 0);
    if four_term { &FOUR } else { &TWO }
}

/// Parameter-shift gradients (see [`GradMethod::ParameterShift`]) added into `gp` and written
/// into `gi`; with `draw`, every shifted circuit is estimated from its own shots (the
/// hardware estimator).
fn shift_vjp<S: Simulate + ?Sized>(
    s: &mut S,
    b: &Batch<'_>,
    d: &[f64],
    gp: &mut [f64],
    mut gi: Option<&mut [f64]>,
    mut draw: Draw<'_>,
) -> Result<(), QsimError> {
    let (ni, batch) = (s.circuit().n_inputs(), b.batch);
    if let Some(gi) = gi.as_deref_mut() {
        gi.fill(0.0);
    }
    let mut sc = std::mem::take(s.scratch());
    for oi in 0..s.gates().len() {
        let op = &s.gates()[oi];
        let (kind, n_angles, angles) = (op.kind, op.n_angles, op.angles);
        for (j, &slot) in angles.iter().enumerate().take(n_angles) {
            if !slot.is_variable() || (matches!(slot, Angle::Input { .. }) && gi.is_none()) {
                continue;
            }
            sc.g_tmp[..batch].fill(0.0);
            for &(sh, coef) in shift_terms(kind, j) {
                let (et, fa, fb) = (&mut sc.e_tmp, &mut sc.f_a, &mut sc.f_b);
                let (sp, sm) = (Some((oi, j, sh)), Some((oi, j, -sh)));
                let mut run = |shift, f: &mut [f64]| weighted_run(s, b, shift, d, &mut draw, et, f);
                let ran = run(sp, fa).and_then(|()| run(sm, fb));
                if let Err(err) = ran {
                    *s.scratch() = sc;
                    return Err(err);
                }
                for k in 0..batch {
                    sc.g_tmp[k] += coef * (sc.f_a[k] - sc.f_b[k]);
                }
            }
            match slot {
                Angle::Param(p) => gp[p] += sc.g_tmp[..batch].iter().sum::<f64>(),
                Angle::Input { index, scale } => {
                    if let Some(gi) = gi.as_deref_mut() {
                        for k in 0..batch {
                            gi[k * ni + index] += scale * sc.g_tmp[k];
                        }
                    }
                }
                Angle::Const(_) => {}
            }
        }
    }
    *s.scratch() = sc;
    Ok(())
}

/// Central finite differences with step `step` in every parameter and input slot.
fn difference_vjp<S: Simulate + ?Sized>(
    s: &mut S,
    step: f64,
    b: &Batch<'_>,
    d: &[f64],
    gp: &mut [f64],
    gi: Option<&mut [f64]>,
) {
    let (ni, np, batch) = (s.circuit().n_inputs(), s.circuit().n_params(), b.batch);
    let mut sc = std::mem::take(s.scratch());
    sc.pbuf.copy_from_slice(b.params);
    let inv = 1.0 / (2.0 * step);
    for p in 0..np {
        let (et, fa, fb) = (&mut sc.e_tmp, &mut sc.f_a, &mut sc.f_b);
        sc.pbuf[p] = b.params[p] + step;
        weighted_exact(
            s,
            &Batch {
                params: &sc.pbuf,
                ..*b
            },
            d,
            et,
            fa,
        );
        sc.pbuf[p] = b.params[p] - step;
        weighted_exact(
            s,
            &Batch {
                params: &sc.pbuf,
                ..*b
            },
            d,
            et,
            fb,
        );
        sc.pbuf[p] = b.params[p];
        let sum: f64 = (0..batch).map(|k| sc.f_a[k] - sc.f_b[k]).sum();
        gp[p] += sum * inv;
    }
    if let Some(gi) = gi {
        let inputs = b.inputs;
        let ib = &mut sc.ibuf[..batch * ni];
        ib.copy_from_slice(inputs);
        for idx in 0..ni {
            let (et, fa, fb) = (&mut sc.e_tmp, &mut sc.f_a, &mut sc.f_b);
            for k in 0..batch {
                ib[k * ni + idx] = inputs[k * ni + idx] + step;
            }
            weighted_exact(s, &Batch { inputs: ib, ..*b }, d, et, fa);
            for k in 0..batch {
                ib[k * ni + idx] = inputs[k * ni + idx] - step;
            }
            weighted_exact(s, &Batch { inputs: ib, ..*b }, d, et, fb);
            for k in 0..batch {
                ib[k * ni + idx] = inputs[k * ni + idx];
                gi[k * ni + idx] = (fa[k] - fb[k]) * inv;
            }
        }
    }
    *s.scratch() = sc;
}
