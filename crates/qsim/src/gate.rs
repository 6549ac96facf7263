//! Gate definitions: names, arities and matrices (Qiskit / TorchQuantum conventions).

use crate::complex::{Complex, Matrix};
use crate::error::QsimError;
use crate::real::Real;

/// The kinds of gate qsim simulates.
///
/// Matrices follow Qiskit / TorchQuantum (and PennyLane), with `c = cos θ/2`, `s = sin θ/2`:
/// `RX = [[c, −is], [−is, c]]`, `RY = [[c, −s], [s, c]]`, `RZ = diag(e^{−iθ/2}, e^{iθ/2})`,
/// `U3(θ, φ, λ) = [[c, −e^{iλ} s], [e^{iφ} s, e^{i(φ+λ)} c]]`, `S = diag(1, i)`,
/// `T = diag(1, e^{iπ/4})`. Controlled gates take wires `[control, target]` and apply their
/// one-qubit block when the control is 1; SWAP takes two wires.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[allow(clippy::upper_case_acronyms)]
pub enum GateKind {
    /// X rotation `e^{−iθX/2}`.
    RX,
    /// Y rotation `e^{−iθY/2}`.
    RY,
    /// Z rotation `e^{−iθZ/2}`.
    RZ,
    /// General one-qubit gate `U3(θ, φ, λ)`.
    U3,
    /// Hadamard.
    H,
    /// Pauli X.
    X,
    /// Pauli Y.
    Y,
    /// Pauli Z.
    Z,
    /// Phase `diag(1, i)`.
    S,
    /// `diag(1, e^{iπ/4})`.
    T,
    /// Controlled X, wires `[control, target]`.
    CNOT,
    /// Controlled Z, wires `[control, target]`.
    CZ,
    /// Controlled RX, wires `[control, target]`.
    CRX,
    /// Controlled RY, wires `[control, target]`.
    CRY,
    /// Controlled RZ, wires `[control, target]`.
    CRZ,
    /// Controlled U3, wires `[control, target]`.
    CU3,
    /// Swap of two wires.
    SWAP,
}

impl GateKind {
    /// Every gate kind, in declaration order.
    pub const ALL: [GateKind; 17] = [
        GateKind::RX,
        GateKind::RY,
        GateKind::RZ,
        GateKind::U3,
        GateKind::H,
        GateKind::X,
        GateKind::Y,
        GateKind::Z,
        GateKind::S,
        GateKind::T,
        GateKind::CNOT,
        GateKind::CZ,
        GateKind::CRX,
        GateKind::CRY,
        GateKind::CRZ,
        GateKind::CU3,
        GateKind::SWAP,
    ];

    /// Number of wires the gate acts on (1 or 2).
    pub fn n_wires(self) -> usize {
        use GateKind::*;
        match self {
            CNOT | CZ | CRX | CRY | CRZ | CU3 | SWAP => 2,
            _ => 1,
        }
    }

    /// Number of angles the gate takes (0, 1 or 3).
    pub fn n_angles(self) -> usize {
        use GateKind::*;
        match self {
            RX | RY | RZ | CRX | CRY | CRZ => 1,
            U3 | CU3 => 3,
            _ => 0,
        }
    }

    /// Whether the gate is a controlled one-qubit gate (wires `[control, target]`).
    pub fn is_controlled(self) -> bool {
        use GateKind::*;
        matches!(self, CNOT | CZ | CRX | CRY | CRZ | CU3)
    }

