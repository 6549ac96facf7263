//! Composing the rotation pieces of a wire: between two steps that block them (a Clifford on
//! the wire, a channel that is not diagonal or is kept on the tape), the pieces of one wire
//! are multiplied into one rotation and the diagonal channels among them moved to its end,
//! where they commute with every piece they pass — a *composite* `diag(f) R_m ⋯ R_1`.
//!
//! **Why it is exact.** Steps on different wires commute, so the pieces of one wire between
//! two blocking steps may run together at the place of the last of them. A diagonal channel
//! `diag(fx, fy, fz)` on `(X, Y, Z)` commutes with every rotation of a shape when its factors
//! are equal on the components the shape mixes: depolarizing (`fx = fy = fz`) with every
//! rotation, phase flip and phase damping (`fx = fy`) with `Rz`, bit flip (`fy = fz`) with
//! none of the shapes here (an `Rx` is a `Full` piece). The test is on the product of the
//! channels not yet past the piece, so `R₃ D₂ R₂ D₁ R₁ = (D₂ D₁) R₃ R₂ R₁` exactly when `D₁`
//! commutes with `R₂` and `D₂ D₁` with `R₃`. A channel that does not commute ends the
//! composite (it is folded at the end of the one before it, which is where it acts); amplitude
//! damping (affine) and tape channels are never moved. A two-qubit depolarizing channel
//! blocks nothing: `(1 − λ) ρ + λ Tr_ab(ρ) ⊗ I/4` commutes with every unitary on its wires
//! `a, b` and, diagonal in the Pauli basis, with every diagonal channel, so the composites of
//! its wires run on across it (it stays in place, in the pass of the gate before it).
//!
//! **Gradients.** The adjoint sweep accumulates one `M = Σ o ⊗ v` per composite (`o` after it,
//! `v` before it); piece `j`'s own accumulator, were it alone, is
//! `M_j = (R_m ⋯ R_{j+1})ᵀ · diag(f) M · (R_{j−1} ⋯ R_1)ᵀ` (`∂L/∂a = Σ (∂R_j/∂a) ∘ M_j`):
//! two 3 × 3 products per piece and sample instead of one accumulator per Pauli triple.

use super::compile::{Clifford, Piece, Step, mul3};
use super::kernels::channel_factors;
use super::passes::Shape;

/// Consecutive pieces of one wire run as one rotation: `diag(fold) · R_m ⋯ R_1`.
#[derive(Debug, Clone)]
pub(super) struct Comp {
    pub(super) wire: usize,
    /// The pieces, in time order.
    pub(super) members: Vec<usize>,
    /// The product of the diagonal channels moved to the end, `(x, y, z)` factors.
    pub(super) fold: Option<[f64; 3]>,
    /// Slot among the lane-varying composites (some member reads an input).
    pub(super) lane: Option<usize>,
    /// Slot among the uniform composites (when `lane` is `None`).
    pub(super) uni: usize,
    /// Whether some member carries a variable angle of a gate with parameters or inputs.
    pub(super) grad: bool,
    /// The entries every product of the members can have non-zero.
    pub(super) shape: Shape,
}

/// Whether `diag(f)` commutes with every rotation of `shape`.
fn commutes(f: [f64; 3], shape: Shape) -> bool {
    match shape {
        Shape::Full => f[0] == f[1] && f[1] == f[2],
        Shape::Xz => f[0] == f[2],
        Shape::Xy => f[0] == f[1],
    }
}

/// A composite being built on one wire: its pieces, the diagonal channels met since its
/// start (step indices) and their product.
#[derive(Default)]
struct Open {
    members: Vec<usize>,
    chans: Vec<usize>,
    f: Option<[f64; 3]>,
}

