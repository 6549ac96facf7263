//! The density-matrix simulator in the Pauli-transfer form: ρ as its real Pauli vector.
//!
//! **Representation.** `ρ = 2⁻ⁿ Σ_P v_P P` over the `4ⁿ` Pauli strings `P` (wire 0 the most
//! significant base-4 digit; digit 0 = I, 1 = X, 2 = Y, 3 = Z), `v_P = Tr(P ρ)`: real, `4ⁿ`
//! numbers instead of `2 · 4ⁿ` — the hermiticity of ρ, used. A one-qubit unitary acts on
//! the `(X, Y, Z)` digits of its wire as a rotation `R ∈ SO(3)` (9 multiplications per
//! 4 entries, against 64 for `U ρ U†` on complex entries); every gate is compiled into such
//! rotations, written as `U3(a₀, a₁, a₂) ↦ Rz(a₁) Ry(a₀) Rz(a₂)` with angles linear in the
//! gate's angles, and the Clifford gates CNOT, CZ, SWAP (signed permutations of the 16
//! digit pairs of their wires): controlled rotations by their textbook two-CNOT (or two-CZ)
//! decompositions, CU3 by Qiskit's. Channels scale digits (amplitude damping also moves
//! `I` into `Z`); the two-qubit depolarizing channel scales every string that is not the
//! identity on both its wires by `1 − λ`. `⟨Z_k⟩ = v_{Z_k}`.
//!
//! **Execution.** The one-qubit steps of each wire between two steps that block them (a
//! Clifford on the wire, a channel kept on the tape, a two-qubit channel met by a translation)
//! are multiplied into one affine map per call, `v_xyz ← M v_xyz + t v_I` — the rotation pieces
//! and every one-qubit channel among them, amplitude damping's `I → Z` the translation `t`
//! (`compose`). The steps are then grouped into passes over at most two wires (`passes`), each
//! one sweep over a block of 4 samples (lanes innermost) in L1-sized tiles (`fused`), over the
//! groups that can be non-zero only: a Clifford relabels the slots of a group instead of
//! moving entries, forward and adjoint.
//!
//! **Adjoint.** `L = Σ_k d_k ⟨Z_k⟩ = ⟨o, v⟩` with `o_{Z_k} = d_k`, propagated backwards by the
//! transposed maps; a rotation's derivative pairs `o` after it with `v` before it:
//! `∂L/∂a_j = Σ_ik (∂R/∂a_j)_ik M_ik`, `M_ik = Σ o_i v_k` (one `M` and one `n_i = Σ o_i v_I` per
//! composite, split into its pieces' by 3 × 3 products), then the chain rule through the
//! linear angle map to the gate's angles and their slots. `v` runs backwards beside `o`:
//! rotations and Cliffords are orthogonal, so un-applying them is exact up to rounding;
//! channels are inverted when every factor is at least ½ (a composite by
//! `M⁻¹ (v_xyz − t v_I)`, `M⁻¹` the product of its elements' inverses; rounding grows by at
//! most 2× per channel; in practice ≈ 1 + 4p/3), and a channel closer to singular keeps its
//! input on a tape per block of samples instead. So the tape is empty at realistic noise
//! levels.
//!
//! **Backward after forward.** The forward pass keeps every block's final state, so
//! [`crate::Simulate::backward`] sweeps those states without running the forward again — one
//! forward pass per training step fewer (a quarter of the arithmetic of forward + adjoint at
//! 5 qubits). Only a circuit with channels on the tape re-runs each block's forward, to
//! record that block's tape (one block's room).

use super::{GradSink, Simulator};
use crate::channel::{PlacedChannel, PlacedPairChannel, Readout};
use crate::circuit::{Angle, Circuit};
use crate::complex::Complex;
use crate::error::QsimError;
use compile::{Part, Piece, Step, clifford, parts, piece_rotation, rotation_derivatives};
use compose::{AFFINE, Comp};
use drive::{PassScratch, Sweep, adjoint_pass, forward_pass};
use fused::Coefs;
use grads::GradCtx;
use kernels::{ChanMode, channel_factors, tape_apply};
use passes::{LOp, Pass};

