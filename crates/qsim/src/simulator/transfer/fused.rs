//! The pass kernels. A [`Pass::Local`](super::passes::Pass) runs tile by tile: [`TILE`]
//! groups at a time (a few KiB, in L1), each step of the pass over every group of the
//! tile, in place in the block, on `C`-lane vectors (`C` consecutive samples of the
//! lane-innermost block) — so a step's coefficients and the offsets of its entries stay in
//! registers across the groups, and the block is swept once per pass instead of once per
//! step. A Clifford is a relabelling of the group's slots (see `passes`), undone by one
//! permutation at the end of the pass when the relabelling is not the identity. Per lane the
//! arithmetic is the same for every `C` (so a sample's result does not depend on the batch
//! it is in).

use super::compose::{AFFINE, Comp};
use super::passes::{LOp, Local, Shape};
use crate::real::{acc2, dot2};

/// `C` lanes of one entry.
type Lanes<const C: usize> = [f64; C];

/// Groups per tile.
pub(super) const TILE: usize = 16;

/// One pass, borrowed, with its per-chunk composite maps.
pub(super) struct PassRef<'a, const C: usize> {
    pub(super) pass: &'a Local,
    /// The pass's composites in op order: forward 12 lane vectors each (`M`, then `t`),
    /// adjoint 21 (`M⁻¹` for the state, `Mᵀ` for the observable, then `t`).
    pub(super) mats: &'a [Lanes<C>],
}

/// Lane vectors per composite: forward, adjoint.
pub(super) const FWD_MAT: usize = 12;
pub(super) const ADJ_MAT: usize = 21;

/// Which of the kernels' variants a composite runs: its shape (0 full, 1 X–Z, 2 X–Y), and
/// whether it reads `v_I` (a translation).
macro_rules! by_shape {
    ($f:ident::<$c:ident>($($arg:expr),*), $shape:expr, $affine:expr $(, $extra:tt)*) => {
        match ($shape, $affine) {
            (Shape::Full, false) => $f::<$c, 0, false $(, $extra)*>($($arg),*),
            (Shape::Xz, false) => $f::<$c, 1, false $(, $extra)*>($($arg),*),
            (Shape::Xy, false) => $f::<$c, 2, false $(, $extra)*>($($arg),*),
            (Shape::Full, true) => $f::<$c, 0, true $(, $extra)*>($($arg),*),
            (Shape::Xz, true) => $f::<$c, 1, true $(, $extra)*>($($arg),*),
            (Shape::Xy, true) => $f::<$c, 2, true $(, $extra)*>($($arg),*),
        }
    };
}

/// `(x, y, z) ← M (x, y, z) + t · i` on every lane, for the quadruples `q` (block offsets
/// `(i, x, y, z)` from a group's base) of every group of `tile`, with only the entries of `M`
/// its shape allows (the others are exact zeros; a pure `Rz`'s `M₂₂` and a pure `Ry`'s `M₁₁`
/// are then only its channels' factors); `m`: `M` then `t`.
#[inline(always)]
fn rot<const C: usize>(
    v: &mut [Lanes<C>],
    tile: &[usize],
    q: &[[usize; 4]],
    m: &[Lanes<C>],
    shape: Shape,
    affine: bool,
) {
    by_shape!(rot_shaped::<C>(v, tile, q, m), shape, affine);
}

/// `M` (9 lane vectors) and `t` (3) of a composite's matrices.
#[inline(always)]
fn split<const C: usize>(m: &[Lanes<C>]) -> (&[Lanes<C>; 9], [Lanes<C>; 3]) {
    let mm: &[Lanes<C>; 9] = m[..9].try_into().unwrap_or_else(|_| unreachable!());
    (mm, [m[9], m[10], m[11]])
}

