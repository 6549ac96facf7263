//! A composite's gradients: its accumulated `M` and `n`, split into its pieces' own
//! accumulators (see `compose`), each through its piece's angle map to the gate's slots.

use super::compile::{Piece, contract3, lane_angle_grads};
use super::compose::{Comp, Elem, elem_map, member_accs, piece_rot};
use super::fused::ACC;
use super::passes::LOp;
use crate::simulator::{COp, GradSink};

/// What a composite's gradient needs from the simulator (borrowed beside the mutable sweep).
pub(super) struct GradCtx<'a> {
    pub(super) pieces: &'a [Piece],
    pub(super) comps: &'a [Comp],
    pub(super) ops: &'a [COp],
    pub(super) udrot: &'a [[[f64; 9]; 3]],
    /// The pieces' rotations: uniform ones, per-sample ones at `(ps * 9 + m) * mb + b`.
    pub(super) urot: &'a [[f64; 9]],
    pub(super) prot: &'a [f64],
    pub(super) pang: &'a [f64],
    pub(super) mb: usize,
}

/// The gradient contraction's buffers: one lane's element maps and accumulators, and every
/// element's `M_k` (lane `l` at `k * C + l`, or summed at `k`).
#[derive(Debug, Clone)]
pub(super) struct GradScratch {
    lin: Vec<[f64; 9]>,
    tz: Vec<f64>,
    accs: Vec<[f64; 9]>,
    qs: Vec<[f64; 3]>,
    macc: Vec<f64>,
}

impl GradScratch {
    /// Room for composites of up to `max_elems` elements and chunks of up to 4 lanes.
    pub(super) fn new(max_elems: usize) -> GradScratch {
        GradScratch {
            lin: vec![[0.0; 9]; max_elems],
            tz: vec![0.0; max_elems],
            accs: vec![[0.0; 9]; max_elems],
            qs: vec![[0.0; 3]; max_elems],
            macc: vec![0.0; 36 * max_elems],
        }
    }

    /// Every element's own accumulator into `accs` (see `compose::member_accs`) from the
    /// composite's `(M_acc, n_acc)`, a piece's rotation in the lane at hand from `rot`.
    fn split(
        &mut self,
        elems: &[Elem],
        rot: impl Fn(usize) -> [f64; 9],
        acc: (&[f64; 9], &[f64; 3]),
    ) {
        let ne = elems.len();
        for (e, el) in elems.iter().enumerate() {
            (self.lin[e], self.tz[e]) = elem_map(el, &rot);
        }
        let (lin, tz) = (&self.lin[..ne], &self.tz[..ne]);
        member_accs(lin, tz, acc, &mut self.accs[..ne], &mut self.qs[..ne]);
    }
}

