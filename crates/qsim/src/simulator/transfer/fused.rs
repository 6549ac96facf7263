//! The pass kernels. A [`Pass::Local`](super::passes::Pass) runs tile by tile: [`TILE`]
//! groups at a time (a few KiB, in L1), each step of the pass over every group of the
//! tile, in place in the block, on `C`-lane vectors (`C` consecutive samples of the
//! lane-innermost block) — so a step's coefficients and the offsets of its entries stay in
//! registers across the groups, and the block is swept once per pass instead of once per
//! step. A Clifford is a relabelling of the group's slots (see `passes`), undone by one
//! permutation at the end of the pass when the relabelling is not the identity. Per lane the
//! arithmetic is the same for every `C` (so a sample's result does not depend on the batch
//! it is in).

use super::compose::Comp;
use super::passes::{LOp, Local, Shape};
use crate::real::{acc2, dot2};

/// `C` lanes of one entry.
type Lanes<const C: usize> = [f64; C];

/// Groups per tile.
pub(super) const TILE: usize = 16;

/// One pass, borrowed, with its per-chunk rotation matrices.
pub(super) struct PassRef<'a, const C: usize> {
    pub(super) pass: &'a Local,
    /// The pass's rotations in op order: forward 9 lane vectors each (`diag(f) R`), adjoint
    /// 18 (`Rᵀ diag(1/f)` for the state, `Rᵀ diag(f)` for the observable).
    pub(super) mats: &'a [Lanes<C>],
}

/// The block offsets (`w` lanes, chunk at `c0`) of the triples `tri` of a step.
#[inline(always)]
fn triple_offsets(tri: &[[u8; 3]], offs: &[usize; 16]) -> ([[usize; 3]; 4], usize) {
    let mut t = [[0usize; 3]; 4];
    for (d, s) in t.iter_mut().zip(tri) {
        *d = s.map(|q| offs[q as usize & 15]);
    }
    (t, tri.len())
}

/// `(x_i, x_j, x_k) ← M (x_i, x_j, x_k)` on every lane, for the triples `t` (block offsets
/// from a group's base) of every group of `tile`, with only the entries of `M` its shape
/// allows (the others are exact zeros; a pure `Rz`'s `M₂₂` and a pure `Ry`'s `M₁₁` are
/// then only a folded channel's factor).
#[inline(always)]
fn rot<const C: usize>(
    v: &mut [Lanes<C>],
    tile: &[usize],
    t: &[[usize; 3]],
    m: &[Lanes<C>],
    shape: Shape,
) {
    match shape {
        Shape::Full => rot_shaped::<C, 0>(v, tile, t, m),
        Shape::Xz => rot_shaped::<C, 1>(v, tile, t, m),
        Shape::Xy => rot_shaped::<C, 2>(v, tile, t, m),
    }
}

/// [`rot`] for shape `S` (0 full, 1 X–Z, 2 X–Y).
#[inline(always)]
fn rot_shaped<const C: usize, const S: u8>(
    v: &mut [Lanes<C>],
    tile: &[usize],
    t: &[[usize; 3]],
    m: &[Lanes<C>],
) {
    let m: &[Lanes<C>; 9] = m[..9].try_into().unwrap_or_else(|_| unreachable!());
    // Two groups at a time: both triples loaded before either is stored, so each
    // coefficient is loaded once for two products.
    let pairs = tile.chunks_exact(2);
    let rest = pairs.remainder();
    for pair in pairs {
        for tr in t {
            let (i, j, k) = (pair[0] + tr[0], pair[0] + tr[1], pair[0] + tr[2]);
            let (i2, j2, k2) = (pair[1] + tr[0], pair[1] + tr[1], pair[1] + tr[2]);
            let (a, b, c) = (v[i], v[j], v[k]);
            let (a2, b2, c2) = (v[i2], v[j2], v[k2]);
            let x = apply3::<C, S>(m, a, b, c);
            let x2 = apply3::<C, S>(m, a2, b2, c2);
            (v[i], v[j], v[k]) = x;
            (v[i2], v[j2], v[k2]) = x2;
        }
    }
    for &at in rest {
        for tr in t {
            let (i, j, k) = (at + tr[0], at + tr[1], at + tr[2]);
            (v[i], v[j], v[k]) = apply3::<C, S>(m, v[i], v[j], v[k]);
        }
    }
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

/// The entries `offs[1..16]` (every slot but the identity pair's) of every group of `tile`
/// scaled by `f`: a two-qubit depolarizing channel.
#[inline(always)]
fn scale_pair<const C: usize>(v: &mut [Lanes<C>], tile: &[usize], offs: &[usize; 16], f: f64) {
    for &at in tile {
        for &q in &offs[1..] {
            v[at + q] = v[at + q].map(|e| e * f);
        }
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
                LOp::Rot { tri, nt, shape, .. } => {
                    let (t, n) = triple_offsets(&tri[..*nt as usize], offs);
                    rot(v, tile, &t[..n], &p.mats[9 * mi..9 * mi + 9], *shape);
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
                LOp::Pair { f } => scale_pair::<C>(v, tile, offs, *f),
            }
        }
        if permuted {
            relabel::<C>(v, tile, &offs[..g], &soffs[..g]);
        }
    });
}

