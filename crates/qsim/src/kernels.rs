//! Fast kernels on a block of states laid out amplitude-major, batch-innermost:
//! amplitude `a` of lane `l` lives at `a * w + l` in separate real and imaginary arrays,
//! so every inner loop runs over the `w` lanes with unit stride.
//!
//! Every product that is summed is fused (`mul_add`, see [`crate::real`]). A gradient
//! accumulator receives each amplitude pair's term, formed with its products fused, through one
//! addition: the accumulator's dependency chain stays one addition per pair (threading the
//! fused products through the accumulator made the one-sample adjoint 1.7× slower at 4 qubits).

use crate::channel::Transfer;
use crate::gate::{Mat2, Pauli};
use crate::real::{Real, acc2, cross2, dot2};

/// The per-lane transform of one amplitude pair, `(a, b) ↦ (a', b')`.
pub(crate) trait LaneOp<T> {
    /// Whether the transform is the same for every lane (then consecutive amplitude pairs
    /// that share the gate's target and control bits are processed as one long run of lanes).
    const UNIFORM: bool = false;
    /// Asserts that every per-lane array holds at least `w` lanes (lets the compiler drop
    /// bounds checks in the lane loop).
    #[inline(always)]
    fn check(&self, _w: usize) {}
    /// The transform of lane `l`'s pair: returns `(Re a', Im a', Re b', Im b')`.
    fn at(&self, l: usize, ar: T, ai: T, br: T, bi: T) -> (T, T, T, T);
}

impl<T, F: Fn(usize, T, T, T, T) -> (T, T, T, T)> LaneOp<T> for F {
    #[inline(always)]
    fn at(&self, l: usize, ar: T, ai: T, br: T, bi: T) -> (T, T, T, T) {
        self(l, ar, ai, br, bi)
    }
}

/// A transform that ignores the lane: one matrix for the whole block.
pub(crate) struct Uniform<F>(pub F);

impl<T, F: Fn(T, T, T, T) -> (T, T, T, T)> LaneOp<T> for Uniform<F> {
    const UNIFORM: bool = true;
    #[inline(always)]
    fn at(&self, _l: usize, ar: T, ai: T, br: T, bi: T) -> (T, T, T, T) {
        (self.0)(ar, ai, br, bi)
    }
}

/// Longest run of lanes (amplitude pairs × block lanes) a uniform transform handles in one
/// call of its lane loop.
pub(crate) const LEN_CAP: usize = 256;

/// [`PerLaneMat`] applies the matrix itself.
pub(crate) const PLAIN: u8 = 0;
/// [`PerLaneMat`] applies the conjugate transpose.
pub(crate) const ADJ: u8 = 1;
/// [`PerLaneMat`] applies the complex conjugate (the column side of `U ρ U†`).
pub(crate) const CONJ: u8 = 2;
/// [`PerLaneMat`] applies the transpose (the column side of `U† O U`).
pub(crate) const TRANS: u8 = 3;

/// One 2×2 matrix per lane, as 8 arrays `[r00, i00, r01, i01, r10, i10, r11, i11]`,
/// applied as given ([`PLAIN`]), conjugate-transposed ([`ADJ`]), conjugated ([`CONJ`]) or
/// transposed ([`TRANS`]).
pub(crate) struct PerLaneMat<'a, T, const MODE: u8> {
    pub e: [&'a [T]; 8],
}

impl<T: Real, const MODE: u8> LaneOp<T> for PerLaneMat<'_, T, MODE> {
    #[inline(always)]
    fn check(&self, w: usize) {
        for x in &self.e {
            assert!(x.len() >= w, "per-lane coefficients shorter than the block");
        }
    }
    #[inline(always)]
    fn at(&self, l: usize, ar: T, ai: T, br: T, bi: T) -> (T, T, T, T) {
        let e = &self.e;
        let m = Mat2 {
            r: [e[0][l], e[2][l], e[4][l], e[6][l]],
            i: [e[1][l], e[3][l], e[5][l], e[7][l]],
        };
        let m = match MODE {
            ADJ => m.adjoint(),
            CONJ => m.conj(),
            TRANS => m.transpose(),
            _ => m,
        };
        mv(&m, ar, ai, br, bi)
    }
}

/// One U3-shaped matrix (real `00` entry) per lane, in [`PerLaneMat`]'s order and modes,
/// applied with [`mv_r00`]: lane by lane the arithmetic of [`apply_u3`] with that lane's
/// matrix (so transformed).
pub(crate) struct PerLaneU3<'a, T, const MODE: u8> {
    pub e: [&'a [T]; 8],
}

impl<T: Real, const MODE: u8> LaneOp<T> for PerLaneU3<'_, T, MODE> {
    #[inline(always)]
    fn check(&self, w: usize) {
        for x in &self.e {
            assert!(x.len() >= w, "per-lane coefficients shorter than the block");
        }
    }
    #[inline(always)]
    fn at(&self, l: usize, ar: T, ai: T, br: T, bi: T) -> (T, T, T, T) {
        let e = &self.e;
        let m = Mat2 {
            r: [e[0][l], e[2][l], e[4][l], e[6][l]],
            i: [e[1][l], e[3][l], e[5][l], e[7][l]],
        };
        let m = match MODE {
            ADJ => m.adjoint(),
            CONJ => m.conj(),
            TRANS => m.transpose(),
            _ => m,
        };
        mv_r00(&m, ar, ai, br, bi)
    }
}

/// Bit mask of qubit `q` in an `n`-qubit index (qubit 0 is the most significant bit).
#[inline(always)]
pub(crate) fn mask(n: usize, q: usize) -> usize {
    1 << (n - 1 - q)
}

/// Longest run of consecutive indices handled as one vector when there is a single sample.
pub(crate) const RUN_CAP: usize = 64;

/// With one sample (`w == 1`), indices `i0 .. i0 + run` share the gate's target and control
/// bits when `run` is the lowest of them: such runs are processed like lanes, so the loop
/// still vectorises. Returns 1 when the target or control is the last qubit.
#[inline(always)]
fn run_len(tmask: usize, cmask: usize) -> usize {
    let m = if cmask == 0 { tmask } else { tmask.min(cmask) };
    m.min(RUN_CAP)
}

/// Adapts a per-lane transform to a run of amplitudes of the single sample: every position
/// uses lane 0's coefficients.
struct Lane0<'a, F>(&'a F);

impl<T, F: LaneOp<T>> LaneOp<T> for Lane0<'_, F> {
    const UNIFORM: bool = F::UNIFORM;
    #[inline(always)]
    fn check(&self, _w: usize) {
        self.0.check(1);
    }
    #[inline(always)]
    fn at(&self, _l: usize, ar: T, ai: T, br: T, bi: T) -> (T, T, T, T) {
        self.0.at(0, ar, ai, br, bi)
    }
}