mod compile;
mod compose;
mod cost;
mod drive;
mod fused;
mod grads;
mod kernels;
mod passes;
mod simulate;

/// Samples in one block: one 4-lane vector of the pass kernels (wider blocks were slower:
/// a 4-lane chunk then uses only part of every cache line it touches).
const LANES: usize = 4;

/// Channels whose every factor is at least this are inverted in the backward sweep (the
/// rounding error grows by at most 1/factor per channel); others keep their input on the tape.
const MIN_INVERTIBLE: f64 = 0.5;

/// Density-matrix simulation in the Pauli-transfer form: the same calls and results as
/// [`crate::DensitySimulator`] (gates, one- and two-qubit noise channels, readout error, shots, adjoint /
/// parameter-shift / finite-difference gradients), about a third of its arithmetic.
#[derive(Debug, Clone)]
pub struct TransferSimulator {
    sv: Simulator,
    circuit: Circuit,
    n: usize,
    len: usize,
    lanes: usize,
    pieces: Vec<Piece>,
    /// The pieces of each wire composed between blocking steps (see [`compose`]).
    comps: Vec<Comp>,
    steps: Vec<Step>,
    /// The steps grouped into sweeps over the block (see [`passes::passes`]).
    passes: Vec<Pass>,
    /// `Λ`, the product of the factors `f` of the two-qubit depolarizing channels in local
    /// passes: each of them runs as `f · diag(1/f on the identity pair, 1 elsewhere)`, the
    /// kernels apply the diagonal (one entry per group instead of fifteen) and `Λ` scales what
    /// is read out of the Pauli vectors — the final expectation values, the shot distribution,
    /// the adjoint's seed (every map is linear, so `v = Λ · v_kernels` at the end and the
    /// gradients are `Λ` times the kernels' sums).
    pair_scale: f64,
    scratch: PassScratch,
    /// `v` of |0…0⟩⟨0…0|: 1 on the strings in {I, Z}ⁿ.
    init: Vec<f64>,
    /// Derivatives `∂R/∂a_j` of every uniform piece (this call).
    udrot: Vec<[[f64; 9]; 3]>,
    /// The parameters the uniform pieces were last computed from (unshifted), when valid.
    uparams: Vec<f64>,
    ucache_valid: bool,
    /// Per call: the rotation (9) and angles (3) of every uniform piece.
    urot: Vec<[f64; 9]>,
    uang: Vec<[f64; 3]>,
    /// Per call: per-sample rotations `(ps * 9 + m) * mb + b` and angles `(ps * 3 + j) * mb + b`.
    prot: Vec<f64>,
    pang: Vec<f64>,
    /// Per call: the uniform composites' maps `(M, t)`, the lane-varying ones' at
    /// `(lane * AFFINE + m) * mb + b`; for the adjoint, their `M⁻¹` (uniform, and at
    /// `(lane * 9 + m) * mb + b`).
    crot: Vec<[f64; AFFINE]>,
    lrot: Vec<f64>,
    cinv: Vec<[f64; 9]>,
    linv: Vec<f64>,
    v: Vec<f64>,
    tape: Vec<f64>,
    o: Vec<f64>,
    /// The state running backwards in the adjoint sweep (one block).
    vw: Vec<f64>,
    diag: Vec<f64>,
    last_batch: Option<usize>,
    readout: Readout,
    d_ro: Vec<f64>,
    /// `forward_each`'s pieces: every uniform piece per-sample, slot `n_ps + uni` of `prot`.
    each_pieces: Vec<Piece>,
    n_ps: usize,
    /// `forward_each`'s composites: every one lane-varying, a uniform one at slot
    /// `n_lane + uni` of `lrot`.
    each_comps: Vec<Comp>,
    /// Whether the pass held came from `forward_each` (no adjoint after it).
    holds_each: bool,
    /// `forward_each`: each lane's last parameters (its rotations kept when unchanged), and
    /// whether `resolve` is to leave the uniform pieces as they are (set only meanwhile).
    lanes_seen: super::api::LaneCache,
    keep_uniform: bool,
}

