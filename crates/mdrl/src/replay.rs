//! The fixed-capacity ring replay buffer and the [`ReplayBuffer`] trait.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::MdrlError;

/// One transition `(o, a, r, o', terminated, truncated)` of one drone.
///
/// `terminated` (a true end of the episode: no bootstrapping) is kept apart from `truncated`
/// (the time limit: the TD target still bootstraps from `o'`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition<'a> {
    /// Observation `o` (length `obs_dim`).
    pub obs: &'a [f64],
    /// Action taken.
    pub action: usize,
    /// Reward received.
    pub reward: f64,
    /// Next observation `o'` (length `obs_dim`).
    pub next_obs: &'a [f64],
    /// The episode ended for this drone (no bootstrapping from `o'`).
    pub terminated: bool,
    /// The episode was cut by the time limit (bootstrapping still applies).
    pub truncated: bool,
}

/// A sampled minibatch in structure-of-arrays form, reused between samples (no allocation
/// once it has reached its largest size).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Batch {
    /// Observation dimension of the rows.
    pub obs_dim: usize,
    /// `len × obs_dim` observations.
    pub obs: Vec<f64>,
    /// `len` actions.
    pub actions: Vec<usize>,
    /// `len` rewards.
    pub rewards: Vec<f64>,
    /// `len × obs_dim` next observations.
    pub next_obs: Vec<f64>,
    /// `len` terminated flags.
    pub terminated: Vec<bool>,
    /// `len` truncated flags.
    pub truncated: Vec<bool>,
}

impl Batch {
    /// Number of transitions in the batch.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether the batch is empty.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// Empty the batch (keeping its allocation) and set the row width.
    pub fn clear(&mut self, obs_dim: usize) {
        self.obs_dim = obs_dim;
        self.obs.clear();
        self.actions.clear();
        self.rewards.clear();
        self.next_obs.clear();
        self.terminated.clear();
        self.truncated.clear();
    }
}

/// A store of transitions that minibatches are drawn from.
pub trait ReplayBuffer {
    /// Observation dimension of the stored rows.
    fn obs_dim(&self) -> usize;
    /// Number of transitions held.
    fn len(&self) -> usize;
    /// Whether nothing is held.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Store a transition (the oldest is overwritten when full).
    fn push(&mut self, t: &Transition<'_>) -> Result<(), MdrlError>;
    /// Append `n` transitions drawn with `rng` to `out` (which is not cleared).
    fn sample_into(
        &self,
        rng: &mut dyn rand::RngCore,
        n: usize,
        out: &mut Batch,
    ) -> Result<(), MdrlError>;
}

/// Fixed-capacity ring buffer with uniform sampling with replacement.
///
/// Storage is allocated once at construction (structure of arrays). Sampling draws each
/// index as `rng.random_range(0..len)`, one draw per sample, so a given RNG state and buffer
/// content always give the same batch. Index `k` of the ring is the `k`-th oldest slot only
/// until the buffer wraps; sampling does not depend on ages.
///
/// Serialised compactly: only the `len` filled slots are written (they are always slots
/// `0..len`), and deserialisation pads back to the capacity.
#[derive(Debug, Clone, PartialEq)]
pub struct UniformReplay {
    capacity: usize,
    obs_dim: usize,
    len: usize,
    head: usize,
    obs: Vec<f64>,
    actions: Vec<u32>,
    rewards: Vec<f64>,
    next_obs: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

#[derive(Serialize)]
struct ReplayRef<'a> {
    capacity: usize,
    obs_dim: usize,
    head: usize,
    obs: &'a [f64],
    actions: &'a [u32],
    rewards: &'a [f64],
    next_obs: &'a [f64],
    terminated: &'a [bool],
    truncated: &'a [bool],
}

#[derive(Deserialize)]
struct ReplayOwned {
    capacity: usize,
    obs_dim: usize,
    head: usize,
    obs: Vec<f64>,
    actions: Vec<u32>,
    rewards: Vec<f64>,
    next_obs: Vec<f64>,
    terminated: Vec<bool>,
    truncated: Vec<bool>,
}

impl Serialize for UniformReplay {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let (n, d) = (self.len, self.obs_dim);
        ReplayRef {
            capacity: self.capacity,
            obs_dim: d,
            head: self.head,
            obs: &self.obs[..n * d],
            actions: &self.actions[..n],
            rewards: &self.rewards[..n],
            next_obs: &self.next_obs[..n * d],
            terminated: &self.terminated[..n],
            truncated: &self.truncated[..n],
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for UniformReplay {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        let r = ReplayOwned::deserialize(d)?;
        let (c, w, n) = (r.capacity, r.obs_dim, r.actions.len());
        let consistent = c > 0
            && n <= c
            && r.head < c
            && (n == c || r.head == n)
            && r.obs.len() == n * w
            && r.next_obs.len() == n * w
            && r.rewards.len() == n
            && r.terminated.len() == n
            && r.truncated.len() == n;
        if !consistent {
            return Err(D::Error::custom(
                "replay buffer contents are inconsistent with its capacity",
            ));
        }
        let pad = |mut v: Vec<f64>, len: usize| {
            v.resize(len, 0.0);
            v
        };
        let mut actions = r.actions;
        actions.resize(c, 0);
        let mut terminated = r.terminated;
        terminated.resize(c, false);
        let mut truncated = r.truncated;
        truncated.resize(c, false);
        Ok(UniformReplay {
            capacity: c,
            obs_dim: w,
            len: n,
            head: r.head,
            obs: pad(r.obs, c * w),
            actions,
            rewards: pad(r.rewards, c),
            next_obs: pad(r.next_obs, c * w),
            terminated,
            truncated,
        })
    }
}

impl UniformReplay {
    /// A buffer holding at most `capacity` transitions of observation width `obs_dim`.
    pub fn new(capacity: usize, obs_dim: usize) -> Result<Self, MdrlError> {
        if capacity == 0 {
            return Err(MdrlError::ZeroCapacity);
        }
        Ok(Self {
            capacity,
            obs_dim,
            len: 0,
            head: 0,
            obs: vec![0.0; capacity * obs_dim],
            actions: vec![0; capacity],
            rewards: vec![0.0; capacity],
            next_obs: vec![0.0; capacity * obs_dim],
            terminated: vec![false; capacity],
            truncated: vec![false; capacity],
        })
    }