/// Disjoint slices `buf[i..i+len]` and `buf[j..j+len]` (`i + len ≤ j`).
#[inline(always)]
fn pair_len<T: Real>(buf: &mut [T], i: usize, j: usize, len: usize) -> (&mut [T], &mut [T]) {
    let (lo, hi) = buf.split_at_mut(j);
    (&mut lo[i..i + len], &mut hi[..len])
}

#[inline(always)]
fn pair<T: Real>(buf: &mut [T], i: usize, j: usize, w: usize) -> (&mut [T], &mut [T]) {
    let (lo, hi) = buf.split_at_mut(j * w);
    (&mut lo[i * w..i * w + w], &mut hi[..w])
}

/// `m · (a, b)` for one lane: returns `(Re a', Im a', Re b', Im b')`.
#[inline(always)]
pub(crate) fn mv<T: Real>(m: &Mat2<T>, ar: T, ai: T, br: T, bi: T) -> (T, T, T, T) {
    (
        acc2(cross2(m.r[1], br, m.i[1], bi), m.r[0], ar, -m.i[0], ai),
        acc2(dot2(m.r[1], bi, m.i[1], br), m.r[0], ai, m.i[0], ar),
        acc2(cross2(m.r[3], br, m.i[3], bi), m.r[2], ar, -m.i[2], ai),
        acc2(dot2(m.r[3], bi, m.i[3], br), m.r[2], ai, m.i[2], ar),
    )
}

/// [`mv`] for a matrix whose `00` entry is real (U3, CU3 and their adjoints): the same
/// arithmetic in the same order, minus the two products with the zero `Im m00`.
#[inline(always)]
pub(crate) fn mv_r00<T: Real>(m: &Mat2<T>, ar: T, ai: T, br: T, bi: T) -> (T, T, T, T) {
    (
        m.r[0].mul_add(ar, cross2(m.r[1], br, m.i[1], bi)),
        m.r[0].mul_add(ai, dot2(m.r[1], bi, m.i[1], br)),
        acc2(cross2(m.r[3], br, m.i[3], bi), m.r[2], ar, -m.i[2], ai),
        acc2(dot2(m.r[3], bi, m.i[3], br), m.r[2], ai, m.i[2], ar),
    )
}

/// Applies a uniform matrix with a real `00` entry (U3, CU3; controlled when `cmask != 0`).
#[inline]
pub(crate) fn apply_u3<T: Real>(
    re: &mut [T],
    im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    cmask: usize,
    m: &Mat2<T>,
) {
    let m = *m;
    apply_with(
        re,
        im,
        w,
        dim,
        tmask,
        cmask,
        Uniform(|a: T, b: T, c: T, d: T| mv_r00(&m, a, b, c, d)),
    );
}

/// A rotation `e^{−iθG/2}` given `c = cos θ/2` and `s = sin θ/2` (negate `s` for the
/// inverse), applied to one lane's pair. Written out so no multiplication by a zero entry
/// is performed.
#[inline(always)]
pub(crate) fn rot<T: Real>(axis: Pauli, c: T, s: T, ar: T, ai: T, br: T, bi: T) -> (T, T, T, T) {
    match axis {
        // [[c, −s], [s, c]]
        Pauli::Y => (
            cross2(c, ar, s, br),
            cross2(c, ai, s, bi),
            dot2(s, ar, c, br),
            dot2(s, ai, c, bi),
        ),
        // [[c, −is], [−is, c]]
        Pauli::X => (
            dot2(c, ar, s, bi),
            cross2(c, ai, s, br),
            dot2(s, ai, c, br),
            cross2(c, bi, s, ar),
        ),
        // diag(c − is, c + is)
        Pauli::Z => (
            dot2(c, ar, s, ai),
            cross2(c, ai, s, ar),
            cross2(c, br, s, bi),
            dot2(c, bi, s, br),
        ),
    }
}

/// Applies `f(lane, a, b)` to every amplitude pair `(a, b)` of the (controlled when
/// `cmask != 0`) qubit with bit `tmask`.
#[inline(always)]
pub(crate) fn apply_with<T: Real, F>(
    re: &mut [T],
    im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    cmask: usize,
    f: F,
) where
    F: LaneOp<T>,
{
    apply_ref(re, im, w, dim, tmask, cmask, &f);
}

/// [`apply_with`] with the transform borrowed.
#[inline(always)]
fn apply_ref<T: Real, F: LaneOp<T>>(
    re: &mut [T],
    im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    cmask: usize,
    f: &F,
) {
    let run = run_len(tmask, cmask);
    if w == 1 && run > 1 {
        for i in (0..dim).step_by(run) {
            if i & tmask != 0 || i & cmask != cmask {
                continue;
            }
            let j = i | tmask;
            let (r0, r1) = pair_len(re, i, j, run);
            let (i0, i1) = pair_len(im, i, j, run);
            lanes_apply(r0, i0, r1, i1, &Lane0(f));
        }
        return;
    }
    if F::UNIFORM && w > 1 && run > 1 {
        // Amplitudes i .. i + r share the gate's bits: their rows form one run of r·w lanes.
        // A power of two, so the runs tile the amplitudes that share the gate's bits.
        let cap = (LEN_CAP / w).max(1);
        let r = run.min(1 << (usize::BITS - 1 - cap.leading_zeros()));
        for i in (0..dim).step_by(r) {
            if i & tmask != 0 || i & cmask != cmask {
                continue;
            }
            let j = i | tmask;
            let (r0, r1) = pair_len(re, i * w, j * w, r * w);
            let (i0, i1) = pair_len(im, i * w, j * w, r * w);
            lanes_apply(r0, i0, r1, i1, f);
        }
        return;
    }
    if w == 1 && tmask == 1 && cmask == 0 {
        // One sample, last qubit: the pairs (2i, 2i+1) are interleaved.
        lanes_apply_il(&mut re[..dim], &mut im[..dim], &Lane0(f));
        return;
    }
    for i in 0..dim {
        if i & tmask != 0 || i & cmask != cmask {
            continue;
        }
        let j = i | tmask;
        if w == 1 {
            let (a, b, c, d) = f.at(0, re[i], im[i], re[j], im[j]);
            (re[i], im[i], re[j], im[j]) = (a, b, c, d);
            continue;
        }
        let (r0, r1) = pair(re, i, j, w);
        let (i0, i1) = pair(im, i, j, w);
        lanes_apply(r0, i0, r1, i1, f);
    }
}