/// [`rot`] for shape `S` (0 full, 1 X–Z, 2 X–Y), with the translation when `AF`.
#[inline(always)]
fn rot_shaped<const C: usize, const S: u8, const AF: bool>(
    v: &mut [Lanes<C>],
    tile: &[usize],
    q: &[[usize; 4]],
    m: &[Lanes<C>],
) {
    let (m, t) = split(m);
    let map = |[i, a, b, c]: [Lanes<C>; 4]| {
        let x = apply3::<C, S>(m, a, b, c);
        if AF { translate(x, &t, i, 1.0) } else { x }
    };
    // Two groups at a time: both quadruples loaded before either is stored, so each
    // coefficient is loaded once for two products.
    let pairs = tile.chunks_exact(2);
    let rest = pairs.remainder();
    for pair in pairs {
        for tr in q {
            let (e, e2) = (tr.map(|o| pair[0] + o), tr.map(|o| pair[1] + o));
            let x = map(load::<C, AF>(v, &e));
            let x2 = map(load::<C, AF>(v, &e2));
            (v[e[1]], v[e[2]], v[e[3]]) = x;
            (v[e2[1]], v[e2[2]], v[e2[3]]) = x2;
        }
    }
    for &at in rest {
        for tr in q {
            let e = tr.map(|o| at + o);
            (v[e[1]], v[e[2]], v[e[3]]) = map(load::<C, AF>(v, &e));
        }
    }
}

/// The quadruple at block offsets `e`; its `I` entry only when `AF` (zero otherwise).
#[inline(always)]
fn load<const C: usize, const AF: bool>(v: &[Lanes<C>], e: &[usize; 4]) -> [Lanes<C>; 4] {
    let i = if AF { v[e[0]] } else { [0.0; C] };
    [i, v[e[1]], v[e[2]], v[e[3]]]
}

/// `x + sign · t · i` on every lane (one rounding per entry).
#[inline(always)]
fn translate<const C: usize>(
    (mut x, mut y, mut z): (Lanes<C>, Lanes<C>, Lanes<C>),
    t: &[Lanes<C>; 3],
    i: Lanes<C>,
    sign: f64,
) -> (Lanes<C>, Lanes<C>, Lanes<C>) {
    for l in 0..C {
        x[l] = (sign * t[0][l]).mul_add(i[l], x[l]);
        y[l] = (sign * t[1][l]).mul_add(i[l], y[l]);
        z[l] = (sign * t[2][l]).mul_add(i[l], z[l]);
    }
    (x, y, z)
}

/// `M⁻¹ ((x, y, z) − t · i)`: the state before a composite from the state after it (`minv`
/// its inverse, `t` its translation).
#[inline(always)]
fn unmap<const C: usize, const S: u8, const AF: bool>(
    minv: &[Lanes<C>; 9],
    t: &[Lanes<C>; 3],
    [i, a, b, c]: [Lanes<C>; 4],
) -> (Lanes<C>, Lanes<C>, Lanes<C>) {
    let (a, b, c) = if AF {
        translate((a, b, c), t, i, -1.0)
    } else {
        (a, b, c)
    };
    apply3::<C, S>(minv, a, b, c)
}

/// `M (a, b, c)` on every lane, for shape `S` (as [`rot_shaped`]).
#[inline(always)]
fn apply3<const C: usize, const S: u8>(
    m: &[Lanes<C>; 9],
    a: Lanes<C>,
    b: Lanes<C>,
    c: Lanes<C>,
) -> (Lanes<C>, Lanes<C>, Lanes<C>) {
    let (mut x, mut y, mut z) = ([0.0; C], [0.0; C], [0.0; C]);
    for l in 0..C {
        match S {
            0 => {
                x[l] = acc2(m[2][l] * c[l], m[0][l], a[l], m[1][l], b[l]);
                y[l] = acc2(m[5][l] * c[l], m[3][l], a[l], m[4][l], b[l]);
                z[l] = acc2(m[8][l] * c[l], m[6][l], a[l], m[7][l], b[l]);
            }
            1 => {
                x[l] = dot2(m[0][l], a[l], m[2][l], c[l]);
                y[l] = m[4][l] * b[l];
                z[l] = dot2(m[6][l], a[l], m[8][l], c[l]);
            }
            _ => {
                x[l] = dot2(m[0][l], a[l], m[1][l], b[l]);
                y[l] = dot2(m[3][l], a[l], m[4][l], b[l]);
                z[l] = m[8][l] * c[l];
            }
        }
    }
    (x, y, z)
}

