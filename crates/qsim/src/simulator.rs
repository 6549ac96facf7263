//! The batched simulator: forward pass, ⟨Z⟩, gradients and finite-shot sampling.

use crate::channel::Readout;
use crate::circuit::{Angle, Circuit};
use crate::complex::Complex;
use crate::error::QsimError;
use crate::fastmath;
use crate::gate::{GateKind, Mat2, Pauli, Trig, base_mat2, dmat_t, dmat2, mat_t};
use crate::kernels::{self, contract, mask};
use crate::real::{Real, cross2, dot2};
use crate::state::StateVector;

mod api;
mod density;
#[cfg(test)]
mod sample_last_tests;
mod transfer;
pub use api::{Batch, Simulate, Vjp};
use api::{Engine, LaneCache, Scratch, Shift, check_len};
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
pub struct COp {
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
    /// Index among the uniform gates with angles (their per-lane matrices in
    /// [`SimulatorIn::forward_each`]'s `each_u`).
    uslot: Option<usize>,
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
    /// `forward_each`: every uniform gate's matrix per lane, `(uslot * 8 + k) * mb + b`.
    each_u: Vec<T>,
    /// Whether the pass held came from `forward_each` (no adjoint after it).
    holds_each: bool,
    /// `forward_each`: each lane's last parameters (its `each_u` kept when unchanged), and
    /// whether `resolve` is to leave the uniform gates as they are (set only meanwhile).
    lanes_seen: LaneCache,
    keep_uniform: bool,
    /// Lanes per block of the pass held (`lanes`, or 1 after `forward_each`).
    held_lanes: usize,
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
                n_channels: circuit.channels().len() + circuit.pair_channels().len(),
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
                uslot: None,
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
        let (mut n_uang, mut n_uslots) = (0, 0);
        for (oi, op) in ops.iter_mut().enumerate() {
            if op.ps.is_none() {
                uoff[oi] = n_uang;
                n_uang += op.n_angles;
                if op.n_angles > 0 {
                    op.uslot = Some(n_uslots);
                    n_uslots += 1;
                }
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
            each_u: vec![
                T::ZERO;
                n_uslots
                    .checked_mul(8 * max_batch)
                    .ok_or(too_large.clone())?
            ],
            holds_each: false,
            lanes_seen: LaneCache::new(max_batch, circuit.n_params()),
            keep_uniform: false,
            held_lanes: lanes,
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
        let reuse = self.keep_uniform
            || shift.is_none()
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
        let n = self.n;
        let mut b0 = 0;
        while b0 < batch {
            let w = self.lanes.min(batch - b0);
            self.run_block(b0 * self.dim, w, b0, &mut expval[b0 * n..(b0 + w) * n]);
            b0 += w;
        }
        self.last_batch = Some(batch);
        self.held_lanes = self.lanes;
        self.holds_each = false;
    }

    /// One block of `w` states at `off` of the state buffers from `|0…0⟩`, the per-sample
    /// coefficients read from lane `b0`, `⟨Z⟩` into `expval` (`w × n`).
    fn run_block(&mut self, off: usize, w: usize, b0: usize, expval: &mut [f64]) {
        let (mb, dim) = (self.max_batch, self.dim);
        let re = &mut self.st_re[off..off + dim * w];
        let im = &mut self.st_im[off..off + dim * w];
        re.fill(T::ZERO);
        im.fill(T::ZERO);
        re[..w].fill(T::ONE);
        for (oi, op) in self.ops.iter().enumerate() {
            if op.skip {
                continue;
            }
            let gate = BlockGate::new(&mut *re, &mut *im, w, dim, b0);
            apply_gate(gate, &self.ops, oi, &self.umat[oi], &self.ps_u, mb);
        }
        kernels::expval_z(re, im, w, self.n, expval, &mut self.probs);
    }

    /// `forward_each` of the state vector: every sample as a forward pass of it alone — its
    /// coefficients by [`SimulatorIn::resolve`] with batch 1 (a lane whose parameters are
    /// unchanged since its last `forward_each` restores its uniform matrices from `each_u`
    /// instead), then its own block of one lane (at this size one lane runs faster than a
    /// block of lanes with a matrix each). The uniform-matrix cache is invalid afterwards.
    fn run_each_lane(&mut self, b: &Batch<'_>, expval: &mut [f64]) {
        let (n, np, ni, mb) = (
            self.n,
            self.circuit.n_params(),
            self.circuit.n_inputs(),
            self.max_batch,
        );
        for s in 0..b.batch {
            let (row, x) = (
                &b.params[s * np..(s + 1) * np],
                &b.inputs[s * ni..(s + 1) * ni],
            );
            let kept = self.lanes_seen.hit(s, row);
            for (oi, op) in self.ops.iter().enumerate() {
                let (Some(u), m) = (op.uslot, &mut self.umat[oi]) else {
                    continue;
                };
                if kept {
                    for k in 0..4 {
                        m.r[k] = self.each_u[(u * 8 + 2 * k) * mb + s];
                        m.i[k] = self.each_u[(u * 8 + 2 * k + 1) * mb + s];
                    }
                }
            }
            self.keep_uniform = kept;
            self.resolve(row, x, 1, None);
            self.keep_uniform = false;
            self.ucache_valid = false;
            if !kept {
                self.store_lane(s);
            }
            self.run_block(s * self.dim, 1, 0, &mut expval[s * n..(s + 1) * n]);
        }
        self.last_batch = Some(b.batch);
        self.held_lanes = 1;
        self.holds_each = true;
    }

    /// The uniform matrices into lane `s` of `each_u`.
    fn store_lane(&mut self, s: usize) {
        let mb = self.max_batch;
        for (oi, op) in self.ops.iter().enumerate() {
            if let Some(u) = op.uslot {
                let m = &self.umat[oi];
                for k in 0..4 {
                    self.each_u[(u * 8 + 2 * k) * mb + s] = m.r[k];
                    self.each_u[(u * 8 + 2 * k + 1) * mb + s] = m.i[k];
                }
            }
        }
    }

    /// The coefficients of every sample of `b` (one parameter set each) as a forward pass of
    /// that sample alone would compute them — [`SimulatorIn::resolve`] with batch 1, lane 0
    /// then copied to the sample's lane (the uniform matrices into `each_u`, recomputed only
    /// when the lane's parameters changed since its last `forward_each`): the density-matrix
    /// simulator's `forward_each`.
    fn resolve_each(&mut self, b: &Batch<'_>) {
        let (np, ni, mb) = (
            self.circuit.n_params(),
            self.circuit.n_inputs(),
            self.max_batch,
        );
        for s in (0..b.batch).rev() {
            let (row, x) = (
                &b.params[s * np..(s + 1) * np],
                &b.inputs[s * ni..(s + 1) * ni],
            );
            let kept = self.lanes_seen.hit(s, row);
            self.keep_uniform = kept;
            self.resolve(row, x, 1, None);
            self.keep_uniform = false;
            if s > 0 {
                for row in self.ps_u.chunks_exact_mut(mb) {
                    row[s] = row[0];
                }
                for row in self.ps_ang.chunks_exact_mut(mb) {
                    row[s] = row[0];
                }
            }
            if !kept {
                self.store_lane(s);
            }
        }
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
                each_u: None,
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
                    w,
                    dim,
                    b0,
                };
                adjoint_step(&view, oi, 0, bufs, &mut self.macc, &mut sink);
            }
            b0 += w;
        }
    }

    fn locate(&self, sample: usize) -> Result<(usize, usize, usize), QsimError> {
        api::locate(self.last_batch, self.held_lanes, self.dim, sample)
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
        check_len("re", re.len(), self.dim)?;
        check_len("im", im.len(), self.dim)?;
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
}

