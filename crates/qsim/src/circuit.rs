//! Circuits: ordered gates whose angles come from parameter slots, input slots or constants.

use crate::channel::{Channel, PairChannel, PlacedChannel, PlacedPairChannel};
use crate::error::QsimError;
use crate::gate::{Gate, GateKind, check_arity};

/// Where a gate angle comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Angle {
    /// Trainable parameter slot `params[i]`, shared by every sample of a batch.
    Param(usize),
    /// Per-sample input: `scale · inputs[sample][index]` (an encoder uses `scale = π`).
    Input {
        /// Input slot.
        index: usize,
        /// Factor applied to the input value.
        scale: f64,
    },
    /// A fixed angle.
    Const(f64),
}

impl Angle {
    /// `Angle::Input { index, scale }`.
    pub fn input(index: usize, scale: f64) -> Angle {
        Angle::Input { index, scale }
    }

    /// The angle's value for the given parameters and one sample's input row, or `None` when
    /// a slot lies beyond the slices.
    pub fn value(&self, params: &[f64], input_row: &[f64]) -> Option<f64> {
        match *self {
            Angle::Param(i) => params.get(i).copied(),
            Angle::Input { index, scale } => input_row.get(index).map(|x| scale * x),
            Angle::Const(c) => Some(c),
        }
    }

    /// Whether the angle varies with the parameters or inputs.
    pub fn is_variable(&self) -> bool {
        !matches!(self, Angle::Const(_))
    }
}

/// One gate of a circuit, its angles given as [`Angle`] sources.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Op {
    kind: GateKind,
    wires: [usize; 2],
    angles: [Angle; 3],
}

impl Op {
    /// The gate kind.
    pub fn kind(&self) -> GateKind {
        self.kind
    }
    /// The wires (`[control, target]` for controlled gates).
    pub fn wires(&self) -> &[usize] {
        &self.wires[..self.kind.n_wires()]
    }
    /// The angle sources (`[θ, φ, λ]` for U3 / CU3).
    pub fn angles(&self) -> &[Angle] {
        &self.angles[..self.kind.n_angles()]
    }
    /// Whether any angle is an [`Angle::Input`] (the gate differs between samples).
    pub fn uses_input(&self) -> bool {
        self.angles()
            .iter()
            .any(|a| matches!(a, Angle::Input { .. }))
    }
}

/// An ordered list of gates on `n_qubits` qubits, built once and run many times, with
/// optional noise channels placed between the gates (run by [`crate::DensitySimulator`]).
///
/// Slot counts: [`Circuit::new`] derives `n_params` / `n_inputs` as one more than the highest
/// slot used (0 when none); [`Circuit::with_slots`] declares them up front, and then appending
/// a gate that names a slot beyond them is an error.
#[derive(Debug, Clone, PartialEq)]
pub struct Circuit {
    n_qubits: usize,
    ops: Vec<Op>,
    channels: Vec<PlacedChannel>,
    pair_channels: Vec<PlacedPairChannel>,
    declared: Option<(usize, usize)>,
    n_params: usize,
    n_inputs: usize,
}

impl Circuit {
    /// An empty circuit; slot counts grow with the slots used.
    pub fn new(n_qubits: usize) -> Result<Circuit, QsimError> {
        if n_qubits == 0 || n_qubits > crate::MAX_QUBITS {
            return Err(QsimError::InvalidQubitCount {
                n_qubits,
                max: crate::MAX_QUBITS,
            });
        }
        Ok(Circuit {
            n_qubits,
            ops: Vec::new(),
            channels: Vec::new(),
            pair_channels: Vec::new(),
            declared: None,
            n_params: 0,
            n_inputs: 0,
        })
    }

    /// An empty circuit with declared slot counts; gates must use slots below them.
    pub fn with_slots(
        n_qubits: usize,
        n_params: usize,
        n_inputs: usize,
    ) -> Result<Circuit, QsimError> {
        let mut c = Circuit::new(n_qubits)?;
        c.declared = Some((n_params, n_inputs));
        c.n_params = n_params;
        c.n_inputs = n_inputs;
        Ok(c)
    }

