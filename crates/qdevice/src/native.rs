//! Native gates (`rz`, `sx`, `x` and one of `cx` / `ecr` / `cz`) and the exact translation of
//! every qsim gate kind into them, up to a global phase.
//!
//! Angles stay affine: every native angle is `scale · slot + offset` of one qsim slot (a
//! parameter or an input) or a constant ([`NAngle`]), so a native circuit keeps qsim's angle
//! slots and its gradients. Only `rz` takes an angle; it is virtual on IBM devices (no error,
//! no duration). Decompositions (operator identities, each tested against qsim's dense
//! reference):
//!
//! - `U3(θ, φ, λ) = RZ(φ + π) · SX · RZ(θ + π) · SX · RZ(λ)` (Qiskit's `rz`–`sx` form), and
//!   `RX(θ) = U3(θ, −π/2, π/2)`, `RY(θ) = U3(θ, 0, 0)`, `H = U3(π/2, 0, π)`,
//!   `Y = U3(π, π/2, π/2)`, `Z, S, T, RZ` = `rz` of π, π/2, π/4, θ;
//! - `CU3` by Qiskit's definition (`p((λ+φ)/2)` on the control, `p((λ−φ)/2)` on the target,
//!   CX, `U3(−θ/2, 0, −(φ+λ)/2)`, CX, `U3(θ/2, φ, 0)`), each `p` of a sum split into two `rz`;
//!   `CRX(θ) = CU3(θ, −π/2, π/2)`, `CRY(θ) = CU3(θ, 0, 0)`, `CRZ(θ)` = `rz(θ/2)`, CX,
//!   `rz(−θ/2)`, CX on the target; `CZ = H_t · CX · H_t`; `SWAP` = three CX;
//! - CX on the basis: `cx` itself, or reversed `CX(c, t) = H_c H_t · CX(t, c) · H_c H_t` when
//!   only the other orientation is calibrated; with `cz`, `CX(c, t) = H_t · CZ · H_t` (and a
//!   logical CZ is one `cz`); with `ecr` (`ECR(a, b) = (X_a − Y_a X_b)/√2`, Qiskit's
//!   matrix), `CX(a, b) = RZ_a(π/2) · SX_b · ECR(a, b) · X_a`;
//! - a routing SWAP right after a gate on the same two qubits whose definition ends with a CX
//!   followed by one-qubit gates only (CNOT, CZ, CRX, CRY, CRZ, CU3: [`merges_swap`]) is
//!   merged into it: `SWAP = CX(c, t) · CX(t, c) · CX(c, t)`, so the gate's last `CX(c, t)`
//!   cancels the SWAP's first, and the one-qubit gates after it move through the SWAP to the
//!   other qubit — gate then SWAP in two CX fewer than apart (a CU3 and a SWAP: 3 CX, not 5),
//!   the angles untouched ([`Translator::op_then_swap`]). A SWAP before a gate on its pair is
//!   the same as the gate with its qubits exchanged followed by the SWAP, so the router needs
//!   only this one merged form.

use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

use qsim::{Angle, GateKind, Op};

use crate::TwoQubitBasis;

/// Where a native angle's variable part comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Source {
    /// No variable part: the angle is its offset.
    Const,
    /// qsim parameter slot `params[i]`.
    Param(usize),
    /// qsim input slot `inputs[sample][i]`.
    Input(usize),
}

/// A native angle `scale · source + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NAngle {
    /// The slot.
    pub source: Source,
    /// Its factor.
    pub scale: f64,
    /// The constant added.
    pub offset: f64,
}

impl NAngle {
    /// The angle's value for the parameters and one input row.
    pub fn value(&self, params: &[f64], input_row: &[f64]) -> f64 {
        let x = match self.source {
            Source::Const => 0.0,
            Source::Param(i) => params[i],
            Source::Input(i) => input_row[i],
        };
        self.scale * x + self.offset
    }
}

/// A sum of affine one-slot terms plus a constant: the angles of the decompositions.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Lin {
    terms: Vec<(Source, f64)>,
    offset: f64,
}

impl Lin {
    fn constant(c: f64) -> Lin {
        Lin {
            terms: Vec::new(),
            offset: c,
        }
    }
    fn of(a: Angle) -> Lin {
        match a {
            Angle::Param(i) => Lin {
                terms: vec![(Source::Param(i), 1.0)],
                offset: 0.0,
            },
            Angle::Input { index, scale } => Lin {
                terms: vec![(Source::Input(index), scale)],
                offset: 0.0,
            },
            Angle::Const(c) => Lin::constant(c),
        }
    }
    /// `s · self + c`.
    fn affine(&self, s: f64, c: f64) -> Lin {
        Lin {
            terms: self.terms.iter().map(|&(src, k)| (src, s * k)).collect(),
            offset: s * self.offset + c,
        }
    }
    fn plus(&self, other: &Lin) -> Lin {
        let mut terms = self.terms.clone();
        terms.extend_from_slice(&other.terms);
        Lin {
            terms,
            offset: self.offset + other.offset,
        }
    }
    /// One `rz` angle per term (the constant folded into the first), or one constant angle;
    /// nothing for the constant 0.
    fn rz_angles(&self) -> Vec<NAngle> {
        if self.terms.is_empty() {
            if self.offset == 0.0 {
                return Vec::new();
            }
            return vec![NAngle {
                source: Source::Const,
                scale: 0.0,
                offset: self.offset,
            }];
        }
        self.terms
            .iter()
            .enumerate()
            .map(|(j, &(source, scale))| NAngle {
                source,
                scale,
                offset: if j == 0 { self.offset } else { 0.0 },
            })
            .collect()
    }
}

