//! One pass over one block: its chunks of lanes (4 at a time, or one), the rotation matrices
//! of each chunk, and in the adjoint the gradients of its rotations.

use super::compose::Comp;
use super::fused::{self, ACC, ADJ_MAT, Coefs, PassRef, for_chunks, zeroed};
use super::grads::{GradCtx, GradScratch};
use super::passes::{LOp, Local};
use crate::simulator::{COp, GradSink};

/// The passes' scratch: the rotation matrices and accumulators of one chunk, the gradient
/// contraction's buffers, which rotations of a pass need a gradient.
#[derive(Debug, Clone)]
pub(super) struct PassScratch {
    pub(super) mats: Vec<f64>,
    pub(super) acc: Vec<f64>,
    pub(super) grads: GradScratch,
    pub(super) want: Vec<bool>,
}

impl PassScratch {
    /// Room for passes of up to `max_rot` composites, `max_grad` of them with gradients, and
    /// composites of up to `max_elems` elements (chunks of up to 4 lanes).
    pub(super) fn new(max_rot: usize, max_grad: usize, max_elems: usize) -> PassScratch {
        PassScratch {
            mats: vec![0.0; 4 * ADJ_MAT * max_rot],
            acc: vec![0.0; 4 * ACC * max_grad],
            grads: GradScratch::new(max_elems),
            want: vec![false; max_rot],
        }
    }
}

/// Runs `pass` forward on the block `v` (`w` lanes, first sample `b0`).
pub(super) fn forward_pass(
    pass: &Local,
    k: &Coefs<'_>,
    s: &mut PassScratch,
    v: &mut [f64],
    w: usize,
    b0: usize,
) {
    for_chunks(w, |c0, four| {
        let at = (b0 + c0, c0);
        if four {
            forward_chunk::<4>(pass, k, s, (v, w), at);
        } else {
            forward_chunk::<1>(pass, k, s, (v, w), at);
        }
    });
}

/// [`forward_pass`] on the lanes of one chunk: `(lane0, c0)` its first sample in the batch
/// and in the block (the uniform composites' matrices filled for the pass's first chunk).
fn forward_chunk<const C: usize>(
    pass: &Local,
    k: &Coefs<'_>,
    s: &mut PassScratch,
    (v, w): (&mut [f64], usize),
    (lane0, c0): (usize, usize),
) {
    let mats = k.fill::<C>(&mut s.mats, &pass.ops, lane0, (false, c0 > 0));
    fused::forward(&PassRef { pass, mats }, v, w, c0);
}

/// What the adjoint sweep of one block reads: the call's rotations and gradient context.
pub(super) struct Sweep<'a> {
    pub(super) k: Coefs<'a>,
    pub(super) g: GradCtx<'a>,
}

/// The adjoint sweep of `pass` on the block (`v` the state after it, `o` the observable;
/// `w` lanes, first sample `b0`), its rotations' gradients into `sink`.
#[allow(clippy::too_many_arguments)]
pub(super) fn adjoint_pass(
    pass: &Local,
    sw: &Sweep<'_>,
    s: &mut PassScratch,
    v: &mut [f64],
    o: &mut [f64],
    w: usize,
    b0: usize,
    sink: &mut GradSink<'_>,
) {
    let want_inputs = sink.needs_inputs();
    let rots = pass.ops.iter().filter_map(|op| match op {
        LOp::Rot(r) => Some(&sw.g.comps[r.ci]),
        _ => None,
    });
    for (wt, c) in s.want.iter_mut().zip(rots) {
        *wt = wanted(c, &sw.g, want_inputs);
    }
    for_chunks(w, |c0, four| {
        let (blk, at) = ((&mut *v, &mut *o, w), (b0 + c0, c0));
        if four {
            adjoint_chunk::<4>(pass, sw, s, blk, at, sink);
        } else {
            adjoint_chunk::<1>(pass, sw, s, blk, at, sink);
        }
    });
}

/// Whether composite `c` needs its accumulator: some member carries a wanted gradient.
fn wanted(c: &Comp, g: &GradCtx<'_>, want_inputs: bool) -> bool {
    let needs = |op: &COp| op.has_param || (op.has_input && want_inputs);
    c.members.iter().any(|&pi| {
        let p = &g.pieces[pi];
        p.grad && needs(&g.ops[p.gate])
    })
}

/// [`adjoint_pass`] on the lanes of one chunk: `(v, o, w)` the block, `(lane0, c0)` its first
/// sample in the batch and in the block.
fn adjoint_chunk<const C: usize>(
    pass: &Local,
    sw: &Sweep<'_>,
    s: &mut PassScratch,
    (v, o, w): (&mut [f64], &mut [f64], usize),
    (lane0, c0): (usize, usize),
    sink: &mut GradSink<'_>,
) {
    let want = &s.want[..pass.n_rot];
    let n_want = want.iter().filter(|&&b| b).count();
    let mats =
        sw.k.fill::<C>(&mut s.mats, &pass.ops, lane0, (true, c0 > 0));
    let acc = zeroed::<C>(&mut s.acc, ACC * n_want);
    fused::adjoint(&PassRef { pass, mats }, want, n_want, v, o, w, c0, acc);
    sw.g.pass_grads(&pass.ops, want, acc, &mut s.grads, lane0, sink);
}
