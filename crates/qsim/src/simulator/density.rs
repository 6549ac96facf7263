//! The batched density-matrix simulator: the same gates as the state-vector one, noise
//! channels between them, readout error, shots and three gradient methods.
//!
//! **Representation.** ρ of `n` qubits is stored vectorised, `ρ[r][c]` at index `r·2^n + c`
//! (row-major, wire 0 the most significant bit of `r` and of `c`), i.e. as a `2n`-qubit
//! "state" whose first `n` virtual wires are the row index and last `n` the column index.
//! A gate `U` on wire `k` is then `U` on virtual wire `k` and `Ū` on virtual wire `n + k`
//! (`U ρ U† = (U ⊗ Ū) vec ρ`), so every state-vector kernel runs unchanged on blocks of
//! samples, batch innermost. Channels act on the 2×2 block of their wire in closed form
//! ([`crate::Channel`]), never as a dense superoperator.
//!
//! **Adjoint in the Heisenberg picture.** `L = Σ_k d_k Tr(Z_k ρ) = ⟨⟨O|ρ⟩⟩` with
//! `O = Σ_k d_k Z_k`, propagated backwards: `O ← U† O U` through a gate, `O ← Σ K† O K`
//! through a channel. For a parameterised gate, `∂L/∂θ = 2 Re ⟨⟨O|(∂U ⊗ I)(I ⊗ Ū)|ρ⟩⟩` with
//! `O` the observable after the gate (and after the channels that follow it) and `ρ` the
//! state before it; with `σ = (U ⊗ Ū) ρ` the state right after the gate this is exactly the
//! state-vector adjoint step on the row side with ψ = σ and λ = O. The forward pass keeps σ
//! of every parameterised gate on a **tape per block of samples** (never for the whole
//! batch): its size is `gates with angles × 4^n × 16 B × lanes`.

use super::api::{self, Batch, Engine, Scratch, Shift, Simulate, check_len};
use super::{BlockGate, COp, GateView, GradSink, Pair, Simulator, adjoint_step, diag_h, per_lane};
use crate::channel::{Readout, Transfer};
use crate::circuit::Circuit;
use crate::error::QsimError;
use crate::gate::{GateKind, Mat2, Pauli};
use crate::kernels::{self, mask};

/// Bytes of one block of density matrices (real + imaginary): 16 samples at 4 qubits.
const BLOCK_BYTES: usize = 64 * 1024;
/// Fewer lanes than this fill the vector registers poorly and multiply the loop overhead
/// per amplitude pair; a single sample instead vectorises over runs of amplitudes (and keeps
/// the adjoint tape small): measured at 5 qubits, 2 or 4 lanes were slower per sample than 1.
const MIN_LANES: usize = 8;
/// Largest number of samples in one block.
const MAX_LANES: usize = 64;
/// The imaginary arrays start this many entries into their allocation. Large buffers are
/// page-aligned, so without an offset `re[i]` and `im[i]` would lie a multiple of 4 KiB
/// apart and every paired load and store would alias in the store buffer ("4K aliasing";
/// measured: the 5-qubit forward pass at B = 32 ran 1.7× slower per sample than at B = 1).
const IM_PAD: usize = 72;

/// One step of the program: a gate (index into the compiled gates) or a channel.
#[derive(Debug, Clone, Copy)]
enum Step {
    Gate(usize),
    Channel {
        t: Transfer,
        rm: usize,
        cm: usize,
    },
    /// A two-qubit depolarizing channel (self-dual): λ and the masks of its wires' row and
    /// column bits `[row a, row b, col a, col b]`.
    Pair {
        lambda: f64,
        masks: [usize; 4],
    },
}

/// Which matrix a gate contributes on one side of `U ρ U†` or `U† O U`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    /// `U` (rows, forward).
    U,
    /// `Ū` (columns, forward).
    Conj,
    /// `U†` (rows, backward).
    Adj,
    /// `Uᵀ` (columns, backward).
    Trans,
}

impl Side {
    fn of(self, m: &Mat2) -> Mat2 {
        match self {
            Side::U => *m,
            Side::Conj => m.conj(),
            Side::Adj => m.adjoint(),
            Side::Trans => m.transpose(),
        }
    }

