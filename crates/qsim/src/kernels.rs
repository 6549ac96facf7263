//! Fast kernels on a block of states laid out amplitude-major, batch-innermost:
//! amplitude `a` of lane `l` lives at `a * w + l` in separate real and imaginary arrays,
//! so every inner loop runs over the `w` lanes with unit stride.

use crate::gate::Mat2;

/// Source of the 2×2 matrix applied to lane `l`.
pub(crate) trait Coefs {
    fn at(&self, l: usize) -> Mat2;
}

/// One matrix for every lane.
pub(crate) struct Uniform(pub Mat2);

impl Coefs for Uniform {
    #[inline(always)]
    fn at(&self, _l: usize) -> Mat2 {
        self.0
    }
}

/// One matrix per lane, entries stored as 8 arrays `[r00, i00, r01, i01, r10, i10, r11, i11]`;
/// `ADJ` applies the conjugate transpose.
pub(crate) struct PerLane<'a, const ADJ: bool> {
    pub e: [&'a [f64]; 8],
}

impl<const ADJ: bool> Coefs for PerLane<'_, ADJ> {
    #[inline(always)]
    fn at(&self, l: usize) -> Mat2 {
        let e = &self.e;
        let m = Mat2 {
            r: [e[0][l], e[2][l], e[4][l], e[6][l]],
            i: [e[1][l], e[3][l], e[5][l], e[7][l]],
        };
        if ADJ { m.adjoint() } else { m }
    }
}

/// Bit mask of qubit `q` in an `n`-qubit index (qubit 0 is the most significant bit).
#[inline(always)]
pub(crate) fn mask(n: usize, q: usize) -> usize {
    1 << (n - 1 - q)
}

#[inline(always)]
fn pair(buf: &mut [f64], i: usize, j: usize, w: usize) -> (&mut [f64], &mut [f64]) {
    let (lo, hi) = buf.split_at_mut(j * w);
    (&mut lo[i * w..i * w + w], &mut hi[..w])
}

#[inline(always)]
fn mv(m: &Mat2, ar: f64, ai: f64, br: f64, bi: f64) -> (f64, f64, f64, f64) {
    (
        m.r[0] * ar - m.i[0] * ai + m.r[1] * br - m.i[1] * bi,
        m.r[0] * ai + m.i[0] * ar + m.r[1] * bi + m.i[1] * br,
        m.r[2] * ar - m.i[2] * ai + m.r[3] * br - m.i[3] * bi,
        m.r[2] * ai + m.i[2] * ar + m.r[3] * bi + m.i[3] * br,
    )
}

/// Applies a (controlled when `cmask != 0`) one-qubit matrix on the qubit with bit `tmask`.
#[inline]
pub(crate) fn apply<C: Coefs>(
    re: &mut [f64],
    im: &mut [f64],
    w: usize,
    dim: usize,
    tmask: usize,
    cmask: usize,
    c: &C,
) {
    for i in 0..dim {
        if i & tmask != 0 || i & cmask != cmask {
            continue;
        }
        let j = i | tmask;
        let (r0, r1) = pair(re, i, j, w);
        let (i0, i1) = pair(im, i, j, w);
        for l in 0..w {
            let m = c.at(l);
            let (a, b, cc, d) = mv(&m, r0[l], i0[l], r1[l], i1[l]);
            r0[l] = a;
            i0[l] = b;
            r1[l] = cc;
            i1[l] = d;
        }
    }
}

