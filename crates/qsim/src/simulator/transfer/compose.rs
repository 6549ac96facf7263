//! Composing a wire's one-qubit steps: between two steps that block them (a Clifford on the
//! wire, a channel kept on the tape, a two-qubit channel met by an affine run), the rotation
//! pieces of one wire and the one-qubit channels among them are multiplied into one *affine*
//! map of the wire's Bloch components, a *composite*
//! `v_xyz ← M v_xyz + t v_I` with `M = L_m ⋯ L_1` and `t` the translation the channels leave:
//! a piece's `L` is its rotation, a channel's is `diag(fx, fy, fz)` with translation
//! `(0, 0, iz)` (amplitude damping moves `I` into `Z`; every other channel has `iz = 0`).
//!
//! **Why it is exact.** Steps on different wires commute, so the steps of one wire between
//! two blocking steps may run together at the place of the last of them; a composite stands
//! at its last piece (the channels after it pass only steps on other wires), or at its last
//! element when a two-qubit channel on its wire came after that piece. A two-qubit
//! depolarizing channel `(1 − λ) ρ + λ Tr_ab(ρ) ⊗ I/4` commutes with every unitary on its
//! wires and, diagonal in the Pauli basis, with every diagonal channel, so a composite
//! without translation runs on across it; one with a translation (amplitude damping inside)
//! ends there. Consecutive channels compose to one of the same form (`g` after `f`:
//! `diag(g f)`, `iz = g_z iz_f + iz_g`), so a run of channels without pieces is one channel
//! op of the kernels; an isotropic channel (depolarizing: a scalar) commutes with every
//! piece and diagonal channel and waits for the run's next translation or its end, so a
//! run of pieces under uniform depolarizing noise is `x · R_m ⋯ R_1`.
//!
//! **Shapes.** A diagonal `L` keeps the block structure of the pieces (`{X, Z} ⊕ {Y}` of an
//! `Ry`, `{X, Y} ⊕ {Z}` of an `Rz`), so a composite has the shape its pieces join to; the
//! translation, on `Z` where amplitude damping puts it, stays in the `{X, Z}` block of an `Ry`
//! and on `Z` under an `Rz`.
//!
//! **Gradients.** The adjoint sweep accumulates `M_acc = Σ o ⊗ v_xyz` and `n_acc = Σ o v_I`
//! per composite (`o` after it, `v` before it). Element `j`'s own accumulator, were it
//! alone, is `M_j = Q_jᵀ (M_acc P_{j−1}ᵀ + n_acc s_{j−1}ᵀ)` with `Q_j = L_m ⋯ L_{j+1}`, and
//! `(P_{j−1}, s_{j−1})` the affine map of the elements before it (`∂L/∂a = Σ (∂R_j/∂a) ∘
//! M_j`): a few 3 × 3 products per element and sample instead of one accumulator per Pauli
//! triple. The state is un-applied in the backward sweep by `v_xyz ← M⁻¹ (v_xyz − t v_I)`,
//! `M⁻¹ = L_1⁻¹ ⋯ L_m⁻¹` (a rotation's inverse its transpose, a channel's `diag(1/f)`: every
//! factor of a composed channel is at least [`super::MIN_INVERTIBLE`]).

use super::compile::{Clifford, Piece, Step, mul3};
use super::kernels::channel_factors;
use super::passes::Shape;

/// One element of a composite, in time order.
#[derive(Debug, Clone, Copy)]
pub(super) enum Elem {
    /// Rotation piece `pi`.
    Piece(usize),
    /// A one-qubit channel: `diag(f)` on `(X, Y, Z)` and `iz · v_I` added to `Z`.
    Chan { f: [f64; 3], iz: f64 },
}

/// Consecutive one-qubit steps of one wire run as one affine map (see the module).
#[derive(Debug, Clone)]
pub(super) struct Comp {
    pub(super) wire: usize,
    /// The pieces, in time order.
    pub(super) members: Vec<usize>,
    /// The pieces and channels, in time order.
    pub(super) elems: Vec<Elem>,
    /// Whether some channel has a translation (`iz ≠ 0`): the kernels read `v_I`.
    pub(super) affine: bool,
    /// Slot among the lane-varying composites (some member reads an input).
    pub(super) lane: Option<usize>,
    /// Slot among the uniform composites (when `lane` is `None`).
    pub(super) uni: usize,
    /// Whether some member carries a variable angle of a gate with parameters or inputs.
    pub(super) grad: bool,
    /// The entries every product of the members can have non-zero.
    pub(super) shape: Shape,
}

/// Numbers per composite and lane this call: `M` row-major (9), then `t` (3).
pub(super) const AFFINE: usize = 12;