/// The entries `slots` (block offsets) of every group of `tile` change sign.
#[inline(always)]
fn negate<const C: usize>(v: &mut [Lanes<C>], tile: &[usize], slots: &[usize]) {
    for &at in tile {
        for &q in slots {
            v[at + q] = v[at + q].map(|e| -e);
        }
    }
}

/// The identity pair's entry `offs[0]` of every group of `tile` scaled by `s`: a two-qubit
/// depolarizing channel up to its factor `f` (`s = 1/f` forward and on the observable, `f`
/// un-applying the state; see [`LOp::Pair`]).
#[inline(always)]
fn scale_identity_pair<const C: usize>(
    v: &mut [Lanes<C>],
    tile: &[usize],
    offs: &[usize; 16],
    s: f64,
) {
    for &at in tile {
        v[at + offs[0]] = v[at + offs[0]].map(|e| e * s);
    }
}

/// How [`channel`] applies a channel.
#[derive(Clone, Copy)]
enum Mode {
    Forward,
    Dual,
    Inverse,
}

/// A channel on the quadruples `(I, X, Y, Z)` (block offsets) of every group of `tile`,
/// as `mode` says (the maps of `kernels::channel_apply`, lane by lane).
#[inline(always)]
fn channel<const C: usize>(
    v: &mut [Lanes<C>],
    tile: &[usize],
    quad: &[[usize; 4]],
    f: &[f64; 4],
    mode: Mode,
) {
    let [fx, fy, fz, iz] = *f;
    for &at in tile {
        for q in quad {
            let [i, a, b, c] = q.map(|e| at + e);
            let (mut xi, mut xa, mut xb, mut xc) = (v[i], v[a], v[b], v[c]);
            for l in 0..C {
                match mode {
                    Mode::Forward => {
                        xa[l] *= fx;
                        xb[l] *= fy;
                        xc[l] = dot2(fz, xc[l], iz, xi[l]);
                    }
                    Mode::Dual => {
                        xa[l] *= fx;
                        xb[l] *= fy;
                        xi[l] = iz.mul_add(xc[l], xi[l]);
                        xc[l] *= fz;
                    }
                    Mode::Inverse => {
                        xa[l] *= 1.0 / fx;
                        xb[l] *= 1.0 / fy;
                        xc[l] = (-iz).mul_add(xi[l], xc[l]) * (1.0 / fz);
                    }
                }
            }
            v[i] = xi;
            v[a] = xa;
            v[b] = xb;
            v[c] = xc;
        }
    }
}

/// `new[to[s]] = old[from[s]]` for the `g` slots of every group of `tile`.
#[inline(always)]
fn relabel<const C: usize>(v: &mut [Lanes<C>], tile: &[usize], from: &[usize], to: &[usize]) {
    let mut tmp = [[0.0; C]; 16];
    for &at in tile {
        for (x, &f) in tmp.iter_mut().zip(from) {
            *x = v[at + f];
        }
        for (x, &t) in tmp.iter().zip(to) {
            v[at + t] = *x;
        }
    }
}

/// The offsets of a pass's slots and its tiles' group starts in the block as `C`-lane
/// vectors (`w` lanes, chunk at `c0`; `w` a multiple of `C`), then `f(tile, offs, soffs)`
/// for every tile of the groups `bases`.
#[inline(always)]
fn for_tiles<const C: usize>(
    p: &PassRef<'_, C>,
    bases: &[u32],
    w: usize,
    c0: usize,
    mut f: impl FnMut(&[usize], &[usize; 16], &[usize; 16]),
) {
    let (offs, soffs) = (
        p.pass.offs.map(|o| o * w / C),
        p.pass.soffs.map(|o| o * w / C),
    );
    let mut at = [0usize; TILE];
    for tile in bases.chunks(TILE) {
        for (a, &e) in at.iter_mut().zip(tile) {
            *a = (e as usize * w + c0) / C;
        }
        f(&at[..tile.len()], &offs, &soffs);
    }
}

