//! Compiling gates into the Pauli-transfer form: one-qubit rotation pieces (`U3` angle maps)
//! and two-qubit Clifford signed permutations, and the rotations' closed forms.

use crate::channel::Channel;
use crate::complex::{Complex, Matrix};
use crate::error::QsimError;
use crate::gate::{Gate, GateKind};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// A one-qubit rotation piece of a compiled gate: `U3(a)` on `wire`, `a = A g + b` with
/// `g` the gate's angles.
#[derive(Debug, Clone, Copy)]
pub(super) struct Piece {
    pub(super) gate: usize,
    pub(super) wire: usize,
    pub(super) a: [[f64; 3]; 3],
    pub(super) b: [f64; 3],
    /// Index among per-sample pieces (the gate reads an input).
    pub(super) ps: Option<usize>,
    /// Whether the piece carries a variable angle of a gate with parameters or inputs.
    pub(super) grad: bool,
    /// Index among uniform pieces (their rotation is computed once per call).
    pub(super) uni: usize,
    /// Only `a₀` is non-zero (an RY): one `sincos`, a cheap gradient.
    pub(super) ry_only: bool,
}

/// A signed permutation of the 16 digit pairs `(p_first, p_second)` of two wires.
#[derive(Debug, Clone)]
pub(super) struct Clifford {
    pub(super) w0: usize,
    pub(super) w1: usize,
    /// Input pair `q` goes to `perm[q]` with sign `sign[q]`.
    pub(super) perm: [usize; 16],
    pub(super) sign: [f64; 16],
}

/// `Rz(α) = [[c, −s, 0], [s, c, 0], [0, 0, 1]]` and `Ry(β) = [[c, 0, s], [0, 1, 0], [−s, 0, c]]`
/// on Bloch components `(x, y, z)`, row-major.
pub(super) fn rz(c: f64, s: f64) -> [f64; 9] {
    [c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0]
}
pub(super) fn ry(c: f64, s: f64) -> [f64; 9] {
    [c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c]
}
pub(super) fn drz(c: f64, s: f64) -> [f64; 9] {
    [-s, -c, 0.0, c, -s, 0.0, 0.0, 0.0, 0.0]
}
pub(super) fn dry(c: f64, s: f64) -> [f64; 9] {
    [-s, 0.0, c, 0.0, 0.0, 0.0, -c, 0.0, -s]
}
pub(super) fn mul3(x: &[f64; 9], y: &[f64; 9]) -> [f64; 9] {
    let mut m = [0.0; 9];
    for i in 0..3 {
        for k in 0..3 {
            m[3 * i + k] = (0..3).map(|j| x[3 * i + j] * y[3 * j + k]).sum();
        }
    }
    m
}

/// `R(a)` of a piece, with one `sincos` for a pure RY.
pub(super) fn piece_rotation(p: &Piece, a: &[f64; 3]) -> [f64; 9] {
    if p.ry_only {
        let (s0, c0) = libm::sincos(a[0]);
        return ry(c0, s0);
    }
    rotation(a)
}

/// `∂R/∂a_j` for `j = 0, 1, 2`.
pub(super) fn rotation_derivatives(a: &[f64; 3]) -> [[f64; 9]; 3] {
    let (s0, c0) = libm::sincos(a[0]);
    let (s1, c1) = libm::sincos(a[1]);
    let (s2, c2) = libm::sincos(a[2]);
    let (z1, y0, z2) = (rz(c1, s1), ry(c0, s0), rz(c2, s2));
    [
        mul3(&mul3(&z1, &dry(c0, s0)), &z2),
        mul3(&mul3(&drz(c1, s1), &y0), &z2),
        mul3(&mul3(&z1, &y0), &drz(c2, s2)),
    ]
}

/// `∂L/∂a_j = Σ_k (∂R/∂a_j)_k M_k`.
pub(super) fn contract3(d: &[[f64; 9]; 3], m: &[f64; 9]) -> [f64; 3] {
    d.map(|dj| (0..9).map(|k| dj[k] * m[k]).sum())
}

