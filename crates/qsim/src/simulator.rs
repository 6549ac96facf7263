//! The batched simulator: forward pass, ⟨Z⟩, gradients and finite-shot sampling.

use crate::channel::Readout;
use crate::circuit::{Angle, Circuit};
use crate::complex::Complex;
use crate::error::QsimError;
use crate::fastmath;
use crate::gate::{GateKind, Mat2, Pauli, Trig, base_mat2, dmat_t, dmat2, mat_t};
use crate::kernels::{self, contract, mask};
use crate::real::{Real, cross2, dot2};
use crate::shots;
use crate::state::StateVector;

mod density;
#[cfg(test)]
mod sample_last_tests;
mod transfer;
pub use density::DensitySimulator;
pub use transfer::TransferSimulator;

/// How [`Simulator::vjp`] differentiates.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum GradMethod {
    /// Adjoint differentiation (Jones & Gacon, arXiv:2009.02823): one forward pass and one
    /// backward sweep for every parameter and input. The default.
    #[default]
    Adjoint,
    /// Parameter-shift rules: two terms (±π/2, factor ½) for rotations, U3 angles and the
    /// phase angles φ, λ of CU3; the four-term rule (shifts ±π/2, ±3π/2,
    /// `c± = (√2 ± 1)/(4√2)`) for CRX, CRY, CRZ and θ of CU3. Two or four forward passes per
    /// variable angle occurrence: what a quantum device would need.
    ParameterShift,
    /// Symmetric difference quotient `(f(v+h) − f(v−h)) / 2h` in every parameter and input
    /// (the paper's method); two forward passes per parameter and per input slot.
    FiniteDifference {
        /// The step `h` (the spec's default is `1e-4`).
        step: f64,
    },
}

/// Bytes of one block of states (real + imaginary) the kernels work on at a time, chosen so
/// the state block and the adjoint's second block stay in a 32 KiB L1 data cache.
const BLOCK_BYTES: usize = 16 * 1024;
/// Largest number of samples in one block.
const MAX_LANES: usize = 64;

#[derive(Debug, Clone)]
struct COp {
    kind: GateKind,
    tmask: usize,
    cmask: usize,
    angles: [Angle; 3],
    n_angles: usize,
    /// Index among the per-sample (input-dependent) gates.
    ps: Option<usize>,
    /// For a per-sample rotation (one input angle): its axis; stored as `cos, sin` of the
    /// half angle.
    rot: Option<Pauli>,
    has_param: bool,
    has_input: bool,
    /// Applied together with a later gate (see `chain`), so skipped in the sweeps.
    skip: bool,
    /// `Some(r)`: this uniform U3 also applies the earlier per-sample rotation at op index
    /// `r` on the same wire, in the same pass (no gate in between touches that wire, so the
    /// rotation commutes up to here).
    chain: Option<usize>,
}

/// A reusable simulator for one [`Circuit`], with every buffer sized for `max_batch`
/// samples and allocated once in [`Simulator::new`]; no call allocates afterwards.
///
/// Samples are processed in blocks of up to 64 that fit in L1 cache; inside a block the
/// layout is amplitude-major with the samples innermost (unit stride).
///
/// The kernels compute in `T` ([`Real`]: `f64`, the default [`Simulator`], or `f32`,
/// [`Simulator32`]); parameters, inputs, `⟨Z⟩` and gradients cross the API as `f64`, and
/// gate coefficients are computed in `f64` and rounded to `T` once per call.
#[derive(Debug, Clone)]
pub struct SimulatorIn<T: Real> {
    circuit: Circuit,
    n: usize,
    dim: usize,
    max_batch: usize,
    lanes: usize,
    ops: Vec<COp>,
    umat: Vec<Mat2<T>>,
    utrig: Vec<Trig>,
    /// Offset of each uniform gate's angles in `uang` (packed: 1 or 3 per gate).
    uoff: Vec<usize>,
    uang: Vec<f64>,
    /// The parameters `umat` and `utrig` were last computed from (unshifted), when
    /// `ucache_valid`: a forward pass with bit-identical parameters reuses them.
    uparams: Vec<f64>,
    ucache_valid: bool,
    usin: Vec<f64>,
    ucos: Vec<f64>,
    half: Vec<f64>,
    /// `sin` and `cos` of `half` (f64, before rounding into `ps_u`).
    half_sin: Vec<f64>,
    half_cos: Vec<f64>,
    ps_u: Vec<T>,
    ps_ang: Vec<f64>,
    st_re: Vec<T>,
    st_im: Vec<T>,
    w_re: Vec<T>,
    w_im: Vec<T>,
    l_re: Vec<T>,
    l_im: Vec<T>,
    macc: Vec<T>,
    dt: Vec<T>,
    hbuf: Vec<T>,
    probs: Vec<T>,
    last_batch: Option<usize>,
    scratch: Scratch,
    cdf: Vec<f64>,
    /// Readout error applied to every `⟨Z⟩` this simulator returns (none by default).
    readout: Readout,
    /// `∂L/∂⟨Z⟩` scaled by the readout factors (scratch).
    d_ro: Vec<f64>,
}

/// The simulator in double precision (the default).
pub type Simulator = SimulatorIn<f64>;
/// The simulator with single-precision kernels (`precision = "f32"`).
pub type Simulator32 = SimulatorIn<f32>;

impl<T: Real> SimulatorIn<T> {
    /// A simulator for `circuit` (cloned) and batches of up to `max_batch` samples. A
    /// circuit with noise channels is an error ([`QsimError::NeedsDensityMatrix`]): run it
    /// with [`DensitySimulator`].
    pub fn new(circuit: &Circuit, max_batch: usize) -> Result<SimulatorIn<T>, QsimError> {
        if circuit.is_noisy() {
            return Err(QsimError::NeedsDensityMatrix {
                n_channels: circuit.channels().len(),
            });
        }
        Self::compile(circuit, max_batch, true)
    }

