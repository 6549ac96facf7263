//! The arithmetic the pass kernels execute per sample, counted from the compiled passes.

use super::TransferSimulator;
use super::compile::Step;
use super::fused::TILE;
use super::passes::{LOp, Pass, RotOp, Shape};

/// Flops of one rotation on one triple, forward (one matrix–vector product).
fn rot_flops(shape: Shape) -> u64 {
    match shape {
        // Three outputs of a·b + (c·d + e·f): one product, two fused multiply-adds.
        Shape::Full => 15,
        // Two outputs a·b + c·d, one scaled.
        Shape::Xz | Shape::Xy => 7,
    }
}

/// Flops of accumulating `M` for one triple (fused multiply-adds of the entries the shape
/// mixes).
fn acc_flops(shape: Shape) -> u64 {
    match shape {
        Shape::Full => 18,
        Shape::Xz | Shape::Xy => 8,
    }
}

/// Flops of a composite's translation on one quadruple (three fused multiply-adds).
const TRANSLATE_FLOPS: u64 = 6;

/// Flops of a channel on one quadruple: two scalings and `fz·z + iz·i` (forward), the same
/// count for the dual and the inverse.
const CHAN_FLOPS: u64 = 5;

/// Flops of a two-qubit depolarizing channel on one group of 16 in a tape pass: the 15
/// entries that are not the identity pair scaled.
const PAIR_FLOPS: u64 = 15;

/// Flops of a two-qubit depolarizing channel on one group of 16 in a local pass: the identity
/// pair's entry scaled (the channel's factor is the simulator's `pair_scale`, applied to the
/// `n` values read out, not counted).
const LOCAL_PAIR_FLOPS: u64 = 1;

