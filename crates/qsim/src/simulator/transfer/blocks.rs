//! Steps fused by locality (the plan; [`super::fused`] runs it): consecutive steps (rotation pieces, Cliffords, channels) whose
//! wires together number at most [`MAX_BLOCK_WIRES`] form a [`Block`], run group by group —
//! the `4^k` entries of one assignment of the other wires' digits, copied into a small local
//! buffer that stays in L1 cache, every step of the block applied there, copied back. The
//! arithmetic is that of the steps one at a time (the same micro-kernels on the same numbers:
//! a step touches only its own wires, so the order of groups does not matter); what changes
//! is one pass over the block of Pauli vectors per fused block instead of one per step.

use super::compile::{Clifford, Piece, cliff_bases};
use super::{Step, kernels::channel_factors};
use crate::channel::Channel;

/// The largest number of wires one fused block touches (`4³ = 64` entries per group).
pub(super) const MAX_BLOCK_WIRES: u32 = 3;

/// One step of a block, its strides those of the local buffer.
#[derive(Debug, Clone, Copy)]
pub(super) enum LStep {
    /// Rotation piece `pi` on the digit with local stride `s`; `acc` indexes its gradient
    /// accumulator within the block; `fold`: the diagonal channel folded into it (applied
    /// after the rotation, `None` when there is none).
    Rot {
        pi: usize,
        s: usize,
        acc: usize,
        fold: Option<[f64; 3]>,
    },
    /// Clifford `ci` on local strides `s0`, `s1`; `cb` indexes the block's group bases.
    Cliff {
        ci: usize,
        s0: usize,
        s1: usize,
        cb: usize,
    },
    /// A channel on local stride `s` (see [`Step::Channel`] for `slot`).
    Channel {
        ch: Channel,
        s: usize,
        slot: Option<usize>,
    },
}

/// Consecutive steps on at most [`MAX_BLOCK_WIRES`] wires.
#[derive(Debug, Clone)]
pub(super) struct Block {
    /// Global offset of every local entry `q` from its group's base.
    pub(super) offs: Vec<usize>,
    /// Contiguous runs of `offs`: `(q, offs[q], count)` with `offs[q + i] = offs[q] + i`.
    pub(super) runs: Vec<(usize, usize, usize)>,
    /// Global indices whose digits on the block's wires are all 0.
    pub(super) bases: Vec<usize>,
    pub(super) steps: Vec<LStep>,
    /// Group bases of the block's Cliffords in the local buffer.
    pub(super) cbases: Vec<Vec<usize>>,
    /// Number of rotation steps (gradient accumulators).
    n_rot: usize,
}

impl Block {
    /// Entries of the local buffer per lane.
    pub(super) fn local_len(&self) -> usize {
        self.offs.len()
    }
    /// Number of gradient accumulators the block needs.
    pub(super) fn n_rot(&self) -> usize {
        self.n_rot
    }
}

/// The wires a step touches, as a bit mask.
fn step_mask(step: &Step, pieces: &[Piece], cliffs: &[Clifford]) -> u32 {
    match *step {
        Step::Rot(pi) => 1 << pieces[pi].wire,
        Step::Cliff(ci) => (1 << cliffs[ci].w0) | (1 << cliffs[ci].w1),
        Step::Channel { wire, .. } => 1 << wire,
    }
}

/// `steps` cut greedily, in order, into blocks of at most [`MAX_BLOCK_WIRES`] wires.
pub(super) fn build_blocks(
    n: usize,
    steps: &[Step],
    pieces: &[Piece],
    cliffs: &[Clifford],
) -> Vec<Block> {
    let mut out = Vec::new();
    let (mut start, mut mask) = (0usize, 0u32);
    for (i, step) in steps.iter().enumerate() {
        let m = step_mask(step, pieces, cliffs);
        if (mask | m).count_ones() > MAX_BLOCK_WIRES.min(n as u32) {
            out.push(block(n, mask, &steps[start..i], pieces, cliffs));
            (start, mask) = (i, 0);
        }
        mask |= m;
    }
    if start < steps.len() {
        out.push(block(n, mask, &steps[start..], pieces, cliffs));
    }
    out
}

