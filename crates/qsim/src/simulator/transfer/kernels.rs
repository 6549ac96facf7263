//! The Pauli-transfer micro-kernels: rotations, Clifford permutations and channels on the
//! digits of one or two wires of a lane-innermost block (`v[e * w + l]`).

use super::compile::Clifford;
use crate::channel::Channel;
use crate::real::{acc2, dot2};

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

/// `(x, y, z) ← R (x, y, z)` (or `Rᵀ` when `transpose`) for every group of the wire with
/// stride `s`, uniform `R`: runs of `s · w` consecutive entries vectorise.
pub(super) fn rot_uniform(
    v: &mut [f64],
    w: usize,
    len: usize,
    s: usize,
    r: &[f64; 9],
    transpose: bool,
) {
    let r = if transpose {
        [r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]]
    } else {
        *r
    };
    let run = s * w;
    for_runs(len, s, |hi| {
        let base = (hi + s) * w;
        let (x, rest) = v[base..base + 3 * run].split_at_mut(run);
        let (y, z) = rest.split_at_mut(run);
        lanes_rot(x, y, z, &r);
    });
}

#[inline(never)]
pub(super) fn lanes_rot(x: &mut [f64], y: &mut [f64], z: &mut [f64], r: &[f64; 9]) {
    let n = x.len();
    let (y, z) = (&mut y[..n], &mut z[..n]);
    for i in 0..n {
        let (a, b, c) = (x[i], y[i], z[i]);
        x[i] = acc2(r[2] * c, r[0], a, r[1], b);
        y[i] = acc2(r[5] * c, r[3], a, r[4], b);
        z[i] = acc2(r[8] * c, r[6], a, r[7], b);
    }
}

/// [`rot_uniform`] with one `R` per lane (per-sample piece `q`).
#[allow(clippy::too_many_arguments)]
pub(super) fn rot_lanes(
    v: &mut [f64],
    w: usize,
    len: usize,
    s: usize,
    prot: &[f64],
    q: usize,
    mb: usize,
    b0: usize,
    transpose: bool,
) {
    let coef: [&[f64]; 9] = std::array::from_fn(|m| {
        let m = if transpose { 3 * (m % 3) + m / 3 } else { m };
        let o = (q * 9 + m) * mb + b0;
        &prot[o..o + w]
    });
    for_runs(len, s, |hi| {
        for j in 0..s {
            let base = (hi + s + j) * w;
            let sw = s * w;
            let (x, rest) = v[base..base + 2 * sw + w].split_at_mut(sw);
            let (y, z) = rest.split_at_mut(sw);
            let (x, y, z) = (&mut x[..w], &mut y[..w], &mut z[..w]);
            for l in 0..w {
                let (a, b, c) = (x[l], y[l], z[l]);
                x[l] = acc2(coef[2][l] * c, coef[0][l], a, coef[1][l], b);
                y[l] = acc2(coef[5][l] * c, coef[3][l], a, coef[4][l], b);
                z[l] = acc2(coef[8][l] * c, coef[6][l], a, coef[7][l], b);
            }
        }
    });
}

/// `M_ik += o_i v_k` per lane over the groups of the wire with stride `s` (`m`: 9 arrays of
/// `w`, zeroed here); a pure RY needs only `(i, k) ∈ {x, z}²`.
pub(super) fn accumulate(
    o: &[f64],
    v: &[f64],
    w: usize,
    len: usize,
    s: usize,
    m: &mut [f64],
    ry_only: bool,
) {
    m.fill(0.0);
    for_runs(len, s, |hi| {
        for j in 0..s {
            let base = (hi + s + j) * w;
            for i in 0..3 {
                if ry_only && i == 1 {
                    continue;
                }
                let oi = &o[base + i * s * w..base + i * s * w + w];
                for k in 0..3 {
                    if ry_only && k == 1 {
                        continue;
                    }
                    let vk = &v[base + k * s * w..base + k * s * w + w];
                    let acc = &mut m[(3 * i + k) * w..(3 * i + k + 1) * w];
                    for l in 0..w {
                        acc[l] = oi[l].mul_add(vk[l], acc[l]);
                    }
                }
            }
        }
    });
}

/// A Clifford's signed permutation on the digit pairs of wires with strides `s0`, `s1`
/// (the inverse, `Pᵀ`, when `transpose`).
#[allow(clippy::too_many_arguments)]
pub(super) fn cliff_apply(
    v: &mut [f64],
    w: usize,
    bases: &[usize],
    s0: usize,
    s1: usize,
    c: &Clifford,
    tmp: &mut [f64],
    transpose: bool,
) {
    let tmp = &mut tmp[..w];
    for &e in bases {
        let idx = |q: usize| (e + (q / 4) * s0 + (q % 4) * s1) * w;
        for cyc in &c.cycles {
            let l = cyc.len();
            // Forward: v[perm[q]] = sign[q] v[q], i.e. each element moves one step along the
            // cycle; the transpose moves it one step back.
            let q0 = cyc[0];
            tmp.copy_from_slice(&v[idx(q0)..idx(q0) + w]);
            if transpose {
                // v[q_i] = sign[q_i] v[q_{i+1}], v[q_{l-1}] = sign[q_{l-1}] t.
                for i in 0..l - 1 {
                    let (dst, src) = (idx(cyc[i]), idx(cyc[i + 1]));
                    move_signed(v, dst, src, w, c.sign[cyc[i]]);
                }
                let d = idx(cyc[l - 1]);
                store_signed(&mut v[d..d + w], tmp, c.sign[cyc[l - 1]]);
            } else {
                // v[q_{i+1}] = sign[q_i] v[q_i], from the end: v[q0] = sign[q_{l-1}] v[q_{l-1}].
                for i in (1..l).rev() {
                    let (dst, src) = (idx(cyc[(i + 1) % l]), idx(cyc[i]));
                    move_signed(v, dst, src, w, c.sign[cyc[i]]);
                }
                let d = idx(cyc[1 % l]);
                store_signed(&mut v[d..d + w], tmp, c.sign[q0]);
            }
        }
    }
}

/// `v[dst..dst+w] = sign · v[src..src+w]` (distinct, non-overlapping ranges).
#[inline(always)]
pub(super) fn move_signed(v: &mut [f64], dst: usize, src: usize, w: usize, sign: f64) {
    if dst == src {
        if sign < 0.0 {
            v[dst..dst + w].iter_mut().for_each(|x| *x = -*x);
        }
        return;
    }
    let (d, s) = if dst < src {
        let (a, b) = v.split_at_mut(src);
        (&mut a[dst..dst + w], &b[..w])
    } else {
        let (a, b) = v.split_at_mut(dst);
        (&mut b[..w], &a[src..src + w])
    };
    store_signed(d, s, sign);
}

#[inline(always)]
pub(super) fn store_signed(d: &mut [f64], s: &[f64], sign: f64) {
    if sign > 0.0 {
        d.copy_from_slice(s);
    } else {
        for (x, y) in d.iter_mut().zip(s) {
            *x = -y;
        }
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