/// The lane loop of [`apply_with`]; separate so the four slices are known not to alias
/// and the loop vectorises.
#[inline(never)]
fn lanes_apply<T: Real, F>(r0: &mut [T], i0: &mut [T], r1: &mut [T], i1: &mut [T], f: &F)
where
    F: LaneOp<T>,
{
    let w = r0.len();
    f.check(w);
    let (i0, r1, i1) = (&mut i0[..w], &mut r1[..w], &mut i1[..w]);
    for l in 0..w {
        let (a, b, c, d) = f.at(l, r0[l], i0[l], r1[l], i1[l]);
        r0[l] = a;
        i0[l] = b;
        r1[l] = c;
        i1[l] = d;
    }
}

/// [`lanes_apply`] for interleaved pairs `(x[2l], x[2l+1])`.
#[inline(never)]
fn lanes_apply_il<T: Real, F: LaneOp<T>>(re: &mut [T], im: &mut [T], f: &F) {
    let n = re.len() / 2;
    f.check(1);
    let (re, im) = (&mut re[..2 * n], &mut im[..2 * n]);
    for l in 0..n {
        let (a, b, c, d) = f.at(l, re[2 * l], im[2 * l], re[2 * l + 1], im[2 * l + 1]);
        (re[2 * l], im[2 * l], re[2 * l + 1], im[2 * l + 1]) = (a, b, c, d);
    }
}

/// Applies a uniform one-qubit matrix (controlled when `cmask != 0`).
#[inline]
pub(crate) fn apply<T: Real>(
    re: &mut [T],
    im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    cmask: usize,
    m: &Mat2<T>,
) {
    let m = *m;
    apply_with(
        re,
        im,
        w,
        dim,
        tmask,
        cmask,
        Uniform(|a: T, b: T, c: T, d: T| mv(&m, a, b, c, d)),
    );
}

/// Swaps the qubits with bits `ma` and `mb`.
pub(crate) fn swap<T: Real>(
    re: &mut [T],
    im: &mut [T],
    w: usize,
    dim: usize,
    ma: usize,
    mb: usize,
) {
    for i in 0..dim {
        // i has bit a set, bit b clear; its partner has them exchanged.
        if i & ma == 0 || i & mb != 0 {
            continue;
        }
        let j = (i & !ma) | mb;
        let (lo, hi) = (i.min(j), i.max(j));
        let (x, y) = pair(re, lo, hi, w);
        x.swap_with_slice(y);
        let (x, y) = pair(im, lo, hi, w);
        x.swap_with_slice(y);
    }
}

/// One step of the adjoint sweep for a one-qubit (controlled) gate, `f` applying its
/// inverse to one lane's pair: `ψ ← U†ψ`; when `macc` is given, `M_ab += conj(λ_a) ψ_b` per
/// lane over the gate's amplitude pairs (λ before its update); then `λ ← U†λ` — all in one
/// pass. `macc` holds 8 arrays of `w`:
/// `[Re M00, Im M00, Re M01, Im M01, Re M10, Im M10, Re M11, Im M11]`, zeroed by the caller.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn adjoint_with<T: Real, F>(
    psi_re: &mut [T],
    psi_im: &mut [T],
    lam_re: &mut [T],
    lam_im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    cmask: usize,
    f: F,
    macc: Option<&mut [T]>,
) where
    F: LaneOp<T>,
{
    let Some(macc) = macc else {
        apply_ref(psi_re, psi_im, w, dim, tmask, cmask, &f);
        apply_ref(lam_re, lam_im, w, dim, tmask, cmask, &f);
        return;
    };
    let (m00r, rest) = macc.split_at_mut(w);
    let (m00i, rest) = rest.split_at_mut(w);
    let (m01r, rest) = rest.split_at_mut(w);
    let (m01i, rest) = rest.split_at_mut(w);
    let (m10r, rest) = rest.split_at_mut(w);
    let (m10i, rest) = rest.split_at_mut(w);
    let (m11r, m11i) = rest.split_at_mut(w);
    let m11i = &mut m11i[..w];
    for i in 0..dim {
        if i & tmask != 0 || i & cmask != cmask {
            continue;
        }
        let j = i | tmask;
        if w == 1 {
            let (ar, ai, br, bi) = f.at(0, psi_re[i], psi_im[i], psi_re[j], psi_im[j]);
            (psi_re[i], psi_im[i], psi_re[j], psi_im[j]) = (ar, ai, br, bi);
            let (xr, xi, yr, yi) = (lam_re[i], lam_im[i], lam_re[j], lam_im[j]);
            m00r[0] += dot2(xr, ar, xi, ai);
            m00i[0] += cross2(xr, ai, xi, ar);
            m01r[0] += dot2(xr, br, xi, bi);
            m01i[0] += cross2(xr, bi, xi, br);
            m10r[0] += dot2(yr, ar, yi, ai);
            m10i[0] += cross2(yr, ai, yi, ar);
            m11r[0] += dot2(yr, br, yi, bi);
            m11i[0] += cross2(yr, bi, yi, br);
            let (a, b, c, d) = f.at(0, xr, xi, yr, yi);
            (lam_re[i], lam_im[i], lam_re[j], lam_im[j]) = (a, b, c, d);
            continue;
        }
        let (p0r, p1r) = pair(psi_re, i, j, w);
        let (p0i, p1i) = pair(psi_im, i, j, w);
        let (l0r, l1r) = pair(lam_re, i, j, w);
        let (l0i, l1i) = pair(lam_im, i, j, w);
        lanes_adjoint(
            p0r, p0i, p1r, p1i, l0r, l0i, l1r, l1i, m00r, m00i, m01r, m01i, m10r, m10i, m11r, m11i,
            &f,
        );
    }
}