impl<T: Real> Engine for SimulatorIn<T> {
    fn gates(&self) -> &[COp] {
        &self.ops
    }
    fn scratch(&mut self) -> &mut Scratch {
        &mut self.scratch
    }
    fn readout_mut(&mut self) -> &mut Readout {
        &mut self.readout
    }
    fn d_ro(&mut self) -> &mut Vec<f64> {
        &mut self.d_ro
    }
    fn run(&mut self, b: &Batch<'_>, shift: Shift, expval: &mut [f64]) {
        self.forward_impl(b.params, b.inputs, b.batch, shift, expval);
    }
    fn run_each(&mut self, b: &Batch<'_>, expval: &mut [f64]) {
        self.run_each_lane(b, expval);
    }
    fn holds_each(&self) -> bool {
        self.holds_each
    }
    fn prepare(&mut self, b: &Batch<'_>) {
        self.resolve(b.params, b.inputs, b.batch, None);
    }
    fn adjoint(
        &mut self,
        batch: usize,
        d: &[f64],
        gp: &mut [f64],
        gi: Option<&mut [f64]>,
        expval: Option<&mut [f64]>,
    ) {
        if let Some(e) = expval {
            self.run_blocks(batch, e);
        }
        self.backward_impl(batch, d, gp, gi);
    }
    fn distribution(&mut self, sample: usize) -> Result<(&mut [f64], &Readout), QsimError> {
        let (off, w, l) = self.locate(sample)?;
        for a in 0..self.dim {
            let (r, i) = (self.st_re[off + a * w + l], self.st_im[off + a * w + l]);
            let (r, i) = (r.to_f64(), i.to_f64());
            self.cdf[a] = dot2(r, r, i, i);
        }
        Ok((&mut self.cdf, &self.readout))
    }
}