    /// The sign of `sin θ/2` that turns a rotation about `axis` into this side's matrix:
    /// `conj RX(θ) = RX(−θ)`, `RYᵀ = RY(−θ)`, `RZ` conjugates to `RZ(−θ)`, and so on.
    fn rot_sign(self, axis: Pauli) -> f64 {
        match (self, axis) {
            (Side::U, _) => 1.0,
            (Side::Adj, _) => -1.0,
            (Side::Conj, Pauli::Y) | (Side::Trans, Pauli::X | Pauli::Z) => 1.0,
            (Side::Conj, _) | (Side::Trans, Pauli::Y) => -1.0,
        }
    }
}

/// A reusable density-matrix simulator for one [`Circuit`] (gates and noise channels),
/// with every buffer sized for `max_batch` samples and allocated in
/// [`DensitySimulator::new`]; no call allocates afterwards.
///
/// Same calls as [`Simulator`]: `forward`, `backward` (adjoint, Heisenberg picture),
/// `vjp` with any [`GradMethod`], shots, readout error. `backward` after `forward` reruns
/// the forward pass block by block to record its tape; `vjp` with
/// [`GradMethod::Adjoint`] does both in one pass and is the cheaper call.
#[derive(Debug, Clone)]
pub struct DensitySimulator {
    /// The compiled gates and their per-call coefficients (its state buffers are unused).
    sv: Simulator,
    circuit: Circuit,
    n: usize,
    dim: usize,
    dim2: usize,
    lanes: usize,
    steps: Vec<Step>,
    /// Tape slot of every gate that may need a gradient.
    slot: Vec<Option<usize>>,
    n_slots: usize,
    rho_re: Vec<f64>,
    rho_im: Vec<f64>,
    tape_re: Vec<f64>,
    tape_im: Vec<f64>,
    o_re: Vec<f64>,
    o_im: Vec<f64>,
    macc: Vec<f64>,
    dt: Vec<f64>,
    hbuf: Vec<f64>,
    diag: Vec<f64>,
    last_batch: Option<usize>,
    /// Whether the pass held came from `forward_each` (no adjoint after it).
    holds_each: bool,
    readout: Readout,
    d_ro: Vec<f64>,
}

impl DensitySimulator {
    /// A simulator for `circuit` (cloned; channels included) and batches of up to
    /// `max_batch` samples.
    pub fn new(circuit: &Circuit, max_batch: usize) -> Result<DensitySimulator, QsimError> {
        let n = circuit.n_qubits();
        if n > crate::MAX_DENSITY_QUBITS {
            return Err(QsimError::InvalidQubitCount {
                n_qubits: n,
                max: crate::MAX_DENSITY_QUBITS,
            });
        }
        let sv = Simulator::compile(&circuit.without_channels(), max_batch, false)?;
        let dim = 1usize << n;
        let too_large = QsimError::TooLarge {
            n_qubits: n,
            batch: max_batch,
        };
        let dim2 = dim.checked_mul(dim).ok_or(too_large.clone())?;
        let lanes = match (BLOCK_BYTES / (16 * dim2)).min(MAX_LANES) {
            l if l >= MIN_LANES => l,
            _ => 1,
        };
        let mut slot = vec![None; sv.ops.len()];
        let mut n_slots = 0;
        for (oi, op) in sv.ops.iter().enumerate() {
            if op.has_param || op.has_input {
                slot[oi] = Some(n_slots);
                n_slots += 1;
            }
        }
        let steps = program(circuit, n);
        let rho_len = dim2.checked_mul(max_batch).ok_or(too_large.clone())?;
        let blk = dim2 * lanes;
        let tape_len = blk.checked_mul(n_slots).ok_or(too_large.clone())?;
        let nb = max_batch.checked_mul(n).ok_or(too_large)?;
        Ok(DensitySimulator {
            sv,
            circuit: circuit.clone(),
            n,
            dim,
            dim2,
            lanes,
            steps,
            slot,
            n_slots,
            rho_re: vec![0.0; rho_len],
            rho_im: vec![0.0; rho_len + IM_PAD],
            tape_re: vec![0.0; tape_len],
            tape_im: vec![0.0; tape_len + IM_PAD],
            o_re: vec![0.0; blk],
            o_im: vec![0.0; blk + IM_PAD],
            macc: vec![0.0; 8 * lanes.max(kernels::RUN_CAP)],
            dt: vec![0.0; n * lanes],
            hbuf: vec![0.0; lanes],
            diag: vec![0.0; dim],
            last_batch: None,
            holds_each: false,
            readout: Readout::none(n),
            d_ro: vec![0.0; nb],
        })
    }