/// The one- and two-qubit channels of a circuit as steps, in the order they were placed
/// (as the density-matrix simulator and the dense reference read them).
struct NoiseSteps<'a> {
    chans: std::iter::Peekable<std::iter::Enumerate<std::slice::Iter<'a, PlacedChannel>>>,
    pairs: std::iter::Peekable<std::slice::Iter<'a, PlacedPairChannel>>,
}

impl<'a> NoiseSteps<'a> {
    fn new(circuit: &'a Circuit) -> NoiseSteps<'a> {
        NoiseSteps {
            chans: circuit.channels().iter().enumerate().peekable(),
            pairs: circuit.pair_channels().iter().peekable(),
        }
    }

    /// Pushes the channels placed after the first `g` gates; a channel whose factors are
    /// below [`MIN_INVERTIBLE`] gets the next tape slot.
    fn push_after(&mut self, g: usize, steps: &mut Vec<Step>, n_slots: &mut usize) {
        let mut slot_if = |singular: bool| {
            singular.then(|| {
                *n_slots += 1;
                *n_slots - 1
            })
        };
        loop {
            let next_single = self
                .chans
                .peek()
                .filter(|(_, c)| c.after == g)
                .map(|&(j, _)| j);
            if let Some(p) = self
                .pairs
                .next_if(|p| p.after == g && next_single.is_none_or(|j| p.before <= j))
            {
                let f = 1.0 - p.channel.lambda();
                steps.push(Step::Pair {
                    wires: p.wires,
                    f,
                    slot: slot_if(f < MIN_INVERTIBLE),
                });
            } else if let Some((_, c)) = self.chans.next_if(|(_, c)| c.after == g) {
                let (fx, fy, fz, _) = channel_factors(&c.channel);
                steps.push(Step::Channel {
                    wire: c.wire,
                    ch: c.channel,
                    slot: slot_if(fx.min(fy).min(fz) < MIN_INVERTIBLE),
                });
            } else {
                return;
            }
        }
    }
}

/// The composites' map buffers: uniform maps and lane-varying ones, forward and inverse.
struct ComposedMaps<'a> {
    forward: (&'a mut [[f64; AFFINE]], &'a mut [f64]),
    inverse: (&'a mut [[f64; 9]], &'a mut [f64]),
}

/// `Λ` of [`TransferSimulator::pair_scale`]: the product of the local passes' two-qubit
/// depolarizing factors.
fn pair_scale(passes: &[Pass]) -> f64 {
    let local = passes.iter().filter_map(|p| match p {
        Pass::Local(l) => Some(&l.ops),
        Pass::Tape(_) => None,
    });
    local
        .flatten()
        .filter_map(|op| match *op {
            LOp::Pair { f, .. } => Some(f),
            _ => None,
        })
        .product()
}

/// The tape slot of a tape step (a channel).
fn tape_slot(st: &Step) -> Option<usize> {
    match *st {
        Step::Channel { slot, .. } | Step::Pair { slot, .. } => slot,
        Step::Rot(_) | Step::Cliff(_) | Step::Chans { .. } => None,
    }
}