impl<T: Real> Simulate for SimulatorIn<T> {
    fn circuit(&self) -> &Circuit {
        &self.circuit
    }
    fn max_batch(&self) -> usize {
        self.max_batch
    }
    fn last_batch(&self) -> Option<usize> {
        self.last_batch
    }
    fn readout(&self) -> &Readout {
        &self.readout
    }
}

/// One block of states while a gate is applied: `w` lanes from sample `b0`, `dim` amplitudes.
struct BlockGate<'a, T> {
    re: &'a mut [T],
    im: &'a mut [T],
    w: usize,
    dim: usize,
    b0: usize,
}

impl<'a, T> BlockGate<'a, T> {
    fn new(re: &'a mut [T], im: &'a mut [T], w: usize, dim: usize, b0: usize) -> Self {
        BlockGate { re, im, w, dim, b0 }
    }
}

/// Applies gate `oi` of `ops` to a block of states: a uniform gate by its matrix `u`, a
/// per-sample gate by its coefficients in `ps_u`.
fn apply_gate<T: Real>(
    g: BlockGate<'_, T>,
    ops: &[COp],
    oi: usize,
    u: &Mat2<T>,
    ps_u: &[T],
    mb: usize,
) {
    let BlockGate { re, im, w, dim, b0 } = g;
    let op = &ops[oi];
    let (tm, cm) = (op.tmask, op.cmask);
    if op.kind == GateKind::SWAP {
        kernels::swap(re, im, w, dim, tm, cm);
        return;
    }
    if let Some(r) = op.chain {
        let rop = &ops[r];
        let e = per_lane(ps_u, rop.ps.unwrap_or(0), mb, b0, w);
        let axis = rop.rot.unwrap_or(Pauli::Y);
        let m = *u;
        let then = move |_l: usize, a: T, b: T, x: T, y: T| kernels::mv_r00(&m, a, b, x, y);
        kernels::apply_rot_then(re, im, w, dim, tm, axis, e[0], e[1], then);
        return;
    }
    match (op.ps, op.rot) {
        (None, _) if matches!(op.kind, GateKind::U3 | GateKind::CU3) => {
            kernels::apply_u3(re, im, w, dim, tm, cm, u)
        }
        (None, _) => kernels::apply(re, im, w, dim, tm, cm, u),
        (Some(s), Some(axis)) => {
            let e = per_lane(ps_u, s, mb, b0, w);
            kernels::apply_rot(re, im, w, dim, tm, cm, axis, e[0], e[1], T::ONE);
        }
        (Some(s), None) => {
            let e = per_lane(ps_u, s, mb, b0, w);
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
    /// `forward_each`'s per-lane matrices of the uniform gates, when in use.
    pub each_u: Option<&'a [T]>,
    pub mb: usize,
}

/// The two registers of an adjoint step on a block of `w` lanes from sample `b0`, `dim`
/// entries each: ψ (the state after the gate; un-applied) and λ (the back-propagated
/// observable; un-applied).
struct Pair<'a, T> {
    pub pr: &'a mut [T],
    pub pi: &'a mut [T],
    pub lr: &'a mut [T],
    pub li: &'a mut [T],
    pub w: usize,
    pub dim: usize,
    pub b0: usize,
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
fn adjoint_step<T: Real>(
    v: &GateView<'_, T>,
    oi: usize,
    sh: usize,
    b: Pair<'_, T>,
    macc: &mut [T],
    sink: &mut GradSink<'_>,
) {
    let op = &v.ops[oi];
    let (tm, cm, mb) = (op.tmask << sh, op.cmask << sh, v.mb);
    let Pair {
        pr,
        pi,
        lr,
        li,
        w,
        dim,
        b0,
    } = b;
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