    /// Qubit count.
    pub fn n_qubits(&self) -> usize {
        self.n_qubits
    }
    /// Trainable-parameter count (length of `params` in every call).
    pub fn n_params(&self) -> usize {
        self.n_params
    }
    /// Inputs per sample (row length of `inputs` in every call).
    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }
    /// The gates, in order.
    pub fn ops(&self) -> &[Op] {
        &self.ops
    }
    /// The noise channels, in circuit order (each after the gates counted by its `after`).
    pub fn channels(&self) -> &[PlacedChannel] {
        &self.channels
    }
    /// The two-qubit noise channels, in circuit order.
    pub fn pair_channels(&self) -> &[PlacedPairChannel] {
        &self.pair_channels
    }
    /// Whether the circuit holds any noise channel (one- or two-qubit).
    pub fn is_noisy(&self) -> bool {
        !self.channels.is_empty() || !self.pair_channels.is_empty()
    }

    /// Appends a two-qubit noise channel on wires `a ≠ b` after the gates and channels
    /// pushed so far (run by [`crate::DensitySimulator`] only); checks the wires and λ.
    pub fn pair_channel(
        &mut self,
        a: usize,
        b: usize,
        channel: PairChannel,
    ) -> Result<&mut Self, QsimError> {
        if a == b {
            return Err(QsimError::DuplicateWire {
                gate: "two-qubit channel",
                wire: a,
            });
        }
        for w in [a, b] {
            if w >= self.n_qubits {
                return Err(QsimError::WireOutOfRange {
                    wire: w,
                    n_qubits: self.n_qubits,
                });
            }
        }
        channel.check()?;
        self.pair_channels.push(PlacedPairChannel {
            after: self.ops.len(),
            before: self.channels.len(),
            wires: [a, b],
            channel,
        });
        Ok(self)
    }

    /// Appends a noise channel on `wire` after the gates pushed so far; checks the wire and
    /// that the probability lies in `[0, 1]`.
    pub fn channel(&mut self, wire: usize, channel: Channel) -> Result<&mut Self, QsimError> {
        if wire >= self.n_qubits {
            return Err(QsimError::WireOutOfRange {
                wire,
                n_qubits: self.n_qubits,
            });
        }
        channel.check()?;
        self.channels.push(PlacedChannel {
            after: self.ops.len(),
            wire,
            channel,
        });
        Ok(self)
    }

    /// The same circuit without its noise channels.
    pub fn without_channels(&self) -> Circuit {
        Circuit {
            channels: Vec::new(),
            pair_channels: Vec::new(),
            ..self.clone()
        }
    }

    /// Number of gates.
    pub fn len(&self) -> usize {
        self.ops.len()
    }
    /// Whether the circuit has no gates.
    pub fn is_empty(&self) -> bool {
        self.ops.is_empty()
    }

    /// Appends a gate; checks wires, angle count, finite constants and declared slots.
    pub fn push(
        &mut self,
        kind: GateKind,
        wires: &[usize],
        angles: &[Angle],
    ) -> Result<&mut Self, QsimError> {
        check_arity(kind, wires, angles.len())?;
        for &w in wires {
            if w >= self.n_qubits {
                return Err(QsimError::WireOutOfRange {
                    wire: w,
                    n_qubits: self.n_qubits,
                });
            }
        }
        let (mut np, mut ni) = (self.n_params, self.n_inputs);
        for a in angles {
            match *a {
                Angle::Param(i) => {
                    if let Some((dp, _)) = self.declared
                        && i >= dp
                    {
                        return Err(QsimError::ParamSlotOutOfRange {
                            slot: i,
                            n_params: dp,
                        });
                    }
                    np = np.max(i + 1);
                }
                Angle::Input { index, scale } => {
                    if !scale.is_finite() {
                        return Err(QsimError::NonFinite {
                            what: "input scale",
                        });
                    }
                    if let Some((_, di)) = self.declared
                        && index >= di
                    {
                        return Err(QsimError::InputSlotOutOfRange {
                            slot: index,
                            n_inputs: di,
                        });
                    }
                    ni = ni.max(index + 1);
                }
                Angle::Const(c) => {
                    if !c.is_finite() {
                        return Err(QsimError::NonFinite {
                            what: "constant angle",
                        });
                    }
                }
            }
        }
        let mut w = [0; 2];
        w[..wires.len()].copy_from_slice(wires);
        let mut a = [Angle::Const(0.0); 3];
        a[..angles.len()].copy_from_slice(angles);
        self.ops.push(Op {
            kind,
            wires: w,
            angles: a,
        });
        self.n_params = np;
        self.n_inputs = ni;
        Ok(self)
    }

    /// Appends RX.
    pub fn rx(&mut self, wire: usize, theta: Angle) -> Result<&mut Self, QsimError> {
        self.push(GateKind::RX, &[wire], &[theta])
    }
    /// Appends RY.
    pub fn ry(&mut self, wire: usize, theta: Angle) -> Result<&mut Self, QsimError> {
        self.push(GateKind::RY, &[wire], &[theta])
    }
    /// Appends RZ.
    pub fn rz(&mut self, wire: usize, theta: Angle) -> Result<&mut Self, QsimError> {
        self.push(GateKind::RZ, &[wire], &[theta])
    }
    /// Appends U3(θ, φ, λ).
    pub fn u3(
        &mut self,
        wire: usize,
        theta: Angle,
        phi: Angle,
        lambda: Angle,
    ) -> Result<&mut Self, QsimError> {
        self.push(GateKind::U3, &[wire], &[theta, phi, lambda])
    }
    /// Appends a fixed one-qubit gate (H, X, Y, Z, S or T).
    pub fn fixed(&mut self, kind: GateKind, wire: usize) -> Result<&mut Self, QsimError> {
        self.push(kind, &[wire], &[])
    }
    /// Appends H.
    pub fn h(&mut self, wire: usize) -> Result<&mut Self, QsimError> {
        self.push(GateKind::H, &[wire], &[])
    }
    /// Appends CNOT.
    pub fn cnot(&mut self, control: usize, target: usize) -> Result<&mut Self, QsimError> {
        self.push(GateKind::CNOT, &[control, target], &[])
    }
    /// Appends CZ.
    pub fn cz(&mut self, control: usize, target: usize) -> Result<&mut Self, QsimError> {
        self.push(GateKind::CZ, &[control, target], &[])
    }
    /// Appends CRX.
    pub fn crx(
        &mut self,
        control: usize,
        target: usize,
        theta: Angle,
    ) -> Result<&mut Self, QsimError> {
        self.push(GateKind::CRX, &[control, target], &[theta])
    }
    /// Appends CRY.
    pub fn cry(
        &mut self,
        control: usize,
        target: usize,
        theta: Angle,
    ) -> Result<&mut Self, QsimError> {
        self.push(GateKind::CRY, &[control, target], &[theta])
    }
    /// Appends CRZ.
    pub fn crz(
        &mut self,
        control: usize,
        target: usize,
        theta: Angle,
    ) -> Result<&mut Self, QsimError> {
        self.push(GateKind::CRZ, &[control, target], &[theta])
    }
    /// Appends CU3(θ, φ, λ).
    pub fn cu3(
        &mut self,
        control: usize,
        target: usize,
        theta: Angle,
        phi: Angle,
        lambda: Angle,
    ) -> Result<&mut Self, QsimError> {
        self.push(GateKind::CU3, &[control, target], &[theta, phi, lambda])
    }
    /// Appends SWAP.
    pub fn swap(&mut self, a: usize, b: usize) -> Result<&mut Self, QsimError> {
        self.push(GateKind::SWAP, &[a, b], &[])
    }

    /// Checks `params` has length `n_params` and `inputs` length `batch · n_inputs`.
    pub fn check_lengths(
        &self,
        params: &[f64],
        inputs: &[f64],
        batch: usize,
    ) -> Result<(), QsimError> {
        if params.len() != self.n_params {
            return Err(QsimError::LengthMismatch {
                what: "params",
                expected: self.n_params,
                got: params.len(),
            });
        }
        let ni = batch
            .checked_mul(self.n_inputs)
            .ok_or(QsimError::TooLarge {
                n_qubits: self.n_qubits,
                batch,
            })?;
        if inputs.len() != ni {
            return Err(QsimError::LengthMismatch {
                what: "inputs",
                expected: ni,
                got: inputs.len(),
            });
        }
        Ok(())
    }

    /// The concrete gates for one sample: `params` (length `n_params`) and that sample's
    /// `input_row` (length `n_inputs`).
    pub fn gates(&self, params: &[f64], input_row: &[f64]) -> Result<Vec<Gate>, QsimError> {
        self.check_lengths(params, input_row, 1)?;
        self.ops
            .iter()
            .map(|op| {
                let mut a = [0.0; 3];
                for (j, s) in op.angles().iter().enumerate() {
                    // Lengths were checked above and slots are below the counts.
                    a[j] = s.value(params, input_row).unwrap_or(f64::NAN);
                }
                Gate::new(op.kind, op.wires(), &a[..op.kind.n_angles()])
            })
            .collect()
    }
}
