//! The checkpoint format: magic, postcard payload, SHA-256 of the payload.
//!
//! A checkpoint holds the run identity (scenario, policy, seed, config hash) and either the
//! full training state (parameters, target parameters, Adam states, replay buffers, every RNG
//! state including the training environment's, the CSV lengths, the epoch) or, once a run has finished, the final actor parameters alone. Reading
//! checks the magic, the checksum and the identity: a corrupted checkpoint or one of another
//! run is refused, never silently used.

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::output::RunIdentity;

/// Magic bytes; the last byte is the format version (3: the algorithm's state is its own
/// serialised bytes).
const MAGIC: &[u8; 8] = b"QMDRLCK\x03";

/// Byte lengths of the run folder's CSV files when the checkpoint was written; resume cuts
/// each file back to its length, dropping whatever a later (crashed) process appended.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CsvLengths {
    /// `metrics.csv`.
    pub metrics: u64,
    /// `eval.csv`.
    pub eval: u64,
    /// `timing.csv`.
    pub timing: u64,
}

/// The full training state after `epoch` completed epochs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainState {
    /// Completed epochs (the next epoch to run).
    pub epoch: usize,
    /// Environment steps taken so far.
    pub steps_total: u64,
    /// CSV byte lengths at checkpoint time.
    pub csv: CsvLengths,
    /// The training environment's episode generator at the epoch boundary (restored with
    /// `TrainEnv::set_rng_state`; the next `reset(None)` continues from it).
    pub env_rng: ChaCha8Rng,
    /// Fingerprint of the training environment's state at the epoch boundary.
    pub env_probe: Vec<u8>,
    /// The algorithm's own state ([`crate::Algorithm::save`]).
    pub algorithm: Vec<u8>,
}

/// What a checkpoint file holds.
#[allow(clippy::large_enum_variant)] // decoded once per resume; boxing buys nothing
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Body {
    /// Everything needed to resume.
    Full(TrainState),
    /// What acting needs once a run has finished ([`crate::Algorithm::save_policy`]).
    Final {
        /// Completed epochs.
        epochs: usize,
        /// The algorithm's policy state.
        policy: Vec<u8>,
    },
}

/// Why a checkpoint was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CheckpointError {
    /// Not a checkpoint of this format (magic bytes differ or the file is too short).
    #[error("not a QMDRL checkpoint (bad magic or truncated file)")]
    BadMagic,
    /// The checksum does not match: the file is corrupted.
    #[error("checkpoint is corrupted (checksum mismatch)")]
    Checksum,
    /// The payload does not decode.
    #[error("checkpoint payload does not decode: {0}")]
    Decode(String),
    /// The checkpoint belongs to another run.
    #[error(
        "checkpoint belongs to another run: its {field} is `{found}`, this run's is `{expected}`"
    )]
    Mismatch {
        /// Which identity field differs.
        field: &'static str,
        /// The checkpoint's value.
        found: String,
        /// This run's value.
        expected: String,
    },
    /// The state does not fit the configured environment or policy.
    #[error("checkpoint does not fit this configuration: {0}")]
    Shape(String),
    /// A replay buffer's capacity is not `train.buffer_capacity`.
    #[error(
        "checkpoint does not fit this configuration: drone {drone}'s replay capacity is {found}, train.buffer_capacity is {expected}"
    )]
    Capacity {
        /// The drone.
        drone: usize,
        /// The configured capacity.
        expected: usize,
        /// The stored capacity.
        found: usize,
    },
    /// A replay buffer holds an action id the environment does not have.
    #[error(
        "checkpoint is invalid: drone {drone}'s replay buffer holds action {action}, but there are {action_count} actions"
    )]
    ActionRange {
        /// The drone.
        drone: usize,
        /// The stored action.
        action: usize,
        /// Number of actions.
        action_count: usize,
    },
}

impl From<mdrl::MdrlError> for CheckpointError {
    fn from(e: mdrl::MdrlError) -> Self {
        match e {
            mdrl::MdrlError::CapacityMismatch {
                drone,
                expected,
                found,
            } => CheckpointError::Capacity {
                drone,
                expected,
                found,
            },
            mdrl::MdrlError::StoredActionRange {
                drone,
                action,
                action_count,
            } => CheckpointError::ActionRange {
                drone,
                action,
                action_count,
            },
            other => CheckpointError::Shape(other.to_string()),
        }
    }
}

fn frame(payload: Vec<u8>) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + 40);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&payload);
    out.extend_from_slice(&Sha256::digest(&payload));
    out
}

/// Encode an owned checkpoint body (the format [`decode`] reads; the trainer itself writes
/// from borrowed state, byte-identically).
pub fn encode(id: &RunIdentity, body: &Body) -> Result<Vec<u8>, CheckpointError> {
    postcard::to_stdvec(&(id, body))
        .map(frame)
        .map_err(|e| CheckpointError::Decode(e.to_string()))
}

/// Decode a checkpoint, checking magic and checksum, and (when given) that it belongs to
/// `expected`.
pub fn decode(
    bytes: &[u8],
    expected: Option<&RunIdentity>,
) -> Result<(RunIdentity, Body), CheckpointError> {
    if bytes.len() < MAGIC.len() + 32 || &bytes[..MAGIC.len()] != MAGIC {
        return Err(CheckpointError::BadMagic);
    }
    let (payload, sum) = bytes[MAGIC.len()..].split_at(bytes.len() - MAGIC.len() - 32);
    if Sha256::digest(payload).as_slice() != sum {
        return Err(CheckpointError::Checksum);
    }
    let (id, body): (RunIdentity, Body) =
        postcard::from_bytes(payload).map_err(|e| CheckpointError::Decode(e.to_string()))?;
    if let Some(exp) = expected
        && let Some((field, found, expected)) = id.difference(exp)
    {
        return Err(CheckpointError::Mismatch {
            field,
            found,
            expected,
        });
    }
    Ok((id, body))
}
