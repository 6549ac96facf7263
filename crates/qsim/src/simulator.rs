//! The batched simulator: forward pass, ⟨Z⟩, gradients and finite-shot sampling.

use crate::circuit::{Angle, Circuit};
use crate::complex::Complex;
use crate::error::QsimError;
use crate::fastmath;
use crate::gate::{GateKind, Mat2, Pauli, Trig, base_mat2, dmat_t, dmat2, mat_t};
use crate::kernels::{self, contract, mask};
use crate::state::StateVector;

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
#[derive(Debug, Clone)]
pub struct Simulator {
    circuit: Circuit,
    n: usize,
    dim: usize,
    max_batch: usize,
    lanes: usize,
    ops: Vec<COp>,
    umat: Vec<Mat2>,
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
    ps_u: Vec<f64>,
    ps_ang: Vec<f64>,
    st_re: Vec<f64>,
    st_im: Vec<f64>,
    w_re: Vec<f64>,
    w_im: Vec<f64>,
    l_re: Vec<f64>,
    l_im: Vec<f64>,
    macc: Vec<f64>,
    dt: Vec<f64>,
    hbuf: Vec<f64>,
    probs: Vec<f64>,
    last_batch: Option<usize>,
    e_tmp: Vec<f64>,
    f_a: Vec<f64>,
    f_b: Vec<f64>,
    g_tmp: Vec<f64>,
    pbuf: Vec<f64>,
    ibuf: Vec<f64>,
    cdf: Vec<f64>,
    ones: Vec<u64>,
}