/// One native gate on positions of a layout (indices into [`crate::NativeCircuit::layout`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NativeOp {
    /// `rz(angle)` (virtual).
    Rz {
        /// Its position.
        wire: usize,
        /// Its angle.
        angle: NAngle,
    },
    /// `sx = √X`.
    Sx {
        /// Its position.
        wire: usize,
    },
    /// `x`.
    X {
        /// Its position.
        wire: usize,
    },
    /// The basis two-qubit gate on `[a, b]` (as calibrated).
    Two {
        /// Which gate.
        basis: TwoQubitBasis,
        /// Its positions, in the gate's order.
        wires: [usize; 2],
    },
}

impl NativeOp {
    /// The positions the gate acts on.
    pub fn wires(&self) -> Vec<usize> {
        match *self {
            NativeOp::Rz { wire, .. } | NativeOp::Sx { wire } | NativeOp::X { wire } => vec![wire],
            NativeOp::Two { wires, .. } => wires.to_vec(),
        }
    }
    /// The gate's calibration name (`rz`, `sx`, `x`, `cx`, `ecr`, `cz`).
    pub fn name(&self) -> &'static str {
        match self {
            NativeOp::Rz { .. } => "rz",
            NativeOp::Sx { .. } => "sx",
            NativeOp::X { .. } => "x",
            NativeOp::Two { basis, .. } => basis.name(),
        }
    }
}

/// Emits native gates for logical gates on positions; `oriented(a, b)` says whether the basis
/// gate is calibrated on `(a, b)` (for `cz` either orientation serves).
pub(crate) struct Translator<'a> {
    pub basis: TwoQubitBasis,
    pub oriented: &'a dyn Fn(usize, usize) -> bool,
    pub out: Vec<NativeOp>,
}

