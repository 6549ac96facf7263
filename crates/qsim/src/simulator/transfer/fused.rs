//! Running the fused blocks of [`super::blocks`]: the forward pass and the adjoint sweep of
//! one block of [`LANES`] samples, group by group through a local buffer.

use super::TransferSimulator;
use super::blocks::{Block, LStep};
use super::compile::{Clifford, Piece, contract3, lane_angle_grads};
use super::kernels::{
    ChanMode, Lane, accumulate, channel_apply, cliff_apply, rot_lanes, rot_uniform, scale_xyz,
};
use crate::simulator::{COp, GradSink};

/// What the block sweeps read: the compiled pieces and this call's coefficients.
struct Ctx<'a> {
    pieces: &'a [Piece],
    cliffs: &'a [Clifford],
    ops: &'a [COp],
    urot: &'a [[f64; 9]],
    udrot: &'a [[[f64; 9]; 3]],
    /// Per-sample rotations `[(q * 9 + m) * nblk + blk]` and angles `[(q * 3 + j) * nblk + blk]`.
    prot: &'a [Lane],
    pang: &'a [Lane],
    nblk: usize,
    /// This block of lanes, and its number of real samples.
    blk: usize,
    w: usize,
}

impl Ctx<'_> {
    /// Rotation piece `pi` on `buf` (`transpose`: `Rᵀ`).
    fn rot(&self, buf: &mut [Lane], ll: usize, pi: usize, s: usize, transpose: bool) {
        let p = &self.pieces[pi];
        match p.ps {
            None => rot_uniform(buf, ll, s, &self.urot[p.uni], transpose),
            Some(q) => rot_lanes(buf, ll, s, &self.lane_rot(q), transpose),
        }
    }

    /// Per-sample piece `q`'s rotation in every lane of the block.
    fn lane_rot(&self, q: usize) -> [Lane; 9] {
        std::array::from_fn(|m| self.prot[(q * 9 + m) * self.nblk + self.blk])
    }

    /// Rotation piece `pi` followed by the diagonal channel `f` folded into it: a uniform
    /// piece as one matrix `diag(f) R`, a per-sample piece with `diag(f)` multiplied into
    /// its lanes' rotations.
    fn rot_folded(&self, buf: &mut [Lane], ll: usize, pi: usize, s: usize, f: &[f64; 3]) {
        let p = &self.pieces[pi];
        match p.ps {
            None => {
                let r = &self.urot[p.uni];
                let fr: [f64; 9] = std::array::from_fn(|m| f[m / 3] * r[m]);
                rot_uniform(buf, ll, s, &fr, false);
            }
            Some(q) => {
                let r = self.lane_rot(q);
                let fr: [Lane; 9] = std::array::from_fn(|m| r[m].map(|x| f[m / 3] * x));
                rot_lanes(buf, ll, s, &fr, false);
            }
        }
    }

    /// Sends piece `pi`'s gradients (from its accumulator `m`, `M_ik` per lane) through its
    /// angle map to the gate's slots.
    fn piece_grads(&self, pi: usize, m: &[Lane; 9], sink: &mut GradSink<'_>) {
        let p = &self.pieces[pi];
        let op = &self.ops[p.gate];
        let to_gate = |ga: [f64; 3]| -> [f64; 3] {
            std::array::from_fn(|m| (0..3).map(|j| ga[j] * p.a[j][m]).sum())
        };
        match p.ps {
            None => {
                // Padding lanes carry o = 0, so they add exact zeros.
                let m: [f64; 9] = std::array::from_fn(|k| m[k].iter().sum());
                let gg = to_gate(contract3(&self.udrot[p.uni], &m));
                for j in 0..op.n_angles {
                    sink.add_total(op.angles[j], gg[j]);
                }
            }
            Some(q) => {
                let at = |x: &[Lane], i: usize, l: usize| x[i * self.nblk + self.blk][l];
                for l in 0..self.w {
                    let ml: [f64; 9] = std::array::from_fn(|k| m[k][l]);
                    let a: [f64; 3] = std::array::from_fn(|j| at(self.pang, q * 3 + j, l));
                    let r: [f64; 9] = std::array::from_fn(|k| at(self.prot, q * 9 + k, l));
                    let gg = to_gate(lane_angle_grads(p, &a, &r, &ml));
                    for j in 0..op.n_angles {
                        if op.angles[j].is_variable() {
                            sink.add_lane(op.angles[j], l, gg[j]);
                        }
                    }
                }
            }
        }
    }

    /// The block's steps forwards on one group's local buffer; a channel with a tape slot
    /// first hands its input to `store`.
    fn forward(&self, blk: &Block, buf: &mut [Lane], store: &mut impl FnMut(usize, &[Lane])) {
        let ll = blk.local_len();
        for st in &blk.steps {
            match *st {
                LStep::Rot { pi, s, fold, .. } => match fold {
                    None => self.rot(buf, ll, pi, s, false),
                    Some(f) => self.rot_folded(buf, ll, pi, s, &f),
                },
                LStep::Cliff { ci, s0, s1, cb } => {
                    cliff_apply(buf, &blk.cbases[cb], s0, s1, &self.cliffs[ci], false);
                }
                LStep::Channel { ch, s, slot } => {
                    if let Some(t) = slot {
                        store(t, buf);
                    }
                    channel_apply(buf, ll, s, &ch, ChanMode::Forward);
                }
            }
        }
    }
}