/// `R(a) = Rz(a₁) Ry(a₀) Rz(a₂)`.
pub(super) fn rotation(a: &[f64; 3]) -> [f64; 9] {
    let (s0, c0) = libm::sincos(a[0]);
    let (s1, c1) = libm::sincos(a[1]);
    let (s2, c2) = libm::sincos(a[2]);
    mul3(&mul3(&rz(c1, s1), &ry(c0, s0)), &rz(c2, s2))
}

/// `∂L/∂a` of a per-sample piece with angles `a` from its accumulator `m` (`M_ik`,
/// row-major 3×3); a pure RY from its stored rotation `r`: `∂Ry/∂a₀ = [[−s,0,c],[0,0,0],[−c,0,−s]]`.
pub(super) fn lane_angle_grads(p: &Piece, a: &[f64; 3], r: &[f64; 9], m: &[f64; 9]) -> [f64; 3] {
    if p.ry_only {
        let (c, s) = (r[0], r[2]);
        return [-s * (m[0] + m[8]) + c * (m[2] - m[6]), 0.0, 0.0];
    }
    contract3(&rotation_derivatives(a), m)
}

/// The one-qubit pieces (`U3` angle maps) and Cliffords a gate compiles to, in time order.
pub(super) enum Part {
    U3 {
        wire: usize,
        a: [[f64; 3]; 3],
        b: [f64; 3],
    },
    Cliff(GateKind, usize, usize),
}

pub(super) fn u3_const(wire: usize, b: [f64; 3]) -> Part {
    Part::U3 {
        wire,
        a: [[0.0; 3]; 3],
        b,
    }
}

/// `U3(θ, φ, λ)` with angle rows `a` (each a combination of the gate's angles).
pub(super) fn u3_lin(wire: usize, a: [[f64; 3]; 3]) -> Part {
    Part::U3 {
        wire,
        a,
        b: [0.0; 3],
    }
}

pub(super) fn parts(kind: GateKind, w: &[usize]) -> Vec<Part> {
    use GateKind::*;
    let z = [0.0; 3];
    let g0 = [1.0, 0.0, 0.0];
    let half = [0.5, 0.0, 0.0];
    let mhalf = [-0.5, 0.0, 0.0];
    match kind {
        RX => vec![Part::U3 {
            wire: w[0],
            a: [g0, z, z],
            b: [0.0, -FRAC_PI_2, FRAC_PI_2],
        }],
        RY => vec![u3_lin(w[0], [g0, z, z])],
        RZ => vec![u3_lin(w[0], [z, z, g0])],
        U3 => vec![u3_lin(
            w[0],
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        )],
        H => vec![u3_const(w[0], [FRAC_PI_2, 0.0, PI])],
        X => vec![u3_const(w[0], [PI, 0.0, PI])],
        Y => vec![u3_const(w[0], [PI, FRAC_PI_2, FRAC_PI_2])],
        Z => vec![u3_const(w[0], [0.0, 0.0, PI])],
        S => vec![u3_const(w[0], [0.0, 0.0, FRAC_PI_2])],
        T => vec![u3_const(w[0], [0.0, 0.0, FRAC_PI_4])],
        CNOT | CZ | SWAP => vec![Part::Cliff(kind, w[0], w[1])],
        // R(θ/2) on the target, CNOT (CZ for RX), R(−θ/2), CNOT: X R(α) X = R(−α) for RY, RZ
        // and Z RX(α) Z = RX(−α).
        CRY => vec![
            u3_lin(w[1], [half, z, z]),
            Part::Cliff(CNOT, w[0], w[1]),
            u3_lin(w[1], [mhalf, z, z]),
            Part::Cliff(CNOT, w[0], w[1]),
        ],
        CRZ => vec![
            u3_lin(w[1], [z, z, half]),
            Part::Cliff(CNOT, w[0], w[1]),
            u3_lin(w[1], [z, z, mhalf]),
            Part::Cliff(CNOT, w[0], w[1]),
        ],
        CRX => vec![
            Part::U3 {
                wire: w[1],
                a: [half, z, z],
                b: [0.0, -FRAC_PI_2, FRAC_PI_2],
            },
            Part::Cliff(CZ, w[0], w[1]),
            Part::U3 {
                wire: w[1],
                a: [mhalf, z, z],
                b: [0.0, -FRAC_PI_2, FRAC_PI_2],
            },
            Part::Cliff(CZ, w[0], w[1]),
        ],
        // Qiskit's CU3: u1((λ+φ)/2) c; u1((λ−φ)/2) t; cx; u3(−θ/2, 0, −(φ+λ)/2) t; cx;
        // u3(θ/2, φ, 0) t.
        CU3 => vec![
            u3_lin(w[0], [z, z, [0.0, 0.5, 0.5]]),
            u3_lin(w[1], [z, z, [0.0, -0.5, 0.5]]),
            Part::Cliff(CNOT, w[0], w[1]),
            u3_lin(w[1], [mhalf, z, [0.0, -0.5, -0.5]]),
            Part::Cliff(CNOT, w[0], w[1]),
            u3_lin(w[1], [half, [0.0, 1.0, 0.0], z]),
        ],
    }
}