/// The block of `steps` on the wires of `mask`.
fn block(n: usize, mask: u32, steps: &[Step], pieces: &[Piece], cliffs: &[Clifford]) -> Block {
    let wires: Vec<usize> = (0..n).filter(|&k| mask & (1 << k) != 0).collect();
    let k = wires.len();
    let gstride = |wire: usize| 1usize << (2 * (n - 1 - wire));
    let lstride = |wire: usize| {
        let i = wires.iter().position(|&x| x == wire).unwrap_or(0);
        1usize << (2 * (k - 1 - i))
    };
    let ll = 1usize << (2 * k);
    let offs: Vec<usize> = (0..ll)
        .map(|q| {
            (0..k)
                .map(|i| ((q >> (2 * (k - 1 - i))) & 3) * gstride(wires[i]))
                .sum()
        })
        .collect();
    let mut runs: Vec<(usize, usize, usize)> = Vec::new();
    for (q, &o) in offs.iter().enumerate() {
        match runs.last_mut() {
            Some((_, o0, c)) if *o0 + *c == o => *c += 1,
            _ => runs.push((q, o, 1)),
        }
    }
    let len = 1usize << (2 * n);
    let bases = (0..len)
        .filter(|&e| wires.iter().all(|&w| (e / gstride(w)) % 4 == 0))
        .collect();
    let (mut lsteps, mut cbases, mut n_rot) = (Vec::new(), Vec::new(), 0);
    for step in steps {
        lsteps.push(match *step {
            Step::Rot(pi) => {
                n_rot += 1;
                LStep::Rot {
                    pi,
                    s: lstride(pieces[pi].wire),
                    acc: n_rot - 1,
                    fold: None,
                }
            }
            Step::Cliff(ci) => {
                let c = &cliffs[ci];
                let (s0, s1) = (lstride(c.w0), lstride(c.w1));
                cbases.push(cliff_bases(ll, s0, s1));
                LStep::Cliff {
                    ci,
                    s0,
                    s1,
                    cb: cbases.len() - 1,
                }
            }
            Step::Channel { wire, ch, slot } => LStep::Channel {
                ch,
                s: lstride(wire),
                slot,
            },
        });
    }
    Block {
        offs,
        runs,
        bases,
        steps: fold_channels(lsteps),
        cbases,
        n_rot,
    }
}

/// Each diagonal channel that directly follows a rotation on its digit (nothing on that
/// digit between them) and needs no tape folds into that rotation's step.
fn fold_channels(steps: Vec<LStep>) -> Vec<LStep> {
    let mut out: Vec<LStep> = Vec::with_capacity(steps.len());
    for st in steps {
        if let LStep::Channel { ch, s, slot: None } = st
            && let Some(f) = diagonal_factors(&ch)
        {
            let prev = out.iter_mut().rev().find(|p| touches(p, s));
            if let Some(LStep::Rot { s: ps, fold, .. }) = prev
                && *ps == s
            {
                let g = fold.unwrap_or([1.0; 3]);
                *fold = Some([g[0] * f[0], g[1] * f[1], g[2] * f[2]]);
                continue;
            }
        }
        out.push(st);
    }
    out
}

/// Whether a local step touches the digit with local stride `s`.
fn touches(st: &LStep, s: usize) -> bool {
    match *st {
        LStep::Rot { s: x, .. } | LStep::Channel { s: x, .. } => x == s,
        LStep::Cliff { s0, s1, .. } => s0 == s || s1 == s,
    }
}

/// The `(x, y, z)` factors of a channel without an `I → Z` term.
fn diagonal_factors(ch: &Channel) -> Option<[f64; 3]> {
    let (fx, fy, fz, iz) = channel_factors(ch);
    (iz == 0.0).then_some([fx, fy, fz])
}
