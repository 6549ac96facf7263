//! Channels on the digits of one wire (or two, for the two-qubit depolarizing channel) of a
//! lane-innermost block (`v[e * w + l]`), for the channels kept on the tape (every other step
//! runs in the pass kernels of `fused`).

use super::compile::Step;
use crate::channel::Channel;
use crate::real::dot2;

/// The base indices (digit of the wire with stride `s` equal to 0) as runs: `(start, run)`
/// pairs where `start .. start + run` are consecutive bases.
#[inline(always)]
pub(super) fn for_runs(len: usize, s: usize, mut f: impl FnMut(usize)) {
    let mut hi = 0;
    while hi < len {
        f(hi);
        hi += 4 * s;
    }
}

/// How [`channel_apply`] applies a channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum ChanMode {
    /// The channel (Schrödinger picture).
    Forward,
    /// Its dual (Heisenberg picture).
    Dual,
    /// Its inverse (the backward sweep's state; only for factors ≥ [`super::MIN_INVERTIBLE`]).
    Inverse,
}

/// Scale factors of a channel's `(x, y, z)` digits, and amplitude damping's `I → Z` term.
pub(super) fn channel_factors(ch: &Channel) -> (f64, f64, f64, f64) {
    match *ch {
        Channel::Depolarizing(p) => {
            let f = 1.0 - 4.0 * p / 3.0;
            (f, f, f, 0.0)
        }
        Channel::AmplitudeDamping(g) => {
            let r = (1.0 - g).sqrt();
            (r, r, 1.0 - g, g)
        }
        Channel::PhaseDamping(g) => {
            let r = (1.0 - g).sqrt();
            (r, r, 1.0, 0.0)
        }
        Channel::BitFlip(p) => (1.0, 1.0 - 2.0 * p, 1.0 - 2.0 * p, 0.0),
        Channel::PhaseFlip(p) => (1.0 - 2.0 * p, 1.0 - 2.0 * p, 1.0, 0.0),
    }
}

/// A channel on the wire with stride `s`, applied as `mode` says.
pub(super) fn channel_apply(
    v: &mut [f64],
    w: usize,
    len: usize,
    s: usize,
    ch: &Channel,
    mode: ChanMode,
) {
    let (fx, fy, fz, iz) = channel_factors(ch);
    let (gx, gy, gz) = (1.0 / fx, 1.0 / fy, 1.0 / fz);
    let run = s * w;
    for_runs(len, s, |hi| {
        let base = hi * w;
        let (i, rest) = v[base..base + 4 * run].split_at_mut(run);
        let (x, rest) = rest.split_at_mut(run);
        let (y, z) = rest.split_at_mut(run);
        match mode {
            ChanMode::Forward => {
                for t in 0..run {
                    x[t] *= fx;
                    y[t] *= fy;
                    z[t] = dot2(fz, z[t], iz, i[t]);
                }
            }
            ChanMode::Dual => {
                for t in 0..run {
                    x[t] *= fx;
                    y[t] *= fy;
                    i[t] = iz.mul_add(z[t], i[t]);
                    z[t] *= fz;
                }
            }
            ChanMode::Inverse => {
                for t in 0..run {
                    x[t] *= gx;
                    y[t] *= gy;
                    z[t] = (-iz).mul_add(i[t], z[t]) * gz;
                }
            }
        }
    });
}

/// A two-qubit depolarizing channel on the wires with strides `sa`, `sb`: every entry whose
/// digit on either wire is not the identity scaled by `f` (forward and dual alike).
pub(super) fn pair_apply(v: &mut [f64], w: usize, len: usize, [sa, sb]: [usize; 2], f: f64) {
    for e in 0..len {
        if (e / sa) % 4 != 0 || (e / sb) % 4 != 0 {
            for x in &mut v[e * w..(e + 1) * w] {
                *x *= f;
            }
        }
    }
}

/// Tape step `st` (a one- or two-qubit channel kept on the tape) on the block `v` of an
/// `n`-qubit state as `mode` says (a pair channel is self-dual; only its forward and dual
/// are asked for), and its tape slot.
pub(super) fn tape_apply(
    st: &Step,
    n: usize,
    v: &mut [f64],
    w: usize,
    mode: ChanMode,
) -> Option<usize> {
    let len = 1 << (2 * n);
    let stride = |k: usize| 1usize << (2 * (n - 1 - k));
    match *st {
        Step::Channel { wire, ch, slot } => {
            channel_apply(v, w, len, stride(wire), &ch, mode);
            slot
        }
        Step::Pair { wires, f, slot } => {
            let f = if mode == ChanMode::Inverse {
                1.0 / f
            } else {
                f
            };
            pair_apply(v, w, len, wires.map(stride), f);
            slot
        }
        Step::Rot(_) | Step::Cliff(_) | Step::Chans { .. } => {
            unreachable!("a tape pass is a channel on the tape")
        }
    }
}