/// Runs the pass forward on lanes `c0 .. c0 + C` of the block `v` (`w` lanes).
pub(super) fn forward<const C: usize>(p: &PassRef<'_, C>, v: &mut [f64], w: usize, c0: usize) {
    let v = v.as_chunks_mut::<C>().0;
    let g = p.pass.g;
    let permuted = p.pass.offs[..g] != p.pass.soffs[..g];
    for_tiles(p, &p.pass.bases, w, c0, |tile, offs, soffs| {
        let mut mi = 0;
        for op in &p.pass.ops {
            match op {
                LOp::Rot(r) => {
                    let (q, n) = r.quads(offs);
                    let m = &p.mats[FWD_MAT * mi..FWD_MAT * (mi + 1)];
                    rot(v, tile, &q[..n], m, r.shape, r.affine);
                    mi += 1;
                }
                LOp::Neg { slots, n } => {
                    let s: [usize; 16] = slots.map(|q| offs[q as usize & 15]);
                    negate::<C>(v, tile, &s[..*n as usize]);
                }
                LOp::Chan { quad, nq, f } => {
                    let q = quad.map(|r| r.map(|e| offs[e as usize & 15]));
                    channel::<C>(v, tile, &q[..*nq as usize], f, Mode::Forward);
                }
                LOp::Pair { inv, .. } => scale_identity_pair::<C>(v, tile, offs, *inv),
            }
        }
        if permuted {
            relabel::<C>(v, tile, &offs[..g], &soffs[..g]);
        }
    });
}

/// The adjoint of the pass on lanes `c0 .. c0 + C`: `v` (the state after the pass) is
/// un-applied step by step beside the observable `o`, and every composite op `k` with
/// `want[k]` adds `M_ik = Σ o_i v_k` and `n_i = Σ o_i v_I` (o after it, v before it) into
/// `acc[12·j ..]` (`j` its rank among the `n_want` wanted ops), summed over the groups. In
/// the groups where the observable is zero (`bases[n_obs..]`) only the state is un-applied.
#[allow(clippy::too_many_arguments)]
pub(super) fn adjoint<const C: usize>(
    p: &PassRef<'_, C>,
    want: &[bool],
    n_want: usize,
    v: &mut [f64],
    o: &mut [f64],
    w: usize,
    c0: usize,
    acc: &mut [Lanes<C>],
) {
    let (v, o) = (v.as_chunks_mut::<C>().0, o.as_chunks_mut::<C>().0);
    let n_rot = p.mats.len() / ADJ_MAT;
    let g = p.pass.g;
    let permuted = p.pass.offs[..g] != p.pass.soffs[..g];
    let (obs, state_only) = p.pass.bases.split_at(p.pass.n_obs);
    for_tiles(p, obs, w, c0, |tile, offs, soffs| {
        if permuted {
            relabel::<C>(v, tile, &soffs[..g], &offs[..g]);
            relabel::<C>(o, tile, &soffs[..g], &offs[..g]);
        }
        let (mut mi, mut ai) = (n_rot, n_want);
        for op in p.pass.ops.iter().rev() {
            match op {
                LOp::Rot(r) => {
                    mi -= 1;
                    let m = &p.mats[ADJ_MAT * mi..ADJ_MAT * (mi + 1)];
                    let (q, n) = r.quads(offs);
                    let a = if want[mi] {
                        ai -= 1;
                        Some(&mut acc[ACC * ai..ACC * (ai + 1)])
                    } else {
                        None
                    };
                    rot_adjoint(v, o, tile, &q[..n], m, (r.shape, r.affine), a);
                }
                LOp::Neg { slots, n } => {
                    let s: [usize; 16] = slots.map(|q| offs[q as usize & 15]);
                    negate::<C>(v, tile, &s[..*n as usize]);
                    negate::<C>(o, tile, &s[..*n as usize]);
                }
                LOp::Chan { quad, nq, f } => {
                    let q = quad.map(|r| r.map(|e| offs[e as usize & 15]));
                    channel::<C>(o, tile, &q[..*nq as usize], f, Mode::Dual);
                    channel::<C>(v, tile, &q[..*nq as usize], f, Mode::Inverse);
                }
                // Self-dual; inverted (f ≥ ½ off the tape).
                LOp::Pair { f, inv } => {
                    scale_identity_pair::<C>(o, tile, offs, *inv);
                    scale_identity_pair::<C>(v, tile, offs, *f);
                }
            }
        }
    });
    for_tiles(p, state_only, w, c0, |tile, offs, soffs| {
        if permuted {
            relabel::<C>(v, tile, &soffs[..g], &offs[..g]);
        }
        let mut mi = n_rot;
        for op in p.pass.ops.iter().rev() {
            match op {
                LOp::Rot(r) => {
                    mi -= 1;
                    let (q, n) = r.quads(offs);
                    let m = &p.mats[ADJ_MAT * mi..ADJ_MAT * (mi + 1)];
                    by_shape!(unrot_shaped::<C>(v, tile, &q[..n], m), r.shape, r.affine);
                }
                LOp::Neg { slots, n } => {
                    let s: [usize; 16] = slots.map(|q| offs[q as usize & 15]);
                    negate::<C>(v, tile, &s[..*n as usize]);
                }
                LOp::Chan { quad, nq, f } => {
                    let q = quad.map(|r| r.map(|e| offs[e as usize & 15]));
                    channel::<C>(v, tile, &q[..*nq as usize], f, Mode::Inverse);
                }
                LOp::Pair { f, .. } => scale_identity_pair::<C>(v, tile, offs, *f),
            }
        }
    });
}