impl TransferSimulator {
    /// The floating-point operations per sample the kernels execute for this circuit:
    /// `(forward, forward + adjoint)`, the second as one `vjp` with
    /// [`crate::GradMethod::Adjoint`] wanting every gradient (parameters and inputs).
    /// Counted from the compiled passes: every multiplication and addition on the Pauli
    /// vectors (a fused multiply-add is 2; sign flips and the relabelling copies are none).
    /// Not counted: the per-call setup of the rotation matrices (sines and cosines, 3 × 3
    /// products) and the contraction of the gradient accumulators through the angle maps
    /// (per rotation piece, not per entry of the Pauli vector).
    pub fn flop_count(&self) -> (u64, u64) {
        let groups = |g: usize| (self.len / g) as u64;
        let (mut fwd, mut adj) = (0u64, 0u64);
        for pass in &self.passes {
            match pass {
                Pass::Local(l) => {
                    // The groups the pass runs (not those zero whatever the angles), and
                    // those of them where the adjoint's observable can be non-zero (in the
                    // others it un-applies the state only).
                    let (ng, no) = (l.bases.len() as u64, l.n_obs as u64);
                    let tiles = no.div_ceil(TILE as u64);
                    for op in &l.ops {
                        match *op {
                            LOp::Rot(RotOp {
                                nt,
                                shape,
                                ci,
                                affine,
                                ..
                            }) => {
                                let (t, to) = (ng * u64::from(nt), no * u64::from(nt));
                                // A translation: `t · v_I` added (3 fused multiply-adds)
                                // forward, subtracted from the state and `tᵀ o` added to
                                // `o_I` in the adjoint.
                                let tr = if affine { TRANSLATE_FLOPS } else { 0 };
                                fwd += t * (rot_flops(shape) + tr);
                                adj += (t + to) * (rot_flops(shape) + tr);
                                if self.comps[ci].grad {
                                    // `n = Σ o v_I` beside `M` with a translation, and the
                                    // sums over each tile's groups added into the
                                    // accumulators: 9 (12) additions per tile.
                                    let (n, sums) = if affine {
                                        (TRANSLATE_FLOPS, 12)
                                    } else {
                                        (0, 9)
                                    };
                                    adj += to * (acc_flops(shape) + n) + sums * tiles;
                                }
                            }
                            LOp::Neg { .. } => {}
                            LOp::Chan { nq, .. } => {
                                let (q, qo) = (ng * u64::from(nq), no * u64::from(nq));
                                fwd += q * CHAN_FLOPS;
                                adj += (q + qo) * CHAN_FLOPS;
                            }
                            // One scaling per group, the same for the dual and the inverse.
                            LOp::Pair { .. } => {
                                fwd += ng * LOCAL_PAIR_FLOPS;
                                adj += (ng + no) * LOCAL_PAIR_FLOPS;
                            }
                        }
                    }
                }
                // A channel kept on the tape: forward on every quadruple of its wire (every
                // group of a pair channel's two), the dual in the adjoint (the state comes back
                // from the tape).
                &Pass::Tape(i) => {
                    let f = match self.steps[i] {
                        Step::Pair { .. } => groups(16) * PAIR_FLOPS,
                        _ => groups(4) * CHAN_FLOPS,
                    };
                    fwd += f;
                    adj += f;
                }
            }
        }
        (fwd, fwd + adj)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests: a panic is a failure
mod tests {
    use crate::{Angle, Channel, Circuit, PairChannel, TransferSimulator};

    /// `(forward, forward + adjoint)` flops per sample of the `qubits`-qubit circuit `build`
    /// writes.
    fn counts(qubits: usize, build: impl FnOnce(&mut Circuit)) -> (u64, u64) {
        let mut c = Circuit::new(qubits).unwrap();
        build(&mut c);
        TransferSimulator::new(&c, 1).unwrap().flop_count()
    }

    /// One qubit: RY(θ) with a depolarizing channel folded into it — one pass, one group,
    /// one X–Z triple: forward 7 flops; adjoint: the state and the observable back through
    /// the rotation (7 + 7), `M`'s four X–Z entries (4 fused multiply-adds: 8) and their
    /// tile sum (9 additions).
    #[test]
    fn one_qubit_count_by_hand() {
        let (fwd, both) = counts(1, |c| {
            c.ry(0, Angle::Param(0)).unwrap();
            c.channel(0, Channel::Depolarizing(0.01)).unwrap();
        });
        assert_eq!(fwd, 7);
        assert_eq!(both, 7 + (7 + 7 + 8 + 9));
    }

    /// Two qubits: RY(θ₀) on 0, U3 on 1, CNOT(0, 1), amplitude damping on 1 (affine: not
    /// folded) — one pass over the single 16-entry group. Forward: RY on 4 triples (4 · 7),
    /// U3 on 4 triples (4 · 15), the CNOT a relabelling (0), the channel on 4 quadruples
    /// (4 · 5) = 108. Adjoint: twice each map (2 · 108), the accumulators of RY (4 · 8 + 9)
    /// and U3 (4 · 18 + 9) = 338.
    #[test]
    fn two_qubit_count_by_hand() {
        let (fwd, both) = counts(2, |c| {
            c.ry(0, Angle::Param(0)).unwrap();
            c.u3(1, Angle::Param(1), Angle::Param(2), Angle::Param(3))
                .unwrap();
            c.cnot(0, 1).unwrap();
            c.channel(1, Channel::AmplitudeDamping(0.1)).unwrap();
        });
        assert_eq!(fwd, 4 * 7 + 4 * 15 + 4 * 5);
        assert_eq!(both, 108 + 2 * 108 + (4 * 8 + 9) + (4 * 18 + 9));
    }

    /// One qubit, a run composed: RY(θ), depolarizing, RZ(φ), depolarizing — one composite
    /// (`Rz Ry`, the channels at its end; a full rotation): forward 15 flops on the one
    /// triple; adjoint: state and observable back (15 + 15), all nine entries of `M` (18) and
    /// their tile sum (9). Each piece alone would cost 7 + 7 forward.
    #[test]
    fn composed_run_count_by_hand() {
        let (fwd, both) = counts(1, |c| {
            c.ry(0, Angle::Param(0)).unwrap();
            c.channel(0, Channel::Depolarizing(0.01)).unwrap();
            c.rz(0, Angle::Param(1)).unwrap();
            c.channel(0, Channel::Depolarizing(0.02)).unwrap();
        });
        assert_eq!(fwd, 15);
        assert_eq!(both, 15 + (15 + 15 + 18 + 9));
    }

    /// One qubit, a phase flip between two RYs: one composite `Ry diag(f) Ry`, still an X–Z
    /// map (a diagonal keeps the blocks), as in `one_qubit_count_by_hand`.
    #[test]
    fn a_diagonal_channel_between_pieces_joins_the_composite() {
        let (fwd, both) = counts(1, |c| {
            c.ry(0, Angle::Param(0)).unwrap();
            c.channel(0, Channel::PhaseFlip(0.1)).unwrap();
            c.ry(0, Angle::Param(1)).unwrap();
        });
        assert_eq!(fwd, 7);
        assert_eq!(both, 7 + (7 + 7 + 8 + 9));
    }

    /// One qubit, amplitude damping between two RYs: one affine X–Z composite. Forward: the
    /// map (7) and `t · v_I` (3 fused multiply-adds: 6) = 13; adjoint: the state back (13),
    /// the observable back with `o_I += tᵀ o` (13), `M`'s four X–Z entries and `n`'s three
    /// (8 + 6), and the tile sum of the 12 accumulators (12).
    #[test]
    fn amplitude_damping_between_pieces_is_a_translation() {
        let (fwd, both) = counts(1, |c| {
            c.ry(0, Angle::Param(0)).unwrap();
            c.channel(0, Channel::AmplitudeDamping(0.1)).unwrap();
            c.ry(0, Angle::Param(1)).unwrap();
        });
        assert_eq!(fwd, 13);
        assert_eq!(both, 13 + (13 + 13 + 14 + 12));
    }

    /// One qubit, three channels and no piece: composed into one channel op — 5 flops
    /// forward, the dual and the inverse in the adjoint (5 + 5); each channel alone would
    /// cost 5 forward.
    #[test]
    fn channels_without_pieces_are_one_channel_op() {
        let (fwd, both) = counts(1, |c| {
            c.channel(0, Channel::AmplitudeDamping(0.1)).unwrap();
            c.channel(0, Channel::PhaseDamping(0.2)).unwrap();
            c.channel(0, Channel::Depolarizing(0.01)).unwrap();
        });
        assert_eq!((fwd, both), (5, 5 + 10));
    }

    /// Two qubits: CNOT then a two-qubit depolarizing channel — one pass over the single
    /// 16-entry group: the CNOT a relabelling (0), the channel one scaling (the identity
    /// pair's entry; its factor is applied to the read-out values). Adjoint: the dual on the
    /// observable and the inverse on the state (1 + 1). At 1 − λ < ½ the channel is a tape
    /// pass of its own: 15 scalings forward, the dual alone in the adjoint.
    #[test]
    fn pair_channel_count_by_hand() {
        for (lambda, fwd_want, adj) in [(0.1, 1, 2), (0.9, 15, 15)] {
            let (fwd, both) = counts(2, |c| {
                c.cnot(0, 1).unwrap();
                c.pair_channel(0, 1, PairChannel::Depolarizing(lambda))
                    .unwrap();
            });
            assert_eq!((fwd, both), (fwd_want, fwd_want + adj), "λ = {lambda}");
        }
    }
}