impl GradCtx<'_> {
    /// Sends piece `pi`'s gradients (from `macc`: `M_k` of lane `l` at `k * w + l`, or
    /// summed over the lanes at `k` for a uniform piece) through its angle map to the
    /// gate's slots.
    pub(super) fn piece_grads(
        &self,
        pi: usize,
        macc: &[f64],
        b0: usize,
        w: usize,
        sink: &mut GradSink<'_>,
    ) {
        let p = &self.pieces[pi];
        let op = &self.ops[p.gate];
        let mb = self.mb;
        let to_gate = |ga: [f64; 3]| -> [f64; 3] {
            std::array::from_fn(|m| (0..3).map(|j| ga[j] * p.a[j][m]).sum())
        };
        match p.ps {
            None => {
                let m: [f64; 9] = std::array::from_fn(|k| macc[k]);
                let gg = to_gate(contract3(&self.udrot[p.uni], &m));
                for j in 0..op.n_angles {
                    sink.add_total(op.angles[j], gg[j]);
                }
            }
            Some(q) => {
                for l in 0..w {
                    let m: [f64; 9] = std::array::from_fn(|k| macc[k * w + l]);
                    let a: [f64; 3] = std::array::from_fn(|j| self.pang[(q * 3 + j) * mb + b0 + l]);
                    let r: [f64; 9] = std::array::from_fn(|k| self.prot[(q * 9 + k) * mb + b0 + l]);
                    let gg = to_gate(lane_angle_grads(p, &a, &r, &m));
                    for j in 0..op.n_angles {
                        if op.angles[j].is_variable() {
                            sink.add_lane(op.angles[j], l, gg[j]);
                        }
                    }
                }
            }
        }
    }

    /// The gradients of a pass's wanted composite ops (`want`, in op order) for lanes
    /// `lane0 .. lane0 + C`, from their accumulators `acc` ([`ACC`] lane vectors each).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn pass_grads<const C: usize>(
        &self,
        ops: &[LOp],
        want: &[bool],
        acc: &[[f64; C]],
        gs: &mut GradScratch,
        lane0: usize,
        sink: &mut GradSink<'_>,
    ) {
        sink.b0 = lane0;
        let rots = ops.iter().filter_map(|op| match op {
            LOp::Rot(r) => Some(r.ci),
            _ => None,
        });
        let wanted = rots.zip(want).filter(|&(_, &w)| w).map(|(ci, _)| ci);
        for (j, ci) in wanted.enumerate() {
            let a: &[[f64; C]; ACC] = acc[ACC * j..ACC * (j + 1)]
                .try_into()
                .unwrap_or_else(|_| unreachable!());
            self.comp_grads(&self.comps[ci], a, gs, lane0, sink);
        }
    }

    /// Composite `c`'s gradients from its accumulators `a` (`M` then `n`; lanes
    /// `lane0 .. lane0 + C`).
    fn comp_grads<const C: usize>(
        &self,
        c: &Comp,
        a: &[[f64; C]; ACC],
        gs: &mut GradScratch,
        lane0: usize,
        sink: &mut GradSink<'_>,
    ) {
        let want_inputs = sink.needs_inputs();
        let needed = |e: &Elem| match *e {
            Elem::Piece(pi) => {
                let (p, op) = (&self.pieces[pi], &self.ops[self.pieces[pi].gate]);
                p.grad && (op.has_param || (op.has_input && want_inputs))
            }
            Elem::Chan { .. } => false,
        };
        // A channel that ends the composite acts on o after every piece: its diagonal scales
        // the accumulators' rows (its translation reaches only o_I), and it leaves the split.
        let (elems, f) = match c.elems.split_last() {
            Some((Elem::Chan { f, .. }, rest)) => (rest, *f),
            _ => (&c.elems[..], [1.0; 3]),
        };
        let ne = elems.len();
        let lane = |l: usize| -> ([f64; 9], [f64; 3]) {
            (
                std::array::from_fn(|k| f[k / 3] * a[k][l]),
                std::array::from_fn(|k| f[k] * a[9 + k][l]),
            )
        };
        if let [Elem::Piece(pi)] = elems[..] {
            // A lone piece: its accumulator is the composite's.
            if self.pieces[pi].ps.is_some() {
                for l in 0..C {
                    for k in 0..9 {
                        gs.macc[k * C + l] = f[k / 3] * a[k][l];
                    }
                }
            } else {
                for k in 0..9 {
                    gs.macc[k] = f[k / 3] * a[k].iter().sum::<f64>();
                }
            }
            return self.piece_grads(pi, &gs.macc, lane0, C, sink);
        }
        if c.lane.is_none() {
            // Every member is uniform: one split of the lanes' sums.
            let m: [f64; 9] = std::array::from_fn(|k| f[k / 3] * a[k].iter().sum::<f64>());
            let n: [f64; 3] = std::array::from_fn(|k| f[k] * a[9 + k].iter().sum::<f64>());
            gs.split(elems, |pi| self.urot[self.pieces[pi].uni], (&m, &n));
            for (e, el) in elems.iter().enumerate() {
                if let Elem::Piece(pi) = *el
                    && needed(el)
                {
                    self.piece_grads(pi, &gs.accs[e], lane0, C, sink);
                }
            }
            return;
        }
        // Lane-varying: split per lane; a uniform member's M summed over the lanes.
        gs.macc[..36 * ne].fill(0.0);
        for l in 0..C {
            let rot =
                |pi: usize| piece_rot(&self.pieces[pi], self.urot, self.prot, self.mb, lane0 + l);
            let (m, n) = lane(l);
            gs.split(elems, rot, (&m, &n));
            let (accs, macc) = (&gs.accs, &mut gs.macc);
            for (e, el) in elems.iter().enumerate() {
                let Elem::Piece(pi) = *el else { continue };
                let mj = &mut macc[36 * e..36 * e + 9 * C];
                match self.pieces[pi].ps {
                    Some(_) => {
                        for k in 0..9 {
                            mj[k * C + l] = accs[e][k];
                        }
                    }
                    None => {
                        for k in 0..9 {
                            mj[k] += accs[e][k];
                        }
                    }
                }
            }
        }
        for (e, el) in elems.iter().enumerate() {
            if let Elem::Piece(pi) = *el
                && needed(el)
            {
                self.piece_grads(pi, &gs.macc[36 * e..36 * e + 9 * C], lane0, C, sink);
            }
        }
    }
}
