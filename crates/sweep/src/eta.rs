//! The time-left estimate of a running sweep ([`crate::SweepStatus::eta_seconds`]).

use crate::Job;
use std::collections::BTreeMap;
use std::path::Path;

/// The time-left estimate of [`crate::SweepStatus::eta_seconds`].
pub(crate) struct Eta {
    /// (scenario, policy) of each selected job, and whether it has settled.
    kinds: Vec<(String, String)>,
    settled: Vec<bool>,
    /// Measured wall seconds per (scenario, policy): sum and count.
    measured: BTreeMap<(String, String), (f64, usize)>,
    workers: usize,
}

impl Eta {
    /// Seeded with the finished runs already in `out` (`timing.csv`).
    pub(crate) fn measured_in(out: &Path, jobs: &[&Job], workers: usize) -> Eta {
        let kinds = jobs
            .iter()
            .map(|j| (j.scenario.clone(), j.policy.name().to_string()))
            .collect();
        let mut eta = Eta::new(kinds, workers);
        for kind in eta.kinds.clone() {
            if let Some(s) = crate::plan::measured_seconds(out, &kind.0, &kind.1) {
                eta.measured.insert(kind, (s, 1));
            }
        }
        eta
    }

    fn new(kinds: Vec<(String, String)>, workers: usize) -> Eta {
        Eta {
            settled: vec![false; kinds.len()],
            kinds,
            measured: BTreeMap::new(),
            workers: workers.max(1),
        }
    }

    /// Job `i` settled (finished in `seconds`, or skipped, interrupted, failed: `None`).
    pub(crate) fn settle(&mut self, i: usize, seconds: Option<f64>) -> crate::SweepStatus {
        if let Some(flag) = self.settled.get_mut(i) {
            *flag = true;
        }
        if let (Some(s), Some(kind)) = (seconds, self.kinds.get(i)) {
            let e = self.measured.entry(kind.clone()).or_insert((0.0, 0));
            e.0 += s;
            e.1 += 1;
        }
        crate::SweepStatus {
            settled: self.settled.iter().filter(|&&s| s).count(),
            total: self.kinds.len(),
            eta_seconds: self.seconds_left(),
        }
    }

    fn seconds_left(&self) -> Option<f64> {
        let means: BTreeMap<&(String, String), f64> = self
            .measured
            .iter()
            .map(|(k, (sum, n))| (k, sum / *n as f64))
            .collect();
        if means.is_empty() {
            return None;
        }
        let fallback = means.values().sum::<f64>() / means.len() as f64;
        let left: f64 = self
            .kinds
            .iter()
            .zip(&self.settled)
            .filter(|(_, settled)| !**settled)
            .map(|(k, _)| means.get(k).copied().unwrap_or(fallback))
            .sum();
        Some(left / self.workers as f64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eta_prices_each_unsettled_run_at_its_kinds_mean() {
        let kind = |p: &str| ("n".to_string(), p.to_string());
        let mut eta = Eta::new(
            vec![kind("quantum"), kind("quantum"), kind("mlp"), kind("mlp")],
            2,
        );
        assert_eq!(eta.seconds_left(), None);
        // quantum measured at 10 s; the unmeasured mlp runs borrow the mean of measured kinds
        let s = eta.settle(0, Some(10.0));
        assert_eq!(
            (s.settled, s.total, s.eta_seconds),
            (1, 4, Some((10.0 + 2.0 * 10.0) / 2.0))
        );
        // mlp measured at 30 s: one quantum and one mlp run left, over two workers
        assert_eq!(
            eta.settle(2, Some(30.0)).eta_seconds,
            Some((10.0 + 30.0) / 2.0)
        );
        // a skipped run settles without a measurement
        assert_eq!(eta.settle(1, None).eta_seconds, Some(30.0 / 2.0));
        assert_eq!(eta.settle(3, Some(50.0)).eta_seconds, Some(0.0));
    }
}