impl Translator<'_> {
    fn rz(&mut self, wire: usize, angle: &Lin) {
        for a in angle.rz_angles() {
            self.out.push(NativeOp::Rz { wire, angle: a });
        }
    }

    /// `U3(θ, φ, λ)` as `rz(λ) sx rz(θ + π) sx rz(φ + π)` (circuit order).
    fn u3(&mut self, wire: usize, theta: &Lin, phi: &Lin, lambda: &Lin) {
        self.rz(wire, lambda);
        self.out.push(NativeOp::Sx { wire });
        self.rz(wire, &theta.affine(1.0, PI));
        self.out.push(NativeOp::Sx { wire });
        self.rz(wire, &phi.affine(1.0, PI));
    }

    fn u3_const(&mut self, wire: usize, theta: f64, phi: f64, lambda: f64) {
        let c = Lin::constant;
        self.u3(wire, &c(theta), &c(phi), &c(lambda));
    }

    fn h(&mut self, wire: usize) {
        self.u3_const(wire, FRAC_PI_2, 0.0, PI);
    }

    fn two(&mut self, a: usize, b: usize) {
        self.out.push(NativeOp::Two {
            basis: self.basis,
            wires: [a, b],
        });
    }

    /// `CX(c, t)` on the basis, in the calibrated orientation.
    pub(crate) fn cx(&mut self, c: usize, t: usize) {
        match self.basis {
            TwoQubitBasis::Cz => {
                let (a, b) = if (self.oriented)(c, t) {
                    (c, t)
                } else {
                    (t, c)
                };
                self.h(t);
                self.two(a, b);
                self.h(t);
            }
            TwoQubitBasis::Cx if (self.oriented)(c, t) => self.two(c, t),
            TwoQubitBasis::Ecr if (self.oriented)(c, t) => {
                self.out.push(NativeOp::X { wire: c });
                self.two(c, t);
                self.rz(c, &Lin::constant(FRAC_PI_2));
                // RX(π/2) = SX up to a global phase
                self.out.push(NativeOp::Sx { wire: t });
            }
            _ => {
                self.h(c);
                self.h(t);
                self.cx(t, c);
                self.h(c);
                self.h(t);
            }
        }
    }

    fn cz(&mut self, c: usize, t: usize) {
        if self.basis == TwoQubitBasis::Cz {
            let (a, b) = if (self.oriented)(c, t) {
                (c, t)
            } else {
                (t, c)
            };
            self.two(a, b);
        } else {
            self.h(t);
            self.cx(c, t);
            self.h(t);
        }
    }

    /// The last `CX(c, t)` of a gate: with `swap`, merged with a SWAP of `(c, t)` after the
    /// gate (module docs) as `CX(t, c) · CX(c, t)`. Returns where the gate's one-qubit gates
    /// after it go: `(c, t)`, or `(t, c)` through the SWAP.
    fn last_cx(&mut self, c: usize, t: usize, swap: bool) -> (usize, usize) {
        if swap {
            self.cx(t, c);
            self.cx(c, t);
            (t, c)
        } else {
            self.cx(c, t);
            (c, t)
        }
    }

    /// `SWAP(a, b)` as three CX.
    pub(crate) fn swap(&mut self, a: usize, b: usize) {
        self.cx(a, b);
        self.cx(b, a);
        self.cx(a, b);
    }

    /// Qiskit's CU3 definition (module docs); with `swap`, then a SWAP of `(c, t)` merged in.
    fn cu3(&mut self, (c, t): (usize, usize), [theta, phi, lambda]: [&Lin; 3], swap: bool) {
        let half = |l: &Lin, s: f64| l.affine(0.5 * s, 0.0);
        self.rz(c, &half(lambda, 1.0).plus(&half(phi, 1.0)));
        self.rz(t, &half(lambda, 1.0).plus(&half(phi, -1.0)));
        self.cx(c, t);
        let minus_sum = half(phi, -1.0).plus(&half(lambda, -1.0));
        self.u3(t, &half(theta, -1.0), &Lin::constant(0.0), &minus_sum);
        let (_, t) = self.last_cx(c, t, swap);
        self.u3(t, &half(theta, 1.0), phi, &Lin::constant(0.0));
    }

    /// Appends the native form of `op` with its wires mapped to positions `w`.
    pub(crate) fn op(&mut self, op: &Op, w: &[usize]) {
        self.op_with(op, w, false);
    }

    /// Appends the native form of `op` on positions `w` followed by `SWAP(w[0], w[1])`, merged
    /// (module docs); only for the kinds [`merges_swap`] admits.
    pub(crate) fn op_then_swap(&mut self, op: &Op, w: &[usize]) {
        self.op_with(op, w, true);
    }

    /// [`Translator::op`], or with `swap` [`Translator::op_then_swap`].
    fn op_with(&mut self, op: &Op, w: &[usize], swap: bool) {
        let a: Vec<Lin> = op.angles().iter().map(|&x| Lin::of(x)).collect();
        let c = Lin::constant;
        use GateKind::*;
        match op.kind() {
            CNOT => {
                self.last_cx(w[0], w[1], swap);
            }
            CZ if swap => {
                self.h(w[1]);
                let (_, t) = self.last_cx(w[0], w[1], true);
                self.h(t);
            }
            CRX => self.cu3((w[0], w[1]), [&a[0], &c(-FRAC_PI_2), &c(FRAC_PI_2)], swap),
            CRY => self.cu3((w[0], w[1]), [&a[0], &c(0.0), &c(0.0)], swap),
            CRZ => {
                self.rz(w[1], &a[0].affine(0.5, 0.0));
                self.cx(w[0], w[1]);
                self.rz(w[1], &a[0].affine(-0.5, 0.0));
                self.last_cx(w[0], w[1], swap);
            }
            CU3 => self.cu3((w[0], w[1]), [&a[0], &a[1], &a[2]], swap),
            _ if swap => unreachable!("{:?} takes no merged SWAP", op.kind()),
            kind => self.one_or_plain(kind, &a, w),
        }
    }

    /// The gates of [`Translator::op_with`] that never take a merged SWAP.
    fn one_or_plain(&mut self, kind: GateKind, a: &[Lin], w: &[usize]) {
        let c = Lin::constant;
        use GateKind::*;
        match kind {
            RX => self.u3(w[0], &a[0], &c(-FRAC_PI_2), &c(FRAC_PI_2)),
            RY => self.u3(w[0], &a[0], &c(0.0), &c(0.0)),
            RZ => self.rz(w[0], &a[0]),
            U3 => self.u3(w[0], &a[0], &a[1], &a[2]),
            H => self.h(w[0]),
            X => self.out.push(NativeOp::X { wire: w[0] }),
            Y => self.u3_const(w[0], PI, FRAC_PI_2, FRAC_PI_2),
            Z => self.rz(w[0], &c(PI)),
            S => self.rz(w[0], &c(FRAC_PI_2)),
            T => self.rz(w[0], &c(FRAC_PI_4)),
            CZ => self.cz(w[0], w[1]),
            SWAP => self.swap(w[0], w[1]),
            CNOT | CRX | CRY | CRZ | CU3 => unreachable!("translated by op_with"),
        }
    }
}

/// Whether a SWAP right after a gate of `kind` on the same qubits merges into it (module
/// docs): its definition ends with a CX followed by one-qubit gates only.
pub(crate) fn merges_swap(kind: GateKind) -> bool {
    use GateKind::*;
    matches!(kind, CNOT | CZ | CRX | CRY | CRZ | CU3)
}