    /// Lower-case name, as in PennyLane / TorchQuantum files (`"rx"`, `"cu3"`, …).
    pub fn name(self) -> &'static str {
        use GateKind::*;
        match self {
            RX => "rx",
            RY => "ry",
            RZ => "rz",
            U3 => "u3",
            H => "h",
            X => "x",
            Y => "y",
            Z => "z",
            S => "s",
            T => "t",
            CNOT => "cnot",
            CZ => "cz",
            CRX => "crx",
            CRY => "cry",
            CRZ => "crz",
            CU3 => "cu3",
            SWAP => "swap",
        }
    }

    /// Parses a lower-case name (the inverse of [`GateKind::name`]).
    pub fn from_name(name: &str) -> Option<GateKind> {
        GateKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// The Pauli generator `G` of a (controlled) rotation, `R(θ) = e^{−iθG/2}`.
    pub(crate) fn rotation_axis(self) -> Option<Pauli> {
        use GateKind::*;
        match self {
            RX | CRX => Some(Pauli::X),
            RY | CRY => Some(Pauli::Y),
            RZ | CRZ => Some(Pauli::Z),
            _ => None,
        }
    }
}

/// A Pauli axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Pauli {
    X,
    Y,
    Z,
}

/// A concrete gate: a kind, its wires and its angles (numbers, not slots).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gate {
    kind: GateKind,
    wires: [usize; 2],
    angles: [f64; 3],
}

impl Gate {
    /// Builds a gate, checking the number of wires and angles and that two wires differ.
    /// Wire ranges are checked where the register size is known (when applied).
    pub fn new(kind: GateKind, wires: &[usize], angles: &[f64]) -> Result<Gate, QsimError> {
        check_arity(kind, wires, angles.len())?;
        if angles.iter().any(|a| !a.is_finite()) {
            return Err(QsimError::NonFinite { what: "gate angle" });
        }
        let mut w = [0; 2];
        w[..wires.len()].copy_from_slice(wires);
        let mut a = [0.0; 3];
        a[..angles.len()].copy_from_slice(angles);
        Ok(Gate {
            kind,
            wires: w,
            angles: a,
        })
    }

    /// The gate kind.
    pub fn kind(&self) -> GateKind {
        self.kind
    }
    /// The wires (`[control, target]` for controlled gates).
    pub fn wires(&self) -> &[usize] {
        &self.wires[..self.kind.n_wires()]
    }
    /// The angles (`[θ, φ, λ]` for U3 / CU3).
    pub fn angles(&self) -> &[f64] {
        &self.angles[..self.kind.n_angles()]
    }

    /// Checks every wire is below `n_qubits`.
    pub fn check_wires(&self, n_qubits: usize) -> Result<(), QsimError> {
        for &w in self.wires() {
            if w >= n_qubits {
                return Err(QsimError::WireOutOfRange { wire: w, n_qubits });
            }
        }
        Ok(())
    }

    /// The gate's unitary on its own wires: 2×2, or 4×4 with the first wire
    /// (`control` for controlled gates) as the more significant bit.
    pub fn matrix(&self) -> Matrix {
        match self.kind {
            GateKind::SWAP => {
                let mut m = Matrix::zeros(4);
                for (r, c) in [(0, 0), (1, 2), (2, 1), (3, 3)] {
                    m.set(r, c, Complex::ONE);
                }
                m
            }
            k if k.is_controlled() => {
                let u = base_mat2(k, &self.angles);
                let mut m = Matrix::identity(4);
                for r in 0..2 {
                    for c in 0..2 {
                        m.set(2 + r, 2 + c, u.get(r, c));
                    }
                }
                m
            }
            k => base_mat2(k, &self.angles).to_matrix(),
        }
    }

    /// `∂U/∂angle_j` on the gate's own wires (same shape as [`Gate::matrix`]); `None` when
    /// the gate has no angle `j`.
    pub fn matrix_derivative(&self, j: usize) -> Option<Matrix> {
        if j >= self.kind.n_angles() {
            return None;
        }
        let d = dmat2(self.kind, &self.angles, j);
        if self.kind.is_controlled() {
            let mut m = Matrix::zeros(4);
            for r in 0..2 {
                for c in 0..2 {
                    m.set(2 + r, 2 + c, d.get(r, c));
                }
            }
            Some(m)
        } else {
            Some(d.to_matrix())
        }
    }
}

