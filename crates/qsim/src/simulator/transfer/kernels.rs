//! The Pauli-transfer micro-kernels: rotations, Clifford permutations and channels on the
//! digits of one or two wires of a block of Pauli vectors stored entry by entry, each entry
//! a [`Lane`] of [`LANES`] samples. The lane count is a constant, so every kernel's inner loop
//! is a fixed number of full-width vector operations (no remainder loops, no length checks
//! per call), and every lane runs the same operations: a sample's result does not depend on
//! the batch it is in.

use super::compile::Clifford;
use crate::channel::Channel;
use crate::real::{acc2, dot2};

/// Samples per block: one 256-bit vector of `f64`, so a rotation's nine coefficients, its
/// three inputs and three outputs fit the sixteen vector registers.
pub(super) const LANES: usize = 4;

/// One entry of the Pauli vector for every lane of a block.
pub(super) type Lane = [f64; LANES];

/// Every base index `e` (digit of the wire with stride `s` equal to 0) below `len`.
#[inline(always)]
fn for_bases(len: usize, s: usize, mut f: impl FnMut(usize)) {
    let mut hi = 0;
    while hi < len {
        for j in 0..s {
            f(hi + j);
        }
        hi += 4 * s;
    }
}

/// `(x, y, z) ← R (x, y, z)` lane by lane, `R` row-major with one row per lane array: the
/// row `i` of lane `l` is `r[3 i + k][l]`.
#[inline(always)]
fn rot3(a: &Lane, b: &Lane, c: &Lane, r: &[Lane; 9]) -> [Lane; 3] {
    let row = |i: usize| -> Lane {
        std::array::from_fn(|l| {
            acc2(
                r[3 * i + 2][l] * c[l],
                r[3 * i][l],
                a[l],
                r[3 * i + 1][l],
                b[l],
            )
        })
    };
    [row(0), row(1), row(2)]
}

/// `Rᵀ` of a row-major 3×3.
#[inline(always)]
pub(super) fn transpose9<T: Copy>(r: &[T; 9]) -> [T; 9] {
    [r[0], r[3], r[6], r[1], r[4], r[7], r[2], r[5], r[8]]
}

/// `(x, y, z) ← R (x, y, z)` on every group of the wire with stride `s`, `R` given per lane
/// (`r[m][l]`, row-major).
#[inline(never)]
fn rot_groups(v: &mut [Lane], len: usize, s: usize, r: &[Lane; 9]) {
    let r = *r;
    let mut hi = 0;
    while hi < len {
        for e in hi..hi + s {
            let [x, y, z] = rot3(&v[e + s], &v[e + 2 * s], &v[e + 3 * s], &r);
            v[e + s] = x;
            v[e + 2 * s] = y;
            v[e + 3 * s] = z;
        }
        hi += 4 * s;
    }
}

/// A uniform rotation `R` (or `Rᵀ` when `transpose`) on the wire with stride `s`: the `s`
/// consecutive entries of each digit form one run of `s · LANES` numbers.
pub(super) fn rot_uniform(v: &mut [Lane], len: usize, s: usize, r: &[f64; 9], transpose: bool) {
    let r = if transpose { transpose9(r) } else { *r };
    let mut hi = 0;
    while hi < len {
        let (x, rest) = v[hi + s..hi + 4 * s].split_at_mut(s);
        let (y, z) = rest.split_at_mut(s);
        lanes_rot(
            x.as_flattened_mut(),
            y.as_flattened_mut(),
            z.as_flattened_mut(),
            &r,
        );
        hi += 4 * s;
    }
}

/// `(x, y, z) ← R (x, y, z)` elementwise over equal-length runs.
#[inline(never)]
fn lanes_rot(x: &mut [f64], y: &mut [f64], z: &mut [f64], r: &[f64; 9]) {
    let n = x.len();
    let (y, z) = (&mut y[..n], &mut z[..n]);
    for i in 0..n {
        let (a, b, c) = (x[i], y[i], z[i]);
        x[i] = acc2(r[2] * c, r[0], a, r[1], b);
        y[i] = acc2(r[5] * c, r[3], a, r[4], b);
        z[i] = acc2(r[8] * c, r[6], a, r[7], b);
    }
}

/// A rotation given per lane (`r[m][l]`; `Rᵀ` when `transpose`) on the wire with stride `s`.
pub(super) fn rot_lanes(v: &mut [Lane], len: usize, s: usize, r: &[Lane; 9], transpose: bool) {
    let r = if transpose { transpose9(r) } else { *r };
    rot_groups(v, len, s, &r);
}