/// Lane vectors of a wanted composite's accumulators: `M` (9), then `n` (3).
pub(super) const ACC: usize = 12;

/// `M⁻¹`, `Mᵀ` and `t` of a composite's adjoint matrices.
#[inline(always)]
#[allow(clippy::type_complexity)]
fn split_adjoint<const C: usize>(
    m: &[Lanes<C>],
) -> (&[Lanes<C>; 9], &[Lanes<C>; 9], [Lanes<C>; 3]) {
    let minv: &[Lanes<C>; 9] = m[..9].try_into().unwrap_or_else(|_| unreachable!());
    let mt: &[Lanes<C>; 9] = m[9..18].try_into().unwrap_or_else(|_| unreachable!());
    (minv, mt, [m[18], m[19], m[20]])
}

/// The state alone back through a composite: `v ← M⁻¹ (v − t v_I)` on the quadruples `q`
/// of every group of `tile`.
#[inline(always)]
fn unrot_shaped<const C: usize, const S: u8, const AF: bool>(
    v: &mut [Lanes<C>],
    tile: &[usize],
    q: &[[usize; 4]],
    m: &[Lanes<C>],
) {
    let (minv, _, t) = split_adjoint(m);
    for &at in tile {
        for tr in q {
            let e = tr.map(|o| at + o);
            (v[e[1]], v[e[2]], v[e[3]]) = unmap::<C, S, AF>(minv, &t, load::<C, AF>(v, &e));
        }
    }
}

/// One composite op of the adjoint sweep over the quadruples `q` of every group of `tile`,
/// in one loop: `v ← M⁻¹ (v − t v_I)` (the state before the op), then (when `acc` is given)
/// `acc[3i + k] += Σ o_i v_k` — only the `(i, k)` the shape mixes, the derivative reads no
/// others — and `acc[9 + i] += Σ o_i v_I` (with a translation), summed in registers over the
/// tile first; then `o_I += tᵀ o`, `o ← Mᵀ o`.
#[inline(always)]
fn rot_adjoint<const C: usize>(
    v: &mut [Lanes<C>],
    o: &mut [Lanes<C>],
    tile: &[usize],
    q: &[[usize; 4]],
    m: &[Lanes<C>],
    (shape, affine): (Shape, bool),
    acc: Option<&mut [Lanes<C>]>,
) {
    match acc {
        None => by_shape!(
            rot_adjoint_shaped::<C>(v, o, tile, q, m, &mut []),
            shape,
            affine,
            false
        ),
        Some(a) => by_shape!(
            rot_adjoint_shaped::<C>(v, o, tile, q, m, a),
            shape,
            affine,
            true
        ),
    }
}