/// The Pauli matrices I, X, Y, Z.
pub(super) fn pauli(p: usize) -> Matrix {
    let c = Complex::new;
    let rows = match p {
        0 => [c(1.0, 0.0), c(0.0, 0.0), c(0.0, 0.0), c(1.0, 0.0)],
        1 => [c(0.0, 0.0), c(1.0, 0.0), c(1.0, 0.0), c(0.0, 0.0)],
        2 => [c(0.0, 0.0), c(0.0, -1.0), c(0.0, 1.0), c(0.0, 0.0)],
        _ => [c(1.0, 0.0), c(0.0, 0.0), c(0.0, 0.0), c(-1.0, 0.0)],
    };
    Matrix::from_rows(&rows).unwrap_or_else(|| Matrix::identity(2))
}

/// The signed permutation `P_q → sign · P_perm[q]` of a Clifford two-qubit gate, from
/// `U P_q U† = Σ_r (¼ Tr(P_r U P_q U†)) P_r`.
pub(super) fn clifford(kind: GateKind, w0: usize, w1: usize) -> Result<Clifford, QsimError> {
    let u = Gate::new(kind, &[0, 1], &[])?.matrix();
    let ud = u.adjoint();
    let pp = |q: usize| pauli(q / 4).kron(&pauli(q % 4));
    let mut c = Clifford {
        w0,
        w1,
        perm: [0; 16],
        sign: [0.0; 16],
    };
    for q in 0..16 {
        let m = u.mul(&pp(q)).mul(&ud);
        for r in 0..16 {
            let t = pp(r).mul(&m);
            let tr: f64 = (0..4).map(|i| t.get(i, i).re).sum::<f64>() / 4.0;
            if tr.abs() > 0.5 {
                c.perm[q] = r;
                c.sign[q] = tr.signum();
            }
        }
    }
    Ok(c)
}

/// One step of the compiled circuit, in time order.
#[derive(Debug, Clone, Copy)]
pub(super) enum Step {
    /// A rotation piece (as compiled), or a composite of pieces (after [`super::compose`]).
    Rot(usize),
    Cliff(usize),
    /// `slot`: a tape slot for the state before the channel, when the channel is too close
    /// to singular to invert in the backward sweep (a factor below [`super::MIN_INVERTIBLE`]).
    Channel {
        wire: usize,
        ch: Channel,
        slot: Option<usize>,
    },
    /// Consecutive one-qubit channels of a wire on no run of pieces, composed (after
    /// [`super::compose`]): `diag(fx, fy, fz)` on `(X, Y, Z)` and `iz · v_I` added to `Z`,
    /// `f = [fx, fy, fz, iz]`.
    Chans {
        wire: usize,
        f: [f64; 4],
    },
    /// A two-qubit depolarizing channel on `wires`: every Pauli string that is not the
    /// identity on both wires scaled by `f = 1 − λ` (diagonal, self-dual; it commutes with
    /// every unitary on its wires and every diagonal channel). `slot` as for a channel: the
    /// tape when `f` is below [`super::MIN_INVERTIBLE`].
    Pair {
        wires: [usize; 2],
        f: f64,
        slot: Option<usize>,
    },
}
