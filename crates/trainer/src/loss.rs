//! TD targets and the TD loss (mean squared error, or Huber) with its gradient.

use serde::{Deserialize, Serialize};

/// The TD loss: mean over the minibatch of `ℓ(Q(o, a) − y)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Loss {
    /// `ℓ(e) = e²` (TRAINING.md's default).
    #[default]
    Mse,
    /// `ℓ(e) = e²/2` for `|e| ≤ δ`, `δ(|e| − δ/2)` beyond (`torch.nn.HuberLoss`).
    Huber {
        /// Transition point δ > 0.
        delta: f64,
    },
}

impl Loss {
    /// `ℓ(e)` and `dℓ/de`.
    pub fn value_and_slope(&self, e: f64) -> (f64, f64) {
        match *self {
            Loss::Mse => (e * e, 2.0 * e),
            Loss::Huber { delta } => {
                if e.abs() <= delta {
                    (0.5 * e * e, e)
                } else {
                    (delta * (e.abs() - 0.5 * delta), delta * e.signum())
                }
            }
        }
    }
}

/// `y_k = r_k + γ (1 − terminated_k) max_a' Q⁻(o'_k, a')` for a batch; `next_q` is
/// `batch × A` target-network values of the next observations.
pub fn td_targets(
    rewards: &[f64],
    terminated: &[bool],
    next_q: &[f64],
    actions: usize,
    gamma: f64,
    out: &mut [f64],
) {
    for (k, y) in out.iter_mut().enumerate() {
        let row = &next_q[k * actions..(k + 1) * actions];
        let max = row.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let boot = if terminated[k] { 0.0 } else { gamma * max };
        *y = rewards[k] + boot;
    }
}

/// Loss `(1/B) Σ_k ℓ(Q(o_k, a_k) − y_k)` and its gradient with respect to the `B × A` values
/// (non-zero only at the taken actions), written into `d_values`.
pub fn td_loss(
    loss: Loss,
    q: &[f64],
    actions_taken: &[usize],
    targets: &[f64],
    n_actions: usize,
    d_values: &mut [f64],
) -> f64 {
    d_values.iter_mut().for_each(|d| *d = 0.0);
    let b = targets.len();
    if b == 0 {
        return 0.0;
    }
    let inv = 1.0 / b as f64;
    let mut total = 0.0;
    for k in 0..b {
        let i = k * n_actions + actions_taken[k];
        let (l, s) = loss.value_and_slope(q[i] - targets[k]);
        total += l;
        d_values[i] = s * inv;
    }
    total * inv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn targets_follow_the_formula() {
        // y = r + γ(1−term)·max Q⁻: rows max 2.0 and 5.0
        let next_q = [1.0, 2.0, -1.0, 5.0, 0.0, 3.0];
        let mut y = [0.0; 2];
        td_targets(&[0.5, 1.0], &[false, true], &next_q, 3, 0.9, &mut y);
        assert_eq!(y, [0.5 + 0.9 * 2.0, 1.0]);
    }

    #[test]
    fn loss_gradients_match_finite_differences() {
        let q = [0.3, -0.7, 1.2, 0.4, 2.5, -1.0];
        let a = [2usize, 0];
        let y = [0.1, 2.9];
        for loss in [
            Loss::Mse,
            Loss::Huber { delta: 1.0 },
            Loss::Huber { delta: 0.2 },
        ] {
            let mut g = [0.0; 6];
            td_loss(loss, &q, &a, &y, 3, &mut g);
            let mut scratch = [0.0; 6];
            for i in 0..6 {
                let h = 1e-6;
                let mut qp = q;
                qp[i] += h;
                let mut qm = q;
                qm[i] -= h;
                let fd = (td_loss(loss, &qp, &a, &y, 3, &mut scratch)
                    - td_loss(loss, &qm, &a, &y, 3, &mut scratch))
                    / (2.0 * h);
                assert!(
                    (fd - g[i]).abs() < 1e-7,
                    "{loss:?} i={i} fd={fd} g={}",
                    g[i]
                );
            }
        }
    }

    #[test]
    fn mse_and_huber_values() {
        // errors e = 1.1 and −2.4 (from q at the taken actions minus y)
        let q = [0.0, 1.2, -2.4];
        let a = [1usize, 2];
        let y = [0.1, 0.0];
        let mut g = [0.0; 6];
        let mse = td_loss(
            Loss::Mse,
            &[q[0], q[1], 0.0, 0.0, 0.0, q[2]],
            &a,
            &y,
            3,
            &mut g,
        );
        assert!((mse - (1.1f64.powi(2) + 2.4f64.powi(2)) / 2.0).abs() < 1e-12);
        let hub = td_loss(
            Loss::Huber { delta: 1.0 },
            &[q[0], q[1], 0.0, 0.0, 0.0, q[2]],
            &a,
            &y,
            3,
            &mut g,
        );
        // Huber(1.1) = 1.1 − 0.5, Huber(2.4) = 2.4 − 0.5 (both beyond δ = 1)
        assert!((hub - (0.6 + 1.9) / 2.0).abs() < 1e-12);
        // Huber's slope is bounded by δ/B
        assert!(g.iter().all(|d| d.abs() <= 0.5 + 1e-15));
    }
}