/// [`rot_adjoint`] for shape `S` (as [`rot_shaped`]), with the translation when `AF`,
/// accumulating when `A`.
#[inline(always)]
fn rot_adjoint_shaped<const C: usize, const S: u8, const AF: bool, const A: bool>(
    v: &mut [Lanes<C>],
    o: &mut [Lanes<C>],
    tile: &[usize],
    q: &[[usize; 4]],
    m: &[Lanes<C>],
    acc: &mut [Lanes<C>],
) {
    let (minv, mt, t) = split_adjoint(m);
    let mut sum = [[0.0; C]; ACC];
    let back = |x: &[Lanes<C>; 4]| -> [Lanes<C>; 3] {
        let y = unmap::<C, S, AF>(minv, &t, *x);
        [y.0, y.1, y.2]
    };
    // Two groups at a time (as `rot_shaped`): both states loaded before either is stored.
    let pairs = tile.chunks_exact(2);
    let rest = pairs.remainder();
    for pair in pairs {
        for tr in q {
            let (e, e2) = (tr.map(|o| pair[0] + o), tr.map(|o| pair[1] + o));
            let (x, x2) = (load::<C, AF>(v, &e), load::<C, AF>(v, &e2));
            let (y, y2) = (back(&x), back(&x2));
            [v[e[1]], v[e[2]], v[e[3]]] = y;
            [v[e2[1]], v[e2[2]], v[e2[3]]] = y2;
            observe::<C, S, AF, A>(o, e, (&x, y), (mt, &t), &mut sum);
            observe::<C, S, AF, A>(o, e2, (&x2, y2), (mt, &t), &mut sum);
        }
    }
    for &at in rest {
        for tr in q {
            let e = tr.map(|o| at + o);
            let x = load::<C, AF>(v, &e);
            let y = back(&x);
            [v[e[1]], v[e[2]], v[e[3]]] = y;
            observe::<C, S, AF, A>(o, e, (&x, y), (mt, &t), &mut sum);
        }
    }
    if A {
        let used = if AF { ACC } else { 9 };
        for (a, s) in acc.iter_mut().zip(&sum).take(used) {
            for l in 0..C {
                a[l] += s[l];
            }
        }
    }
}

/// Whether a composite of shape `S` mixes components `i` and `k` (the accumulator entries
/// its derivative reads).
#[inline(always)]
const fn mixes<const S: u8>(i: usize, k: usize) -> bool {
    match S {
        0 => true,
        1 => i != 1 && k != 1,
        _ => i != 2 && k != 2,
    }
}

/// The accumulators and the observable of one quadruple `e` of [`rot_adjoint_shaped`]: `x`
/// the state after the op, `y` its `(X, Y, Z)` before it; `(mt, t)` the op's `Mᵀ` and `t`.
#[inline(always)]
fn observe<const C: usize, const S: u8, const AF: bool, const A: bool>(
    o: &mut [Lanes<C>],
    e: [usize; 4],
    (x, y): (&[Lanes<C>; 4], [Lanes<C>; 3]),
    (mt, t): (&[Lanes<C>; 9], &[Lanes<C>; 3]),
    sum: &mut [Lanes<C>; ACC],
) {
    let ov = [o[e[1]], o[e[2]], o[e[3]]];
    if A {
        for r in 0..3 {
            for k in 0..3 {
                if mixes::<S>(r, k) {
                    for l in 0..C {
                        sum[3 * r + k][l] = ov[r][l].mul_add(y[k][l], sum[3 * r + k][l]);
                    }
                }
            }
            if AF {
                for l in 0..C {
                    sum[9 + r][l] = ov[r][l].mul_add(x[0][l], sum[9 + r][l]);
                }
            }
        }
    }
    if AF {
        let mut oi = o[e[0]];
        for l in 0..C {
            oi[l] = acc2(oi[l], t[0][l], ov[0][l], t[1][l], ov[1][l]);
            oi[l] = t[2][l].mul_add(ov[2][l], oi[l]);
        }
        o[e[0]] = oi;
    }
    (o[e[1]], o[e[2]], o[e[3]]) = apply3::<C, S>(mt, ov[0], ov[1], ov[2]);
}