/// `M_ik += o_i v_k` per lane over the groups of the wire with stride `s`; a pure RY needs
/// only `(i, k) ∈ {x, z}²`.
pub(super) fn accumulate(
    o: &[Lane],
    v: &[Lane],
    len: usize,
    s: usize,
    m: &mut [Lane; 9],
    ry_only: bool,
) {
    if ry_only {
        accumulate_pairs::<true>(o, v, len, s, m);
    } else {
        accumulate_pairs::<false>(o, v, len, s, m);
    }
}

/// [`accumulate`], the pure-RY case (`y` left out) a compile-time choice.
#[inline(never)]
fn accumulate_pairs<const RY: bool>(
    o: &[Lane],
    v: &[Lane],
    len: usize,
    s: usize,
    m: &mut [Lane; 9],
) {
    let mut acc = *m;
    let mut hi = 0;
    while hi < len {
        for e in hi..hi + s {
            let oo = [o[e + s], o[e + 2 * s], o[e + 3 * s]];
            let vv = [v[e + s], v[e + 2 * s], v[e + 3 * s]];
            for i in 0..3 {
                for k in 0..3 {
                    if RY && (i == 1 || k == 1) {
                        continue;
                    }
                    let a = &mut acc[3 * i + k];
                    for l in 0..LANES {
                        a[l] = oo[i][l].mul_add(vv[k][l], a[l]);
                    }
                }
            }
        }
        hi += 4 * s;
    }
    *m = acc;
}

/// A Clifford's signed permutation on the digit pairs of wires with strides `s0`, `s1`
/// (the inverse, `Pᵀ`, when `transpose`), at every base of `bases`.
pub(super) fn cliff_apply(
    v: &mut [Lane],
    bases: &[usize],
    s0: usize,
    s1: usize,
    c: &Clifford,
    transpose: bool,
) {
    let idx = |e: usize, q: usize| e + (q / 4) * s0 + (q % 4) * s1;
    for &e in bases {
        let old: [Lane; 16] = std::array::from_fn(|q| v[idx(e, q)]);
        for &q in &c.moved {
            let (dst, src) = if transpose {
                (q, c.perm[q])
            } else {
                (c.perm[q], q)
            };
            v[idx(e, dst)] = if c.sign[q] > 0.0 {
                old[src]
            } else {
                old[src].map(|x| -x)
            };
        }
    }
}

/// `(x, y, z) ← f ⊙ (x, y, z)` on the wire with stride `s` (`inverse`: divided by `f`): a
/// diagonal channel folded into the rotation before it.
pub(super) fn scale_xyz(v: &mut [Lane], len: usize, s: usize, f: &[f64; 3], inverse: bool) {
    let f = if inverse { f.map(|x| 1.0 / x) } else { *f };
    for_bases(len, s, |e| {
        for d in 0..3 {
            v[e + (d + 1) * s] = v[e + (d + 1) * s].map(|x| x * f[d]);
        }
    });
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
pub(super) fn channel_apply(v: &mut [Lane], len: usize, s: usize, ch: &Channel, mode: ChanMode) {
    let (fx, fy, fz, iz) = channel_factors(ch);
    let (gx, gy, gz) = (1.0 / fx, 1.0 / fy, 1.0 / fz);
    for_bases(len, s, |e| {
        let (i, x, y, z) = (v[e], v[e + s], v[e + 2 * s], v[e + 3 * s]);
        let (i, x, y, z): (Lane, Lane, Lane, Lane) = match mode {
            ChanMode::Forward => (
                i,
                x.map(|t| t * fx),
                y.map(|t| t * fy),
                std::array::from_fn(|l| dot2(fz, z[l], iz, i[l])),
            ),
            ChanMode::Dual => (
                std::array::from_fn(|l| iz.mul_add(z[l], i[l])),
                x.map(|t| t * fx),
                y.map(|t| t * fy),
                z.map(|t| t * fz),
            ),
            ChanMode::Inverse => (
                i,
                x.map(|t| t * gx),
                y.map(|t| t * gy),
                std::array::from_fn(|l| (-iz).mul_add(i[l], z[l]) * gz),
            ),
        };
        v[e] = i;
        v[e + s] = x;
        v[e + 2 * s] = y;
        v[e + 3 * s] = z;
    });
}