/// A composite being built on one wire: its elements, the steps they came from, and the
/// product of the isotropic channels (depolarizing) not yet placed — a scalar, it commutes
/// with every piece and diagonal channel, so it waits for the next translation or the end.
#[derive(Default)]
struct Open {
    elems: Vec<Elem>,
    at: Vec<usize>,
    n_pieces: usize,
    affine: bool,
    scalar: Option<f64>,
    /// The step of the last piece, and whether a two-qubit channel on the wire came after it.
    last_piece: Option<usize>,
    pair_after: bool,
}

impl Open {
    /// Channel `(f, iz)` after the elements: merged into a channel that ends them (the two
    /// compose to one of the same form), else a new element.
    fn push_chan(&mut self, f: [f64; 3], iz: f64) {
        if let Some(Elem::Chan { f: g, iz: jz }) = self.elems.last_mut() {
            *jz = f[2].mul_add(*jz, iz);
            *g = [g[0] * f[0], g[1] * f[1], g[2] * f[2]];
        } else {
            self.elems.push(Elem::Chan { f, iz });
        }
    }

    /// The waiting scalar placed after the elements.
    fn flush(&mut self) {
        if let Some(x) = self.scalar.take() {
            self.push_chan([x; 3], 0.0);
        }
    }
}

/// The steps with every wire's runs composed: `Step::Rot` then indexes the returned
/// composites; a composite stands at the place of its last piece (of its last element when a
/// two-qubit channel on its wire came after that piece), its channels are gone
/// from the steps; the channels of a run without pieces are one `Step::Chans` at the place
/// of the last of them.
pub(super) fn compose(
    steps: &[Step],
    pieces: &[Piece],
    cliffs: &[Clifford],
    n: usize,
) -> (Vec<Step>, Vec<Comp>) {
    let mut b = Builder {
        pieces,
        open: (0..n).map(|_| Open::default()).collect(),
        out: Vec::new(),
        comps: Vec::new(),
        n_lane: 0,
        n_uni: 0,
    };
    for (i, st) in steps.iter().enumerate() {
        match *st {
            Step::Rot(pi) => b.push(pieces[pi].wire, Elem::Piece(pi), i),
            Step::Cliff(ci) => {
                b.close(cliffs[ci].w0);
                b.close(cliffs[ci].w1);
                b.out.push((i, *st));
            }
            Step::Channel {
                wire,
                ch,
                slot: None,
            } => {
                let (fx, fy, fz, iz) = channel_factors(&ch);
                b.push(
                    wire,
                    Elem::Chan {
                        f: [fx, fy, fz],
                        iz,
                    },
                    i,
                );
            }
            Step::Chans { wire, f } => {
                let (f, iz) = ([f[0], f[1], f[2]], f[3]);
                b.push(wire, Elem::Chan { f, iz }, i);
            }
            Step::Channel { wire, .. } => {
                b.close(wire);
                b.out.push((i, *st));
            }
            // Commutes with every piece and diagonal channel of its wires: the composites
            // open on them without a translation run on across it.
            Step::Pair { wires, .. } => {
                for w in wires {
                    if b.open[w].affine {
                        b.close(w);
                    }
                    b.open[w].pair_after = b.open[w].last_piece.is_some();
                }
                b.out.push((i, *st));
            }
        }
    }
    for w in 0..n {
        b.close(w);
    }
    b.out.sort_by_key(|&(i, _)| i);
    (b.out.into_iter().map(|(_, s)| s).collect(), b.comps)
}

struct Builder<'a> {
    pieces: &'a [Piece],
    open: Vec<Open>,
    /// The new steps with the index of the old step whose place they take.
    out: Vec<(usize, Step)>,
    comps: Vec<Comp>,
    n_lane: usize,
    n_uni: usize,
}