pub(crate) fn check_arity(
    kind: GateKind,
    wires: &[usize],
    n_angles: usize,
) -> Result<(), QsimError> {
    if wires.len() != kind.n_wires() {
        return Err(QsimError::WrongWireCount {
            gate: kind.name(),
            expected: kind.n_wires(),
            got: wires.len(),
        });
    }
    if n_angles != kind.n_angles() {
        return Err(QsimError::WrongAngleCount {
            gate: kind.name(),
            expected: kind.n_angles(),
            got: n_angles,
        });
    }
    if wires.len() == 2 && wires[0] == wires[1] {
        return Err(QsimError::DuplicateWire {
            gate: kind.name(),
            wire: wires[0],
        });
    }
    Ok(())
}

/// A 2×2 complex matrix in split form: entries `[00, 01, 10, 11]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Mat2<T = f64> {
    pub r: [T; 4],
    pub i: [T; 4],
}

impl<T: Real> Mat2<T> {
    pub(crate) fn adjoint(&self) -> Mat2<T> {
        Mat2 {
            r: [self.r[0], self.r[2], self.r[1], self.r[3]],
            i: [-self.i[0], -self.i[2], -self.i[1], -self.i[3]],
        }
    }
    pub(crate) fn conj(&self) -> Mat2<T> {
        Mat2 {
            r: self.r,
            i: [-self.i[0], -self.i[1], -self.i[2], -self.i[3]],
        }
    }
    pub(crate) fn transpose(&self) -> Mat2<T> {
        Mat2 {
            r: [self.r[0], self.r[2], self.r[1], self.r[3]],
            i: [self.i[0], self.i[2], self.i[1], self.i[3]],
        }
    }
}

impl Mat2 {
    pub(crate) fn from_c(e: [Complex; 4]) -> Mat2 {
        Mat2 {
            r: [e[0].re, e[1].re, e[2].re, e[3].re],
            i: [e[0].im, e[1].im, e[2].im, e[3].im],
        }
    }
    /// The entries rounded to `T`.
    pub(crate) fn cast<T: Real>(&self) -> Mat2<T> {
        Mat2 {
            r: self.r.map(T::from_f64),
            i: self.i.map(T::from_f64),
        }
    }
    pub(crate) fn get(&self, r: usize, c: usize) -> Complex {
        Complex::new(self.r[2 * r + c], self.i[2 * r + c])
    }
    pub(crate) fn to_matrix(self) -> Matrix {
        let mut m = Matrix::zeros(2);
        for r in 0..2 {
            for c in 0..2 {
                m.set(r, c, self.get(r, c));
            }
        }
        m
    }
}

/// The trigonometric values a gate matrix is built from: `cos θ/2`, `sin θ/2`, `e^{iφ}`,
/// `e^{iλ}` (the last two only for U3 / CU3). Computed once per gate and call, so the gate
/// and its derivatives cost no further `sin` / `cos`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Trig {
    pub c: f64,
    pub s: f64,
    pub ep: Complex,
    pub el: Complex,
}

/// The [`Trig`] values of a gate with angles `a`.
pub(crate) fn trig(kind: GateKind, a: &[f64; 3]) -> Trig {
    let (s, c) = libm::sincos(0.5 * a[0]);
    match kind {
        GateKind::U3 | GateKind::CU3 => Trig {
            c,
            s,
            ep: Complex::cis(a[1]),
            el: Complex::cis(a[2]),
        },
        _ => Trig {
            c,
            s,
            ..Trig::default()
        },
    }
}

/// The one-qubit block of a gate (the target block for controlled gates; X for CNOT, Z for
/// CZ). SWAP has none and returns the identity.
pub(crate) fn base_mat2(kind: GateKind, a: &[f64; 3]) -> Mat2 {
    mat_t(kind, &trig(kind, a))
}

/// `∂(one-qubit block)/∂angle_j`.
pub(crate) fn dmat2(kind: GateKind, a: &[f64; 3], j: usize) -> Mat2 {
    dmat_t(kind, &trig(kind, a), j)
}

