//! A rotation piece's gradient: its accumulated `M` through the angle map to the gate's slots.

use super::compile::{Piece, contract3, lane_angle_grads};
use crate::simulator::{COp, GradSink};

/// What a piece's gradient needs from the simulator (borrowed beside the mutable sweep).
pub(super) struct GradCtx<'a> {
    pub(super) pieces: &'a [Piece],
    pub(super) ops: &'a [COp],
    pub(super) macc: &'a [f64],
    pub(super) udrot: &'a [[[f64; 9]; 3]],
    pub(super) prot: &'a [f64],
    pub(super) pang: &'a [f64],
    pub(super) mb: usize,
}

impl GradCtx<'_> {
    /// Sends piece `pi`'s gradients (from `macc`) through its angle map to the gate's slots.
    pub(super) fn piece_grads(&self, pi: usize, b0: usize, w: usize, sink: &mut GradSink<'_>) {
        let p = &self.pieces[pi];
        let op = &self.ops[p.gate];
        let mb = self.mb;
        let to_gate = |ga: [f64; 3]| -> [f64; 3] {
            std::array::from_fn(|m| (0..3).map(|j| ga[j] * p.a[j][m]).sum())
        };
        match p.ps {
            None => {
                let m: [f64; 9] = std::array::from_fn(|k| self.macc[k]);
                let gg = to_gate(contract3(&self.udrot[p.uni], &m));
                for j in 0..op.n_angles {
                    sink.add_total(op.angles[j], gg[j]);
                }
            }
            Some(q) => {
                for l in 0..w {
                    let m: [f64; 9] = std::array::from_fn(|k| self.macc[k * w + l]);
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
}