    /// The simulator of `circuit`'s gates; `fuse` chains encoder rotations into the
    /// following U3 (the state-vector sweeps do; the density-matrix ones do not).
    fn compile(
        circuit: &Circuit,
        max_batch: usize,
        fuse: bool,
    ) -> Result<SimulatorIn<T>, QsimError> {
        let n = circuit.n_qubits();
        let dim = 1usize << n;
        let too_large = QsimError::TooLarge {
            n_qubits: n,
            batch: max_batch,
        };
        let st_len = dim.checked_mul(max_batch).ok_or(too_large.clone())?;
        // Fewer lanes than one 32-byte vector holds are slower than one lane (whose loops run
        // over amplitudes instead): 9 qubits in f64 ran 1.4× slower per gate than 10.
        let lanes = match (BLOCK_BYTES / (2 * T::BYTES * dim)).min(MAX_LANES) {
            w if w < 32 / T::BYTES => 1,
            w => w,
        };
        let mut ops = Vec::with_capacity(circuit.len());
        let mut n_ps = 0;
        for op in circuit.ops() {
            let w = op.wires();
            let (tmask, cmask) = match op.kind() {
                GateKind::SWAP => (mask(n, w[0]), mask(n, w[1])),
                k if k.is_controlled() => (mask(n, w[1]), mask(n, w[0])),
                _ => (mask(n, w[0]), 0),
            };
            let mut angles = [Angle::Const(0.0); 3];
            angles[..op.angles().len()].copy_from_slice(op.angles());
            let has_input = op.uses_input();
            let has_param = op.angles().iter().any(|a| matches!(a, Angle::Param(_)));
            let ps = has_input.then(|| {
                n_ps += 1;
                n_ps - 1
            });
            ops.push(COp {
                kind: op.kind(),
                tmask,
                cmask,
                angles,
                n_angles: op.kind().n_angles(),
                ps,
                rot: if has_input {
                    op.kind().rotation_axis()
                } else {
                    None
                },
                has_param,
                has_input,
                skip: false,
                chain: None,
            });
        }
        let ps_len = |k: usize| {
            n_ps.checked_mul(k)
                .and_then(|x| x.checked_mul(max_batch))
                .ok_or(too_large.clone())
        };
        let nb = max_batch.checked_mul(n).ok_or(too_large.clone())?;
        let nib = max_batch
            .checked_mul(circuit.n_inputs())
            .ok_or(too_large.clone())?;
        // Chain each per-sample one-qubit rotation to the next gate on its wire when that
        // gate is a uniform U3: one pass over the amplitudes for both, forward and adjoint.
        for i in 0..ops.len() {
            if !fuse || ops[i].rot.is_none() || ops[i].cmask != 0 {
                continue;
            }
            let bit = ops[i].tmask;
            let next = (i + 1..ops.len()).find(|&k| (ops[k].tmask | ops[k].cmask) & bit != 0);
            if let Some(k) = next {
                let o = &ops[k];
                if o.kind == GateKind::U3 && o.ps.is_none() && o.chain.is_none() {
                    ops[k].chain = Some(i);
                    ops[i].skip = true;
                }
            }
        }
        let mut uoff = vec![0; ops.len()];
        let mut n_uang = 0;
        for (oi, op) in ops.iter().enumerate() {
            if op.ps.is_none() {
                uoff[oi] = n_uang;
                n_uang += op.n_angles;
            }
        }
        let blk = dim * lanes;
        let mut sim = SimulatorIn {
            circuit: circuit.clone(),
            n,
            dim,
            max_batch,
            lanes,
            umat: vec![Mat2::default(); ops.len()],
            utrig: vec![Trig::default(); ops.len()],
            uoff,
            uang: vec![0.0; n_uang],
            uparams: vec![0.0; circuit.n_params()],
            ucache_valid: false,
            usin: vec![0.0; n_uang],
            ucos: vec![0.0; n_uang],
            half: vec![0.0; max_batch],
            half_sin: vec![0.0; max_batch],
            half_cos: vec![0.0; max_batch],
            ops,
            ps_u: vec![T::ZERO; ps_len(8)?],
            ps_ang: vec![0.0; ps_len(3)?],
            st_re: vec![T::ZERO; st_len],
            st_im: vec![T::ZERO; st_len],
            w_re: vec![T::ZERO; blk],
            w_im: vec![T::ZERO; blk],
            l_re: vec![T::ZERO; blk],
            l_im: vec![T::ZERO; blk],
            macc: vec![T::ZERO; 8 * lanes.max(kernels::RUN_CAP)],
            dt: vec![T::ZERO; n * lanes],
            hbuf: vec![T::ZERO; lanes],
            probs: vec![T::ZERO; (n + 1) * lanes],
            last_batch: None,
            scratch: Scratch::new(nb, max_batch, circuit.n_params(), nib),
            cdf: vec![0.0; dim],
            readout: Readout::none(n),
            d_ro: vec![0.0; nb],
        };
        // Fixed gates never change: compute their matrices once.
        for (oi, op) in sim.ops.iter().enumerate() {
            if op.n_angles == 0 {
                sim.umat[oi] = base_mat2(op.kind, &[0.0; 3]).cast();
            }
        }
        Ok(sim)
    }

    /// The circuit this simulator runs.
    pub fn circuit(&self) -> &Circuit {
        &self.circuit
    }
    /// The largest batch a call may use.
    pub fn max_batch(&self) -> usize {
        self.max_batch
    }
    /// The batch of the last forward pass, if any.
    pub fn last_batch(&self) -> Option<usize> {
        self.last_batch
    }

    fn check_batch(&self, batch: usize) -> Result<(), QsimError> {
        if batch > self.max_batch {
            return Err(QsimError::BatchTooLarge {
                batch,
                max_batch: self.max_batch,
            });
        }
        Ok(())
    }

    fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), QsimError> {
        if got != expected {
            return Err(QsimError::LengthMismatch {
                what,
                expected,
                got,
            });
        }
        Ok(())
    }

    fn check_inputs(&self, params: &[f64], inputs: &[f64], batch: usize) -> Result<(), QsimError> {
        self.check_batch(batch)?;
        self.circuit.check_lengths(params, inputs, batch)?;
        if params.iter().any(|x| !x.is_finite()) {
            return Err(QsimError::NonFinite { what: "params" });
        }
        if inputs.iter().any(|x| !x.is_finite()) {
            return Err(QsimError::NonFinite { what: "inputs" });
        }
        Ok(())
    }

    /// Runs the circuit on `batch` samples from `|0…0⟩` and writes `⟨Z_k⟩` of sample `b`
    /// into `expval[b * n_qubits + k]`.
    ///
    /// `params` has length `n_params`; `inputs` is row-major `batch × n_inputs`. The final
    /// states and every gate matrix are kept, so a following [`Simulator::backward`] does
    /// not redo this pass.
    pub fn forward(
        &mut self,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        expval: &mut [f64],
    ) -> Result<(), QsimError> {
        self.check_inputs(params, inputs, batch)?;
        Self::check_len("expval", expval.len(), batch * self.n)?;
        self.forward_impl(params, inputs, batch, None, expval);
        self.readout.apply(expval);
        Ok(())
    }

    /// Resolves the gate matrices and runs all blocks. `shift = (op, angle, delta)` adds
    /// `delta` to one angle occurrence (for parameter shift).
    fn forward_impl(
        &mut self,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        shift: Option<(usize, usize, f64)>,
        expval: &mut [f64],
    ) {
        self.resolve(params, inputs, batch, shift);
        self.run_blocks(batch, expval);
    }

    /// Computes every gate's coefficients for this call (uniform matrices reused when the
    /// parameters are bit-for-bit those of the last unshifted call).
    fn resolve(
        &mut self,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        shift: Option<(usize, usize, f64)>,
    ) {
        let ni = self.circuit.n_inputs();
        let mb = self.max_batch;
        // Uniform gate matrices depend on `params` only: reuse them when the parameters are
        // bit-for-bit those of the last unshifted pass (the same arithmetic would follow).
        let reuse = shift.is_none()
            && self.ucache_valid
            && self.uparams.len() == params.len()
            && self
                .uparams
                .iter()
                .zip(params)
                .all(|(a, b)| a.to_bits() == b.to_bits());
        for (oi, op) in self.ops.iter().enumerate() {
            if op.n_angles == 0 || (reuse && op.ps.is_none()) {
                continue;
            }
            let sh = |j: usize| match shift {
                Some((so, sj, d)) if so == oi && sj == j => d,
                _ => 0.0,
            };
            match (op.ps, op.rot) {
                (None, _) => {
                    let mut a = [0.0; 3];
                    for j in 0..op.n_angles {
                        a[j] = match op.angles[j] {
                            Angle::Param(p) => params[p],
                            Angle::Const(c) => c,
                            Angle::Input { .. } => 0.0, // not reached: ps is None
                        } + sh(j);
                    }
                    // sin/cos of θ/2 (and φ, λ) for all uniform gates in one batched call
                    // below, packed in op order.
                    self.uang[self.uoff[oi]] = 0.5 * a[0];
                    if op.n_angles == 3 {
                        self.uang[self.uoff[oi] + 1] = a[1];
                        self.uang[self.uoff[oi] + 2] = a[2];
                    }
                }
                (Some(s), Some(_)) => {
                    let Angle::Input { index, scale } = op.angles[0] else {
                        continue; // not reached: a per-sample rotation's angle is an input
                    };
                    let d = sh(0);
                    let (cs, rest) = self.ps_u[s * 8 * mb..(s * 8 + 2) * mb].split_at_mut(mb);
                    let half = &mut self.half[..batch];
                    for b in 0..batch {
                        half[b] = 0.5 * (scale * inputs[b * ni + index] + d);
                    }
                    let (hs, hc) = (&mut self.half_sin[..batch], &mut self.half_cos[..batch]);
                    fastmath::sin_cos(half, hs, hc);
                    round_into(hs, &mut rest[..batch]);
                    round_into(hc, &mut cs[..batch]);
                }
                (Some(s), None) => {
                    for b in 0..batch {
                        let row = &inputs[b * ni..(b + 1) * ni];
                        let mut a = [0.0; 3];
                        for j in 0..op.n_angles {
                            a[j] = match op.angles[j] {
                                Angle::Param(p) => params[p],
                                Angle::Const(c) => c,
                                Angle::Input { index, scale } => scale * row[index],
                            } + sh(j);
                            self.ps_ang[(s * 3 + j) * mb + b] = a[j];
                        }
                        let u = base_mat2(op.kind, &a);
                        for k in 0..4 {
                            self.ps_u[(s * 8 + 2 * k) * mb + b] = T::from_f64(u.r[k]);
                            self.ps_u[(s * 8 + 2 * k + 1) * mb + b] = T::from_f64(u.i[k]);
                        }
                    }
                }
            }
        }
        if !reuse {
            self.update_uniform();
            self.ucache_valid = shift.is_none();
            if shift.is_none() {
                self.uparams.copy_from_slice(params);
            }
        }
    }

    /// Runs every block of the batch from `|0…0⟩` with the resolved coefficients.
    fn run_blocks(&mut self, batch: usize, expval: &mut [f64]) {
        let (mb, n, dim) = (self.max_batch, self.n, self.dim);
        let mut b0 = 0;
        while b0 < batch {
            let w = self.lanes.min(batch - b0);
            let off = b0 * dim;
            let re = &mut self.st_re[off..off + dim * w];
            let im = &mut self.st_im[off..off + dim * w];
            re.fill(T::ZERO);
            im.fill(T::ZERO);
            re[..w].fill(T::ONE);
            for (oi, op) in self.ops.iter().enumerate() {
                let (tm, cm) = (op.tmask, op.cmask);
                if op.skip {
                    continue;
                }
                if op.kind == GateKind::SWAP {
                    kernels::swap(re, im, w, dim, tm, cm);
                    continue;
                }
                if let Some(r) = op.chain {
                    let rop = &self.ops[r];
                    let e = per_lane(&self.ps_u, rop.ps.unwrap_or(0), mb, b0, w);
                    let axis = rop.rot.unwrap_or(Pauli::Y);
                    kernels::apply_rot_then(re, im, w, dim, tm, axis, e[0], e[1], &self.umat[oi]);
                    continue;
                }
                match (op.ps, op.rot) {
                    (None, _) if matches!(op.kind, GateKind::U3 | GateKind::CU3) => {
                        kernels::apply_u3(re, im, w, dim, tm, cm, &self.umat[oi])
                    }
                    (None, _) => kernels::apply(re, im, w, dim, tm, cm, &self.umat[oi]),
                    (Some(s), Some(axis)) => {
                        let e = per_lane(&self.ps_u, s, mb, b0, w);
                        kernels::apply_rot(re, im, w, dim, tm, cm, axis, e[0], e[1], T::ONE);
                    }
                    (Some(s), None) => {
                        let e = per_lane(&self.ps_u, s, mb, b0, w);
                        kernels::apply_with(
                            re,
                            im,
                            w,
                            dim,
                            tm,
                            cm,
                            kernels::PerLaneMat::<_, { kernels::PLAIN }> { e },
                        );
                    }
                }
            }
            kernels::expval_z(
                re,
                im,
                w,
                n,
                &mut expval[b0 * n..(b0 + w) * n],
                &mut self.probs,
            );
            b0 += w;
        }
        self.last_batch = Some(batch);
    }

    /// Matrices (`umat`) and trigonometric values (`utrig`) of every uniform gate with
    /// angles, from the packed half angles and phases in `uang`.
    fn update_uniform(&mut self) {
        fastmath::sin_cos(&self.uang, &mut self.usin, &mut self.ucos);
        for (oi, op) in self.ops.iter().enumerate() {
            if op.n_angles == 0 || op.ps.is_some() {
                continue;
            }
            let o = self.uoff[oi];
            let (c, s) = (
                &self.ucos[o..o + op.n_angles],
                &self.usin[o..o + op.n_angles],
            );
            self.utrig[oi] = if op.n_angles == 3 {
                Trig {
                    c: c[0],
                    s: s[0],
                    ep: Complex::new(c[1], s[1]),
                    el: Complex::new(c[2], s[2]),
                }
            } else {
                Trig {
                    c: c[0],
                    s: s[0],
                    ..Trig::default()
                }
            };
            self.umat[oi] = mat_t(op.kind, &self.utrig[oi]).cast();
        }
    }

    /// The adjoint backward sweep after [`Simulator::forward`] (same batch): given
    /// `d_expval[b * n_qubits + k] = ∂L/∂⟨Z_k⟩_b`, **adds** `∂L/∂θ` summed over the batch
    /// into `grad_params` (length `n_params`) and, when given, **overwrites** `grad_inputs`
    /// (row-major `batch × n_inputs`) with `∂L/∂x`. The stored final states are left
    /// intact, so backward may be called again with another `d_expval`.
    pub fn backward(
        &mut self,
        d_expval: &[f64],
        grad_params: &mut [f64],
        grad_inputs: Option<&mut [f64]>,
    ) -> Result<(), QsimError> {
        let batch = self.last_batch.ok_or(QsimError::NoForward)?;
        Self::check_len("d_expval", d_expval.len(), batch * self.n)?;
        Self::check_len("grad_params", grad_params.len(), self.circuit.n_params())?;
        let ni = self.circuit.n_inputs();
        if let Some(gi) = &grad_inputs {
            Self::check_len("grad_inputs", gi.len(), batch * ni)?;
        }
        let mut d_ro = std::mem::take(&mut self.d_ro);
        let d = readout_scaled(&self.readout, d_expval, &mut d_ro);
        self.backward_impl(batch, d, grad_params, grad_inputs);
        self.d_ro = d_ro;
        Ok(())
    }

    fn backward_impl(
        &mut self,
        batch: usize,
        d_expval: &[f64],
        grad_params: &mut [f64],
        grad_inputs: Option<&mut [f64]>,
    ) {
        let ni = self.circuit.n_inputs();
        let (n, dim) = (self.n, self.dim);
        let mut sink = GradSink::new(grad_params, grad_inputs, ni);
        let mut b0 = 0;
        while b0 < batch {
            let w = self.lanes.min(batch - b0);
            let off = b0 * dim;
            let pr = &mut self.w_re[..dim * w];
            let pi = &mut self.w_im[..dim * w];
            pr.copy_from_slice(&self.st_re[off..off + dim * w]);
            pi.copy_from_slice(&self.st_im[off..off + dim * w]);
            let lr = &mut self.l_re[..dim * w];
            let li = &mut self.l_im[..dim * w];
            // λ = H ψ with H = Σ_k d_k Z_k (diagonal).
            let d = &d_expval[b0 * n..(b0 + w) * n];
            // dt[k][l] = d[l][k], so the loops below run over lanes with unit stride.
            let dt = &mut self.dt[..n * w];
            for l in 0..w {
                for k in 0..n {
                    dt[k * w + l] = T::from_f64(d[l * n + k]);
                }
            }
            let h = &mut self.hbuf[..w];
            for a in 0..dim {
                diag_h(a, n, w, dt, h);
                let (lra, lia) = (&mut lr[a * w..(a + 1) * w], &mut li[a * w..(a + 1) * w]);
                let (pra, pia) = (&pr[a * w..(a + 1) * w], &pi[a * w..(a + 1) * w]);
                for l in 0..w {
                    lra[l] = h[l] * pra[l];
                    lia[l] = h[l] * pia[l];
                }
            }
            sink.b0 = b0;
            let view = GateView {
                ops: &self.ops,
                umat: &self.umat,
                utrig: &self.utrig,
                ps_u: &self.ps_u,
                ps_ang: &self.ps_ang,
                mb: self.max_batch,
            };
            for (oi, op) in self.ops.iter().enumerate().rev() {
                if op.skip {
                    continue;
                }
                if op.kind == GateKind::SWAP {
                    kernels::swap(pr, pi, w, dim, op.tmask, op.cmask);
                    kernels::swap(lr, li, w, dim, op.tmask, op.cmask);
                    continue;
                }
                let bufs = Pair {
                    pr: &mut *pr,
                    pi: &mut *pi,
                    lr: &mut *lr,
                    li: &mut *li,
                };
                adjoint_step(&view, oi, 0, bufs, w, dim, b0, &mut self.macc, &mut sink);
            }
            b0 += w;
        }
    }

    /// Forward pass plus gradient in one call, by any [`GradMethod`]: writes `expval`
    /// (`batch × n_qubits`), **adds** `∂L/∂θ` (summed over the batch) into `grad_params`
    /// and, when given, **overwrites** `grad_inputs` (`batch × n_inputs`) with `∂L/∂x`,
    /// for `L = Σ_b Σ_k d_expval[b·n+k] ⟨Z_k⟩_b`. Afterwards the simulator holds the
    /// unshifted forward pass (for [`Simulator::state`] or a further
    /// [`Simulator::backward`]).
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
    ) -> Result<(), QsimError> {
        self.check_inputs(params, inputs, batch)?;
        let (n, np, ni) = (self.n, self.circuit.n_params(), self.circuit.n_inputs());
        check_vjp_lens(
            n,
            np,
            ni,
            batch,
            d_expval,
            expval,
            grad_params,
            &grad_inputs,
        )?;
        if let GradMethod::FiniteDifference { step } = method
            && !(step.is_finite() && step > 0.0)
        {
            return Err(QsimError::InvalidStep { step });
        }
        let mut d_ro = std::mem::take(&mut self.d_ro);
        let d = readout_scaled(&self.readout, d_expval, &mut d_ro);
        let ran = match method {
            GradMethod::Adjoint => {
                self.forward_impl(params, inputs, batch, None, expval);
                self.backward_impl(batch, d, grad_params, grad_inputs);
                Ok(())
            }
            GradMethod::ParameterShift => numeric_vjp(
                self,
                None,
                params,
                inputs,
                batch,
                d,
                expval,
                grad_params,
                grad_inputs,
            ),
            GradMethod::FiniteDifference { step } => {
                let (p, x, g) = (params, inputs, grad_params);
                numeric_vjp(self, Some(step), p, x, batch, d, expval, g, grad_inputs)
            }
        };
        self.d_ro = d_ro;
        ran?;
        self.readout.apply(&mut expval[..batch * n]);
        Ok(())
    }

    /// [`GradMethod::ParameterShift`] as a device would run it: every shifted circuit is
    /// estimated from `shots` shots of its own (readout error included), and `expval` is a
    /// `shots`-shot estimate at the unshifted point. Deterministic for a given `rng` state.
    #[allow(clippy::too_many_arguments)]
    pub fn vjp_parameter_shift_shots<R: rand::RngCore>(
        &mut self,
        shots: u32,
        rng: &mut R,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        d_expval: &[f64],
        expval: &mut [f64],
        grad_params: &mut [f64],
        grad_inputs: Option<&mut [f64]>,
    ) -> Result<(), QsimError> {
        self.check_inputs(params, inputs, batch)?;
        let (n, np, ni) = (self.n, self.circuit.n_params(), self.circuit.n_inputs());
        check_vjp_lens(
            n,
            np,
            ni,
            batch,
            d_expval,
            expval,
            grad_params,
            &grad_inputs,
        )?;
        if shots == 0 {
            return Err(QsimError::ZeroShots);
        }
        let (p, x, g) = (params, inputs, grad_params);
        shots_shift_vjp(
            self,
            shots,
            rng,
            p,
            x,
            batch,
            d_expval,
            expval,
            g,
            grad_inputs,
        )
    }

    /// Sets the readout error applied to every `⟨Z⟩` this simulator returns (and to shots).
    pub fn set_readout(&mut self, readout: &Readout) -> Result<(), QsimError> {
        if readout.flips().len() != self.n {
            return Err(QsimError::ReadoutWires {
                got: readout.flips().len(),
                n_qubits: self.n,
            });
        }
        self.readout = readout.clone();
        Ok(())
    }

    /// The readout error in use.
    pub fn readout(&self) -> &Readout {
        &self.readout
    }

    fn locate(&self, sample: usize) -> Result<(usize, usize, usize), QsimError> {
        let batch = self.last_batch.ok_or(QsimError::NoForward)?;
        if sample >= batch {
            return Err(QsimError::SampleOutOfRange { sample, batch });
        }
        let b0 = sample / self.lanes * self.lanes;
        let w = self.lanes.min(batch - b0);
        Ok((b0 * self.dim, w, sample - b0))
    }

    /// Copies the final state of `sample` (from the last forward pass) into `re` and `im`
    /// (length `2^n` each).
    pub fn state_into(
        &self,
        sample: usize,
        re: &mut [f64],
        im: &mut [f64],
    ) -> Result<(), QsimError> {
        let (off, w, l) = self.locate(sample)?;
        Self::check_len("re", re.len(), self.dim)?;
        Self::check_len("im", im.len(), self.dim)?;
        for a in 0..self.dim {
            re[a] = self.st_re[off + a * w + l].to_f64();
            im[a] = self.st_im[off + a * w + l].to_f64();
        }
        Ok(())
    }

    /// The final state of `sample` from the last forward pass.
    pub fn state(&self, sample: usize) -> Result<StateVector, QsimError> {
        let mut s = StateVector {
            re: vec![0.0; self.dim],
            im: vec![0.0; self.dim],
        };
        self.state_into(sample, &mut s.re, &mut s.im)?;
        Ok(s)
    }

    /// Finite-shot estimate of `⟨Z_k⟩` for every sample of the last forward pass: draws
    /// `shots` outcomes per sample from `|ψ_i|²` (joint over all qubits, as a device would
    /// return them; a multinomial by successive binomials, so the cost does not grow with
    /// `shots`), flips each shot's bits by the readout error, and writes the mean of `Z_k`
    /// into `out[b * n_qubits + k]`. Deterministic for a given `rng` state.
    pub fn sample_expval_z<R: rand::Rng + ?Sized>(
        &mut self,
        shots: u32,
        rng: &mut R,
        out: &mut [f64],
    ) -> Result<(), QsimError> {
        let batch = self.last_batch.ok_or(QsimError::NoForward)?;
        if shots == 0 {
            return Err(QsimError::ZeroShots);
        }
        let n = self.n;
        Self::check_len("out", out.len(), batch * n)?;
        for b in 0..batch {
            let (off, w, l) = self.locate(b)?;
            for a in 0..self.dim {
                let (r, i) = (self.st_re[off + a * w + l], self.st_im[off + a * w + l]);
                let (r, i) = (r.to_f64(), i.to_f64());
                self.cdf[a] = dot2(r, r, i, i);
            }
            let row = &mut out[b * n..(b + 1) * n];
            shots::sample_expval(&mut self.cdf, n, shots, self.readout.flips(), rng, row);
        }
        Ok(())
    }
}

