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
    #[serde(with = "byte_string")]
    pub env_probe: Vec<u8>,
    /// The algorithm's own state ([`crate::Algorithm::save`]).
    #[serde(with = "byte_string")]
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
        #[serde(with = "byte_string")]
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

/// Encode an owned checkpoint body (the format [`decode`] reads).
pub fn encode(id: &RunIdentity, body: &Body) -> Result<Vec<u8>, CheckpointError> {
    let mut out = Vec::new();
    encode_into(id, body, &mut out)?;
    Ok(out)
}

/// [`encode`] into `out`, which is cleared first and whose allocation is reused (the trainer
/// keeps one buffer for every checkpoint of a run): magic, payload, then the SHA-256 of the
/// payload, with the payload serialised in place.
pub fn encode_into(
    id: &RunIdentity,
    body: &Body,
    out: &mut Vec<u8>,
) -> Result<(), CheckpointError> {
    out.clear();
    out.extend_from_slice(MAGIC);
    postcard_into(&(id, body), out)?;
    let sum = Sha256::digest(&out[MAGIC.len()..]);
    out.extend_from_slice(&sum);
    Ok(())
}

/// Appends the postcard encoding of `value` to `out` (a slice of bytes is copied in one piece,
/// not pushed byte by byte as postcard's own `Vec` output does).
pub(crate) fn postcard_into<T: Serialize + ?Sized>(
    value: &T,
    out: &mut Vec<u8>,
) -> Result<(), CheckpointError> {
    postcard::serialize_with_flavor(value, AppendTo(out))
        .map_err(|e| CheckpointError::Decode(e.to_string()))
}

/// A postcard output that appends to a borrowed `Vec`.
struct AppendTo<'a>(&'a mut Vec<u8>);

impl postcard::ser_flavors::Flavor for AppendTo<'_> {
    type Output = ();

    #[inline]
    fn try_extend(&mut self, data: &[u8]) -> postcard::Result<()> {
        self.0.extend_from_slice(data);
        Ok(())
    }

    #[inline]
    fn try_push(&mut self, data: u8) -> postcard::Result<()> {
        self.0.push(data);
        Ok(())
    }

    fn finalize(self) -> postcard::Result<()> {
        Ok(())
    }
}

/// `Vec<u8>` fields as one byte string (`serialize_bytes`) rather than serde's default
/// sequence of `u8`s. In postcard both are the length (varint) followed by the bytes, so the
/// file format is unchanged; only the work differs (one copy instead of a call per byte).
mod byte_string {
    use serde::{Deserializer, Serializer, de};

    pub fn serialize<S: Serializer>(v: &[u8], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(v)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        d.deserialize_byte_buf(Bytes)
    }

    struct Bytes;

    impl<'de> de::Visitor<'de> for Bytes {
        type Value = Vec<u8>;

        fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("a byte string")
        }

        fn visit_bytes<E: de::Error>(self, v: &[u8]) -> Result<Vec<u8>, E> {
            Ok(v.to_vec())
        }

        fn visit_byte_buf<E: de::Error>(self, v: Vec<u8>) -> Result<Vec<u8>, E> {
            Ok(v)
        }

        fn visit_seq<A: de::SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<u8>, A::Error> {
            let mut v = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 20));
            while let Some(b) = seq.next_element()? {
                v.push(b);
            }
            Ok(v)
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// The checkpoint types as format 3 was first written: the byte fields as serde's default
    /// `Vec<u8>` (a sequence of `u8`s), framed by a copy of the payload.
    mod as_written_before {
        use super::*;

        #[derive(Serialize, Deserialize)]
        pub struct TrainState {
            pub epoch: usize,
            pub steps_total: u64,
            pub csv: CsvLengths,
            pub env_rng: ChaCha8Rng,
            pub env_probe: Vec<u8>,
            pub algorithm: Vec<u8>,
        }

        #[allow(clippy::large_enum_variant)] // as the real `Body`
        #[derive(Serialize, Deserialize)]
        pub enum Body {
            Full(TrainState),
            Final { epochs: usize, policy: Vec<u8> },
        }

        pub fn encode(id: &RunIdentity, body: &Body) -> Vec<u8> {
            let payload = postcard::to_stdvec(&(id, body)).expect("encodes");
            let mut out = MAGIC.to_vec();
            out.extend_from_slice(&payload);
            out.extend_from_slice(&Sha256::digest(&payload));
            out
        }
    }

    fn id() -> RunIdentity {
        RunIdentity {
            scenario: "nominal".into(),
            policy: "mlp".into(),
            seed: 7,
            config_hash: "ab12".into(),
        }
    }

    /// Bytes 0, 1, …, n − 1 (mod 256): long enough that the length takes a multi-byte varint.
    fn ramp(n: usize) -> Vec<u8> {
        (0..n).map(|i| i as u8).collect()
    }

    fn state(algorithm: Vec<u8>) -> TrainState {
        TrainState {
            epoch: 50,
            steps_total: 2000,
            csv: CsvLengths {
                metrics: 10,
                eval: 20,
                timing: 30,
            },
            env_rng: ChaCha8Rng::seed_from_u64(3),
            env_probe: ramp(32),
            algorithm,
        }
    }

    /// A byte field is the varint of its length followed by the bytes, as postcard writes a
    /// sequence of `u8`s: 300 = 0b1_0010_1100 is the varint `0xAC 0x02` (low seven bits
    /// first, high bit = more follows).
    #[test]
    fn a_byte_field_is_its_varint_length_then_its_bytes() {
        let body = Body::Final {
            epochs: 5,
            policy: ramp(300),
        };
        let mut expected = vec![1, 5, 0xAC, 0x02]; // variant 1 (`Final`), epochs 5, length 300
        expected.extend(ramp(300));
        assert_eq!(postcard::to_stdvec(&body).expect("encodes"), expected);
    }

    #[test]
    fn checkpoints_are_byte_identical_to_the_format_as_first_written() {
        let alg = ramp(70_000);
        let new = encode(&id(), &Body::Full(state(alg.clone()))).expect("encodes");
        let s = state(alg);
        let old = as_written_before::encode(
            &id(),
            &as_written_before::Body::Full(as_written_before::TrainState {
                epoch: s.epoch,
                steps_total: s.steps_total,
                csv: s.csv,
                env_rng: s.env_rng.clone(),
                env_probe: s.env_probe.clone(),
                algorithm: s.algorithm.clone(),
            }),
        );
        assert_eq!(new, old);
        assert_eq!(decode(&old, Some(&id())), Ok((id(), Body::Full(s))));

        let new = encode(
            &id(),
            &Body::Final {
                epochs: 9,
                policy: ramp(1000),
            },
        )
        .expect("encodes");
        let old = as_written_before::encode(
            &id(),
            &as_written_before::Body::Final {
                epochs: 9,
                policy: ramp(1000),
            },
        );
        assert_eq!(new, old);
    }

    #[test]
    fn a_reused_buffer_holds_only_the_latest_checkpoint() {
        let mut buf = Vec::new();
        encode_into(&id(), &Body::Full(state(ramp(5000))), &mut buf).expect("encodes");
        let small = Body::Full(state(ramp(10)));
        encode_into(&id(), &small, &mut buf).expect("encodes");
        assert_eq!(buf, encode(&id(), &small).expect("encodes"));
        assert_eq!(decode(&buf, None), Ok((id(), small)));
    }
}
