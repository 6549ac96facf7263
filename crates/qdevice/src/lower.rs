//! A native circuit as a qsim [`Circuit`] on its layout's positions, for simulation.
//!
//! Each `rz` whose angle comes from a parameter gets a fresh qsim parameter slot
//! ([`SlotMap`]: native `k` = `scale · logical[slot] + offset`), so qsim's gradients with
//! respect to the native slots scatter back to the logical ones ([`Lowered::scatter_grad`]);
//! an input-driven `rz` keeps its input slot (`Angle::Input` with the native scale) followed
//! by a constant `rz` for its offset. `sx` runs as `RX(π/2)`, `ecr(a, b)` as
//! `X_a, CX(a, b), RZ_a(−π/2), RX_b(−π/2)` — each equal to the native gate up to a global
//! phase (tested against the closed-form matrices).

use std::f64::consts::FRAC_PI_2;

use qsim::{Angle, Circuit, GateKind};

use crate::native::{NativeOp, Source};
use crate::{DeviceError, NativeCircuit, TwoQubitBasis};

/// Where a native parameter slot comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlotMap {
    /// The logical parameter.
    pub slot: usize,
    /// Its factor.
    pub scale: f64,
    /// The constant added.
    pub offset: f64,
}

/// Where [`NativeCircuit::lower_around`] calls its hook.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LowerStep<'a> {
    /// Before native gate `i` (`ops[i]`) is appended.
    Before(usize, &'a NativeOp),
    /// After native gate `i` is appended.
    After(usize, &'a NativeOp),
    /// After the last gate.
    End,
}

/// A native circuit lowered to qsim.
#[derive(Debug, Clone, PartialEq)]
pub struct Lowered {
    /// The qsim circuit on the layout's positions (inputs: the logical input slots).
    pub circuit: Circuit,
    /// One entry per qsim parameter slot.
    pub slots: Vec<SlotMap>,
    /// Logical parameter count.
    pub n_logical_params: usize,
}

fn qsim_err(e: qsim::QsimError) -> DeviceError {
    DeviceError::Simulator(e.to_string())
}

impl Lowered {
    /// The qsim parameters for logical parameters `logical` (of length `n_logical_params`).
    pub fn native_params(&self, logical: &[f64]) -> Result<Vec<f64>, DeviceError> {
        if logical.len() != self.n_logical_params {
            return Err(DeviceError::Simulator(format!(
                "{} parameters given, the circuit has {}",
                logical.len(),
                self.n_logical_params
            )));
        }
        Ok(self
            .slots
            .iter()
            .map(|s| s.scale * logical[s.slot] + s.offset)
            .collect())
    }

    /// Adds the gradient with respect to the qsim parameters (`native`) into the logical
    /// gradient (`logical`, `+=`, of length `n_logical_params`; entries beyond it are not
    /// written) by the chain rule.
    pub fn scatter_grad(&self, native: &[f64], logical: &mut [f64]) {
        for (s, g) in self.slots.iter().zip(native) {
            if let Some(x) = logical.get_mut(s.slot) {
                *x += s.scale * g;
            }
        }
    }
}

impl NativeCircuit {
    /// The qsim circuit without noise.
    pub fn lower(&self) -> Result<Lowered, DeviceError> {
        self.lower_with(&mut |_, _| Ok(()))
    }

    /// The qsim circuit, calling `after(op, circuit)` after each native gate (where noise
    /// channels go).
    pub fn lower_with(
        &self,
        after: &mut dyn FnMut(&NativeOp, &mut Circuit) -> Result<(), DeviceError>,
    ) -> Result<Lowered, DeviceError> {
        self.lower_around(&mut |step, c| match step {
            LowerStep::After(_, op) => after(op, c),
            LowerStep::Before(..) | LowerStep::End => Ok(()),
        })
    }

    /// The qsim circuit, calling `hook(step, circuit)` before and after each native gate and
    /// once after the last (where channels go: gate noise after a gate, idle relaxation
    /// before the gate that ends the idle interval or at the end).
    pub fn lower_around(
        &self,
        hook: &mut dyn FnMut(LowerStep<'_>, &mut Circuit) -> Result<(), DeviceError>,
    ) -> Result<Lowered, DeviceError> {
        let n_native = self
            .ops
            .iter()
            .filter(|op| matches!(op, NativeOp::Rz { angle, .. } if matches!(angle.source, Source::Param(_))))
            .count();
        let mut c =
            Circuit::with_slots(self.layout.len(), n_native, self.n_inputs).map_err(qsim_err)?;
        let mut slots = Vec::with_capacity(n_native);
        for (i, op) in self.ops.iter().enumerate() {
            hook(LowerStep::Before(i, op), &mut c)?;
            push_native(&mut c, op, &mut slots).map_err(qsim_err)?;
            hook(LowerStep::After(i, op), &mut c)?;
        }
        hook(LowerStep::End, &mut c)?;
        Ok(Lowered {
            circuit: c,
            slots,
            n_logical_params: self.n_params,
        })
    }
}

fn push_native(
    c: &mut Circuit,
    op: &NativeOp,
    slots: &mut Vec<SlotMap>,
) -> Result<(), qsim::QsimError> {
    match *op {
        NativeOp::Rz { wire, angle } => match angle.source {
            Source::Const => {
                c.rz(wire, Angle::Const(angle.offset))?;
            }
            Source::Param(slot) => {
                c.rz(wire, Angle::Param(slots.len()))?;
                slots.push(SlotMap {
                    slot,
                    scale: angle.scale,
                    offset: angle.offset,
                });
            }
            Source::Input(index) => {
                c.rz(wire, Angle::input(index, angle.scale))?;
                if angle.offset != 0.0 {
                    c.rz(wire, Angle::Const(angle.offset))?;
                }
            }
        },
        NativeOp::Sx { wire } => {
            c.rx(wire, Angle::Const(FRAC_PI_2))?;
        }
        NativeOp::X { wire } => {
            c.fixed(GateKind::X, wire)?;
        }
        NativeOp::Two {
            basis,
            wires: [a, b],
        } => match basis {
            TwoQubitBasis::Cx => {
                c.cnot(a, b)?;
            }
            TwoQubitBasis::Cz => {
                c.cz(a, b)?;
            }
            TwoQubitBasis::Ecr => {
                c.fixed(GateKind::X, a)?;
                c.cnot(a, b)?;
                c.rz(a, Angle::Const(-FRAC_PI_2))?;
                c.rx(b, Angle::Const(-FRAC_PI_2))?;
            }
        },
    }
    Ok(())
}
