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
/// Storage is structure of arrays holding exactly the `len` filled slots: it is reserved for
/// the full capacity at construction and grows by appending until the buffer is full, then
/// slots are overwritten in ring order. Sampling draws each index as
/// `rng.random_range(0..len)`, one draw per sample, so a given RNG state and buffer content
/// always give the same batch. Index `k` of the ring is the `k`-th oldest slot only until the
/// buffer wraps; sampling does not depend on ages.
///
/// Serialised compactly: only the `len` filled slots are written (they are always slots
/// `0..len`). Deserialisation checks the lengths with overflow-checked arithmetic and
/// allocates nothing from the stored capacity (a crafted file cannot make it reserve memory);
/// [`UniformReplay::check_against`] then compares capacity, width and actions with the
/// configuration.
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

/// [`ReplayParts`] borrowed (serialising without copying the buffer); same fields, same order.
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

/// The serialised form of a [`UniformReplay`] (what a checkpoint stores): only the filled
/// slots, in slot order. Public so tools and tests can inspect or craft one; deserialising a
/// `UniformReplay` checks that the parts are consistent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReplayParts {
    /// Capacity of the ring.
    pub capacity: usize,
    /// Observation width.
    pub obs_dim: usize,
    /// Next slot to be written.
    pub head: usize,
    /// Observations, `len × obs_dim`.
    pub obs: Vec<f64>,
    /// Actions.
    pub actions: Vec<u32>,
    /// Rewards.
    pub rewards: Vec<f64>,
    /// Next observations, `len × obs_dim`.
    pub next_obs: Vec<f64>,
    /// Terminal flags.
    pub terminated: Vec<bool>,
    /// Time-limit flags.
    pub truncated: Vec<bool>,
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
        let r = ReplayParts::deserialize(d)?;
        let (c, w, n) = (r.capacity, r.obs_dim, r.actions.len());
        let rows = n.checked_mul(w);
        let consistent = c > 0
            && n <= c
            && r.head < c
            && (n == c || r.head == n)
            && rows.is_some_and(|k| r.obs.len() == k && r.next_obs.len() == k)
            && r.rewards.len() == n
            && r.terminated.len() == n
            && r.truncated.len() == n;
        if !consistent {
            return Err(D::Error::custom(
                "replay buffer contents are inconsistent with its capacity",
            ));
        }
        Ok(UniformReplay {
            capacity: c,
            obs_dim: w,
            len: n,
            head: r.head,
            obs: r.obs,
            actions: r.actions,
            rewards: r.rewards,
            next_obs: r.next_obs,
            terminated: r.terminated,
            truncated: r.truncated,
        })
    }
}

impl UniformReplay {
    /// A buffer holding at most `capacity` transitions of observation width `obs_dim`
    /// (storage for all of them is reserved now).
    pub fn new(capacity: usize, obs_dim: usize) -> Result<Self, MdrlError> {
        if capacity == 0 {
            return Err(MdrlError::ZeroCapacity);
        }
        let rows = capacity
            .checked_mul(obs_dim)
            .ok_or(MdrlError::CorruptBuffer)?;
        Ok(Self {
            capacity,
            obs_dim,
            len: 0,
            head: 0,
            obs: Vec::with_capacity(rows),
            actions: Vec::with_capacity(capacity),
            rewards: Vec::with_capacity(capacity),
            next_obs: Vec::with_capacity(rows),
            terminated: Vec::with_capacity(capacity),
            truncated: Vec::with_capacity(capacity),
        })
    }

    /// Maximum number of transitions.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The transition stored in ring slot `slot` (`slot < len`).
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

    /// Check that deserialised contents are consistent (lengths match `len`, the head fits).
    pub fn check(&self) -> Result<(), MdrlError> {
        let (c, n) = (self.capacity, self.len);
        let ok = c > 0
            && n <= c
            && self.head < c
            && (n == c || self.head == n)
            && n.checked_mul(self.obs_dim)
                .is_some_and(|k| self.obs.len() == k && self.next_obs.len() == k)
            && self.actions.len() == n
            && self.rewards.len() == n
            && self.terminated.len() == n
            && self.truncated.len() == n;
        if ok {
            Ok(())
        } else {
            Err(MdrlError::CorruptBuffer)
        }
    }