    /// Bytes of the adjoint tape (one block of samples).
    pub fn tape_bytes(&self) -> usize {
        16 * self.n_slots * self.dim2 * self.lanes
    }

    /// Every block's forward pass with the coefficients resolved (`each`: the uniform gates'
    /// matrices per lane, see [`Simulate::forward_each`]), `⟨Z⟩` into `expval`.
    fn run_blocks(&mut self, batch: usize, expval: &mut [f64], each: bool) {
        let n = self.n;
        let mut b0 = 0;
        while b0 < batch {
            let w = self.lanes.min(batch - b0);
            self.run_block(b0, w, false, each);
            self.block_expval(b0, w, &mut expval[b0 * n..(b0 + w) * n]);
            b0 += w;
        }
        self.last_batch = Some(batch);
        self.holds_each = each;
    }

    /// Per block: the forward pass with its tape, `⟨Z⟩` when `expval` is given, then the
    /// Heisenberg-picture sweep.
    fn adjoint_impl(
        &mut self,
        batch: usize,
        d_expval: &[f64],
        grad_params: &mut [f64],
        grad_inputs: Option<&mut [f64]>,
        mut expval: Option<&mut [f64]>,
    ) {
        let n = self.n;
        let mut sink = GradSink::new(grad_params, grad_inputs, self.circuit.n_inputs());
        let want_inputs = sink.needs_inputs();
        let mut b0 = 0;
        while b0 < batch {
            let w = self.lanes.min(batch - b0);
            self.run_block(b0, w, true, false);
            if let Some(e) = expval.as_deref_mut() {
                self.block_expval(b0, w, &mut e[b0 * n..(b0 + w) * n]);
            }
            sink.b0 = b0;
            self.sweep_block(
                b0,
                w,
                &d_expval[b0 * n..(b0 + w) * n],
                want_inputs,
                &mut sink,
            );
            b0 += w;
        }
    }

    /// The forward pass of samples `b0 .. b0 + w` into their slot of `rho`; with `record`,
    /// σ after every gate that may need a gradient is copied to the tape.
    fn run_block(&mut self, b0: usize, w: usize, record: bool, each: bool) {
        let (n, dim2) = (self.n, self.dim2);
        let off = b0 * dim2;
        let re = &mut self.rho_re[off..off + dim2 * w];
        let im = &mut self.rho_im[IM_PAD + off..IM_PAD + off + dim2 * w];
        re.fill(0.0);
        im.fill(0.0);
        re[..w].fill(1.0);
        let v = view(&self.sv, each);
        for step in &self.steps {
            match *step {
                Step::Gate(oi) => {
                    apply_side(&v, oi, BlockGate::new(re, im, w, dim2, b0), n, Side::U);
                    apply_side(&v, oi, BlockGate::new(re, im, w, dim2, b0), 0, Side::Conj);
                    if let (true, Some(t)) = (record, self.slot[oi]) {
                        let o = t * dim2 * self.lanes;
                        self.tape_re[o..o + dim2 * w].copy_from_slice(re);
                        self.tape_im[IM_PAD + o..IM_PAD + o + dim2 * w].copy_from_slice(im);
                    }
                }
                Step::Channel { t, rm, cm } => kernels::channel(re, im, w, dim2, rm, cm, &t),
                Step::Pair { lambda, masks } => {
                    kernels::depolarize_pair(re, im, w, dim2, masks, lambda)
                }
            }
        }
    }