/// The one-qubit block from precomputed trigonometric values.
pub(crate) fn mat_t(kind: GateKind, t: &Trig) -> Mat2 {
    use GateKind::*;
    let c = Complex::new;
    let z = Complex::ZERO;
    let one = Complex::ONE;
    let (co, si) = (t.c, t.s);
    match kind {
        RX | CRX => Mat2::from_c([c(co, 0.0), c(0.0, -si), c(0.0, -si), c(co, 0.0)]),
        RY | CRY => Mat2::from_c([c(co, 0.0), c(-si, 0.0), c(si, 0.0), c(co, 0.0)]),
        RZ | CRZ => Mat2::from_c([c(co, -si), z, z, c(co, si)]),
        U3 | CU3 => {
            let epl = t.ep * t.el;
            Mat2::from_c([c(co, 0.0), -t.el.scale(si), t.ep.scale(si), epl.scale(co)])
        }
        H => {
            let h = std::f64::consts::FRAC_1_SQRT_2;
            Mat2::from_c([c(h, 0.0), c(h, 0.0), c(h, 0.0), c(-h, 0.0)])
        }
        X | CNOT => Mat2::from_c([z, one, one, z]),
        Y => Mat2::from_c([z, c(0.0, -1.0), c(0.0, 1.0), z]),
        Z | CZ => Mat2::from_c([one, z, z, c(-1.0, 0.0)]),
        S => Mat2::from_c([one, z, z, Complex::I]),
        T => {
            let h = std::f64::consts::FRAC_1_SQRT_2;
            Mat2::from_c([one, z, z, c(h, h)])
        }
        SWAP => Mat2::from_c([one, z, z, one]),
    }
}

/// `∂(one-qubit block)/∂angle_j` from precomputed trigonometric values.
pub(crate) fn dmat_t(kind: GateKind, t: &Trig, j: usize) -> Mat2 {
    use GateKind::*;
    let c = Complex::new;
    let z = Complex::ZERO;
    let (co, si) = (t.c, t.s);
    match kind {
        RX | CRX => Mat2::from_c([
            c(-0.5 * si, 0.0),
            c(0.0, -0.5 * co),
            c(0.0, -0.5 * co),
            c(-0.5 * si, 0.0),
        ]),
        RY | CRY => Mat2::from_c([
            c(-0.5 * si, 0.0),
            c(-0.5 * co, 0.0),
            c(0.5 * co, 0.0),
            c(-0.5 * si, 0.0),
        ]),
        // d/dθ e^{∓iθ/2} = ∓(i/2) e^{∓iθ/2}
        RZ | CRZ => Mat2::from_c([c(-0.5 * si, -0.5 * co), z, z, c(-0.5 * si, 0.5 * co)]),
        U3 | CU3 => {
            let (ep, el) = (t.ep, t.el);
            let epl = ep * el;
            let i = Complex::I;
            match j {
                0 => Mat2::from_c([
                    c(-0.5 * si, 0.0),
                    -el.scale(0.5 * co),
                    ep.scale(0.5 * co),
                    -epl.scale(0.5 * si),
                ]),
                1 => Mat2::from_c([z, z, i * ep.scale(si), i * epl.scale(co)]),
                _ => Mat2::from_c([z, -(i * el.scale(si)), z, i * epl.scale(co)]),
            }
        }
        _ => Mat2::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_match_central_differences() {
        let h = 1e-6;
        for kind in GateKind::ALL {
            for j in 0..kind.n_angles() {
                let a = [0.37, -1.21, 2.05];
                let mut ap = a;
                ap[j] += h;
                let mut am = a;
                am[j] -= h;
                let p = base_mat2(kind, &ap);
                let m = base_mat2(kind, &am);
                let d = dmat2(kind, &a, j);
                for k in 0..4 {
                    let fr = (p.r[k] - m.r[k]) / (2.0 * h);
                    let fi = (p.i[k] - m.i[k]) / (2.0 * h);
                    assert!(
                        (fr - d.r[k]).abs() < 1e-9 && (fi - d.i[k]).abs() < 1e-9,
                        "{kind:?} {j}"
                    );
                }
            }
        }
    }
}
