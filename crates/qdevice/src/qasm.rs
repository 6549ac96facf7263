//! OpenQASM export of a native circuit on its physical qubits (`q[p]` of a register as large
//! as the device): OpenQASM 3 with the parameters baked in and the observation as
//! `input float[64] x<i>` (each input-driven `rz` angle an affine expression in it), or with
//! a concrete observation; OpenQASM 2.0 for a concrete instance. The final measurement reads
//! logical qubit `k` from its measured physical qubit into `c[k]`. `ecr` is not in
//! `stdgates.inc` or `qelib1.inc`, so a program using it defines it (`x a; cx a, b;
//! rz(−π/2) a; rx(−π/2) b;`, equal to Qiskit's `ECRGate` up to a global phase), and an
//! OpenQASM 2 program defines `sx` (`sdg; h; sdg`), which the original `qelib1.inc` lacks.

use std::fmt::Write;

use crate::native::{NAngle, NativeOp, Source};
use crate::{NativeCircuit, TwoQubitBasis};

/// How the angles appear in the program.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum QasmAngles<'a> {
    /// The parameters and one observation row, as numbers (OpenQASM 3 or 2).
    Values {
        /// The parameters.
        params: &'a [f64],
        /// One observation row.
        inputs: &'a [f64],
    },
    /// The parameters baked in, the observation as `input float[64] x<i>` (OpenQASM 3).
    Inputs {
        /// The parameters.
        params: &'a [f64],
    },
    /// The parameters as `input float[64] p<j>` too: one program for every parameter set
    /// (OpenQASM 3).
    Symbolic,
}

/// The OpenQASM dialect.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QasmVersion {
    /// OpenQASM 3 (`stdgates.inc`).
    V3,
    /// OpenQASM 2.0 (`qelib1.inc`).
    V2,
}

/// An `f64` as OpenQASM reads it back exactly (Rust's shortest round-trip form).
pub(crate) fn num(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains('e') || s.contains('.') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

impl NativeCircuit {
    /// The program on a register of `device_qubits` qubits with the angles as `angles` says;
    /// `None` for OpenQASM 2 with symbolic angles (it has no `input`).
    pub fn to_qasm(
        &self,
        version: QasmVersion,
        device_qubits: usize,
        angles: QasmAngles<'_>,
    ) -> Option<String> {
        if version == QasmVersion::V2 && !matches!(angles, QasmAngles::Values { .. }) {
            return None;
        }
        let mut s = String::new();
        let n = self.measure.len();
        let uses_ecr = self.basis == TwoQubitBasis::Ecr;
        match version {
            QasmVersion::V3 => {
                s.push_str("OPENQASM 3.0;\ninclude \"stdgates.inc\";\n");
                if uses_ecr {
                    s.push_str("gate ecr a, b { x a; cx a, b; rz(-pi/2) a; rx(-pi/2) b; }\n");
                }
                if angles == QasmAngles::Symbolic {
                    for j in self.used_params() {
                        let _ = writeln!(s, "input float[64] p{j};");
                    }
                }
                if !matches!(angles, QasmAngles::Values { .. }) {
                    for i in self.used_inputs() {
                        let _ = writeln!(s, "input float[64] x{i};");
                    }
                }
                let _ = writeln!(s, "qubit[{device_qubits}] q;\nbit[{n}] c;");
            }
            QasmVersion::V2 => {
                // the original qelib1.inc has no sx: S†·H·S† = e^{−iπ/4} SX
                s.push_str(
                    "OPENQASM 2.0;\ninclude \"qelib1.inc\";\ngate sx a { sdg a; h a; sdg a; }\n",
                );
                if uses_ecr {
                    s.push_str("gate ecr a,b { x a; cx a,b; rz(-pi/2) a; rx(-pi/2) b; }\n");
                }
                let _ = writeln!(s, "qreg q[{device_qubits}];\ncreg c[{n}];");
            }
        }
        let q = |p: usize| self.layout[p];
        for op in &self.ops {
            let _ = match *op {
                NativeOp::Rz { wire, angle } => {
                    let a = angle_text(&angle, angles);
                    writeln!(s, "rz({a}) q[{}];", q(wire))
                }
                NativeOp::Sx { wire } => writeln!(s, "sx q[{}];", q(wire)),
                NativeOp::X { wire } => writeln!(s, "x q[{}];", q(wire)),
                NativeOp::Two {
                    basis,
                    wires: [a, b],
                } => {
                    writeln!(s, "{} q[{}], q[{}];", basis.name(), q(a), q(b))
                }
            };
        }
        for (k, &p) in self.measure.iter().enumerate() {
            let _ = match version {
                QasmVersion::V3 => writeln!(s, "c[{k}] = measure q[{}];", q(p)),
                QasmVersion::V2 => writeln!(s, "measure q[{}] -> c[{k}];", q(p)),
            };
        }
        Some(s)
    }

    /// The input slots the circuit's angles read, sorted.
    pub fn used_inputs(&self) -> Vec<usize> {
        self.used(|s| match s {
            Source::Input(i) => Some(i),
            _ => None,
        })
    }

    /// The parameter slots the circuit's angles read, sorted.
    pub fn used_params(&self) -> Vec<usize> {
        self.used(|s| match s {
            Source::Param(i) => Some(i),
            _ => None,
        })
    }

    fn used(&self, pick: impl Fn(Source) -> Option<usize>) -> Vec<usize> {
        let mut v: Vec<usize> = self
            .ops
            .iter()
            .filter_map(|op| match op {
                NativeOp::Rz { angle, .. } => pick(angle.source),
                _ => None,
            })
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }
}

/// An angle's text: its value, or `scale*x<i> + offset` / `scale*p<j> + offset` for a slot
/// the program declares as an input.
fn angle_text(a: &NAngle, angles: QasmAngles<'_>) -> String {
    let symbolic = |name: &str| format!("{}*{name} + {}", num(a.scale), num(a.offset));
    match (a.source, angles) {
        (Source::Input(i), QasmAngles::Inputs { .. } | QasmAngles::Symbolic) => {
            symbolic(&format!("x{i}"))
        }
        (Source::Param(j), QasmAngles::Symbolic) => symbolic(&format!("p{j}")),
        (_, QasmAngles::Values { params, inputs }) => num(a.value(params, inputs)),
        (_, QasmAngles::Inputs { params }) => num(a.value(params, &[])),
        (_, QasmAngles::Symbolic) => num(a.value(&[], &[])),
    }
}