    /// The backward sweep of one block (its tape recorded by `run_block`).
    fn sweep_block(
        &mut self,
        b0: usize,
        w: usize,
        d: &[f64],
        want_inputs: bool,
        sink: &mut GradSink<'_>,
    ) {
        let (n, dim, dim2) = (self.n, self.dim, self.dim2);
        let lr = &mut self.o_re[..dim2 * w];
        let li = &mut self.o_im[IM_PAD..IM_PAD + dim2 * w];
        // O = Σ_k d_k Z_k: diagonal, real.
        lr.fill(0.0);
        li.fill(0.0);
        let dt = &mut self.dt[..n * w];
        for l in 0..w {
            for k in 0..n {
                dt[k * w + l] = d[l * n + k];
            }
        }
        let h = &mut self.hbuf[..w];
        for r in 0..dim {
            diag_h(r, n, w, dt, h);
            let a = r * dim + r;
            lr[a * w..(a + 1) * w].copy_from_slice(h);
        }
        let v = view(&self.sv, false);
        for step in self.steps.iter().rev() {
            let oi = match *step {
                Step::Channel { t, rm, cm } => {
                    kernels::channel(lr, li, w, dim2, rm, cm, &t.dual());
                    continue;
                }
                Step::Pair { lambda, masks } => {
                    kernels::depolarize_pair(lr, li, w, dim2, masks, lambda);
                    continue;
                }
                Step::Gate(oi) => oi,
            };
            let op = &v.ops[oi];
            let needed = op.has_param || (op.has_input && want_inputs);
            match self.slot[oi] {
                Some(t) if needed && op.kind != GateKind::SWAP => {
                    let o = t * dim2 * self.lanes;
                    let bufs = Pair {
                        pr: &mut self.tape_re[o..o + dim2 * w],
                        pi: &mut self.tape_im[IM_PAD + o..IM_PAD + o + dim2 * w],
                        lr: &mut *lr,
                        li: &mut *li,
                        w,
                        dim: dim2,
                        b0,
                    };
                    adjoint_step(&v, oi, n, bufs, &mut self.macc, sink);
                }
                _ => apply_side(&v, oi, BlockGate::new(lr, li, w, dim2, b0), n, Side::Adj),
            }
            apply_side(&v, oi, BlockGate::new(lr, li, w, dim2, b0), 0, Side::Trans);
        }
    }

    /// `⟨Z_k⟩` of the block's samples from the diagonals of their density matrices.
    fn block_expval(&self, b0: usize, w: usize, out: &mut [f64]) {
        let (n, dim, dim2) = (self.n, self.dim, self.dim2);
        let re = &self.rho_re[b0 * dim2..(b0 + w) * dim2];
        out[..w * n].fill(0.0);
        for r in 0..dim {
            let a = r * dim + r;
            let p = &re[a * w..(a + 1) * w];
            for l in 0..w {
                for k in 0..n {
                    if r & mask(n, k) == 0 {
                        out[l * n + k] += p[l];
                    } else {
                        out[l * n + k] -= p[l];
                    }
                }
            }
        }
    }

    fn locate(&self, sample: usize) -> Result<(usize, usize, usize), QsimError> {
        api::locate(self.last_batch, self.lanes, self.dim2, sample)
    }

    /// Copies the final density matrix of `sample` (row-major `2^n × 2^n`) into `re`, `im`.
    pub fn density_into(
        &self,
        sample: usize,
        re: &mut [f64],
        im: &mut [f64],
    ) -> Result<(), QsimError> {
        let (off, w, l) = self.locate(sample)?;
        check_len("re", re.len(), self.dim2)?;
        check_len("im", im.len(), self.dim2)?;
        for a in 0..self.dim2 {
            re[a] = self.rho_re[off + a * w + l];
            im[a] = self.rho_im[IM_PAD + off + a * w + l];
        }
        Ok(())
    }