    /// Maximum number of transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The transition stored in ring slot `slot` (`slot < len`), as owned parts:
    /// `(obs, action, reward, next_obs, terminated, truncated)`.
    pub fn get(&self, slot: usize) -> Option<Transition<'_>> {
        if slot >= self.len {
            return None;
        }
        let d = self.obs_dim;
        Some(Transition {
            obs: &self.obs[slot * d..(slot + 1) * d],
            action: self.actions[slot] as usize,
            reward: self.rewards[slot],
            next_obs: &self.next_obs[slot * d..(slot + 1) * d],
            terminated: self.terminated[slot],
            truncated: self.truncated[slot],
        })
    }

    /// Check that deserialised contents are consistent (lengths match the capacity).
    pub fn check(&self) -> Result<(), MdrlError> {
        let c = self.capacity;
        let d = self.obs_dim;
        let ok = c > 0
            && self.len <= c
            && self.head < c
            && self.obs.len() == c * d
            && self.next_obs.len() == c * d
            && self.actions.len() == c
            && self.rewards.len() == c
            && self.terminated.len() == c
            && self.truncated.len() == c;
        if ok {
            Ok(())
        } else {
            Err(MdrlError::CorruptBuffer)
        }
    }
}

impl ReplayBuffer for UniformReplay {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn len(&self) -> usize {
        self.len
    }