/// The adjoint of the pass on lanes `c0 .. c0 + C`: `v` (the state after the pass) is
/// un-applied step by step beside the observable `o`, and every rotation op `k` with
/// `want[k]` adds `M_ik = Σ o_i v_k` (o after it, v before it; a folded channel's factors
/// not yet applied to o) into `acc[9·j ..]` (`j` its rank among the `n_want` wanted ops),
/// summed over the groups. In the groups where the observable is zero (`bases[n_obs..]`)
/// only the state is un-applied.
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
    let n_rot = p.mats.len() / 18;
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
                LOp::Rot { tri, nt, shape, .. } => {
                    mi -= 1;
                    let m = &p.mats[18 * mi..18 * mi + 18];
                    let (t, n) = triple_offsets(&tri[..*nt as usize], offs);
                    let t = &t[..n];
                    let a = if want[mi] {
                        ai -= 1;
                        Some(&mut acc[9 * ai..9 * ai + 9])
                    } else {
                        None
                    };
                    rot_adjoint(v, o, tile, t, m, *shape, a);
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
                LOp::Pair { f } => {
                    scale_pair::<C>(o, tile, offs, *f);
                    scale_pair::<C>(v, tile, offs, 1.0 / f);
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
                LOp::Rot { tri, nt, shape, .. } => {
                    mi -= 1;
                    let (t, n) = triple_offsets(&tri[..*nt as usize], offs);
                    rot(v, tile, &t[..n], &p.mats[18 * mi..18 * mi + 9], *shape);
                }
                LOp::Neg { slots, n } => {
                    let s: [usize; 16] = slots.map(|q| offs[q as usize & 15]);
                    negate::<C>(v, tile, &s[..*n as usize]);
                }
                LOp::Chan { quad, nq, f } => {
                    let q = quad.map(|r| r.map(|e| offs[e as usize & 15]));
                    channel::<C>(v, tile, &q[..*nq as usize], f, Mode::Inverse);
                }
                LOp::Pair { f } => scale_pair::<C>(v, tile, offs, 1.0 / f),
            }
        }
    });
}

/// One rotation op of the adjoint sweep over the triples `t` of every group of `tile`, in
/// one loop: `v ← Mv v` (the state before the op), then `acc[3i + k] += Σ o_{t_i} v_{t_k}`
/// (when `acc` is given; only the `(i, k)` the shape mixes — the derivative reads no others;
/// summed in registers over the tile first), then `o ← Mo o`.
#[inline(always)]
fn rot_adjoint<const C: usize>(
    v: &mut [Lanes<C>],
    o: &mut [Lanes<C>],
    tile: &[usize],
    t: &[[usize; 3]],
    m: &[Lanes<C>],
    shape: Shape,
    acc: Option<&mut [Lanes<C>]>,
) {
    match (shape, acc) {
        (Shape::Full, None) => rot_adjoint_shaped::<C, 0, false>(v, o, tile, t, m, &mut []),
        (Shape::Xz, None) => rot_adjoint_shaped::<C, 1, false>(v, o, tile, t, m, &mut []),
        (Shape::Xy, None) => rot_adjoint_shaped::<C, 2, false>(v, o, tile, t, m, &mut []),
        (Shape::Full, Some(a)) => rot_adjoint_shaped::<C, 0, true>(v, o, tile, t, m, a),
        (Shape::Xz, Some(a)) => rot_adjoint_shaped::<C, 1, true>(v, o, tile, t, m, a),
        (Shape::Xy, Some(a)) => rot_adjoint_shaped::<C, 2, true>(v, o, tile, t, m, a),
    }
}