/// Copies group `e`'s entries of `v` into `loc`.
fn gather(blk: &Block, v: &[Lane], e: usize, loc: &mut [Lane]) {
    for &(q, o, c) in &blk.runs {
        loc[q..q + c].copy_from_slice(&v[e + o..e + o + c]);
    }
}

/// Copies `loc` back to group `e`'s entries of `v`.
fn scatter(blk: &Block, loc: &[Lane], e: usize, v: &mut [Lane]) {
    for &(q, o, c) in &blk.runs {
        v[e + o..e + o + c].copy_from_slice(&loc[q..q + c]);
    }
}

/// Whether a rotation piece's gradient is wanted.
fn wants(p: &Piece, ops: &[COp], want_inputs: bool) -> bool {
    let op = &ops[p.gate];
    p.grad && (op.has_param || (op.has_input && want_inputs))
}

impl TransferSimulator {
    /// The context of lane block `blk` holding `w` real samples.
    fn ctx(&self, blk: usize, w: usize) -> Ctx<'_> {
        Ctx {
            pieces: &self.pieces,
            cliffs: &self.cliffs,
            ops: &self.sv.ops,
            urot: &self.urot,
            udrot: &self.udrot,
            prot: &self.prot,
            pang: &self.pang,
            nblk: self.nblk,
            blk,
            w,
        }
    }

    /// Forward pass of lane block `blk` (`w` real samples) from `|0…0⟩` into `v`; with
    /// `record`, channels with a tape slot store their input on the tape.
    pub(super) fn run_block(&mut self, blk: usize, w: usize, record: bool) {
        let len = self.len;
        let mut v = std::mem::take(&mut self.v);
        let mut tape = std::mem::take(&mut self.tape);
        let mut loc = std::mem::take(&mut self.loc);
        let vb = &mut v[blk * len..(blk + 1) * len];
        vb.copy_from_slice(&self.init);
        let ctx = self.ctx(blk, w);
        for b in &self.blocks {
            let ll = b.local_len();
            for &e in &b.bases {
                let mut store = |t: usize, buf: &[Lane]| {
                    if record {
                        scatter(b, buf, e, &mut tape[t * len..(t + 1) * len]);
                    }
                };
                if ll == len {
                    ctx.forward(b, vb, &mut store); // one group: no copies
                } else {
                    let loc = &mut loc[..ll];
                    gather(b, vb, e, loc);
                    ctx.forward(b, loc, &mut store);
                    scatter(b, loc, e, vb);
                }
            }
        }
        (self.v, self.tape, self.loc) = (v, tape, loc);
    }

    /// The adjoint sweep of lane block `blk` (after [`Self::run_block`] with `record`): `d`
    /// is its samples' `∂L/∂⟨Z⟩` (`w × n`), gradients go to `sink`.
    pub(super) fn sweep_block(&mut self, blk: usize, w: usize, d: &[f64], sink: &mut GradSink<'_>) {
        let (n, len) = (self.n, self.len);
        let (mut o, mut v) = (std::mem::take(&mut self.o), std::mem::take(&mut self.vw));
        let (mut loc2, mut macc) = (
            std::mem::take(&mut self.loc2),
            std::mem::take(&mut self.macc),
        );
        o.fill([0.0; super::LANES]); // padding lanes keep o = 0
        for k in 0..n {
            let e = 3 * (1 << (2 * (n - 1 - k)));
            for l in 0..w {
                o[e][l] = d[l * n + k];
            }
        }
        v.copy_from_slice(&self.v[blk * len..(blk + 1) * len]);
        let ctx = self.ctx(blk, w);
        let sweep = Sweep {
            ctx: &ctx,
            tape: &self.tape,
            len,
            want_inputs: sink.needs_inputs(),
        };
        for b in self.blocks.iter().rev() {
            let ll = b.local_len();
            let macc = &mut macc[..b.n_rot()];
            macc.fill([[0.0; super::LANES]; 9]);
            for &e in &b.bases {
                if ll == len {
                    sweep.group(b, e, &mut o, &mut v, macc);
                } else {
                    let (lo, lv) = loc2.split_at_mut(ll);
                    let lv = &mut lv[..ll];
                    gather(b, &o, e, lo);
                    gather(b, &v, e, lv);
                    sweep.group(b, e, lo, lv, macc);
                    scatter(b, lo, e, &mut o);
                    scatter(b, lv, e, &mut v);
                }
            }
            sweep.grads(b, macc, sink);
        }
        (self.o, self.vw, self.loc2, self.macc) = (o, v, loc2, macc);
    }
}