    /// The final density matrix of `sample` as `(re, im)`, row-major `2^n × 2^n`.
    pub fn density(&self, sample: usize) -> Result<(Vec<f64>, Vec<f64>), QsimError> {
        let (mut re, mut im) = (vec![0.0; self.dim2], vec![0.0; self.dim2]);
        self.density_into(sample, &mut re, &mut im)?;
        Ok((re, im))
    }
}

impl Engine for DensitySimulator {
    fn gates(&self) -> &[COp] {
        &self.sv.ops
    }
    fn scratch(&mut self) -> &mut Scratch {
        &mut self.sv.scratch
    }
    fn readout_mut(&mut self) -> &mut Readout {
        &mut self.readout
    }
    fn d_ro(&mut self) -> &mut Vec<f64> {
        &mut self.d_ro
    }
    fn run(&mut self, b: &Batch<'_>, shift: Shift, expval: &mut [f64]) {
        self.sv.resolve(b.params, b.inputs, b.batch, shift);
        self.run_blocks(b.batch, expval, false);
    }
    fn run_each(&mut self, b: &Batch<'_>, expval: &mut [f64]) {
        self.sv.resolve_each(b);
        self.run_blocks(b.batch, expval, true);
    }
    fn holds_each(&self) -> bool {
        self.holds_each
    }
    fn prepare(&mut self, b: &Batch<'_>) {
        self.sv.resolve(b.params, b.inputs, b.batch, None);
        self.last_batch = Some(b.batch);
        self.holds_each = false;
    }
    fn adjoint(
        &mut self,
        batch: usize,
        d: &[f64],
        gp: &mut [f64],
        gi: Option<&mut [f64]>,
        expval: Option<&mut [f64]>,
    ) {
        self.adjoint_impl(batch, d, gp, gi, expval);
    }
    /// The diagonal of ρ (the noisy distribution).
    fn distribution(&mut self, sample: usize) -> Result<(&mut [f64], &Readout), QsimError> {
        let (off, w, l) = self.locate(sample)?;
        for r in 0..self.dim {
            self.diag[r] = self.rho_re[off + (r * self.dim + r) * w + l];
        }
        Ok((&mut self.diag, &self.readout))
    }
}

impl Simulate for DensitySimulator {
    fn circuit(&self) -> &Circuit {
        &self.circuit
    }
    fn max_batch(&self) -> usize {
        self.sv.max_batch
    }
    fn last_batch(&self) -> Option<usize> {
        self.last_batch
    }
    fn readout(&self) -> &Readout {
        &self.readout
    }
}

/// The gates and channels of `circuit` in order (channels after the gates they follow; one-
/// and two-qubit channels in the order they were placed).
fn program(circuit: &Circuit, n: usize) -> Vec<Step> {
    let n_steps = circuit.len() + circuit.channels().len() + circuit.pair_channels().len();
    let mut steps = Vec::with_capacity(n_steps);
    let mut ch = circuit.channels().iter().enumerate().peekable();
    let mut pairs = circuit.pair_channels().iter().peekable();
    for g in 0..=circuit.len() {
        loop {
            let next_single = ch.peek().filter(|(_, c)| c.after == g).map(|&(j, _)| j);
            if let Some(p) =
                pairs.next_if(|p| p.after == g && next_single.is_none_or(|j| p.before <= j))
            {
                let [a, b] = p.wires;
                let (ma, mb) = (mask(n, a), mask(n, b));
                steps.push(Step::Pair {
                    lambda: p.channel.lambda(),
                    masks: [ma << n, mb << n, ma, mb],
                });
            } else if let Some((_, c)) = ch.next_if(|(_, c)| c.after == g) {
                let cm = mask(n, c.wire);
                steps.push(Step::Channel {
                    t: c.channel.transfer(),
                    rm: cm << n,
                    cm,
                });
            } else {
                break;
            }
        }
        if g < circuit.len() {
            steps.push(Step::Gate(g));
        }
    }
    steps
}

/// The gates of `sv` as resolved; `each`: with their per-lane matrices of `forward_each`.
fn view(sv: &Simulator, each: bool) -> GateView<'_, f64> {
    GateView {
        ops: &sv.ops,
        umat: &sv.umat,
        utrig: &sv.utrig,
        ps_u: &sv.ps_u,
        ps_ang: &sv.ps_ang,
        each_u: each.then_some(&sv.each_u[..]),
        mb: sv.max_batch,
    }
}