impl Simulator {
    /// A simulator for `circuit` (cloned) and batches of up to `max_batch` samples.
    pub fn new(circuit: &Circuit, max_batch: usize) -> Result<Simulator, QsimError> {
        let n = circuit.n_qubits();
        let dim = 1usize << n;
        let too_large = QsimError::TooLarge {
            n_qubits: n,
            batch: max_batch,
        };
        let st_len = dim.checked_mul(max_batch).ok_or(too_large.clone())?;
        let lanes = (BLOCK_BYTES / (16 * dim)).clamp(1, MAX_LANES);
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
            if ops[i].rot.is_none() || ops[i].cmask != 0 {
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
        let mut sim = Simulator {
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
            ops,
            ps_u: vec![0.0; ps_len(8)?],
            ps_ang: vec![0.0; ps_len(3)?],
            st_re: vec![0.0; st_len],
            st_im: vec![0.0; st_len],
            w_re: vec![0.0; blk],
            w_im: vec![0.0; blk],
            l_re: vec![0.0; blk],
            l_im: vec![0.0; blk],
            macc: vec![0.0; 8 * lanes.max(kernels::RUN_CAP)],
            dt: vec![0.0; n * lanes],
            hbuf: vec![0.0; lanes],
            probs: vec![0.0; (n + 1) * lanes],
            last_batch: None,
            e_tmp: vec![0.0; nb],
            f_a: vec![0.0; max_batch],
            f_b: vec![0.0; max_batch],
            g_tmp: vec![0.0; max_batch],
            pbuf: vec![0.0; circuit.n_params()],
            ibuf: vec![0.0; nib],
            cdf: vec![0.0; dim],
            ones: vec![0; n],
        };
        // Fixed gates never change: compute their matrices once.
        for (oi, op) in sim.ops.iter().enumerate() {
            if op.n_angles == 0 {
                sim.umat[oi] = base_mat2(op.kind, &[0.0; 3]);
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
        let ni = self.circuit.n_inputs();
        let mb = self.max_batch;
        let n = self.n;
        let dim = self.dim;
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
                    fastmath::sin_cos(half, &mut rest[..batch], &mut cs[..batch]);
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
                            self.ps_u[(s * 8 + 2 * k) * mb + b] = u.r[k];
                            self.ps_u[(s * 8 + 2 * k + 1) * mb + b] = u.i[k];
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
        let mut b0 = 0;
        while b0 < batch {
            let w = self.lanes.min(batch - b0);
            let off = b0 * dim;
            let re = &mut self.st_re[off..off + dim * w];
            let im = &mut self.st_im[off..off + dim * w];
            re.fill(0.0);
            im.fill(0.0);
            re[..w].fill(1.0);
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
                        kernels::apply_rot(re, im, w, dim, tm, cm, axis, e[0], e[1], 1.0);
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
                            kernels::PerLaneMat::<false> { e },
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
            self.umat[oi] = mat_t(op.kind, &self.utrig[oi]);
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
        self.backward_impl(batch, d_expval, grad_params, grad_inputs);
        Ok(())
    }

    fn backward_impl(
        &mut self,
        batch: usize,
        d_expval: &[f64],
        grad_params: &mut [f64],
        mut grad_inputs: Option<&mut [f64]>,
    ) {
        let ni = self.circuit.n_inputs();
        let (n, dim, mb) = (self.n, self.dim, self.max_batch);
        if let Some(gi) = grad_inputs.as_deref_mut() {
            gi.fill(0.0);
        }
        let want_inputs = grad_inputs.is_some();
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
                    dt[k * w + l] = d[l * n + k];
                }
            }
            let h = &mut self.hbuf[..w];
            for a in 0..dim {
                h.fill(0.0);
                for k in 0..n {
                    let dk = &dt[k * w..(k + 1) * w];
                    if a & mask(n, k) == 0 {
                        h.iter_mut().zip(dk).for_each(|(x, y)| *x += y);
                    } else {
                        h.iter_mut().zip(dk).for_each(|(x, y)| *x -= y);
                    }
                }
                let (lra, lia) = (&mut lr[a * w..(a + 1) * w], &mut li[a * w..(a + 1) * w]);
                let (pra, pia) = (&pr[a * w..(a + 1) * w], &pi[a * w..(a + 1) * w]);
                for l in 0..w {
                    lra[l] = h[l] * pra[l];
                    lia[l] = h[l] * pia[l];
                }
            }
            for (oi, op) in self.ops.iter().enumerate().rev() {
                let (tm, cm) = (op.tmask, op.cmask);
                if op.skip {
                    continue;
                }
                if op.kind == GateKind::SWAP {
                    kernels::swap(pr, pi, w, dim, tm, cm);
                    kernels::swap(lr, li, w, dim, tm, cm);
                    continue;
                }
                if let Some(r) = op.chain {
                    let rop = &self.ops[r];
                    let e = per_lane(&self.ps_u, rop.ps.unwrap_or(0), mb, b0, w);
                    let axis = rop.rot.unwrap_or(Pauli::Y);
                    let u = &self.umat[oi];
                    kernels::adjoint_rot_then_u3(
                        pr,
                        pi,
                        lr,
                        li,
                        w,
                        dim,
                        tm,
                        axis,
                        e[0],
                        e[1],
                        u,
                        &mut self.macc,
                    );
                    let acc = &self.macc[..5 * w];
                    let sum = |k: usize| acc[k * w..(k + 1) * w].iter().sum::<f64>();
                    let ep = self.utrig[oi].ep;
                    let g = [
                        ep.re * sum(1) - ep.im * sum(2),
                        -2.0 * sum(0),
                        -2.0 * sum(3),
                    ];
                    for j in 0..3 {
                        if let Angle::Param(p) = op.angles[j] {
                            grad_params[p] += g[j];
                        }
                    }
                    match rop.angles[0] {
                        Angle::Param(p) => grad_params[p] += sum(4),
                        Angle::Input { index, scale } => {
                            if let Some(gi) = grad_inputs.as_deref_mut() {
                                for l in 0..w {
                                    gi[(b0 + l) * ni + index] += scale * acc[4 * w + l];
                                }
                            }
                        }
                        Angle::Const(_) => {}
                    }
                    continue;
                }
                let need = op.has_param || (op.has_input && want_inputs);
                if need && let Some(axis) = op.kind.rotation_axis() {
                    // Rotations: one generator accumulator per lane (see `adjoint_rotation`).
                    let coef = match op.ps {
                        None => kernels::RotCoef::Uniform(self.umat[oi]),
                        Some(s) => {
                            let e = per_lane(&self.ps_u, s, mb, b0, w);
                            kernels::RotCoef::Lanes(e[0], e[1])
                        }
                    };
                    kernels::adjoint_rotation(
                        pr,
                        pi,
                        lr,
                        li,
                        w,
                        dim,
                        tm,
                        cm,
                        axis,
                        coef,
                        &mut self.macc,
                    );
                    let acc = &self.macc[..w];
                    match op.angles[0] {
                        Angle::Param(p) => grad_params[p] += acc.iter().sum::<f64>(),
                        Angle::Input { index, scale } => {
                            if let Some(gi) = grad_inputs.as_deref_mut() {
                                for (l, g) in acc.iter().enumerate() {
                                    gi[(b0 + l) * ni + index] += scale * g;
                                }
                            }
                        }
                        Angle::Const(_) => {}
                    }
                    continue;
                }
                if need && op.ps.is_none() && matches!(op.kind, GateKind::U3 | GateKind::CU3) {
                    kernels::adjoint_u3(
                        pr,
                        pi,
                        lr,
                        li,
                        w,
                        dim,
                        tm,
                        cm,
                        &self.umat[oi],
                        &mut self.macc,
                    );
                    let acc = &self.macc[..4 * w];
                    let sum = |k: usize| acc[k * w..(k + 1) * w].iter().sum::<f64>();
                    let ep = self.utrig[oi].ep;
                    let g = [
                        ep.re * sum(1) - ep.im * sum(2),
                        -2.0 * sum(0),
                        -2.0 * sum(3),
                    ];
                    for j in 0..3 {
                        if let Angle::Param(p) = op.angles[j] {
                            grad_params[p] += g[j];
                        }
                    }
                    continue;
                }
                let macc = &mut self.macc[..8 * w];
                if need {
                    macc.fill(0.0);
                }
                let macc_opt = if need { Some(&mut *macc) } else { None };
                match (op.ps, op.rot) {
                    (None, _) => {
                        let m = self.umat[oi].adjoint();
                        kernels::adjoint_with(
                            pr,
                            pi,
                            lr,
                            li,
                            w,
                            dim,
                            tm,
                            cm,
                            |_: usize, a: f64, b: f64, c: f64, d: f64| kernels::mv(&m, a, b, c, d),
                            macc_opt,
                        );
                    }
                    (Some(s), Some(axis)) => {
                        let e = per_lane(&self.ps_u, s, mb, b0, w);
                        kernels::adjoint_rot(
                            pr, pi, lr, li, w, dim, tm, cm, axis, e[0], e[1], macc_opt,
                        );
                    }
                    (Some(s), None) => {
                        let e = per_lane(&self.ps_u, s, mb, b0, w);
                        kernels::adjoint_with(
                            pr,
                            pi,
                            lr,
                            li,
                            w,
                            dim,
                            tm,
                            cm,
                            kernels::PerLaneMat::<true> { e },
                            macc_opt,
                        );
                    }
                }
                if !need {
                    continue;
                }
                if op.ps.is_none() {
                    let mut m = [0.0; 8];
                    for (k, mk) in m.iter_mut().enumerate() {
                        *mk = macc[k * w..(k + 1) * w].iter().sum();
                    }
                    for j in 0..op.n_angles {
                        if let Angle::Param(p) = op.angles[j] {
                            grad_params[p] += contract(&dmat_t(op.kind, &self.utrig[oi], j), &m);
                        }
                    }
                    continue;
                }
                let s = op.ps.unwrap_or(0);
                let e = per_lane(&self.ps_u, s, mb, b0, w);
                for l in 0..w {
                    let b = b0 + l;
                    let mut m = [0.0; 8];
                    for (k, mk) in m.iter_mut().enumerate() {
                        *mk = macc[k * w + l];
                    }
                    let mut a = [0.0; 3];
                    if op.rot.is_none() {
                        for (j, aj) in a.iter_mut().enumerate().take(op.n_angles) {
                            *aj = self.ps_ang[(s * 3 + j) * mb + b];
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
                                    c: e[0][l],
                                    s: e[1][l],
                                    ..Trig::default()
                                };
                                dmat_t(op.kind, &t, 0)
                            }
                            None => dmat2(op.kind, &a, j),
                        };
                        let g = contract(&du, &m);
                        match slot {
                            Angle::Param(p) => grad_params[p] += g,
                            Angle::Input { index, scale } => {
                                if let Some(gi) = grad_inputs.as_deref_mut() {
                                    gi[b * ni + index] += scale * g;
                                }
                            }
                            Angle::Const(_) => {}
                        }
                    }
                }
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
        mut grad_inputs: Option<&mut [f64]>,
    ) -> Result<(), QsimError> {
        self.check_inputs(params, inputs, batch)?;
        let n = self.n;
        let ni = self.circuit.n_inputs();
        let np = self.circuit.n_params();
        Self::check_len("expval", expval.len(), batch * n)?;
        Self::check_len("d_expval", d_expval.len(), batch * n)?;
        Self::check_len("grad_params", grad_params.len(), np)?;
        if let Some(gi) = &grad_inputs {
            Self::check_len("grad_inputs", gi.len(), batch * ni)?;
        }
        match method {
            GradMethod::Adjoint => {
                self.forward_impl(params, inputs, batch, None, expval);
                self.backward_impl(batch, d_expval, grad_params, grad_inputs);
            }
            GradMethod::ParameterShift => {
                if let Some(gi) = grad_inputs.as_deref_mut() {
                    gi.fill(0.0);
                }
                let half_pi = std::f64::consts::FRAC_PI_2;
                let two = [(half_pi, 0.5)];
                let cp = (2f64.sqrt() + 1.0) / (4.0 * 2f64.sqrt());
                let cm = (2f64.sqrt() - 1.0) / (4.0 * 2f64.sqrt());
                let four = [(half_pi, cp), (3.0 * half_pi, -cm)];
                let mut e_tmp = std::mem::take(&mut self.e_tmp);
                let mut g = std::mem::take(&mut self.g_tmp);
                let mut fa = std::mem::take(&mut self.f_a);
                let mut fb = std::mem::take(&mut self.f_b);
                for oi in 0..self.ops.len() {
                    let op = &self.ops[oi];
                    let (kind, n_angles, angles) = (op.kind, op.n_angles, op.angles);
                    for (j, &slot) in angles.iter().enumerate().take(n_angles) {
                        if !slot.is_variable() {
                            continue;
                        }
                        if matches!(slot, Angle::Input { .. }) && grad_inputs.is_none() {
                            continue;
                        }
                        let four_term =
                            matches!(kind, GateKind::CRX | GateKind::CRY | GateKind::CRZ)
                                || (kind == GateKind::CU3 && j == 0);
                        let terms: &[(f64, f64)] = if four_term { &four } else { &two };
                        g[..batch].fill(0.0);
                        for &(s, coef) in terms {
                            self.forward_impl(
                                params,
                                inputs,
                                batch,
                                Some((oi, j, s)),
                                &mut e_tmp[..batch * n],
                            );
                            weighted(&e_tmp[..batch * n], d_expval, n, &mut fa[..batch]);
                            self.forward_impl(
                                params,
                                inputs,
                                batch,
                                Some((oi, j, -s)),
                                &mut e_tmp[..batch * n],
                            );
                            weighted(&e_tmp[..batch * n], d_expval, n, &mut fb[..batch]);
                            for b in 0..batch {
                                g[b] += coef * (fa[b] - fb[b]);
                            }
                        }
                        match slot {
                            Angle::Param(p) => grad_params[p] += g[..batch].iter().sum::<f64>(),
                            Angle::Input { index, scale } => {
                                if let Some(gi) = grad_inputs.as_deref_mut() {
                                    for b in 0..batch {
                                        gi[b * ni + index] += scale * g[b];
                                    }
                                }
                            }
                            Angle::Const(_) => {}
                        }
                    }
                }
                self.e_tmp = e_tmp;
                self.g_tmp = g;
                self.f_a = fa;
                self.f_b = fb;
                self.forward_impl(params, inputs, batch, None, expval);
            }
            GradMethod::FiniteDifference { step } => {
                if !(step.is_finite() && step > 0.0) {
                    return Err(QsimError::InvalidStep { step });
                }
                let mut e_tmp = std::mem::take(&mut self.e_tmp);
                let mut fa = std::mem::take(&mut self.f_a);
                let mut fb = std::mem::take(&mut self.f_b);
                let mut pbuf = std::mem::take(&mut self.pbuf);
                let mut ibuf = std::mem::take(&mut self.ibuf);
                pbuf.copy_from_slice(params);
                let inv = 1.0 / (2.0 * step);
                for p in 0..np {
                    pbuf[p] = params[p] + step;
                    self.forward_impl(&pbuf, inputs, batch, None, &mut e_tmp[..batch * n]);
                    weighted(&e_tmp[..batch * n], d_expval, n, &mut fa[..batch]);
                    pbuf[p] = params[p] - step;
                    self.forward_impl(&pbuf, inputs, batch, None, &mut e_tmp[..batch * n]);
                    weighted(&e_tmp[..batch * n], d_expval, n, &mut fb[..batch]);
                    pbuf[p] = params[p];
                    let s: f64 = (0..batch).map(|b| fa[b] - fb[b]).sum();
                    grad_params[p] += s * inv;
                }
                if let Some(gi) = grad_inputs {
                    let ib = &mut ibuf[..batch * ni];
                    ib.copy_from_slice(inputs);
                    for idx in 0..ni {
                        for b in 0..batch {
                            ib[b * ni + idx] = inputs[b * ni + idx] + step;
                        }
                        self.forward_impl(params, ib, batch, None, &mut e_tmp[..batch * n]);
                        weighted(&e_tmp[..batch * n], d_expval, n, &mut fa[..batch]);
                        for b in 0..batch {
                            ib[b * ni + idx] = inputs[b * ni + idx] - step;
                        }
                        self.forward_impl(params, ib, batch, None, &mut e_tmp[..batch * n]);
                        weighted(&e_tmp[..batch * n], d_expval, n, &mut fb[..batch]);
                        for b in 0..batch {
                            ib[b * ni + idx] = inputs[b * ni + idx];
                            gi[b * ni + idx] = (fa[b] - fb[b]) * inv;
                        }
                    }
                }
                self.e_tmp = e_tmp;
                self.f_a = fa;
                self.f_b = fb;
                self.pbuf = pbuf;
                self.ibuf = ibuf;
                self.forward_impl(params, inputs, batch, None, expval);
            }
        }
        Ok(())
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
            re[a] = self.st_re[off + a * w + l];
            im[a] = self.st_im[off + a * w + l];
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
    /// `shots` basis states per sample from `|ψ_i|²` (joint over all qubits, as a device
    /// would return them) and writes the mean of `Z_k` into `out[b * n_qubits + k]`.
    /// Deterministic for a given `rng` state.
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
            let mut acc = 0.0;
            for a in 0..self.dim {
                let (r, i) = (self.st_re[off + a * w + l], self.st_im[off + a * w + l]);
                acc += r * r + i * i;
                self.cdf[a] = acc;
            }
            self.ones.fill(0);
            for _ in 0..shots {
                let u = rng.random::<f64>() * acc;
                let idx = self.cdf.partition_point(|&c| c <= u).min(self.dim - 1);
                for k in 0..n {
                    if idx & mask(n, k) != 0 {
                        self.ones[k] += 1;
                    }
                }
            }
            for k in 0..n {
                let ones = self.ones[k] as f64;
                out[b * n + k] = (shots as f64 - 2.0 * ones) / shots as f64;
            }
        }
        Ok(())
    }
}

/// The 8 per-lane coefficient arrays of per-sample gate `s` for samples `b0..b0+w`.
#[inline]
fn per_lane(ps_u: &[f64], s: usize, mb: usize, b0: usize, w: usize) -> [&[f64]; 8] {
    std::array::from_fn(|k| {
        let o = (s * 8 + k) * mb + b0;
        &ps_u[o..o + w]
    })
}

/// `f_b = Σ_k d[b·n+k] e[b·n+k]`.
fn weighted(e: &[f64], d: &[f64], n: usize, f: &mut [f64]) {
    for (b, fb) in f.iter_mut().enumerate() {
        *fb = (0..n).map(|k| d[b * n + k] * e[b * n + k]).sum();
    }
}