/// What one group's backward pass reads beside the block context.
struct Sweep<'a> {
    ctx: &'a Ctx<'a>,
    tape: &'a [Lane],
    len: usize,
    want_inputs: bool,
}

impl Sweep<'_> {
    /// The block's steps backwards on group `e`: `lv` un-applied (channels inverted or
    /// restored from the tape), `M` accumulated, `lo` through the dual maps.
    fn group(
        &self,
        blk: &Block,
        e: usize,
        lo: &mut [Lane],
        lv: &mut [Lane],
        macc: &mut [[Lane; 9]],
    ) {
        let (c, ll) = (self.ctx, blk.local_len());
        for st in blk.steps.iter().rev() {
            match *st {
                LStep::Rot { pi, s, acc, fold } => {
                    if let Some(f) = fold {
                        scale_xyz(lo, ll, s, &f, false);
                        scale_xyz(lv, ll, s, &f, true);
                    }
                    c.rot(lv, ll, pi, s, true);
                    let p = &c.pieces[pi];
                    if wants(p, c.ops, self.want_inputs) {
                        accumulate(lo, lv, ll, s, &mut macc[acc], p.ry_only);
                    }
                    c.rot(lo, ll, pi, s, true);
                }
                LStep::Cliff { ci, s0, s1, cb } => {
                    let cl = &c.cliffs[ci];
                    cliff_apply(lo, &blk.cbases[cb], s0, s1, cl, true);
                    cliff_apply(lv, &blk.cbases[cb], s0, s1, cl, true);
                }
                LStep::Channel { ch, s, slot } => {
                    channel_apply(lo, ll, s, &ch, ChanMode::Dual);
                    match slot {
                        Some(t) => gather(blk, &self.tape[t * self.len..(t + 1) * self.len], e, lv),
                        None => channel_apply(lv, ll, s, &ch, ChanMode::Inverse),
                    }
                }
            }
        }
    }

    /// Sends the block's accumulated `M` of every wanted rotation to the gradient sink.
    fn grads(&self, blk: &Block, macc: &[[Lane; 9]], sink: &mut GradSink<'_>) {
        for st in blk.steps.iter().rev() {
            if let LStep::Rot { pi, acc, .. } = *st
                && wants(&self.ctx.pieces[pi], self.ctx.ops, self.want_inputs)
            {
                self.ctx.piece_grads(pi, &macc[acc], sink);
            }
        }
    }
}