impl<T: Real> Engine for SimulatorIn<T> {
    fn gates(&self) -> &[COp] {
        &self.ops
    }
    fn n_qubits(&self) -> usize {
        self.n
    }
    fn n_params(&self) -> usize {
        self.circuit.n_params()
    }
    fn n_inputs(&self) -> usize {
        self.circuit.n_inputs()
    }
    fn scratch(&mut self) -> &mut Scratch {
        &mut self.scratch
    }
    fn run(
        &mut self,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        shift: Option<(usize, usize, f64)>,
        expval: &mut [f64],
    ) {
        self.forward_impl(params, inputs, batch, shift, expval);
    }
    fn sample_last(
        &mut self,
        shots: u32,
        rng: &mut dyn rand::RngCore,
        out: &mut [f64],
    ) -> Result<(), QsimError> {
        self.sample_expval_z(shots, rng, out)
    }
}

/// The 8 per-lane coefficient arrays of per-sample gate `s` for samples `b0..b0+w`.
#[inline]
fn per_lane<T>(ps_u: &[T], s: usize, mb: usize, b0: usize, w: usize) -> [&[T]; 8] {
    std::array::from_fn(|k| {
        let o = (s * 8 + k) * mb + b0;
        &ps_u[o..o + w]
    })
}

/// `Σ_l x[l]` in `f64`, in lane order.
#[inline]
fn lane_sum<T: Real>(x: &[T]) -> f64 {
    x.iter().map(|v| v.to_f64()).sum()
}

