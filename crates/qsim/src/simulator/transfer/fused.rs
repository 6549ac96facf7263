//! The pass kernels: every group of a [`Pass::Local`] is loaded into a local array of
//! `C`-lane vectors (`C` consecutive samples of the lane-innermost block), its steps run
//! there, and it is stored back: one sweep over the block per pass instead of one per step.
//! Per lane the arithmetic is the same for every `C` (so a sample's result does not depend
//! on the batch it is in).

use super::compile::Piece;
use super::passes::{LOp, Shape};
use crate::real::{acc2, dot2};

/// `C` lanes of one local entry.
type Lanes<const C: usize> = [f64; C];

/// One pass, borrowed: its local steps, groups and the per-chunk rotation matrices.
pub(super) struct PassRef<'a, const C: usize> {
    pub(super) g: usize,
    pub(super) ops: &'a [LOp],
    pub(super) bases: &'a [u32],
    /// Where the slots are loaded from and stored to (the adjoint swaps them).
    pub(super) offs: &'a [usize; 16],
    pub(super) soffs: &'a [usize; 16],
    /// The pass's rotations in op order: forward 9 lane vectors each (`diag(f) R`), adjoint
    /// 18 (`Rᵀ diag(1/f)` for the state, `Rᵀ diag(f)` for the observable).
    pub(super) mats: &'a [Lanes<C>],
}

/// `(x_i, x_j, x_k) ← M (x_i, x_j, x_k)` on every lane, for every triple of `tri`, with
/// only the entries of `M` its shape allows (the others are exact zeros; a pure `Rz`'s
/// `M₂₂` and a pure `Ry`'s `M₁₁` are its only diagonal factor).
#[inline(always)]
fn rot<const C: usize>(x: &mut [Lanes<C>; 16], tri: &[[u8; 3]], m: &[Lanes<C>], shape: Shape) {
    match shape {
        Shape::Full => rot_shaped::<C, 0>(x, tri, m),
        Shape::Xz => rot_shaped::<C, 1>(x, tri, m),
        Shape::Xy => rot_shaped::<C, 2>(x, tri, m),
    }
}

/// [`rot`] for shape `S` (0 full, 1 X–Z, 2 X–Y).
#[inline(always)]
fn rot_shaped<const C: usize, const S: u8>(x: &mut [Lanes<C>; 16], tri: &[[u8; 3]], m: &[Lanes<C>]) {
    let m: &[Lanes<C>; 9] = m[..9].try_into().unwrap_or_else(|_| unreachable!());
    let one = |x: &mut [Lanes<C>; 16], t: [u8; 3]| {
        let (i, j, k) = (t[0] as usize & 15, t[1] as usize & 15, t[2] as usize & 15);
        let (a, b, c) = (x[i], x[j], x[k]);
        for l in 0..C {
            match S {
                0 => {
                    x[i][l] = acc2(m[2][l] * c[l], m[0][l], a[l], m[1][l], b[l]);
                    x[j][l] = acc2(m[5][l] * c[l], m[3][l], a[l], m[4][l], b[l]);
                    x[k][l] = acc2(m[8][l] * c[l], m[6][l], a[l], m[7][l], b[l]);
                }
                1 => {
                    x[i][l] = dot2(m[0][l], a[l], m[2][l], c[l]);
                    x[j][l] = m[4][l] * b[l];
                    x[k][l] = dot2(m[6][l], a[l], m[8][l], c[l]);
                }
                _ => {
                    x[i][l] = dot2(m[0][l], a[l], m[1][l], b[l]);
                    x[j][l] = dot2(m[3][l], a[l], m[4][l], b[l]);
                    x[k][l] = m[8][l] * c[l];
                }
            }
        }
    };
    if let Ok(t4) = <&[[u8; 3]; 4]>::try_from(tri) {
        for &t in t4 {
            one(x, t);
        }
    } else {
        for &t in tri {
            one(x, t);
        }
    }
}