/// The steps with every wire's runs of pieces composed: `Step::Rot` then indexes the
/// returned composites; a composite stands at the place of its last piece, its channels
/// are gone from the steps; channels that were not moved keep their places.
pub(super) fn compose(
    steps: &[Step],
    pieces: &[Piece],
    cliffs: &[Clifford],
    n: usize,
) -> (Vec<Step>, Vec<Comp>) {
    let mut b = Builder {
        steps,
        pieces,
        open: (0..n).map(|_| Open::default()).collect(),
        out: Vec::new(),
        comps: Vec::new(),
        n_lane: 0,
        n_uni: 0,
    };
    for (i, st) in steps.iter().enumerate() {
        match *st {
            Step::Rot(pi) => b.piece(pi),
            Step::Cliff(ci) => {
                b.close(cliffs[ci].w0);
                b.close(cliffs[ci].w1);
                b.out.push((i, *st));
            }
            Step::Channel {
                wire,
                ch,
                slot: None,
            } if channel_factors(&ch).3 == 0.0 => {
                let (fx, fy, fz, _) = channel_factors(&ch);
                let o = &mut b.open[wire];
                let g = o.f.unwrap_or([1.0; 3]);
                o.f = Some([g[0] * fx, g[1] * fy, g[2] * fz]);
                o.chans.push(i);
            }
            Step::Channel { wire, .. } => {
                b.close(wire);
                b.out.push((i, *st));
            }
            // Commutes with every piece and diagonal channel of its wires: the composites
            // open on them run on across it.
            Step::Pair { .. } => b.out.push((i, *st)),
        }
    }
    for w in 0..n {
        b.close(w);
    }
    b.out.sort_by_key(|&(i, _)| i);
    (b.out.into_iter().map(|(_, s)| s).collect(), b.comps)
}

struct Builder<'a> {
    steps: &'a [Step],
    pieces: &'a [Piece],
    open: Vec<Open>,
    /// The new steps with the index of the old step whose place they take.
    out: Vec<(usize, Step)>,
    comps: Vec<Comp>,
    n_lane: usize,
    n_uni: usize,
}

impl Builder<'_> {
    /// Piece `pi` joins its wire's composite when the channels met so far commute with it.
    fn piece(&mut self, pi: usize) {
        let w = self.pieces[pi].wire;
        let f = self.open[w].f.unwrap_or([1.0; 3]);
        if !commutes(f, Shape::of(&self.pieces[pi])) {
            self.close(w);
        }
        self.open[w].members.push(pi);
    }

    /// Ends wire `w`'s composite: its channels folded at its end, or, without pieces,
    /// left in place.
    fn close(&mut self, w: usize) {
        let o = std::mem::take(&mut self.open[w]);
        let Some(&last) = o.members.last() else {
            self.out.extend(o.chans.iter().map(|&i| (i, self.steps[i])));
            return;
        };
        let ps = o.members.iter().map(|&pi| &self.pieces[pi]);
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
        let at = self
            .steps
            .iter()
            .position(|s| matches!(*s, Step::Rot(p) if p == last))
            .unwrap_or_else(|| unreachable!("a member is a step"));
        self.out.push((at, Step::Rot(self.comps.len())));
        self.comps.push(Comp {
            wire: w,
            members: o.members,
            fold: o.f,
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

/// `R_m ⋯ R_1` of the rotations `rots` in time order (the first alone when there is one).
pub(super) fn product(rots: impl IntoIterator<Item = [f64; 9]>) -> [f64; 9] {
    let mut it = rots.into_iter();
    let first = it
        .next()
        .unwrap_or([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
    it.fold(first, |acc, r| mul3(&r, &acc))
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

/// Every member's own accumulator `M_j = (R_m ⋯ R_{j+1})ᵀ · dm · (R_{j−1} ⋯ R_1)ᵀ` from the
/// composite's `dm = diag(f) M`, the members' rotations `rots` in time order, into `out`.
pub(super) fn member_accs(rots: &[[f64; 9]], dm: &[f64; 9], out: &mut [[f64; 9]]) {
    let m = rots.len();
    out[m - 1] = *dm;
    for j in (1..m).rev() {
        out[j - 1] = mul3_tn(&rots[j], &out[j]);
    }
    let mut before = rots[0];
    for j in 1..m {
        out[j] = mul3_nt(&out[j], &before);
        before = mul3(&rots[j], &before);
    }
}