/// `dst[i] = src[i]` rounded to `T`.
#[inline]
fn round_into<T: Real>(src: &[f64], dst: &mut [T]) {
    for (d, s) in dst.iter_mut().zip(src) {
        *d = T::from_f64(*s);
    }
}

/// `f_b = Σ_k d[b·n+k] e[b·n+k]`.
fn weighted(e: &[f64], d: &[f64], n: usize, f: &mut [f64]) {
    for (b, fb) in f.iter_mut().enumerate() {
        *fb = (0..n).map(|k| d[b * n + k] * e[b * n + k]).sum();
    }
}

/// `h[l] = Σ_k d_k(l) z_k(a)` for basis state `a`: the diagonal of `H = Σ_k d_k Z_k` at `a`
/// for every lane (`dt[k * w + l]` = lane `l`'s `d_k`).
#[inline]
fn diag_h<T: Real>(a: usize, n: usize, w: usize, dt: &[T], h: &mut [T]) {
    h.fill(T::ZERO);
    for k in 0..n {
        let dk = &dt[k * w..(k + 1) * w];
        if a & mask(n, k) == 0 {
            h.iter_mut().zip(dk).for_each(|(x, y)| *x += *y);
        } else {
            h.iter_mut().zip(dk).for_each(|(x, y)| *x -= *y);
        }
    }
}