impl TransferSimulator {
    /// A simulator for `circuit` (cloned; channels included) and batches of up to
    /// `max_batch` samples.
    pub fn new(circuit: &Circuit, max_batch: usize) -> Result<TransferSimulator, QsimError> {
        let n = circuit.n_qubits();
        if n > crate::MAX_DENSITY_QUBITS {
            return Err(QsimError::InvalidQubitCount {
                n_qubits: n,
                max: crate::MAX_DENSITY_QUBITS,
            });
        }
        let sv = Simulator::compile(&circuit.without_channels(), max_batch, false)?;
        let too_large = QsimError::TooLarge {
            n_qubits: n,
            batch: max_batch,
        };
        let len = 1usize.checked_shl(2 * n as u32).ok_or(too_large.clone())?;
        let lanes = LANES;
        let (mut pieces, mut cliffs, mut steps) = (Vec::new(), Vec::new(), Vec::new());
        let (mut n_ps, mut n_slots, mut n_uni) = (0usize, 0usize, 0usize);
        let mut noise = NoiseSteps::new(circuit);
        for g in 0..=circuit.len() {
            noise.push_after(g, &mut steps, &mut n_slots);
            let Some(op) = circuit.ops().get(g) else {
                continue;
            };
            let cop = &sv.ops[g];
            for part in parts(op.kind(), op.wires()) {
                match part {
                    Part::U3 { wire, a, b } => {
                        let variable = a.iter().flatten().any(|&x| x != 0.0);
                        let ps = cop.ps.map(|_| {
                            n_ps += 1;
                            n_ps - 1
                        });
                        let grad = variable && (cop.has_param || cop.has_input);
                        let uni = if ps.is_none() {
                            n_uni += 1;
                            n_uni - 1
                        } else {
                            0
                        };
                        let ry_only =
                            a[1] == [0.0; 3] && a[2] == [0.0; 3] && b[1] == 0.0 && b[2] == 0.0;
                        steps.push(Step::Rot(pieces.len()));
                        pieces.push(Piece {
                            gate: g,
                            wire,
                            a,
                            b,
                            ps,
                            grad,
                            uni,
                            ry_only,
                        });
                    }
                    Part::Cliff(kind, w0, w1) => {
                        steps.push(Step::Cliff(cliffs.len()));
                        cliffs.push(clifford(kind, w0, w1)?);
                    }
                }
            }
        }
        let (steps, comps) = compose::compose(&steps, &pieces, &cliffs, n);
        let each_pieces = simulate::each_pieces(&pieces, n_ps);
        let (each_comps, n_lane) = simulate::each_comps(&comps);
        let n_ucomp = comps.len() - n_lane;
        let max_elems = comps.iter().map(|c| c.elems.len()).max().unwrap_or(1);
        let blk = len * lanes;
        let mul = |a: usize, b: usize| a.checked_mul(b).ok_or(too_large.clone());
        let stride = |k: usize| 1usize << (2 * (n - 1 - k));
        let passes = passes::passes(&steps, &comps, &cliffs, n);
        let (max_rot, max_grad) = passes.iter().fold((0, 0), |(r, g), p| match p {
            Pass::Local(l) => (r.max(l.n_rot), g.max(l.n_grad)),
            Pass::Tape(_) => (r, g),
        });
        let pair_scale = pair_scale(&passes);
        let init = (0..len)
            .map(|e| {
                let zi = (0..n).all(|k| matches!((e / stride(k)) % 4, 0 | 3));
                if zi { 1.0 } else { 0.0 }
            })
            .collect();
        let nb = mul(max_batch, n)?;
        Ok(TransferSimulator {
            sv,
            circuit: circuit.clone(),
            n,
            len,
            lanes,
            passes,
            pair_scale,
            scratch: PassScratch::new(max_rot, max_grad, max_elems),
            init,
            udrot: vec![[[0.0; 9]; 3]; n_uni],
            uparams: vec![0.0; circuit.n_params()],
            ucache_valid: false,
            urot: vec![[0.0; 9]; n_uni],
            uang: vec![[0.0; 3]; n_uni],
            prot: vec![0.0; mul(mul(n_ps + n_uni, 9)?, max_batch)?],
            pang: vec![0.0; mul(mul(n_ps, 3)?, max_batch)?],
            crot: vec![[0.0; AFFINE]; n_ucomp],
            lrot: vec![0.0; mul(mul(comps.len(), AFFINE)?, max_batch)?],
            cinv: vec![[0.0; 9]; n_ucomp],
            linv: vec![0.0; mul(mul(comps.len(), 9)?, max_batch)?],
            pieces,
            comps,
            steps,
            v: vec![0.0; mul(len, max_batch)?],
            tape: vec![0.0; mul(blk, n_slots)?],
            o: vec![0.0; blk],
            vw: vec![0.0; blk],
            diag: vec![0.0; 1 << n],
            last_batch: None,
            readout: Readout::none(n),
            d_ro: vec![0.0; nb],
            each_pieces,
            n_ps,
            each_comps,
            holds_each: false,
            lanes_seen: super::api::LaneCache::new(max_batch, circuit.n_params()),
            keep_uniform: false,
        })
    }