/// Swaps the qubits with bits `ma` and `mb`.
pub(crate) fn swap(re: &mut [f64], im: &mut [f64], w: usize, dim: usize, ma: usize, mb: usize) {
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

/// One step of the adjoint sweep for a one-qubit (controlled) gate `U`, given `c` = `U†`:
/// `ψ ← U†ψ`, then (when `macc` is given) `M_ab += conj(λ_a) ψ_b` per lane over the gate's
/// amplitude pairs, then `λ ← U†λ`. `macc` holds 8 arrays of `w`:
/// `[Re M00, Im M00, Re M01, Im M01, Re M10, Im M10, Re M11, Im M11]`, zeroed by the caller.
#[allow(clippy::too_many_arguments)]
#[inline]
pub(crate) fn adjoint_step<C: Coefs>(
    psi_re: &mut [f64],
    psi_im: &mut [f64],
    lam_re: &mut [f64],
    lam_im: &mut [f64],
    w: usize,
    dim: usize,
    tmask: usize,
    cmask: usize,
    c: &C,
    macc: Option<&mut [f64]>,
) {
    apply(psi_re, psi_im, w, dim, tmask, cmask, c);
    if let Some(macc) = macc {
        let (m00r, rest) = macc.split_at_mut(w);
        let (m00i, rest) = rest.split_at_mut(w);
        let (m01r, rest) = rest.split_at_mut(w);
        let (m01i, rest) = rest.split_at_mut(w);
        let (m10r, rest) = rest.split_at_mut(w);
        let (m10i, rest) = rest.split_at_mut(w);
        let (m11r, m11i) = rest.split_at_mut(w);
        for i in 0..dim {
            if i & tmask != 0 || i & cmask != cmask {
                continue;
            }
            let j = i | tmask;
            let (p0r, p1r) = (&psi_re[i * w..i * w + w], &psi_re[j * w..j * w + w]);
            let (p0i, p1i) = (&psi_im[i * w..i * w + w], &psi_im[j * w..j * w + w]);
            let (l0r, l1r) = (&lam_re[i * w..i * w + w], &lam_re[j * w..j * w + w]);
            let (l0i, l1i) = (&lam_im[i * w..i * w + w], &lam_im[j * w..j * w + w]);
            for l in 0..w {
                // conj(λa)·ψb = (λr ψr + λi ψi) + i (λr ψi − λi ψr)
                m00r[l] += l0r[l] * p0r[l] + l0i[l] * p0i[l];
                m00i[l] += l0r[l] * p0i[l] - l0i[l] * p0r[l];
                m01r[l] += l0r[l] * p1r[l] + l0i[l] * p1i[l];
                m01i[l] += l0r[l] * p1i[l] - l0i[l] * p1r[l];
                m10r[l] += l1r[l] * p0r[l] + l1i[l] * p0i[l];
                m10i[l] += l1r[l] * p0i[l] - l1i[l] * p0r[l];
                m11r[l] += l1r[l] * p1r[l] + l1i[l] * p1i[l];
                m11i[l] += l1r[l] * p1i[l] - l1i[l] * p1r[l];
            }
        }
    }
    apply(lam_re, lam_im, w, dim, tmask, cmask, c);
}

/// `2 Re Σ_ab dU_ab M_ab` with `M` given as 8 numbers.
#[inline(always)]
pub(crate) fn contract(d: &Mat2, m: &[f64; 8]) -> f64 {
    let mut s = 0.0;
    for k in 0..4 {
        s += d.r[k] * m[2 * k] - d.i[k] * m[2 * k + 1];
    }
    2.0 * s
}

/// Writes `⟨Z_k⟩` of every lane into `out[l * n + k]`.
pub(crate) fn expval_z(
    re: &[f64],
    im: &[f64],
    w: usize,
    n: usize,
    out: &mut [f64],
    probs: &mut [f64],
) {
    let dim = 1 << n;
    let probs = &mut probs[..w];
    for k in 0..n {
        let m = mask(n, k);
        probs.fill(0.0);
        for a in 0..dim {
            let r = &re[a * w..a * w + w];
            let i = &im[a * w..a * w + w];
            if a & m == 0 {
                for l in 0..w {
                    probs[l] += r[l] * r[l] + i[l] * i[l];
                }
            } else {
                for l in 0..w {
                    probs[l] -= r[l] * r[l] + i[l] * i[l];
                }
            }
        }
        for l in 0..w {
            out[l * n + k] = probs[l];
        }
    }
}