/// The lane loop of [`adjoint_with`] (separate so the slices are known not to alias).
/// Every slice is a separate argument: only then does the compiler know they do not alias.
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn lanes_adjoint<T: Real, F>(
    p0r: &mut [T],
    p0i: &mut [T],
    p1r: &mut [T],
    p1i: &mut [T],
    l0r: &mut [T],
    l0i: &mut [T],
    l1r: &mut [T],
    l1i: &mut [T],
    m00r: &mut [T],
    m00i: &mut [T],
    m01r: &mut [T],
    m01i: &mut [T],
    m10r: &mut [T],
    m10i: &mut [T],
    m11r: &mut [T],
    m11i: &mut [T],
    f: &F,
) where
    F: LaneOp<T>,
{
    let w = p0r.len();
    f.check(w);
    let (p0i, p1r, p1i) = (&mut p0i[..w], &mut p1r[..w], &mut p1i[..w]);
    let (l0r, l0i, l1r, l1i) = (&mut l0r[..w], &mut l0i[..w], &mut l1r[..w], &mut l1i[..w]);
    let (m00r, m00i, m01r, m01i) = (
        &mut m00r[..w],
        &mut m00i[..w],
        &mut m01r[..w],
        &mut m01i[..w],
    );
    let (m10r, m10i, m11r, m11i) = (
        &mut m10r[..w],
        &mut m10i[..w],
        &mut m11r[..w],
        &mut m11i[..w],
    );
    for l in 0..w {
        let (ar, ai, br, bi) = f.at(l, p0r[l], p0i[l], p1r[l], p1i[l]);
        p0r[l] = ar;
        p0i[l] = ai;
        p1r[l] = br;
        p1i[l] = bi;
        let (xr, xi, yr, yi) = (l0r[l], l0i[l], l1r[l], l1i[l]);
        // conj(λa)·ψb = (λr ψr + λi ψi) + i (λr ψi − λi ψr)
        m00r[l] += dot2(xr, ar, xi, ai);
        m00i[l] += cross2(xr, ai, xi, ar);
        m01r[l] += dot2(xr, br, xi, bi);
        m01i[l] += cross2(xr, bi, xi, br);
        m10r[l] += dot2(yr, ar, yi, ai);
        m10i[l] += cross2(yr, ai, yi, ar);
        m11r[l] += dot2(yr, br, yi, bi);
        m11i[l] += cross2(yr, bi, yi, br);
        let (a, b, c, d) = f.at(l, xr, xi, yr, yi);
        l0r[l] = a;
        l0i[l] = b;
        l1r[l] = c;
        l1i[l] = d;
    }
}

/// `2 Re Σ_ab dU_ab M_ab` with `M` given as 8 numbers.
#[inline(always)]
pub(crate) fn contract<T: Real>(d: &Mat2<T>, m: &[T; 8]) -> T {
    let mut s = T::ZERO;
    for k in 0..4 {
        s = acc2(s, d.r[k], m[2 * k], -d.i[k], m[2 * k + 1]);
    }
    s + s
}

/// Writes `⟨Z_k⟩` of every lane into `out[l * n + k]`; `probs` needs room for
/// `(n + 1) · w`. One pass over the amplitudes: each `|ψ_a|²` is computed once and added to
/// (or subtracted from) every qubit's accumulator, in amplitude order as before.
pub(crate) fn expval_z<T: Real>(
    re: &[T],
    im: &[T],
    w: usize,
    n: usize,
    out: &mut [f64],
    probs: &mut [T],
) {
    let dim = 1 << n;
    let (p, acc) = probs[..(n + 1) * w].split_at_mut(w);
    acc.fill(T::ZERO);
    for a in 0..dim {
        let r = &re[a * w..a * w + w];
        let i = &im[a * w..a * w + w];
        for l in 0..w {
            p[l] = dot2(r[l], r[l], i[l], i[l]);
        }
        for k in 0..n {
            let q = &mut acc[k * w..(k + 1) * w];
            if a & mask(n, k) == 0 {
                for l in 0..w {
                    q[l] += p[l];
                }
            } else {
                for l in 0..w {
                    q[l] -= p[l];
                }
            }
        }
    }
    for k in 0..n {
        for l in 0..w {
            out[l * n + k] = acc[k * w + l].to_f64();
        }
    }
}

/// Applies a per-lane rotation about `axis` with half-angle cosines `c` and sines `s`
/// (times `sign`: −1 applies the inverse).
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn apply_rot<T: Real>(
    re: &mut [T],
    im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    cmask: usize,
    axis: Pauli,
    c: &[T],
    s: &[T],
    sign: T,
) {
    let (c, s) = (&c[..w], &s[..w]);
    // `sign` is ±1: `sign · s` is exactly `s` or `−s`.
    let inv = sign < T::ZERO;
    macro_rules! go {
        ($ax:expr, $inv:expr) => {
            apply_with(
                re,
                im,
                w,
                dim,
                tmask,
                cmask,
                RotLanes::<T, $ax, $inv> { c, s },
            )
        };
    }
    match axis {
        Pauli::X if inv => go!(0, true),
        Pauli::X => go!(0, false),
        Pauli::Y if inv => go!(1, true),
        Pauli::Y => go!(1, false),
        Pauli::Z if inv => go!(2, true),
        Pauli::Z => go!(2, false),
    }
}

/// [`adjoint_with`] for a per-lane rotation about `axis` (`c`, `s` of the forward gate).
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn adjoint_rot<T: Real>(
    psi_re: &mut [T],
    psi_im: &mut [T],
    lam_re: &mut [T],
    lam_im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    cmask: usize,
    axis: Pauli,
    c: &[T],
    s: &[T],
    macc: Option<&mut [T]>,
) {
    let (c, s) = (&c[..w], &s[..w]);
    let (pr, pi, lr, li) = (psi_re, psi_im, lam_re, lam_im);
    match axis {
        Pauli::X => adjoint_with(
            pr,
            pi,
            lr,
            li,
            w,
            dim,
            tmask,
            cmask,
            RotLanes::<T, 0, true> { c, s },
            macc,
        ),
        Pauli::Y => adjoint_with(
            pr,
            pi,
            lr,
            li,
            w,
            dim,
            tmask,
            cmask,
            RotLanes::<T, 1, true> { c, s },
            macc,
        ),
        Pauli::Z => adjoint_with(
            pr,
            pi,
            lr,
            li,
            w,
            dim,
            tmask,
            cmask,
            RotLanes::<T, 2, true> { c, s },
            macc,
        ),
    }
}

/// `Im⟨λ|G|ψ⟩` contributed by one amplitude pair `(a, b)` of ψ and `(x, y)` of λ, for the
/// generator `G` of a rotation (restricted to the control-1 pairs for controlled gates).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn gen_term<T: Real>(axis: Pauli, ar: T, ai: T, br: T, bi: T, xr: T, xi: T, yr: T, yi: T) -> T {
    match axis {
        Pauli::X => acc2(cross2(xr, bi, xi, br), yr, ai, -yi, ar),
        Pauli::Y => acc2(cross2(yr, ar, xr, br), yi, ai, -xi, bi),
        Pauli::Z => acc2(cross2(xr, ai, xi, ar), -yr, bi, yi, br),
    }
}

/// The coefficients of a rotation in the adjoint sweep.
pub(crate) enum RotCoef<'a, T> {
    /// One matrix (the forward gate's `U`) for every lane.
    Uniform(Mat2<T>),
    /// Per-lane `cos θ/2`, `sin θ/2`.
    Lanes(&'a [T], &'a [T]),
}