    /// The angles of gate `g` for `params` and one input row, `shift` applied.
    fn gate_angles(
        &self,
        g: usize,
        params: &[f64],
        row: &[f64],
        shift: Option<(usize, usize, f64)>,
    ) -> [f64; 3] {
        let op = &self.sv.ops[g];
        let mut a = [0.0; 3];
        for j in 0..op.n_angles {
            a[j] = match op.angles[j] {
                Angle::Param(p) => params[p],
                Angle::Const(c) => c,
                Angle::Input { index, scale } => scale * row[index],
            };
            if let Some((so, sj, d)) = shift
                && so == g
                && sj == j
            {
                a[j] += d;
            }
        }
        a
    }

    fn piece_angles(p: &Piece, g: &[f64; 3]) -> [f64; 3] {
        std::array::from_fn(|j| p.b[j] + (0..3).map(|m| p.a[j][m] * g[m]).sum::<f64>())
    }

    /// Every piece's and composite's rotation for this call.
    fn resolve(
        &mut self,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        shift: Option<(usize, usize, f64)>,
    ) {
        self.resolve_pieces(params, inputs, batch, shift);
        self.compose_rotations(batch);
    }

    /// The composites, their pieces' rotations this call, and the map buffers of both sweeps
    /// (forward `(M, t)`, adjoint `M⁻¹`), borrowed apart.
    fn compose_parts(&mut self) -> (&[Comp], compose::Rots<'_>, ComposedMaps<'_>) {
        let r = compose::Rots {
            pieces: &self.pieces,
            urot: &self.urot,
            prot: &self.prot,
            mb: self.sv.max_batch,
        };
        let maps = ComposedMaps {
            forward: (&mut self.crot[..], &mut self.lrot[..]),
            inverse: (&mut self.cinv[..], &mut self.linv[..]),
        };
        (&self.comps, r, maps)
    }

    /// Every composite's map `(M, t)` from its elements (lanes `0 .. batch`).
    fn compose_rotations(&mut self, batch: usize) {
        let (comps, r, maps) = self.compose_parts();
        compose::per_composite(comps, &r, batch, maps.forward, |c, rot| {
            compose::affine_map(&c.elems, c.affine, rot)
        });
    }

    /// Every composite's `M⁻¹` for the adjoint sweep (lanes `0 .. batch`).
    fn compose_inverses(&mut self, batch: usize) {
        let (comps, r, maps) = self.compose_parts();
        compose::per_composite(comps, &r, batch, maps.inverse, |c, rot| {
            compose::inverse_linear(&c.elems, rot)
        });
    }

    /// Every piece's rotation for this call.
    fn resolve_pieces(
        &mut self,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        shift: Option<(usize, usize, f64)>,
    ) {
        let (ni, mb) = (self.circuit.n_inputs(), self.sv.max_batch);
        // Uniform pieces depend on `params` only: reuse them when the parameters are
        // bit-for-bit those of the last unshifted call.
        let reuse = self.keep_uniform
            || shift.is_none()
                && self.ucache_valid
                && self
                    .uparams
                    .iter()
                    .zip(params)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
        for pi in 0..self.pieces.len() {
            let p = self.pieces[pi];
            match p.ps {
                None if reuse => {}
                None => {
                    let a = Self::piece_angles(&p, &self.gate_angles(p.gate, params, &[], shift));
                    self.uang[p.uni] = a;
                    self.urot[p.uni] = piece_rotation(&p, &a);
                    if p.grad {
                        self.udrot[p.uni] = rotation_derivatives(&a);
                    }
                }
                Some(s) => {
                    for b in 0..batch {
                        let row = &inputs[b * ni..(b + 1) * ni];
                        let a =
                            Self::piece_angles(&p, &self.gate_angles(p.gate, params, row, shift));
                        let r = piece_rotation(&p, &a);
                        for m in 0..9 {
                            self.prot[(s * 9 + m) * mb + b] = r[m];
                        }
                        for j in 0..3 {
                            self.pang[(s * 3 + j) * mb + b] = a[j];
                        }
                    }
                }
            }
        }
        if !reuse {
            self.ucache_valid = shift.is_none();
            if shift.is_none() {
                self.uparams.copy_from_slice(params);
            }
        }
    }