/// Applies gate `oi`'s `side` matrix on the virtual wire of its masks shifted by `sh` bits
/// (`n`: the row side, 0: the column side) to a block of vectorised density matrices.
fn apply_side(v: &GateView<'_, f64>, oi: usize, blk: BlockGate<'_, f64>, sh: usize, side: Side) {
    let BlockGate {
        re,
        im,
        w,
        dim: dim2,
        b0,
    } = blk;
    let op = &v.ops[oi];
    let (tm, cm) = (op.tmask << sh, op.cmask << sh);
    if op.kind == GateKind::SWAP {
        kernels::swap(re, im, w, dim2, tm, cm);
        return;
    }
    match (op.ps, op.rot) {
        (None, _) if v.each_u.is_some() && op.uslot.is_some() => {
            let (eu, u) = (v.each_u.unwrap_or(&[]), op.uslot.unwrap_or(0));
            let e = per_lane(eu, u, v.mb, b0, w);
            let u3 = matches!(op.kind, GateKind::U3 | GateKind::CU3);
            let blk = BlockGate::new(re, im, w, dim2, b0);
            match side {
                Side::U => apply_lanes::<{ kernels::PLAIN }>(blk, tm, cm, e, u3),
                Side::Conj => apply_lanes::<{ kernels::CONJ }>(blk, tm, cm, e, u3),
                Side::Adj => apply_lanes::<{ kernels::ADJ }>(blk, tm, cm, e, u3),
                Side::Trans => apply_lanes::<{ kernels::TRANS }>(blk, tm, cm, e, u3),
            }
        }
        (None, _) => {
            let m = side.of(&v.umat[oi]);
            if matches!(op.kind, GateKind::U3 | GateKind::CU3) {
                kernels::apply_u3(re, im, w, dim2, tm, cm, &m);
            } else {
                kernels::apply(re, im, w, dim2, tm, cm, &m);
            }
        }
        (Some(s), Some(axis)) => {
            let e = per_lane(v.ps_u, s, v.mb, b0, w);
            let sign = side.rot_sign(axis);
            kernels::apply_rot(re, im, w, dim2, tm, cm, axis, e[0], e[1], sign);
        }
        (Some(s), None) => {
            let e = per_lane(v.ps_u, s, v.mb, b0, w);
            match side {
                Side::U => kernels::apply_with(
                    re,
                    im,
                    w,
                    dim2,
                    tm,
                    cm,
                    kernels::PerLaneMat::<_, { kernels::PLAIN }> { e },
                ),
                Side::Conj => kernels::apply_with(
                    re,
                    im,
                    w,
                    dim2,
                    tm,
                    cm,
                    kernels::PerLaneMat::<_, { kernels::CONJ }> { e },
                ),
                Side::Adj => kernels::apply_with(
                    re,
                    im,
                    w,
                    dim2,
                    tm,
                    cm,
                    kernels::PerLaneMat::<_, { kernels::ADJ }> { e },
                ),
                Side::Trans => kernels::apply_with(
                    re,
                    im,
                    w,
                    dim2,
                    tm,
                    cm,
                    kernels::PerLaneMat::<_, { kernels::TRANS }> { e },
                ),
            }
        }
    }
}

/// One matrix per lane (`e`, [`kernels::PerLaneMat`] order) transformed by `MODE`, applied as
/// the uniform path would apply that lane's matrix (`u3`: a real `00` entry).
fn apply_lanes<const MODE: u8>(
    blk: BlockGate<'_, f64>,
    tm: usize,
    cm: usize,
    e: [&[f64]; 8],
    u3: bool,
) {
    let BlockGate { re, im, w, dim, .. } = blk;
    if u3 {
        kernels::apply_with(re, im, w, dim, tm, cm, kernels::PerLaneU3::<_, MODE> { e });
    } else {
        kernels::apply_with(re, im, w, dim, tm, cm, kernels::PerLaneMat::<_, MODE> { e });
    }
}