/// One adjoint step for a (controlled) rotation `R(θ) = e^{−iθG/2}`: with ψ the state after
/// the gate, `acc[l] += Im⟨λ|G|ψ⟩` (so `∂L/∂θ = acc`, since `∂R/∂θ = −(i/2) G R`), then
/// `ψ ← R†ψ`, `λ ← R†λ` — one accumulator instead of the general step's eight.
#[allow(clippy::too_many_arguments)]
pub(crate) fn adjoint_rotation<T: Real>(
    psi_re: &mut [T],
    psi_im: &mut [T],
    lam_re: &mut [T],
    lam_im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    cmask: usize,
    axis: Pauli,
    coef: RotCoef<'_, T>,
    acc: &mut [T],
) {
    macro_rules! go {
        ($ax:expr, $f:expr) => {
            adjoint_gen(
                psi_re,
                psi_im,
                lam_re,
                lam_im,
                w,
                dim,
                tmask,
                cmask,
                $f,
                |ar, ai, br, bi, xr, xi, yr, yi| gen_term($ax, ar, ai, br, bi, xr, xi, yr, yi),
                acc,
            )
        };
    }
    match coef {
        RotCoef::Uniform(u) => {
            let m = u.adjoint();
            let f = |_l: usize, a: T, b: T, c: T, d: T| mv(&m, a, b, c, d);
            match axis {
                Pauli::X => go!(Pauli::X, f),
                Pauli::Y => go!(Pauli::Y, f),
                Pauli::Z => go!(Pauli::Z, f),
            }
        }
        RotCoef::Lanes(c, s) => {
            let (c, s) = (&c[..w], &s[..w]);
            match axis {
                Pauli::X => go!(Pauli::X, RotLanes::<T, 0, true> { c, s }),
                Pauli::Y => go!(Pauli::Y, RotLanes::<T, 1, true> { c, s }),
                Pauli::Z => go!(Pauli::Z, RotLanes::<T, 2, true> { c, s }),
            }
        }
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn adjoint_gen<T: Real, F, G>(
    psi_re: &mut [T],
    psi_im: &mut [T],
    lam_re: &mut [T],
    lam_im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    cmask: usize,
    f: F,
    g: G,
    acc: &mut [T],
) where
    F: LaneOp<T>,
    G: Fn(T, T, T, T, T, T, T, T) -> T,
{
    let run = run_len(tmask, cmask);
    if w == 1 && run > 1 {
        let acc = &mut acc[..run];
        acc.fill(T::ZERO);
        for i in (0..dim).step_by(run) {
            if i & tmask != 0 || i & cmask != cmask {
                continue;
            }
            let j = i | tmask;
            let (p0r, p1r) = pair_len(psi_re, i, j, run);
            let (p0i, p1i) = pair_len(psi_im, i, j, run);
            let (l0r, l1r) = pair_len(lam_re, i, j, run);
            let (l0i, l1i) = pair_len(lam_im, i, j, run);
            lanes_gen(
                p0r,
                p0i,
                p1r,
                p1i,
                l0r,
                l0i,
                l1r,
                l1i,
                &mut *acc,
                &Lane0(&f),
                &g,
            );
        }
        acc[0] = acc.iter().sum();
        return;
    }
    let acc = &mut acc[..w];
    acc.fill(T::ZERO);
    for i in 0..dim {
        if i & tmask != 0 || i & cmask != cmask {
            continue;
        }
        let j = i | tmask;
        if w == 1 {
            let (ar, ai, br, bi) = (psi_re[i], psi_im[i], psi_re[j], psi_im[j]);
            let (xr, xi, yr, yi) = (lam_re[i], lam_im[i], lam_re[j], lam_im[j]);
            acc[0] += g(ar, ai, br, bi, xr, xi, yr, yi);
            (psi_re[i], psi_im[i], psi_re[j], psi_im[j]) = f.at(0, ar, ai, br, bi);
            (lam_re[i], lam_im[i], lam_re[j], lam_im[j]) = f.at(0, xr, xi, yr, yi);
            continue;
        }
        let (p0r, p1r) = pair(psi_re, i, j, w);
        let (p0i, p1i) = pair(psi_im, i, j, w);
        let (l0r, l1r) = pair(lam_re, i, j, w);
        let (l0i, l1i) = pair(lam_im, i, j, w);
        lanes_gen(p0r, p0i, p1r, p1i, l0r, l0i, l1r, l1i, &mut *acc, &f, &g);
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn lanes_gen<T: Real, F, G>(
    p0r: &mut [T],
    p0i: &mut [T],
    p1r: &mut [T],
    p1i: &mut [T],
    l0r: &mut [T],
    l0i: &mut [T],
    l1r: &mut [T],
    l1i: &mut [T],
    acc: &mut [T],
    f: &F,
    g: &G,
) where
    F: LaneOp<T>,
    G: Fn(T, T, T, T, T, T, T, T) -> T,
{
    let w = p0r.len();
    f.check(w);
    let (p0i, p1r, p1i) = (&mut p0i[..w], &mut p1r[..w], &mut p1i[..w]);
    let (l0r, l0i, l1r, l1i) = (&mut l0r[..w], &mut l0i[..w], &mut l1r[..w], &mut l1i[..w]);
    let acc = &mut acc[..w];
    for l in 0..w {
        let (ar, ai, br, bi) = (p0r[l], p0i[l], p1r[l], p1i[l]);
        let (xr, xi, yr, yi) = (l0r[l], l0i[l], l1r[l], l1i[l]);
        acc[l] += g(ar, ai, br, bi, xr, xi, yr, yi);
        (p0r[l], p0i[l], p1r[l], p1i[l]) = f.at(l, ar, ai, br, bi);
        (l0r[l], l0i[l], l1r[l], l1i[l]) = f.at(l, xr, xi, yr, yi);
    }
}

/// One adjoint step for a uniform (controlled) `U3(θ, φ, λ) = P(φ)·RY(θ)·P(λ)` given its
/// matrix `u`, with four accumulators per lane instead of the general step's eight.
/// With ψ, λ the states after the gate and ψ', λ' after un-applying it (`P1 = |1⟩⟨1|`):
/// `∂/∂φ = −2 Im⟨λ|P1|ψ⟩` (`acc[0]` holds `Im Σ conj(λ₁)ψ₁`);
/// `∂/∂θ = Im⟨λ|P(φ) Y P(φ)†|ψ⟩ = cos φ·acc[1] − sin φ·acc[2]` with
/// `acc[1] = Re Σ (conj(λ₁)ψ₀ − conj(λ₀)ψ₁)`, `acc[2] = Im Σ (conj(λ₁)ψ₀ + conj(λ₀)ψ₁)`;
/// `∂/∂λ = −2 Im⟨λ'|P1|ψ'⟩` (`acc[3]`). On return `acc` holds 4 arrays of `w` (zeroed
/// here; `acc` needs room for `4 · max(w, RUN_CAP)`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn adjoint_u3<T: Real>(
    psi_re: &mut [T],
    psi_im: &mut [T],
    lam_re: &mut [T],
    lam_im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    cmask: usize,
    u: &Mat2<T>,
    acc: &mut [T],
) {
    let m = u.adjoint();
    let run = run_len(tmask, cmask);
    if w == 1 && run > 1 {
        let acc = &mut acc[..4 * RUN_CAP];
        for k in 0..4 {
            acc[k * RUN_CAP..k * RUN_CAP + run].fill(T::ZERO);
        }
        let (a0, rest) = acc.split_at_mut(RUN_CAP);
        let (a1, rest) = rest.split_at_mut(RUN_CAP);
        let (a2, a3) = rest.split_at_mut(RUN_CAP);
        for i in (0..dim).step_by(run) {
            if i & tmask != 0 || i & cmask != cmask {
                continue;
            }
            let j = i | tmask;
            let (p0r, p1r) = pair_len(psi_re, i, j, run);
            let (p0i, p1i) = pair_len(psi_im, i, j, run);
            let (l0r, l1r) = pair_len(lam_re, i, j, run);
            let (l0i, l1i) = pair_len(lam_im, i, j, run);
            lanes_u3(p0r, p0i, p1r, p1i, l0r, l0i, l1r, l1i, a0, a1, a2, a3, &m);
        }
        let t: [T; 4] = std::array::from_fn(|k| acc[k * RUN_CAP..k * RUN_CAP + run].iter().sum());
        acc[..4].copy_from_slice(&t);
        return;
    }
    let acc = &mut acc[..4 * w];
    acc.fill(T::ZERO);
    let (a0, rest) = acc.split_at_mut(w);
    let (a1, rest) = rest.split_at_mut(w);
    let (a2, a3) = rest.split_at_mut(w);
    let a3 = &mut a3[..w];
    for i in 0..dim {
        if i & tmask != 0 || i & cmask != cmask {
            continue;
        }
        let j = i | tmask;
        if w == 1 {
            let (ar, ai, br, bi) = (psi_re[i], psi_im[i], psi_re[j], psi_im[j]);
            let (xr, xi, yr, yi) = (lam_re[i], lam_im[i], lam_re[j], lam_im[j]);
            a0[0] += cross2(yr, bi, yi, br);
            a1[0] += acc2(cross2(yr, ar, xr, br), yi, ai, -xi, bi);
            a2[0] += acc2(cross2(yr, ai, yi, ar), xr, bi, -xi, br);
            let (qar, qai, qbr, qbi) = mv_r00(&m, ar, ai, br, bi);
            let (xr2, xi2, yr2, yi2) = mv_r00(&m, xr, xi, yr, yi);
            a3[0] += cross2(yr2, qbi, yi2, qbr);
            (psi_re[i], psi_im[i], psi_re[j], psi_im[j]) = (qar, qai, qbr, qbi);
            (lam_re[i], lam_im[i], lam_re[j], lam_im[j]) = (xr2, xi2, yr2, yi2);
            continue;
        }
        let (p0r, p1r) = pair(psi_re, i, j, w);
        let (p0i, p1i) = pair(psi_im, i, j, w);
        let (l0r, l1r) = pair(lam_re, i, j, w);
        let (l0i, l1i) = pair(lam_im, i, j, w);
        lanes_u3(p0r, p0i, p1r, p1i, l0r, l0i, l1r, l1i, a0, a1, a2, a3, &m);
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn lanes_u3<T: Real>(
    p0r: &mut [T],
    p0i: &mut [T],
    p1r: &mut [T],
    p1i: &mut [T],
    l0r: &mut [T],
    l0i: &mut [T],
    l1r: &mut [T],
    l1i: &mut [T],
    a0: &mut [T],
    a1: &mut [T],
    a2: &mut [T],
    a3: &mut [T],
    m: &Mat2<T>,
) {
    let w = p0r.len();
    let (p0i, p1r, p1i) = (&mut p0i[..w], &mut p1r[..w], &mut p1i[..w]);
    let (l0r, l0i, l1r, l1i) = (&mut l0r[..w], &mut l0i[..w], &mut l1r[..w], &mut l1i[..w]);
    let (a0, a1, a2, a3) = (&mut a0[..w], &mut a1[..w], &mut a2[..w], &mut a3[..w]);
    let m = *m;
    for l in 0..w {
        let (ar, ai, br, bi) = (p0r[l], p0i[l], p1r[l], p1i[l]);
        let (xr, xi, yr, yi) = (l0r[l], l0i[l], l1r[l], l1i[l]);
        a0[l] += cross2(yr, bi, yi, br);
        a1[l] += acc2(cross2(yr, ar, xr, br), yi, ai, -xi, bi);
        a2[l] += acc2(cross2(yr, ai, yi, ar), xr, bi, -xi, br);
        let (qar, qai, qbr, qbi) = mv_r00(&m, ar, ai, br, bi);
        let (xr2, xi2, yr2, yi2) = mv_r00(&m, xr, xi, yr, yi);
        a3[l] += cross2(yr2, qbi, yi2, qbr);
        (p0r[l], p0i[l], p1r[l], p1i[l]) = (qar, qai, qbr, qbi);
        (l0r[l], l0i[l], l1r[l], l1i[l]) = (xr2, xi2, yr2, yi2);
    }
}

/// A per-lane rotation about axis `AX` (0: X, 1: Y, 2: Z) from `cos, sin` of the half
/// angles, the inverse when `INV` (sine negated): the arithmetic of [`rot`], with the
/// coefficient arrays' length checked once per lane loop instead of at every lane.
pub(crate) struct RotLanes<'a, T, const AX: u8, const INV: bool> {
    pub c: &'a [T],
    pub s: &'a [T],
}

impl<T: Real, const AX: u8, const INV: bool> LaneOp<T> for RotLanes<'_, T, AX, INV> {
    #[inline(always)]
    fn check(&self, w: usize) {
        assert!(
            self.c.len() >= w && self.s.len() >= w,
            "per-lane coefficients shorter than the block"
        );
    }
    #[inline(always)]
    fn at(&self, l: usize, ar: T, ai: T, br: T, bi: T) -> (T, T, T, T) {
        let axis = match AX {
            0 => Pauli::X,
            1 => Pauli::Y,
            _ => Pauli::Z,
        };
        let s = if INV { -self.s[l] } else { self.s[l] };
        rot(axis, self.c[l], s, ar, ai, br, bi)
    }
}

/// `second ∘ first`: two one-qubit transforms on the same wire applied in one pass.
pub(crate) struct Chain<A, B>(pub A, pub B);

impl<T, A: LaneOp<T>, B: LaneOp<T>> LaneOp<T> for Chain<A, B> {
    const UNIFORM: bool = A::UNIFORM && B::UNIFORM;
    #[inline(always)]
    fn check(&self, w: usize) {
        self.0.check(w);
        self.1.check(w);
    }
    #[inline(always)]
    fn at(&self, l: usize, ar: T, ai: T, br: T, bi: T) -> (T, T, T, T) {
        let (a, b, c, d) = self.0.at(l, ar, ai, br, bi);
        self.1.at(l, a, b, c, d)
    }
}

/// Forward pass of a per-lane rotation (axis, `c`, `s`) followed by the transform `then` (a
/// U3: uniform, or one per lane) on the same (uncontrolled) qubit, in one pass over the
/// amplitudes.
#[allow(clippy::too_many_arguments)]
pub(crate) fn apply_rot_then<T: Real, G: LaneOp<T>>(
    re: &mut [T],
    im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    axis: Pauli,
    c: &[T],
    s: &[T],
    then: G,
) {
    let (c, s) = (&c[..w], &s[..w]);
    macro_rules! go {
        ($ax:expr) => {
            apply_with(
                re,
                im,
                w,
                dim,
                tmask,
                0,
                Chain(RotLanes::<T, $ax, false> { c, s }, then),
            )
        };
    }
    match axis {
        Pauli::X => go!(0),
        Pauli::Y => go!(1),
        Pauli::Z => go!(2),
    }
}

/// The adjoint step of [`apply_rot_then`] with a U3 as `u`: the U3's four accumulators (see
/// [`adjoint_u3`]) in `acc[0..4]` and the rotation's generator accumulator (see
/// [`adjoint_rotation`]) in `acc[4]`, each an array of `w` on return (`acc` needs room for
/// `5 · max(w, RUN_CAP)`); ψ and λ are loaded and stored once for both gates.
#[allow(clippy::too_many_arguments)]
pub(crate) fn adjoint_rot_then_u3<T: Real>(
    psi_re: &mut [T],
    psi_im: &mut [T],
    lam_re: &mut [T],
    lam_im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    axis: Pauli,
    c: &[T],
    s: &[T],
    u: &Mat2<T>,
    acc: &mut [T],
) {
    let (c, s) = (&c[..w], &s[..w]);
    let m = u.adjoint();
    macro_rules! go {
        ($ax:expr, $k:expr) => {
            chain_sweep(
                psi_re,
                psi_im,
                lam_re,
                lam_im,
                w,
                dim,
                tmask,
                &m,
                RotLanes::<T, $k, true> { c, s },
                |ar, ai, br, bi, xr, xi, yr, yi| gen_term($ax, ar, ai, br, bi, xr, xi, yr, yi),
                acc,
            )
        };
    }
    match axis {
        Pauli::X => go!(Pauli::X, 0),
        Pauli::Y => go!(Pauli::Y, 1),
        Pauli::Z => go!(Pauli::Z, 2),
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn chain_sweep<T: Real, F, G>(
    psi_re: &mut [T],
    psi_im: &mut [T],
    lam_re: &mut [T],
    lam_im: &mut [T],
    w: usize,
    dim: usize,
    tmask: usize,
    m: &Mat2<T>,
    rinv: F,
    g: G,
    acc: &mut [T],
) where
    F: LaneOp<T>,
    G: Fn(T, T, T, T, T, T, T, T) -> T,
{
    if w == 1 && tmask == 1 {
        // One sample, last qubit: interleaved pairs, in blocks of RUN_CAP pairs.
        let len = (dim / 2).min(RUN_CAP);
        let acc = &mut acc[..5 * len];
        acc.fill(T::ZERO);
        let (a0, rest) = acc.split_at_mut(len);
        let (a1, rest) = rest.split_at_mut(len);
        let (a2, rest) = rest.split_at_mut(len);
        let (a3, a4) = rest.split_at_mut(len);
        let mut b = 0;
        while b < dim {
            let e = (b + 2 * len).min(dim);
            lanes_chain_il(
                &mut psi_re[b..e],
                &mut psi_im[b..e],
                &mut lam_re[b..e],
                &mut lam_im[b..e],
                a0,
                a1,
                a2,
                a3,
                a4,
                m,
                &Lane0(&rinv),
                &g,
            );
            b = e;
        }
        let t: [T; 5] = std::array::from_fn(|k| acc[k * len..(k + 1) * len].iter().sum());
        acc[..5].copy_from_slice(&t);
        return;
    }
    let run = run_len(tmask, 0);
    let (len, stride) = if w == 1 && run > 1 {
        (run, RUN_CAP)
    } else {
        (w, w)
    };
    let acc = &mut acc[..5 * stride];
    for k in 0..5 {
        acc[k * stride..k * stride + len].fill(T::ZERO);
    }
    let (a0, rest) = acc.split_at_mut(stride);
    let (a1, rest) = rest.split_at_mut(stride);
    let (a2, rest) = rest.split_at_mut(stride);
    let (a3, a4) = rest.split_at_mut(stride);
    let step = if w == 1 && run > 1 { run } else { 1 };
    for i in (0..dim).step_by(step) {
        if i & tmask != 0 {
            continue;
        }
        let j = i | tmask;
        let (o_i, o_j) = if step > 1 { (i, j) } else { (i * w, j * w) };
        let (p0r, p1r) = pair_len(psi_re, o_i, o_j, len);
        let (p0i, p1i) = pair_len(psi_im, o_i, o_j, len);
        let (l0r, l1r) = pair_len(lam_re, o_i, o_j, len);
        let (l0i, l1i) = pair_len(lam_im, o_i, o_j, len);
        if step > 1 {
            lanes_chain(
                p0r,
                p0i,
                p1r,
                p1i,
                l0r,
                l0i,
                l1r,
                l1i,
                a0,
                a1,
                a2,
                a3,
                a4,
                m,
                &Lane0(&rinv),
                &g,
            );
        } else {
            lanes_chain(
                p0r, p0i, p1r, p1i, l0r, l0i, l1r, l1i, a0, a1, a2, a3, a4, m, &rinv, &g,
            );
        }
    }
    if step > 1 {
        let t: [T; 5] = std::array::from_fn(|k| acc[k * RUN_CAP..k * RUN_CAP + run].iter().sum());
        acc[..5].copy_from_slice(&t);
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn lanes_chain<T: Real, F, G>(
    p0r: &mut [T],
    p0i: &mut [T],
    p1r: &mut [T],
    p1i: &mut [T],
    l0r: &mut [T],
    l0i: &mut [T],
    l1r: &mut [T],
    l1i: &mut [T],
    a0: &mut [T],
    a1: &mut [T],
    a2: &mut [T],
    a3: &mut [T],
    a4: &mut [T],
    m: &Mat2<T>,
    rinv: &F,
    g: &G,
) where
    F: LaneOp<T>,
    G: Fn(T, T, T, T, T, T, T, T) -> T,
{
    let w = p0r.len();
    rinv.check(w);
    let (p0i, p1r, p1i) = (&mut p0i[..w], &mut p1r[..w], &mut p1i[..w]);
    let (l0r, l0i, l1r, l1i) = (&mut l0r[..w], &mut l0i[..w], &mut l1r[..w], &mut l1i[..w]);
    let (a0, a1, a2, a3, a4) = (
        &mut a0[..w],
        &mut a1[..w],
        &mut a2[..w],
        &mut a3[..w],
        &mut a4[..w],
    );
    let m = *m;
    for l in 0..w {
        let (ar, ai, br, bi) = (p0r[l], p0i[l], p1r[l], p1i[l]);
        let (xr, xi, yr, yi) = (l0r[l], l0i[l], l1r[l], l1i[l]);
        // The U3 (applied last in the forward pass), exactly as in `lanes_u3`.
        a0[l] += cross2(yr, bi, yi, br);
        a1[l] += acc2(cross2(yr, ar, xr, br), yi, ai, -xi, bi);
        a2[l] += acc2(cross2(yr, ai, yi, ar), xr, bi, -xi, br);
        let (ar, ai, br, bi) = mv_r00(&m, ar, ai, br, bi);
        let (xr, xi, yr, yi) = mv_r00(&m, xr, xi, yr, yi);
        a3[l] += cross2(yr, bi, yi, br);
        // Then the rotation, on the state between the two gates.
        a4[l] += g(ar, ai, br, bi, xr, xi, yr, yi);
        (p0r[l], p0i[l], p1r[l], p1i[l]) = rinv.at(l, ar, ai, br, bi);
        (l0r[l], l0i[l], l1r[l], l1i[l]) = rinv.at(l, xr, xi, yr, yi);
    }
}

/// [`lanes_chain`] for interleaved pairs `(x[2l], x[2l+1])` (one sample, last qubit).
#[allow(clippy::too_many_arguments)]
#[inline(never)]
fn lanes_chain_il<T: Real, F, G>(
    pr: &mut [T],
    pi: &mut [T],
    lr: &mut [T],
    li: &mut [T],
    a0: &mut [T],
    a1: &mut [T],
    a2: &mut [T],
    a3: &mut [T],
    a4: &mut [T],
    m: &Mat2<T>,
    rinv: &F,
    g: &G,
) where
    F: LaneOp<T>,
    G: Fn(T, T, T, T, T, T, T, T) -> T,
{
    let n = pr.len() / 2;
    rinv.check(1);
    let (pr, pi, lr, li) = (
        &mut pr[..2 * n],
        &mut pi[..2 * n],
        &mut lr[..2 * n],
        &mut li[..2 * n],
    );
    let (a0, a1, a2, a3, a4) = (
        &mut a0[..n],
        &mut a1[..n],
        &mut a2[..n],
        &mut a3[..n],
        &mut a4[..n],
    );
    let m = *m;
    for l in 0..n {
        let (i, j) = (2 * l, 2 * l + 1);
        let (ar, ai, br, bi) = (pr[i], pi[i], pr[j], pi[j]);
        let (xr, xi, yr, yi) = (lr[i], li[i], lr[j], li[j]);
        a0[l] += cross2(yr, bi, yi, br);
        a1[l] += acc2(cross2(yr, ar, xr, br), yi, ai, -xi, bi);
        a2[l] += acc2(cross2(yr, ai, yi, ar), xr, bi, -xi, br);
        let (ar, ai, br, bi) = mv_r00(&m, ar, ai, br, bi);
        let (xr, xi, yr, yi) = mv_r00(&m, xr, xi, yr, yi);
        a3[l] += cross2(yr, bi, yi, br);
        a4[l] += g(ar, ai, br, bi, xr, xi, yr, yi);
        (pr[i], pi[i], pr[j], pi[j]) = rinv.at(l, ar, ai, br, bi);
        (lr[i], li[i], lr[j], li[j]) = rinv.at(l, xr, xi, yr, yi);
    }
}

/// Applies a one-qubit channel's closed form (see [`Transfer`]) to a block of vectorised
/// density matrices (`dim2 = 4^n` entries per lane, row index in the high bits): `rm` is the
/// wire's row bit and `cm < rm` its column bit. Real coefficients, so the real and
/// imaginary parts transform alike.
pub(crate) fn channel(
    re: &mut [f64],
    im: &mut [f64],
    w: usize,
    dim2: usize,
    rm: usize,
    cm: usize,
    t: &Transfer,
) {
    for i in 0..dim2 {
        if i & (rm | cm) != 0 {
            continue;
        }
        for x in [&mut *re, &mut *im] {
            let (a, d) = pair(x, i, i | rm | cm, w);
            lanes_mix(a, d, &t.pop);
            let (b, c) = pair(x, i | cm, i | rm, w);
            lanes_mix(b, c, &t.coh);
        }
    }
}

/// The two-qubit depolarizing channel `ρ → (1 − λ) ρ + λ Tr_ab(ρ) ⊗ I/4` on a block of
/// vectorised density matrices (or, being self-dual, its Heisenberg-picture dual on an
/// observable). `masks` are the bits of row a, row b, column a, column b. Per group of 16
/// entries (those bits free, the others fixed) every entry is scaled by `1 − λ` and the four
/// whose row bits equal their column bits get `λ/4` of their sum added.
pub(crate) fn depolarize_pair(
    re: &mut [f64],
    im: &mut [f64],
    w: usize,
    dim2: usize,
    masks: [usize; 4],
    lambda: f64,
) {
    let all = masks.iter().fold(0, |acc, m| acc | m);
    let [ra, rb, ca, cb] = masks;
    let diag = [0, ra | ca, rb | cb, ra | rb | ca | cb];
    let keep = 1.0 - lambda;
    let add = 0.25 * lambda;
    for i in 0..dim2 {
        if i & all != 0 {
            continue;
        }
        for x in [&mut *re, &mut *im] {
            for l in 0..w {
                let trace: f64 = diag.iter().map(|&d| x[(i | d) * w + l]).sum();
                for sub in 0..16usize {
                    let off = (0..4)
                        .filter(|&b| sub >> b & 1 == 1)
                        .fold(0, |acc, b| acc | masks[b]);
                    x[(i | off) * w + l] *= keep;
                }
                for &d in &diag {
                    x[(i | d) * w + l] += add * trace;
                }
            }
        }
    }
}

/// `(a, b) ← m · (a, b)` lane by lane, `m` real 2×2 row-major.
#[inline(always)]
fn lanes_mix(a: &mut [f64], b: &mut [f64], m: &[f64; 4]) {
    let w = a.len();
    let b = &mut b[..w];
    for l in 0..w {
        let (x, y) = (a[l], b[l]);
        a[l] = dot2(m[0], x, m[1], y);
        b[l] = dot2(m[2], x, m[3], y);
    }
}