/// [`rot_adjoint`] for shape `S` (as [`rot_shaped`]), accumulating when `A`.
#[inline(always)]
fn rot_adjoint_shaped<const C: usize, const S: u8, const A: bool>(
    v: &mut [Lanes<C>],
    o: &mut [Lanes<C>],
    tile: &[usize],
    t: &[[usize; 3]],
    m: &[Lanes<C>],
    acc: &mut [Lanes<C>],
) {
    let mv: &[Lanes<C>; 9] = m[..9].try_into().unwrap_or_else(|_| unreachable!());
    let mo: &[Lanes<C>; 9] = m[9..18].try_into().unwrap_or_else(|_| unreachable!());
    let mixes = |i: usize, k: usize| match S {
        0 => true,
        1 => i != 1 && k != 1,
        _ => i != 2 && k != 2,
    };
    let mut sum = [[0.0; C]; 9];
    let mut add = |ov: [Lanes<C>; 3], vv: [Lanes<C>; 3]| {
        for r in 0..3 {
            for q in 0..3 {
                if mixes(r, q) {
                    for l in 0..C {
                        sum[3 * r + q][l] = ov[r][l].mul_add(vv[q][l], sum[3 * r + q][l]);
                    }
                }
            }
        }
    };
    // Two groups at a time (as `rot_shaped`).
    let pairs = tile.chunks_exact(2);
    let rest = pairs.remainder();
    for pair in pairs {
        for tr in t {
            let (i, j, k) = (pair[0] + tr[0], pair[0] + tr[1], pair[0] + tr[2]);
            let (i2, j2, k2) = (pair[1] + tr[0], pair[1] + tr[1], pair[1] + tr[2]);
            let (x, x2) = ((v[i], v[j], v[k]), (v[i2], v[j2], v[k2]));
            let y = apply3::<C, S>(mv, x.0, x.1, x.2);
            let y2 = apply3::<C, S>(mv, x2.0, x2.1, x2.2);
            ((v[i], v[j], v[k]), (v[i2], v[j2], v[k2])) = (y, y2);
            let (x, x2) = ((o[i], o[j], o[k]), (o[i2], o[j2], o[k2]));
            if A {
                add([x.0, x.1, x.2], [y.0, y.1, y.2]);
                add([x2.0, x2.1, x2.2], [y2.0, y2.1, y2.2]);
            }
            let z = apply3::<C, S>(mo, x.0, x.1, x.2);
            let z2 = apply3::<C, S>(mo, x2.0, x2.1, x2.2);
            ((o[i], o[j], o[k]), (o[i2], o[j2], o[k2])) = (z, z2);
        }
    }
    for &at in rest {
        for tr in t {
            let (i, j, k) = (at + tr[0], at + tr[1], at + tr[2]);
            let y = apply3::<C, S>(mv, v[i], v[j], v[k]);
            (v[i], v[j], v[k]) = y;
            let x = (o[i], o[j], o[k]);
            if A {
                add([x.0, x.1, x.2], [y.0, y.1, y.2]);
            }
            (o[i], o[j], o[k]) = apply3::<C, S>(mo, x.0, x.1, x.2);
        }
    }
    if A {
        for (a, s) in acc.iter_mut().zip(&sum) {
            for l in 0..C {
                a[l] += s[l];
            }
        }
    }
}

/// Where a pass's rotation matrices come from (this call's composites).
pub(super) struct Coefs<'a> {
    pub(super) comps: &'a [Comp],
    /// The uniform composites' rotations, and the lane-varying ones' at
    /// `(lane * 9 + m) * mb + b`.
    pub(super) urot: &'a [[f64; 9]],
    pub(super) lrot: &'a [f64],
    pub(super) mb: usize,
}

impl Coefs<'_> {
    /// The matrices of the rotation ops of `ops` for lanes `lane0 .. lane0 + C`, 9 lane
    /// vectors each, into `buf`: `diag(f) R` (the channels `f` moved to the composite's end)
    /// forward, `Rᵀ diag(1/f)` and `Rᵀ diag(f)` for the adjoint.
    pub(super) fn fill<'b, const C: usize>(
        &self,
        buf: &'b mut [f64],
        ops: &[LOp],
        lane0: usize,
        adjoint: bool,
    ) -> &'b [Lanes<C>] {
        let (lanes, _) = buf.as_chunks_mut::<C>();
        let per = if adjoint { 18 } else { 9 };
        let mut mi = 0;
        for op in ops {
            let LOp::Rot { ci, .. } = op else { continue };
            let c = &self.comps[*ci];
            let f = c.fold.unwrap_or([1.0; 3]);
            for m in 0..per {
                let (i, k) = ((m % 9) / 3, m % 3);
                // Forward: (diag(f) R)_ik; adjoint: (Rᵀ diag(1/f))_ik, then (Rᵀ diag(f))_ik.
                let (src, scale) = match (adjoint, m < 9) {
                    (false, _) => (3 * i + k, f[i]),
                    (true, true) => (3 * k + i, 1.0 / f[k]),
                    (true, false) => (3 * k + i, f[k]),
                };
                let dst = &mut lanes[per * mi + m];
                match c.lane {
                    None => *dst = [scale * self.urot[c.uni][src]; C],
                    Some(q) => {
                        let o = (q * 9 + src) * self.mb + lane0;
                        for (d, r) in dst.iter_mut().zip(&self.lrot[o..o + C]) {
                            *d = scale * r;
                        }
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