impl Builder<'_> {
    /// Element `e` (step `i`) joins wire `w`'s composite.
    fn push(&mut self, w: usize, e: Elem, i: usize) {
        let o = &mut self.open[w];
        o.at.push(i);
        match e {
            Elem::Piece(_) => {
                o.n_pieces += 1;
                o.elems.push(e);
                (o.last_piece, o.pair_after) = (Some(i), false);
            }
            Elem::Chan { f, iz: 0.0 } if f[0] == f[1] && f[1] == f[2] => {
                o.scalar = Some(o.scalar.unwrap_or(1.0) * f[0]);
            }
            Elem::Chan { f, iz } => {
                if iz != 0.0 {
                    o.affine = true;
                    o.flush();
                }
                o.push_chan(f, iz);
            }
        }
    }

    /// Ends wire `w`'s composite; without pieces its channels are one channel step at the
    /// place of the last of them.
    fn close(&mut self, w: usize) {
        let mut o = std::mem::take(&mut self.open[w]);
        o.flush();
        if o.n_pieces == 0 {
            if let Some(&at) = o.at.last() {
                let f = o.elems.iter().fold([1.0, 1.0, 1.0, 0.0], |g, e| match *e {
                    Elem::Chan { f, iz } => [
                        g[0] * f[0],
                        g[1] * f[1],
                        g[2] * f[2],
                        f[2].mul_add(g[3], iz),
                    ],
                    Elem::Piece(_) => unreachable!("no pieces"),
                });
                self.out.push((at, Step::Chans { wire: w, f }));
            }
            return;
        }
        let members: Vec<usize> = o
            .elems
            .iter()
            .filter_map(|e| match *e {
                Elem::Piece(pi) => Some(pi),
                Elem::Chan { .. } => None,
            })
            .collect();
        let ps = members.iter().map(|&pi| &self.pieces[pi]);
        let shape = ps.clone().map(Shape::of).reduce(Shape::join);
        let varying = ps.clone().any(|p| p.ps.is_some());
        let grad = ps.clone().any(|p| p.grad);
        let (lane, uni) = if varying {
            self.n_lane += 1;
            (Some(self.n_lane - 1), 0)
        } else {
            self.n_uni += 1;
            (None, self.n_uni - 1)
        };
        // At its last piece: the channels after it on the wire commute with every step in
        // between (steps on other wires) — unless a two-qubit channel on the wire came after
        // it, which amplitude damping must not cross: then at its last element.
        let at = match (o.pair_after, o.last_piece) {
            (false, Some(p)) => p,
            _ => {
                o.at.last()
                    .copied()
                    .unwrap_or_else(|| unreachable!("a piece"))
            }
        };
        self.out.push((at, Step::Rot(self.comps.len())));
        self.comps.push(Comp {
            wire: w,
            members,
            elems: o.elems,
            affine: o.affine,
            lane,
            uni,
            grad,
            shape: shape.unwrap_or(Shape::Full),
        });
    }
}

/// Piece `p`'s rotation for sample `b` (uniform pieces from `urot`, per-sample ones from
/// `prot` at `(ps * 9 + m) * mb + b`).
pub(super) fn piece_rot(
    p: &Piece,
    urot: &[[f64; 9]],
    prot: &[f64],
    mb: usize,
    b: usize,
) -> [f64; 9] {
    match p.ps {
        None => urot[p.uni],
        Some(q) => std::array::from_fn(|k| prot[(q * 9 + k) * mb + b]),
    }
}

/// Where a composite's pieces' rotations are this call: `piece_rot` over these.
pub(super) struct Rots<'a> {
    pub(super) pieces: &'a [Piece],
    pub(super) urot: &'a [[f64; 9]],
    pub(super) prot: &'a [f64],
    pub(super) mb: usize,
}

/// `map(c, rot)` of every composite `c` for lanes `0 .. batch` (`rot` its pieces' rotations in
/// one lane): a uniform one's once into `uni[c.uni]`, a lane-varying one's `K` numbers to
/// `lanes[(lane * K + m) * mb + b]`.
pub(super) fn per_composite<const K: usize>(
    comps: &[Comp],
    r: &Rots<'_>,
    batch: usize,
    (uni, lanes): (&mut [[f64; K]], &mut [f64]),
    map: impl Fn(&Comp, &dyn Fn(usize) -> [f64; 9]) -> [f64; K],
) {
    let rot = |b: usize| move |pi: usize| piece_rot(&r.pieces[pi], r.urot, r.prot, r.mb, b);
    for c in comps {
        match c.lane {
            None => uni[c.uni] = map(c, &rot(0)),
            Some(q) => {
                for b in 0..batch {
                    for (m, x) in map(c, &rot(b)).into_iter().enumerate() {
                        lanes[(q * K + m) * r.mb + b] = x;
                    }
                }
            }
        }
    }
}

/// `diag(f) x`.
fn scale_rows(f: &[f64; 3], x: &[f64; 9]) -> [f64; 9] {
    std::array::from_fn(|k| f[k / 3] * x[k])
}

/// `x diag(f)`.
fn scale_cols(x: &[f64; 9], f: &[f64; 3]) -> [f64; 9] {
    std::array::from_fn(|k| x[k] * f[k % 3])
}

/// `x v`.
fn mul3v(x: &[f64; 9], v: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| (0..3).map(|j| x[3 * i + j] * v[j]).sum())
}