/// Where a pass's composite maps come from (this call's composites).
pub(super) struct Coefs<'a> {
    pub(super) comps: &'a [Comp],
    /// The uniform composites' `(M, t)`, and the lane-varying ones' at
    /// `(lane * AFFINE + m) * mb + b`; their `M⁻¹` (uniform, and at `(lane * 9 + m) * mb + b`;
    /// read by the adjoint only).
    pub(super) urot: &'a [[f64; AFFINE]],
    pub(super) lrot: &'a [f64],
    pub(super) uinv: &'a [[f64; 9]],
    pub(super) linv: &'a [f64],
    pub(super) mb: usize,
}

impl Coefs<'_> {
    /// The matrices of the composite ops of `ops` for lanes `lane0 .. lane0 + C` into `buf`:
    /// forward `M`, `t` ([`FWD_MAT`] lane vectors each); adjoint `M⁻¹`, `Mᵀ`, `t`
    /// ([`ADJ_MAT`]). With `lanes_only`, the uniform composites' broadcasts are left as they
    /// are in `buf` (the same for every chunk of a pass: filled for its first chunk).
    pub(super) fn fill<'b, const C: usize>(
        &self,
        buf: &'b mut [f64],
        ops: &[LOp],
        lane0: usize,
        (adjoint, lanes_only): (bool, bool),
    ) -> &'b [Lanes<C>] {
        let (lanes, _) = buf.as_chunks_mut::<C>();
        let per = if adjoint { ADJ_MAT } else { FWD_MAT };
        let mut mi = 0;
        for op in ops {
            let LOp::Rot(r) = op else { continue };
            let c = &self.comps[r.ci];
            if lanes_only && c.lane.is_none() {
                mi += 1;
                continue;
            }
            for m in 0..per {
                // Forward: (M, t) as stored; adjoint: M⁻¹, then Mᵀ, then t.
                let (inv, src) = match (adjoint, m) {
                    (false, _) => (false, m),
                    (true, 0..9) => (true, m),
                    (true, 9..18) => (false, 3 * ((m - 9) % 3) + (m - 9) / 3),
                    (true, _) => (false, m - 9),
                };
                let dst = &mut lanes[per * mi + m];
                match (c.lane, inv) {
                    (None, false) => *dst = [self.urot[c.uni][src]; C],
                    (None, true) => *dst = [self.uinv[c.uni][src]; C],
                    (Some(q), false) => {
                        let o = (q * AFFINE + src) * self.mb + lane0;
                        dst.copy_from_slice(&self.lrot[o..o + C]);
                    }
                    (Some(q), true) => {
                        let o = (q * 9 + src) * self.mb + lane0;
                        dst.copy_from_slice(&self.linv[o..o + C]);
                    }
                }
            }
            mi += 1;
        }
        &lanes[..per * mi]
    }
}

/// `n` zeroed lane vectors at the start of `buf`.
pub(super) fn zeroed<const C: usize>(buf: &mut [f64], n: usize) -> &mut [Lanes<C>] {
    let s = &mut buf[..n * C];
    s.fill(0.0);
    s.as_chunks_mut::<C>().0
}

/// Calls `f(c0, four)` for the chunks of a block of `w` lanes: 4 lanes at a time when `w`
/// is a multiple of 4 (the kernels index the block as 4-lane vectors), else one at a time.
pub(super) fn for_chunks(w: usize, mut f: impl FnMut(usize, bool)) {
    let four = w.is_multiple_of(4);
    let step = if four { 4 } else { 1 };
    for c0 in (0..w).step_by(step) {
        f(c0, four);
    }
}