    fn forward_impl(
        &mut self,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
        shift: Option<(usize, usize, f64)>,
        expval: &mut [f64],
    ) {
        self.resolve(params, inputs, batch, shift);
        let n = self.n;
        let mut b0 = 0;
        while b0 < batch {
            let w = self.lanes.min(batch - b0);
            self.run_block(b0, w, false);
            self.block_expval(b0, w, &mut expval[b0 * n..(b0 + w) * n]);
            b0 += w;
        }
        self.last_batch = Some(batch);
    }

    /// Stride of wire `k`'s digit.
    fn stride(&self, k: usize) -> usize {
        1 << (2 * (self.n - 1 - k))
    }

    fn run_block(&mut self, b0: usize, w: usize, record: bool) {
        let len = self.len;
        let v = &mut self.v[b0 * len..(b0 + w) * len];
        for (e, &x) in self.init.iter().enumerate() {
            v[e * w..(e + 1) * w].fill(x);
        }
        let k = Coefs {
            comps: &self.comps,
            urot: &self.crot,
            lrot: &self.lrot,
            uinv: &self.cinv,
            linv: &self.linv,
            mb: self.sv.max_batch,
        };
        for pass in &self.passes {
            match pass {
                Pass::Local(l) => forward_pass(l, &k, &mut self.scratch, v, w, b0),
                &Pass::Tape(i) => {
                    if let (true, Some(t)) = (record, tape_slot(&self.steps[i])) {
                        let o = t * len * self.lanes;
                        self.tape[o..o + len * w].copy_from_slice(v);
                    }
                    tape_apply(&self.steps[i], self.n, v, w, ChanMode::Forward);
                }
            }
        }
    }

    /// Entry `at` of the held Pauli vectors as the true state has it: the kernels' value
    /// times `Λ` (every read of `v` out of the simulator goes through here).
    fn entry(&self, at: usize) -> f64 {
        self.pair_scale * self.v[at]
    }

    fn block_expval(&self, b0: usize, w: usize, out: &mut [f64]) {
        let (n, len) = (self.n, self.len);
        for k in 0..n {
            let e = 3 * self.stride(k);
            for l in 0..w {
                out[l * n + k] = self.entry(b0 * len + e * w + l);
            }
        }
    }

    fn adjoint_impl(
        &mut self,
        batch: usize,
        d_expval: &[f64],
        grad_params: &mut [f64],
        grad_inputs: Option<&mut [f64]>,
        mut expval: Option<&mut [f64]>,
    ) {
        let n = self.n;
        self.compose_inverses(batch);
        let mut sink = GradSink::new(grad_params, grad_inputs, self.circuit.n_inputs());
        // without `expval` the pass held is swept: its final states are in `self.v`
        let run = expval.is_some() || self.has_tape();
        let mut b0 = 0;
        while b0 < batch {
            let w = self.lanes.min(batch - b0);
            if run {
                self.run_block(b0, w, true);
            }
            if let Some(e) = expval.as_deref_mut() {
                self.block_expval(b0, w, &mut e[b0 * n..(b0 + w) * n]);
            }
            sink.b0 = b0;
            self.sweep_block(b0, w, &d_expval[b0 * n..(b0 + w) * n], &mut sink);
            b0 += w;
        }
    }

    /// Whether a channel keeps its input on the tape (then the adjoint runs each block's
    /// forward again to record it).
    fn has_tape(&self) -> bool {
        self.passes
            .iter()
            .any(|p| matches!(*p, Pass::Tape(i) if tape_slot(&self.steps[i]).is_some()))
    }