/// The entries `slots` change sign.
#[inline(always)]
fn negate<const C: usize>(x: &mut [Lanes<C>; 16], slots: &[u8]) {
    for &q in slots {
        let q = q as usize & 15;
        for l in 0..C {
            x[q][l] = -x[q][l];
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

/// A channel on the local quadruples `(I, X, Y, Z)`, as `mode` says (the maps of
/// `kernels::channel_apply`, lane by lane).
#[inline(always)]
fn channel<const C: usize>(x: &mut [Lanes<C>; 16], quad: &[[u8; 4]], f: &[f64; 4], mode: Mode) {
    let [fx, fy, fz, iz] = *f;
    for q in quad {
        let [i, a, b, c] = q.map(|e| e as usize & 15);
        for l in 0..C {
            match mode {
                Mode::Forward => {
                    x[a][l] *= fx;
                    x[b][l] *= fy;
                    x[c][l] = dot2(fz, x[c][l], iz, x[i][l]);
                }
                Mode::Dual => {
                    x[a][l] *= fx;
                    x[b][l] *= fy;
                    x[i][l] = iz.mul_add(x[c][l], x[i][l]);
                    x[c][l] *= fz;
                }
                Mode::Inverse => {
                    x[a][l] *= 1.0 / fx;
                    x[b][l] *= 1.0 / fy;
                    x[c][l] = (-iz).mul_add(x[i][l], x[c][l]) * (1.0 / fz);
                }
            }
        }
    }
}

#[inline(always)]
fn load<const C: usize>(x: &mut [Lanes<C>; 16], v: &[f64], at: usize, offs: &[usize], w: usize) {
    for (xq, &oq) in x.iter_mut().zip(offs) {
        let o = at + oq * w;
        xq.copy_from_slice(&v[o..o + C]);
    }
}

#[inline(always)]
fn store<const C: usize>(x: &[Lanes<C>; 16], v: &mut [f64], at: usize, offs: &[usize], w: usize) {
    for (xq, &oq) in x.iter().zip(offs) {
        let o = at + oq * w;
        v[o..o + C].copy_from_slice(xq);
    }
}

/// Runs the pass forward on lanes `c0 .. c0 + C` of the block `v` (`w` lanes).
pub(super) fn forward<const C: usize>(p: &PassRef<'_, C>, v: &mut [f64], w: usize, c0: usize) {
    let mut x = [[0.0; C]; 16];
    let (offs, soffs) = (&p.offs[..p.g], &p.soffs[..p.g]);
    for &e in p.bases {
        let at = e as usize * w + c0;
        load(&mut x, v, at, offs, w);
        let mut mi = 0;
        for op in p.ops {
            match op {
                LOp::Rot { tri, nt, shape, .. } => {
                    let m = &p.mats[9 * mi..9 * mi + 9];
                    rot(&mut x, &tri[..*nt as usize], m, *shape);
                    mi += 1;
                }
                LOp::Neg { slots, n } => negate(&mut x, &slots[..*n as usize]),
                LOp::Chan { quad, nq, f } => {
                    channel(&mut x, &quad[..*nq as usize], f, Mode::Forward)
                }
            }
        }
        store(&x, v, at, soffs, w);
    }
}

/// The adjoint of the pass on lanes `c0 .. c0 + C`: `v` (the state after the pass) is
/// un-applied step by step beside the observable `o`, and every rotation op `k` with
/// `want[k]` adds `M_ik = Σ o_i v_k` (o after it, v before it; a folded channel's factors
/// not yet applied to o) into `acc[9·j ..]` (`j` its rank among the `n_want` wanted ops),
/// summed over the groups.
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
    let n_rot = p.mats.len() / 18;
    let (mut x, mut y) = ([[0.0; C]; 16], [[0.0; C]; 16]);
    let (offs, soffs) = (&p.offs[..p.g], &p.soffs[..p.g]);
    for &e in p.bases {
        let at = e as usize * w + c0;
        load(&mut x, v, at, soffs, w);
        load(&mut y, o, at, soffs, w);
        let (mut mi, mut ai) = (n_rot, n_want);
        for op in p.ops.iter().rev() {
            match op {
                LOp::Rot { tri, nt, shape, .. } => {
                    mi -= 1;
                    let m = &p.mats[18 * mi..18 * mi + 18];
                    let tri = &tri[..*nt as usize];
                    rot(&mut x, tri, &m[..9], *shape);
                    if want[mi] {
                        ai -= 1;
                        let a = &mut acc[9 * ai..9 * ai + 9];
                        accumulate(&x, &y, tri, *shape, a);
                    }
                    rot(&mut y, tri, &m[9..], *shape);
                }
                LOp::Neg { slots, n } => {
                    negate(&mut x, &slots[..*n as usize]);
                    negate(&mut y, &slots[..*n as usize]);
                }
                LOp::Chan { quad, nq, f } => {
                    let q = &quad[..*nq as usize];
                    channel(&mut y, q, f, Mode::Dual);
                    channel(&mut x, q, f, Mode::Inverse);
                }
            }
        }
        store(&x, v, at, offs, w);
        store(&y, o, at, offs, w);
    }
}

/// `acc[3i + k] += Σ_t o_{t_i} v_{t_k}` over the triples `tri` for the `(i, k)` the shape
/// mixes (the derivative reads no others), summed in registers first.
#[inline(always)]
fn accumulate<const C: usize>(
    v: &[Lanes<C>; 16],
    o: &[Lanes<C>; 16],
    tri: &[[u8; 3]],
    shape: Shape,
    acc: &mut [Lanes<C>],
) {
    let mut m = [[0.0; C]; 9];
    for t in tri {
        let t = t.map(|e| e as usize & 15);
        for i in 0..3 {
            for k in 0..3 {
                if !shape.mixes(i, k) {
                    continue;
                }
                for l in 0..C {
                    m[3 * i + k][l] = o[t[i]][l].mul_add(v[t[k]][l], m[3 * i + k][l]);
                }
            }
        }
    }
    for (a, s) in acc.iter_mut().zip(&m) {
        for l in 0..C {
            a[l] += s[l];
        }
    }
}

/// Where a pass's rotation matrices come from (this call's resolved pieces).
pub(super) struct Coefs<'a> {
    pub(super) pieces: &'a [Piece],
    pub(super) urot: &'a [[f64; 9]],
    pub(super) prot: &'a [f64],
    pub(super) mb: usize,
}

impl Coefs<'_> {
    /// The matrices of the rotation ops of `ops` for lanes `lane0 .. lane0 + C`, 9 lane
    /// vectors each, into `buf`: `diag(f) R` (a folded channel's factors `f`) forward, `Rᵀ`
    /// for the adjoint.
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
            let LOp::Rot { pi, .. } = op else { continue };
            let p = &self.pieces[*pi];
            let f = p.fold.unwrap_or([1.0; 3]);
            for m in 0..per {
                let (i, k) = ((m % 9) / 3, m % 3);
                // Forward: (diag(f) R)_ik; adjoint: (Rᵀ diag(1/f))_ik, then (Rᵀ diag(f))_ik.
                let (src, scale) = match (adjoint, m < 9) {
                    (false, _) => (3 * i + k, f[i]),
                    (true, true) => (3 * k + i, 1.0 / f[k]),
                    (true, false) => (3 * k + i, f[k]),
                };
                let dst = &mut lanes[per * mi + m];
                match p.ps {
                    None => *dst = [scale * self.urot[p.uni][src]; C],
                    Some(q) => {
                        let o = (q * 9 + src) * self.mb + lane0;
                        for (d, r) in dst.iter_mut().zip(&self.prot[o..o + C]) {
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

/// Calls `f(c0, four)` for the chunks of a block of `w` lanes: 4 lanes at a time, then one.
pub(super) fn for_chunks(w: usize, mut f: impl FnMut(usize, bool)) {
    let mut c0 = 0;
    while c0 + 4 <= w {
        f(c0, true);
        c0 += 4;
    }
    while c0 < w {
        f(c0, false);
        c0 += 1;
    }
}
