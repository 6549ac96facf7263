//! A rotation piece's gradient: its accumulated `M` through the angle map to the gate's slots.

use super::compile::{Piece, contract3, lane_angle_grads};
use super::passes::LOp;
use crate::simulator::{COp, GradSink};

/// What a piece's gradient needs from the simulator (borrowed beside the mutable sweep).
pub(super) struct GradCtx<'a> {
    pub(super) pieces: &'a [Piece],
    pub(super) ops: &'a [COp],
    pub(super) udrot: &'a [[[f64; 9]; 3]],
    pub(super) prot: &'a [f64],
    pub(super) pang: &'a [f64],
    pub(super) mb: usize,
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

    /// The gradients of a pass's wanted rotation ops (`want`, in op order) for lanes
    /// `lane0 .. lane0 + C`, from their accumulators `acc` (9 lane vectors each).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn pass_grads<const C: usize>(
        &self,
        ops: &[LOp],
        want: &[bool],
        acc: &[[f64; C]],
        macc: &mut [f64],
        lane0: usize,
        sink: &mut GradSink<'_>,
    ) {
        sink.b0 = lane0;
        let rots = ops.iter().filter_map(|op| match op {
            LOp::Rot { pi, .. } => Some(*pi),
            _ => None,
        });
        let wanted = rots.zip(want).filter(|&(_, &w)| w).map(|(pi, _)| pi);
        for (j, pi) in wanted.enumerate() {
            let a = &acc[9 * j..9 * j + 9];
            // A folded channel's factors, applied to o after the piece: M's rows.
            let f = self.pieces[pi].fold.unwrap_or([1.0; 3]);
            if self.pieces[pi].ps.is_some() {
                for k in 0..9 {
                    for l in 0..C {
                        macc[k * C + l] = f[k / 3] * a[k][l];
                    }
                }
            } else {
                for k in 0..9 {
                    macc[k] = f[k / 3] * a[k].iter().sum::<f64>();
                }
            }
            self.piece_grads(pi, macc, lane0, C, sink);
        }
    }
}