    fn sweep_block(&mut self, b0: usize, w: usize, d: &[f64], sink: &mut GradSink<'_>) {
        let (n, len) = (self.n, self.len);
        let o = &mut self.o[..len * w];
        o.fill(0.0);
        for k in 0..n {
            let e = 3 * (1 << (2 * (n - 1 - k)));
            for l in 0..w {
                o[e * w + l] = self.pair_scale * d[l * n + k];
            }
        }
        // v runs backwards beside o: the orthogonal pieces and Cliffords are un-applied
        // exactly, channels inverted (or restored from the tape).
        let v = &mut self.vw[..len * w];
        v.copy_from_slice(&self.v[b0 * len..(b0 + w) * len]);
        let k = Coefs {
            comps: &self.comps,
            urot: &self.crot,
            lrot: &self.lrot,
            uinv: &self.cinv,
            linv: &self.linv,
            mb: self.sv.max_batch,
        };
        let sw = Sweep {
            k,
            g: GradCtx {
                pieces: &self.pieces,
                comps: &self.comps,
                ops: &self.sv.ops,
                udrot: &self.udrot,
                urot: &self.urot,
                prot: &self.prot,
                pang: &self.pang,
                mb: self.sv.max_batch,
            },
        };
        for pass in self.passes.iter().rev() {
            match pass {
                Pass::Local(l) => adjoint_pass(l, &sw, &mut self.scratch, v, o, w, b0, sink),
                &Pass::Tape(i) => {
                    let st = &self.steps[i];
                    match tape_apply(st, n, o, w, ChanMode::Dual) {
                        Some(t) => {
                            let off = t * len * self.lanes;
                            v.copy_from_slice(&self.tape[off..off + len * w]);
                        }
                        None => _ = tape_apply(st, n, v, w, ChanMode::Inverse),
                    }
                }
            }
        }
    }

    fn locate(&self, sample: usize) -> Result<(usize, usize, usize), QsimError> {
        super::api::locate(self.last_batch, self.lanes, self.len, sample)
    }

    /// The Pauli vector `v_P = Tr(P ρ)` of `sample` (length `4ⁿ`).
    pub fn pauli_vector(&self, sample: usize) -> Result<Vec<f64>, QsimError> {
        let (off, w, l) = self.locate(sample)?;
        Ok((0..self.len).map(|e| self.entry(off + e * w + l)).collect())
    }

    /// The final density matrix of `sample` as `(re, im)`, row-major `2ⁿ × 2ⁿ`.
    pub fn density(&self, sample: usize) -> Result<(Vec<f64>, Vec<f64>), QsimError> {
        let v = self.pauli_vector(sample)?;
        let (n, dim) = (self.n, 1usize << self.n);
        let (mut re, mut im) = (vec![0.0; dim * dim], vec![0.0; dim * dim]);
        let scale = 1.0 / dim as f64;
        for (e, &x) in v.iter().enumerate() {
            if x == 0.0 {
                continue;
            }
            let digit = |k: usize| (e >> (2 * (n - 1 - k))) & 3;
            let flip: usize = (0..n)
                .filter(|&k| matches!(digit(k), 1 | 2))
                .map(|k| 1 << (n - 1 - k))
                .sum();
            for r in 0..dim {
                // Entry (r, r ⊕ flip) of the Pauli string: Π_k of X: 1, Y: −i (bit 0) / i,
                // Z: ±1, I: 1.
                let mut ph = Complex::ONE;
                for k in 0..n {
                    let bit = (r >> (n - 1 - k)) & 1;
                    ph = match (digit(k), bit) {
                        (2, 0) => ph * Complex::new(0.0, -1.0),
                        (2, _) => ph * Complex::I,
                        (3, 1) => -ph,
                        _ => ph,
                    };
                }
                let c = r ^ flip;
                re[r * dim + c] += scale * x * ph.re;
                im[r * dim + c] += scale * x * ph.im;
            }
        }
        Ok((re, im))
    }
}
