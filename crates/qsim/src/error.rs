//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong when building or running a circuit.
///
/// Bad input is always reported as one of these values, never as a panic.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum QsimError {
    /// The qubit count is zero or above [`crate::MAX_QUBITS`].
    #[error("invalid qubit count {n_qubits}: must be between 1 and {max}")]
    InvalidQubitCount {
        /// The requested qubit count.
        n_qubits: usize,
        /// The largest supported qubit count.
        max: usize,
    },
    /// A gate names a wire that the register does not have.
    #[error("wire {wire} out of range for a {n_qubits}-qubit register")]
    WireOutOfRange {
        /// The offending wire.
        wire: usize,
        /// The register's qubit count.
        n_qubits: usize,
    },
    /// A two-qubit gate names the same wire twice (e.g. a control equal to its target).
    #[error("gate {gate} uses wire {wire} twice (control equal to target)")]
    DuplicateWire {
        /// The gate's name.
        gate: &'static str,
        /// The repeated wire.
        wire: usize,
    },
    /// A gate was given the wrong number of wires.
    #[error("gate {gate} takes {expected} wire(s), got {got}")]
    WrongWireCount {
        /// The gate's name.
        gate: &'static str,
        /// Wires the gate takes.
        expected: usize,
        /// Wires given.
        got: usize,
    },
    /// A gate was given the wrong number of angles.
    #[error("gate {gate} takes {expected} angle(s), got {got}")]
    WrongAngleCount {
        /// The gate's name.
        gate: &'static str,
        /// Angles the gate takes.
        expected: usize,
        /// Angles given.
        got: usize,
    },
    /// An angle refers to a trainable-parameter slot the circuit does not declare.
    #[error("parameter slot {slot} does not exist (circuit has {n_params})")]
    ParamSlotOutOfRange {
        /// The requested slot.
        slot: usize,
        /// Declared parameter count.
        n_params: usize,
    },
    /// An angle refers to an input slot the circuit does not declare.
    #[error("input slot {slot} does not exist (circuit has {n_inputs})")]
    InputSlotOutOfRange {
        /// The requested slot.
        slot: usize,
        /// Declared input count.
        n_inputs: usize,
    },
    /// An angle, scale or value is NaN or infinite where a finite number is required.
    #[error("non-finite value in {what}")]
    NonFinite {
        /// Which value.
        what: &'static str,
    },
    /// The batch is larger than the simulator was sized for.
    #[error("batch {batch} exceeds the simulator's max batch {max_batch}")]
    BatchTooLarge {
        /// The requested batch.
        batch: usize,
        /// The simulator's capacity.
        max_batch: usize,
    },
    /// A slice has the wrong length for the circuit and batch.
    #[error("{what}: expected length {expected}, got {got}")]
    LengthMismatch {
        /// Which argument.
        what: &'static str,
        /// Required length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A call needs the results of a preceding `forward` that has not been run.
    #[error("no forward pass to use: call forward first")]
    NoForward,
    /// A gradient of the pass of a `forward_each` was asked for (it has one parameter set
    /// per sample; run `forward` or `vjp` instead).
    #[error("no adjoint after forward_each: run forward (one parameter set) first")]
    NoAdjointAfterForwardEach,
    /// A sample index beyond the batch of the last forward pass.
    #[error("sample {sample} out of range for batch {batch}")]
    SampleOutOfRange {
        /// The requested sample.
        sample: usize,
        /// The batch size.
        batch: usize,
    },
    /// Finite-shot sampling was asked for zero shots.
    #[error("shots must be at least 1")]
    ZeroShots,
    /// The finite-difference step is not a positive finite number.
    #[error("finite-difference step {step} must be positive and finite")]
    InvalidStep {
        /// The given step.
        step: f64,
    },
    /// The requested buffers would not fit in memory addressing (qubits × batch too large).
    #[error("state buffer of {n_qubits} qubits × batch {batch} is too large")]
    TooLarge {
        /// Qubit count.
        n_qubits: usize,
        /// Batch size.
        batch: usize,
    },
    /// A channel name other than those of [`crate::Channel`].
    #[error(
        "unknown channel {0:?} (expected depolarizing, amplitude_damping, phase_damping, bit_flip or phase_flip)"
    )]
    UnknownChannel(String),
    /// A channel or readout probability outside `[0, 1]` (or NaN).
    #[error("{what} probability {p} must lie in [0, 1]")]
    InvalidProbability {
        /// Which channel (or `"readout"`).
        what: &'static str,
        /// The given probability.
        p: f64,
    },
    /// A circuit with noise channels given to the state-vector [`crate::Simulator`].
    #[error("the circuit has {n_channels} noise channel(s): simulate it with DensitySimulator")]
    NeedsDensityMatrix {
        /// Number of channels in the circuit.
        n_channels: usize,
    },
    /// A readout error for a different number of wires than the circuit has.
    #[error("readout error given for {got} wires, the circuit has {n_qubits}")]
    ReadoutWires {
        /// Wires of the readout error.
        got: usize,
        /// The circuit's qubit count.
        n_qubits: usize,
    },
}