    fn push(&mut self, t: &Transition<'_>) -> Result<(), MdrlError> {
        let d = self.obs_dim;
        if t.obs.len() != d || t.next_obs.len() != d {
            return Err(MdrlError::ObsLength {
                expected: d,
                got: t.obs.len().max(t.next_obs.len()),
            });
        }
        let action =
            u32::try_from(t.action).map_err(|_| MdrlError::ActionRange { action: t.action })?;
        let s = self.head;
        self.obs[s * d..(s + 1) * d].copy_from_slice(t.obs);
        self.next_obs[s * d..(s + 1) * d].copy_from_slice(t.next_obs);
        self.actions[s] = action;
        self.rewards[s] = t.reward;
        self.terminated[s] = t.terminated;
        self.truncated[s] = t.truncated;
        self.head = (s + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
        Ok(())
    }

    fn sample_into(
        &self,
        rng: &mut dyn rand::RngCore,
        n: usize,
        out: &mut Batch,
    ) -> Result<(), MdrlError> {
        if self.len == 0 {
            return Err(MdrlError::EmptyBuffer);
        }
        if out.obs_dim != self.obs_dim && !out.is_empty() {
            return Err(MdrlError::ObsLength {
                expected: out.obs_dim,
                got: self.obs_dim,
            });
        }
        out.obs_dim = self.obs_dim;
        let d = self.obs_dim;
        for _ in 0..n {
            let s = rng.random_range(0..self.len);
            out.obs.extend_from_slice(&self.obs[s * d..(s + 1) * d]);
            out.next_obs
                .extend_from_slice(&self.next_obs[s * d..(s + 1) * d]);
            out.actions.push(self.actions[s] as usize);
            out.rewards.push(self.rewards[s]);
            out.terminated.push(self.terminated[s]);
            out.truncated.push(self.truncated[s]);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn tr(buf: &mut UniformReplay, k: usize) {
        let o = [k as f64, 0.5];
        let o2 = [k as f64 + 1.0, -0.5];
        buf.push(&Transition {
            obs: &o,
            action: k % 5,
            reward: k as f64 * 0.1,
            next_obs: &o2,
            terminated: k % 3 == 0,
            truncated: k % 4 == 0,
        })
        .expect("push");
    }

    #[test]
    fn ring_overwrites_oldest_and_keeps_flags_apart() {
        let mut b = UniformReplay::new(3, 2).expect("new");
        for k in 0..5 {
            tr(&mut b, k);
        }
        assert_eq!(b.len(), 3);
        // slots: 0 <- k=3, 1 <- k=4, 2 <- k=2
        let expect = [3usize, 4, 2];
        for (slot, &k) in expect.iter().enumerate() {
            let t = b.get(slot).expect("slot");
            assert_eq!(t.obs, &[k as f64, 0.5]);
            assert_eq!(t.next_obs, &[k as f64 + 1.0, -0.5]);
            assert_eq!(t.action, k % 5);
            assert_eq!(t.terminated, k % 3 == 0);
            assert_eq!(t.truncated, k % 4 == 0);
        }
        assert!(b.get(3).is_none());
    }

    #[test]
    fn sampling_is_uniform_with_replacement_and_seeded() {
        let mut b = UniformReplay::new(10, 2).expect("new");
        for k in 0..4 {
            tr(&mut b, k);
        }
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let mut batch = Batch::default();
        b.sample_into(&mut rng, 40_000, &mut batch).expect("sample");
        let mut counts = [0usize; 4];
        for i in 0..batch.len() {
            let k = batch.obs[2 * i] as usize;
            counts[k] += 1;
            // rows stay together
            assert_eq!(batch.next_obs[2 * i], k as f64 + 1.0);
            assert_eq!(batch.actions[i], k % 5);
            assert_eq!(batch.terminated[i], k % 3 == 0);
        }
        // each of the 4 held slots gets 1/4; binomial sd = sqrt(40000·¼·¾) ≈ 87
        for c in counts {
            assert!((c as i64 - 10_000).abs() < 500, "{counts:?}");
        }
        // same seed, same batch
        let mut rng2 = ChaCha8Rng::seed_from_u64(7);
        let mut batch2 = Batch::default();
        b.sample_into(&mut rng2, 40_000, &mut batch2)
            .expect("sample");
        assert_eq!(batch, batch2);
    }

    #[test]
    fn errors_are_values() {
        assert!(matches!(
            UniformReplay::new(0, 2),
            Err(MdrlError::ZeroCapacity)
        ));
        let b = UniformReplay::new(2, 2).expect("new");
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        assert!(matches!(
            b.sample_into(&mut rng, 1, &mut Batch::default()),
            Err(MdrlError::EmptyBuffer)
        ));
        let mut b = b;
        let r = b.push(&Transition {
            obs: &[1.0],
            action: 0,
            reward: 0.0,
            next_obs: &[1.0, 2.0],
            terminated: false,
            truncated: false,
        });
        assert!(matches!(r, Err(MdrlError::ObsLength { expected: 2, .. })));
    }

    #[test]
    fn serde_round_trip() {
        let mut b = UniformReplay::new(4, 2).expect("new");
        for k in 0..6 {
            tr(&mut b, k);
        }
        let bytes = postcard::to_stdvec(&b).expect("ser");
        let back: UniformReplay = postcard::from_bytes(&bytes).expect("de");
        assert_eq!(back, b);
        back.check().expect("consistent");
        // a partly filled buffer writes only its filled slots and reads back equal
        let mut p = UniformReplay::new(1000, 2).expect("new");
        for k in 0..3 {
            tr(&mut p, k);
        }
        let bytes = postcard::to_stdvec(&p).expect("ser");
        assert!(bytes.len() < 200, "{} bytes", bytes.len());
        let back: UniformReplay = postcard::from_bytes(&bytes).expect("de");
        assert_eq!(back, p);
        // sampling continues identically after a round trip
        let mut r1 = ChaCha8Rng::seed_from_u64(3);
        let mut r2 = r1.clone();
        let (mut b1, mut b2) = (Batch::default(), Batch::default());
        p.sample_into(&mut r1, 50, &mut b1).expect("s");
        back.sample_into(&mut r2, 50, &mut b2).expect("s");
        assert_eq!(b1, b2);
    }
}