/// `xᵀ v`.
fn mul3tv(x: &[f64; 9], v: &[f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| (0..3).map(|j| x[3 * j + i] * v[j]).sum())
}

/// `xᵀ`.
fn transpose(x: &[f64; 9]) -> [f64; 9] {
    std::array::from_fn(|k| x[3 * (k % 3) + k / 3])
}

const IDENTITY: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];

/// The composite's map `(M, t)` (`M` row-major, then `t`) from its elements, a piece's
/// rotation given by `rot` (`t` stays zero unless `affine`).
pub(super) fn affine_map(
    elems: &[Elem],
    affine: bool,
    rot: impl Fn(usize) -> [f64; 9],
) -> [f64; AFFINE] {
    let (mut m, mut t) = (IDENTITY, [0.0; 3]);
    for (k, e) in elems.iter().enumerate() {
        match *e {
            Elem::Piece(pi) => {
                let r = rot(pi);
                if affine {
                    t = mul3v(&r, &t);
                }
                m = if k == 0 { r } else { mul3(&r, &m) };
            }
            Elem::Chan { f, iz } => {
                if affine {
                    t = [f[0] * t[0], f[1] * t[1], f[2].mul_add(t[2], iz)];
                }
                m = scale_rows(&f, &m);
            }
        }
    }
    std::array::from_fn(|k| if k < 9 { m[k] } else { t[k - 9] })
}

/// `M⁻¹ = L_1⁻¹ ⋯ L_m⁻¹` of the composite's elements (a rotation's inverse its transpose).
pub(super) fn inverse_linear(elems: &[Elem], rot: impl Fn(usize) -> [f64; 9]) -> [f64; 9] {
    let mut x = None::<[f64; 9]>;
    for e in elems {
        let next = match *e {
            Elem::Piece(pi) => {
                let rt = transpose(&rot(pi));
                x.map_or(rt, |x| mul3(&x, &rt))
            }
            Elem::Chan { f, .. } => scale_cols(&x.unwrap_or(IDENTITY), &f.map(|g| 1.0 / g)),
        };
        x = Some(next);
    }
    x.unwrap_or(IDENTITY)
}

/// The linear part of element `e` (`rot` gives a piece's rotation) and its translation on Z.
pub(super) fn elem_map(e: &Elem, rot: impl Fn(usize) -> [f64; 9]) -> ([f64; 9], f64) {
    match *e {
        Elem::Piece(pi) => (rot(pi), 0.0),
        Elem::Chan { f, iz } => (scale_rows(&f, &IDENTITY), iz),
    }
}

/// `xᵀ y`.
fn mul3_tn(x: &[f64; 9], y: &[f64; 9]) -> [f64; 9] {
    std::array::from_fn(|e| (0..3).map(|j| x[3 * j + e / 3] * y[3 * j + e % 3]).sum())
}

/// `x yᵀ`.
fn mul3_nt(x: &[f64; 9], y: &[f64; 9]) -> [f64; 9] {
    std::array::from_fn(|e| {
        (0..3)
            .map(|j| x[3 * (e / 3) + j] * y[3 * (e % 3) + j])
            .sum()
    })
}

/// Every element's own accumulator `M_j = Q_jᵀ (M_acc P_{j−1}ᵀ + n_acc s_{j−1}ᵀ)` (see the
/// module) from the composite's accumulators `macc`, `nacc` and its elements' maps
/// `(lin[j], tz[j])` in time order, into `out` (`qs`: scratch of the same length).
pub(super) fn member_accs(
    lin: &[[f64; 9]],
    tz: &[f64],
    (macc, nacc): (&[f64; 9], &[f64; 3]),
    out: &mut [[f64; 9]],
    qs: &mut [[f64; 3]],
) {
    let m = lin.len();
    let (mut a, mut q) = (*macc, *nacc);
    for j in (0..m).rev() {
        out[j] = a;
        qs[j] = q;
        if j > 0 {
            a = mul3_tn(&lin[j], &a);
            q = mul3tv(&lin[j], &q);
        }
    }
    let (mut p, mut s) = (IDENTITY, [0.0; 3]);
    let mut translated = false;
    for j in 0..m {
        if j > 0 {
            out[j] = mul3_nt(&out[j], &p);
            if translated {
                for (i, row) in out[j].chunks_exact_mut(3).enumerate() {
                    for (k, x) in row.iter_mut().enumerate() {
                        *x = qs[j][i].mul_add(s[k], *x);
                    }
                }
            }
        }
        p = mul3(&lin[j], &p);
        s = mul3v(&lin[j], &s);
        s[2] += tz[j];
        translated |= tz[j] != 0.0;
    }
}