    /// [`UniformReplay::check`], and that the buffer fits the configuration: capacity
    /// `capacity`, width `obs_dim`, and every stored action below `action_count` (drone `id`
    /// is named in the error).
    pub fn check_against(
        &self,
        id: usize,
        capacity: usize,
        obs_dim: usize,
        action_count: usize,
    ) -> Result<(), MdrlError> {
        self.check()?;
        if self.capacity != capacity {
            return Err(MdrlError::CapacityMismatch {
                drone: id,
                expected: capacity,
                found: self.capacity,
            });
        }
        if self.obs_dim != obs_dim {
            return Err(MdrlError::Shape);
        }
        if let Some(&a) = self.actions.iter().find(|&&a| a as usize >= action_count) {
            return Err(MdrlError::StoredActionRange {
                drone: id,
                action: a as usize,
                action_count,
            });
        }
        Ok(())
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
        if self.len < self.capacity {
            // not yet full: the head is the end of the filled slots
            self.obs.extend_from_slice(t.obs);
            self.next_obs.extend_from_slice(t.next_obs);
            self.actions.push(action);
            self.rewards.push(t.reward);
            self.terminated.push(t.terminated);
            self.truncated.push(t.truncated);
            self.len += 1;
        } else {
            self.obs[s * d..(s + 1) * d].copy_from_slice(t.obs);
            self.next_obs[s * d..(s + 1) * d].copy_from_slice(t.next_obs);
            self.actions[s] = action;
            self.rewards[s] = t.reward;
            self.terminated[s] = t.terminated;
            self.truncated[s] = t.truncated;
        }
        self.head = (s + 1) % self.capacity;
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
        // Draw a chunk of indices ahead of its copies, so the cache misses of its random rows
        // overlap instead of waiting one by one behind the generator and the copies (same
        // draws, same order).
        let mut slots = [0usize; 16];
        let mut left = n;
        while left > 0 {
            let k = left.min(slots.len());
            for s in &mut slots[..k] {
                *s = rng.random_range(0..self.len);
            }
            self.copy_rows(&slots[..k], out);
            left -= k;
        }
        Ok(())
    }
}

impl UniformReplay {
    /// Appends the transitions in `slots` to `out`, in order.
    fn copy_rows(&self, slots: &[usize], out: &mut Batch) {
        std::hint::black_box(self.touch(slots));
        let d = self.obs_dim;
        for &s in slots {
            out.obs.extend_from_slice(&self.obs[s * d..(s + 1) * d]);
            out.next_obs
                .extend_from_slice(&self.next_obs[s * d..(s + 1) * d]);
            out.actions.push(self.actions[s] as usize);
            out.rewards.push(self.rewards[s]);
            out.terminated.push(self.terminated[s]);
            out.truncated.push(self.truncated[s]);
        }
    }

    /// Reads the first and last entry of the rows of `slots` (a row of 16 entries spans two
    /// or three cache lines): independent loads, so every row's cache misses are in flight
    /// before the copies start. The sum is only there to keep the loads.
    fn touch(&self, slots: &[usize]) -> f64 {
        let d = self.obs_dim;
        slots
            .iter()
            .filter(|_| d > 0)
            .map(|&s| {
                let (a, b) = (s * d, (s + 1) * d - 1);
                self.obs[a] + self.obs[b] + self.next_obs[a] + self.next_obs[b]
            })
            .sum()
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
            terminated: k.is_multiple_of(3),
            truncated: k.is_multiple_of(4),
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
            assert_eq!(batch.terminated[i], k.is_multiple_of(3));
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

    fn craft(
        b: &UniformReplay,
        edit: impl FnOnce(&mut ReplayParts),
    ) -> Result<UniformReplay, String> {
        let mut raw: ReplayParts =
            postcard::from_bytes(&postcard::to_stdvec(b).expect("ser")).expect("de");
        edit(&mut raw);
        postcard::from_bytes(&postcard::to_stdvec(&raw).expect("ser")).map_err(|e| e.to_string())
    }

    #[test]
    fn crafted_buffers_are_refused_without_overflow_or_allocation() {
        let mut b = UniformReplay::new(10, 2).expect("new");
        for k in 0..3 {
            tr(&mut b, k);
        }
        craft(&b, |_| {}).expect("untouched");
        // n·w overflows: refused, not a panic
        assert!(craft(&b, |r| r.obs_dim = usize::MAX / 2 + 1).is_err());
        // a huge capacity decodes without reserving it, and is refused against the config
        let huge = craft(&b, |r| r.capacity = usize::MAX).expect("no allocation from capacity");
        assert!(matches!(
            huge.check_against(4, 10, 2, 5),
            Err(MdrlError::CapacityMismatch {
                drone: 4,
                expected: 10,
                found: usize::MAX
            })
        ));
        // an action the policy does not have
        let bad = craft(&b, |r| r.actions[1] = 5).expect("decodes");
        assert!(matches!(
            bad.check_against(0, 10, 2, 5),
            Err(MdrlError::StoredActionRange {
                drone: 0,
                action: 5,
                action_count: 5
            })
        ));
        b.check_against(0, 10, 2, 5).expect("the original fits");
        assert!(matches!(
            b.check_against(0, 10, 3, 5),
            Err(MdrlError::Shape)
        ));
        // inconsistent lengths and heads
        assert!(craft(&b, |r| r.head = 1).is_err());
        assert!(
            craft(&b, |r| {
                r.rewards.pop();
            })
            .is_err()
        );
        assert!(craft(&b, |r| r.capacity = 2).is_err());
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