/// The compiled gates and their coefficients of the last forward pass, borrowed for a sweep.
struct GateView<'a, T> {
    pub ops: &'a [COp],
    pub umat: &'a [Mat2<T>],
    pub utrig: &'a [Trig],
    pub ps_u: &'a [T],
    pub ps_ang: &'a [f64],
    pub mb: usize,
}

/// The two registers of an adjoint step: ψ (the state after the gate; un-applied) and λ
/// (the back-propagated observable; un-applied).
struct Pair<'a, T> {
    pub pr: &'a mut [T],
    pub pi: &'a mut [T],
    pub lr: &'a mut [T],
    pub li: &'a mut [T],
}

/// Where the adjoint sweeps put gradients: the one place that knows how an angle slot
/// receives `∂L/∂angle` — a [`Angle::Param`] summed over the batch, an [`Angle::Input`]
/// per sample times its scale, a [`Angle::Const`] nowhere.
struct GradSink<'a> {
    params: &'a mut [f64],
    inputs: Option<&'a mut [f64]>,
    ni: usize,
    /// First sample of the block being swept.
    pub b0: usize,
}

impl<'a> GradSink<'a> {
    /// A sink adding into `params` and overwriting `inputs` (zeroed here).
    fn new(params: &'a mut [f64], mut inputs: Option<&'a mut [f64]>, ni: usize) -> GradSink<'a> {
        if let Some(gi) = inputs.as_deref_mut() {
            gi.fill(0.0);
        }
        GradSink {
            params,
            inputs,
            ni,
            b0: 0,
        }
    }

    /// Whether input gradients are wanted.
    fn needs_inputs(&self) -> bool {
        self.inputs.is_some()
    }

    /// Whether gate `op` has an angle whose gradient is wanted.
    fn needs(&self, op: &COp) -> bool {
        op.has_param || (op.has_input && self.inputs.is_some())
    }

    /// `g[l]` = `∂L/∂slot` of lane `l` of the block.
    fn add_lanes<T: Real>(&mut self, slot: Angle, g: &[T]) {
        match slot {
            Angle::Param(p) => self.params[p] += g.iter().map(|x| x.to_f64()).sum::<f64>(),
            Angle::Input { index, scale } => {
                if let Some(gi) = self.inputs.as_deref_mut() {
                    for (l, x) in g.iter().enumerate() {
                        gi[(self.b0 + l) * self.ni + index] += scale * x.to_f64();
                    }
                }
            }
            Angle::Const(_) => {}
        }
    }

    /// `g` = `∂L/∂slot` of lane `l` alone.
    fn add_lane(&mut self, slot: Angle, l: usize, g: f64) {
        match slot {
            Angle::Param(p) => self.params[p] += g,
            Angle::Input { index, scale } => {
                if let Some(gi) = self.inputs.as_deref_mut() {
                    gi[(self.b0 + l) * self.ni + index] += scale * g;
                }
            }
            Angle::Const(_) => {}
        }
    }

    /// `g` = `∂L/∂slot` summed over the block (a uniform gate: parameters only).
    fn add_total(&mut self, slot: Angle, g: f64) {
        if let Angle::Param(p) = slot {
            self.params[p] += g;
        }
    }
}

/// `∂L/∂(θ, φ, λ)` of a U3 (or CU3) from the four accumulators of [`kernels::adjoint_u3`]
/// (arrays of `w` lanes in `acc`), with `e^{iφ}` of the gate.
fn u3_grad<T: Real>(ep: Complex, acc: &[T], w: usize) -> [f64; 3] {
    let sum = |k: usize| lane_sum(&acc[k * w..(k + 1) * w]);
    [
        cross2(ep.re, sum(1), ep.im, sum(2)),
        -2.0 * sum(0),
        -2.0 * sum(3),
    ]
}

/// One step of the adjoint sweep for gate `oi` (not a SWAP): un-applies it to ψ and λ and
/// sends the gradients of its variable angles to `sink`. The gate's masks are shifted left
/// by `sh` bits (0 for a state vector; `n` for the row side of a vectorised density matrix).
#[allow(clippy::too_many_arguments)]
fn adjoint_step<T: Real>(
    v: &GateView<'_, T>,
    oi: usize,
    sh: usize,
    b: Pair<'_, T>,
    w: usize,
    dim: usize,
    b0: usize,
    macc: &mut [T],
    sink: &mut GradSink<'_>,
) {
    let op = &v.ops[oi];
    let (tm, cm, mb) = (op.tmask << sh, op.cmask << sh, v.mb);
    let Pair { pr, pi, lr, li } = b;
    if let Some(r) = op.chain {
        let rop = &v.ops[r];
        let e = per_lane(v.ps_u, rop.ps.unwrap_or(0), mb, b0, w);
        let axis = rop.rot.unwrap_or(Pauli::Y);
        let u = &v.umat[oi];
        kernels::adjoint_rot_then_u3(pr, pi, lr, li, w, dim, tm, axis, e[0], e[1], u, macc);
        let g = u3_grad(v.utrig[oi].ep, &macc[..4 * w], w);
        for j in 0..3 {
            sink.add_total(op.angles[j], g[j]);
        }
        sink.add_lanes(rop.angles[0], &macc[4 * w..5 * w]);
        return;
    }
    let need = sink.needs(op);
    if need && let Some(axis) = op.kind.rotation_axis() {
        // Rotations: one generator accumulator per lane (see `adjoint_rotation`).
        let coef = match op.ps {
            None => kernels::RotCoef::Uniform(v.umat[oi]),
            Some(s) => {
                let e = per_lane(v.ps_u, s, mb, b0, w);
                kernels::RotCoef::Lanes(e[0], e[1])
            }
        };
        kernels::adjoint_rotation(pr, pi, lr, li, w, dim, tm, cm, axis, coef, macc);
        sink.add_lanes(op.angles[0], &macc[..w]);
        return;
    }
    if need && op.ps.is_none() && matches!(op.kind, GateKind::U3 | GateKind::CU3) {
        kernels::adjoint_u3(pr, pi, lr, li, w, dim, tm, cm, &v.umat[oi], macc);
        let g = u3_grad(v.utrig[oi].ep, &macc[..4 * w], w);
        for j in 0..3 {
            sink.add_total(op.angles[j], g[j]);
        }
        return;
    }
    let macc = &mut macc[..8 * w];
    if need {
        macc.fill(T::ZERO);
    }
    let macc_opt = if need { Some(&mut *macc) } else { None };
    match (op.ps, op.rot) {
        (None, _) => {
            let m = v.umat[oi].adjoint();
            kernels::adjoint_with(
                pr,
                pi,
                lr,
                li,
                w,
                dim,
                tm,
                cm,
                kernels::Uniform(|a: T, b: T, c: T, d: T| kernels::mv(&m, a, b, c, d)),
                macc_opt,
            );
        }
        (Some(s), Some(axis)) => {
            let e = per_lane(v.ps_u, s, mb, b0, w);
            kernels::adjoint_rot(pr, pi, lr, li, w, dim, tm, cm, axis, e[0], e[1], macc_opt);
        }
        (Some(s), None) => {
            let e = per_lane(v.ps_u, s, mb, b0, w);
            kernels::adjoint_with(
                pr,
                pi,
                lr,
                li,
                w,
                dim,
                tm,
                cm,
                kernels::PerLaneMat::<_, { kernels::ADJ }> { e },
                macc_opt,
            );
        }
    }
    if !need {
        return;
    }
    if op.ps.is_none() {
        let mut m = [0.0; 8];
        for (k, mk) in m.iter_mut().enumerate() {
            *mk = lane_sum(&macc[k * w..(k + 1) * w]);
        }
        for j in 0..op.n_angles {
            sink.add_total(
                op.angles[j],
                contract(&dmat_t(op.kind, &v.utrig[oi], j), &m),
            );
        }
        return;
    }
    let s = op.ps.unwrap_or(0);
    let e = per_lane(v.ps_u, s, mb, b0, w);
    for l in 0..w {
        let mut m = [0.0; 8];
        for (k, mk) in m.iter_mut().enumerate() {
            *mk = macc[k * w + l].to_f64();
        }
        let mut a = [0.0; 3];
        if op.rot.is_none() {
            for (j, aj) in a.iter_mut().enumerate().take(op.n_angles) {
                *aj = v.ps_ang[(s * 3 + j) * mb + b0 + l];
            }
        }
        for j in 0..op.n_angles {
            let slot = op.angles[j];
            if !slot.is_variable() {
                continue;
            }
            let du = match op.rot {
                Some(_) => {
                    let t = Trig {
                        c: e[0][l].to_f64(),
                        s: e[1][l].to_f64(),
                        ..Trig::default()
                    };
                    dmat_t(op.kind, &t, 0)
                }
                None => dmat2(op.kind, &a, j),
            };
            sink.add_lane(slot, l, contract(&du, &m));
        }
    }
}

/// Work buffers of the parameter-shift and finite-difference drivers.
#[derive(Debug, Clone, Default)]
struct Scratch {
    e_tmp: Vec<f64>,
    f_a: Vec<f64>,
    f_b: Vec<f64>,
    g_tmp: Vec<f64>,
    pbuf: Vec<f64>,
    ibuf: Vec<f64>,
}

impl Scratch {
    /// Sized for `nb = max_batch · n_qubits` values and `nib = max_batch · n_inputs` inputs.
    fn new(nb: usize, max_batch: usize, n_params: usize, nib: usize) -> Scratch {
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

/// What the parameter-shift and finite-difference drivers need of a simulator (state
/// vector or density matrix): its gates, a forward pass and shot sampling.
trait Engine {
    fn gates(&self) -> &[COp];
    fn n_qubits(&self) -> usize;
    fn n_params(&self) -> usize;
    fn n_inputs(&self) -> usize;
    fn scratch(&mut self) -> &mut Scratch;
    /// Exact `⟨Z⟩` (no readout error), `shift` as in `Simulator::forward_impl`.
    fn run(
        &mut self,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        shift: Option<(usize, usize, f64)>,
        expval: &mut [f64],
    );
    /// Shot estimates of `⟨Z⟩` (readout error included) from the last `run`.
    fn sample_last(
        &mut self,
        shots: u32,
        rng: &mut dyn rand::RngCore,
        out: &mut [f64],
    ) -> Result<(), QsimError>;
}

/// Optional shot estimation of every circuit a driver runs.
type Shots<'a> = Option<(u32, &'a mut dyn rand::RngCore)>;

/// Runs the circuit (shifted) and returns `f_b = Σ_k d[b·n+k] ⟨Z_k⟩_b` in `f`, the values
/// exact or, with `shots`, shot estimates.
#[allow(clippy::too_many_arguments)]
fn weighted_run<E: Engine>(
    e: &mut E,
    params: &[f64],
    inputs: &[f64],
    batch: usize,
    shift: Option<(usize, usize, f64)>,
    d: &[f64],
    shots: &mut Shots<'_>,
    e_tmp: &mut [f64],
    f: &mut [f64],
) -> Result<(), QsimError> {
    let n = e.n_qubits();
    e.run(params, inputs, batch, shift, &mut e_tmp[..batch * n]);
    if let Some((s, rng)) = shots.as_mut() {
        e.sample_last(*s, &mut **rng, &mut e_tmp[..batch * n])?;
    }
    weighted(&e_tmp[..batch * n], d, n, &mut f[..batch]);
    Ok(())
}

/// [`weighted_run`] unshifted and without shots (finite differences): exact, so infallible.
#[allow(clippy::too_many_arguments)]
fn weighted_exact<E: Engine>(
    e: &mut E,
    params: &[f64],
    inputs: &[f64],
    batch: usize,
    d: &[f64],
    e_tmp: &mut [f64],
    f: &mut [f64],
) {
    let n = e.n_qubits();
    e.run(params, inputs, batch, None, &mut e_tmp[..batch * n]);
    weighted(&e_tmp[..batch * n], d, n, &mut f[..batch]);
}

/// The numerical arms of every simulator's `vjp`: parameter shift (`step = None`) or finite
/// differences (`Some(step)`), then the unshifted forward pass into `expval` (exact, before
/// readout), so the simulator holds it afterwards.
#[allow(clippy::too_many_arguments)]
fn numeric_vjp<E: Engine>(
    e: &mut E,
    step: Option<f64>,
    params: &[f64],
    inputs: &[f64],
    batch: usize,
    d_expval: &[f64],
    expval: &mut [f64],
    grad_params: &mut [f64],
    grad_inputs: Option<&mut [f64]>,
) -> Result<(), QsimError> {
    match step {
        None => shift_vjp(
            e,
            params,
            inputs,
            batch,
            d_expval,
            grad_params,
            grad_inputs,
            None,
        )?,
        Some(h) => difference_vjp(
            e,
            h,
            params,
            inputs,
            batch,
            d_expval,
            grad_params,
            grad_inputs,
        ),
    }
    e.run(params, inputs, batch, None, expval);
    Ok(())
}

/// Every simulator's `vjp_parameter_shift_shots` once its arguments are checked: each shifted
/// circuit estimated from `shots` shots of its own, then `expval` a `shots`-shot estimate at the
/// unshifted point (readout error included).
#[allow(clippy::too_many_arguments)]
fn shots_shift_vjp<E: Engine, R: rand::RngCore>(
    e: &mut E,
    shots: u32,
    rng: &mut R,
    params: &[f64],
    inputs: &[f64],
    batch: usize,
    d_expval: &[f64],
    expval: &mut [f64],
    grad_params: &mut [f64],
    grad_inputs: Option<&mut [f64]>,
) -> Result<(), QsimError> {
    let sh: Shots<'_> = Some((shots, rng));
    shift_vjp(
        e,
        params,
        inputs,
        batch,
        d_expval,
        grad_params,
        grad_inputs,
        sh,
    )?;
    e.run(params, inputs, batch, None, expval);
    e.sample_last(shots, rng, expval)
}

/// Parameter-shift gradients (see [`GradMethod::ParameterShift`]) added into `grad_params`
/// and written into `grad_inputs`; with `shots`, every shifted circuit is estimated from
/// its own shots (the hardware estimator).
#[allow(clippy::too_many_arguments)]
fn shift_vjp<E: Engine>(
    e: &mut E,
    params: &[f64],
    inputs: &[f64],
    batch: usize,
    d_expval: &[f64],
    grad_params: &mut [f64],
    mut grad_inputs: Option<&mut [f64]>,
    mut shots: Shots<'_>,
) -> Result<(), QsimError> {
    let ni = e.n_inputs();
    if let Some(gi) = grad_inputs.as_deref_mut() {
        gi.fill(0.0);
    }
    let half_pi = std::f64::consts::FRAC_PI_2;
    let two = [(half_pi, 0.5)];
    let cp = (2f64.sqrt() + 1.0) / (4.0 * 2f64.sqrt());
    let cm = (2f64.sqrt() - 1.0) / (4.0 * 2f64.sqrt());
    let four = [(half_pi, cp), (3.0 * half_pi, -cm)];
    let mut sc = std::mem::take(e.scratch());
    for oi in 0..e.gates().len() {
        let op = &e.gates()[oi];
        let (kind, n_angles, angles) = (op.kind, op.n_angles, op.angles);
        for (j, &slot) in angles.iter().enumerate().take(n_angles) {
            if !slot.is_variable() {
                continue;
            }
            if matches!(slot, Angle::Input { .. }) && grad_inputs.is_none() {
                continue;
            }
            let four_term = matches!(kind, GateKind::CRX | GateKind::CRY | GateKind::CRZ)
                || (kind == GateKind::CU3 && j == 0);
            let terms: &[(f64, f64)] = if four_term { &four } else { &two };
            sc.g_tmp[..batch].fill(0.0);
            for &(s, coef) in terms {
                let (et, fa, fb) = (&mut sc.e_tmp, &mut sc.f_a, &mut sc.f_b);
                let (sp, sm) = (Some((oi, j, s)), Some((oi, j, -s)));
                let mut run = |sh, f: &mut [f64]| {
                    weighted_run(e, params, inputs, batch, sh, d_expval, &mut shots, et, f)
                };
                let ran = run(sp, fa).and_then(|()| run(sm, fb));
                if let Err(err) = ran {
                    *e.scratch() = sc;
                    return Err(err);
                }
                for b in 0..batch {
                    sc.g_tmp[b] += coef * (sc.f_a[b] - sc.f_b[b]);
                }
            }
            match slot {
                Angle::Param(p) => grad_params[p] += sc.g_tmp[..batch].iter().sum::<f64>(),
                Angle::Input { index, scale } => {
                    if let Some(gi) = grad_inputs.as_deref_mut() {
                        for b in 0..batch {
                            gi[b * ni + index] += scale * sc.g_tmp[b];
                        }
                    }
                }
                Angle::Const(_) => {}
            }
        }
    }
    *e.scratch() = sc;
    Ok(())
}

/// Central finite differences with step `step` in every parameter and input slot.
#[allow(clippy::too_many_arguments)]
fn difference_vjp<E: Engine>(
    e: &mut E,
    step: f64,
    params: &[f64],
    inputs: &[f64],
    batch: usize,
    d_expval: &[f64],
    grad_params: &mut [f64],
    grad_inputs: Option<&mut [f64]>,
) {
    let (ni, np) = (e.n_inputs(), e.n_params());
    let mut sc = std::mem::take(e.scratch());
    sc.pbuf.copy_from_slice(params);
    let inv = 1.0 / (2.0 * step);
    for p in 0..np {
        let (et, fa, fb) = (&mut sc.e_tmp, &mut sc.f_a, &mut sc.f_b);
        sc.pbuf[p] = params[p] + step;
        weighted_exact(e, &sc.pbuf, inputs, batch, d_expval, et, fa);
        sc.pbuf[p] = params[p] - step;
        weighted_exact(e, &sc.pbuf, inputs, batch, d_expval, et, fb);
        sc.pbuf[p] = params[p];
        let s: f64 = (0..batch).map(|b| sc.f_a[b] - sc.f_b[b]).sum();
        grad_params[p] += s * inv;
    }
    if let Some(gi) = grad_inputs {
        let ib = &mut sc.ibuf[..batch * ni];
        ib.copy_from_slice(inputs);
        for idx in 0..ni {
            let (et, fa, fb) = (&mut sc.e_tmp, &mut sc.f_a, &mut sc.f_b);
            for b in 0..batch {
                ib[b * ni + idx] = inputs[b * ni + idx] + step;
            }
            weighted_exact(e, params, ib, batch, d_expval, et, fa);
            for b in 0..batch {
                ib[b * ni + idx] = inputs[b * ni + idx] - step;
            }
            weighted_exact(e, params, ib, batch, d_expval, et, fb);
            for b in 0..batch {
                ib[b * ni + idx] = inputs[b * ni + idx];
                gi[b * ni + idx] = (fa[b] - fb[b]) * inv;
            }
        }
    }
    *e.scratch() = sc;
}

/// Checks the slices of a `vjp` call.
#[allow(clippy::too_many_arguments)]
fn check_vjp_lens(
    n: usize,
    np: usize,
    ni: usize,
    batch: usize,
    d_expval: &[f64],
    expval: &[f64],
    grad_params: &[f64],
    grad_inputs: &Option<&mut [f64]>,
) -> Result<(), QsimError> {
    Simulator::check_len("expval", expval.len(), batch * n)?;
    Simulator::check_len("d_expval", d_expval.len(), batch * n)?;
    Simulator::check_len("grad_params", grad_params.len(), np)?;
    if let Some(gi) = grad_inputs {
        Simulator::check_len("grad_inputs", gi.len(), batch * ni)?;
    }
    Ok(())
}

/// `d` scaled by the readout factors into `out` (the chain rule through `(1 − 2r) ⟨Z⟩`), or
/// `d` itself when there is no readout error.
fn readout_scaled<'a>(ro: &Readout, d: &'a [f64], out: &'a mut [f64]) -> &'a [f64] {
    if ro.is_off() {
        return d;
    }
    let out = &mut out[..d.len()];
    out.copy_from_slice(d);
    ro.apply(out);
    out
}
