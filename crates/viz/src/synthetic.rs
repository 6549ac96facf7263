//! A small deterministic generator of plausible episode records, for tests, benchmarks and
//! examples that must not depend on the simulator: drones drift towards the hotspots, users
//! wander around them, a user is served by the nearest alive drone within the coverage
//! radius, and drone `fail_drone` (if any) fails at step `fail_at`.

use drone_env::{ACTION_COUNT, EpisodeRecord, Frame, ObservationLayout, StepMetrics, WorldInfo};
use trainer::{Decision, DecisionRecord, ValueKind};

/// Parameters of [`episode`].
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticSpec {
    /// Number of drones.
    pub n_drones: usize,
    /// Number of users.
    pub n_users: usize,
    /// Last step `T` (the record has `T + 1` frames).
    pub t_max: usize,
    /// Seed of the internal SplitMix64 stream.
    pub seed: u64,
    /// `Some((drone, step))`: that drone fails at that step.
    pub failure: Option<(usize, usize)>,
}

impl Default for SyntheticSpec {
    fn default() -> Self {
        SyntheticSpec {
            n_drones: 4,
            n_users: 40,
            t_max: 40,
            seed: 7,
            failure: Some((1, 20)),
        }
    }
}

struct SplitMix(u64);
impl SplitMix {
    fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Generate an episode record (deterministic in `spec`).
pub fn episode(spec: &SyntheticSpec) -> EpisodeRecord {
    let area = 100.0;
    let radius = 18.0;
    let mut rng = SplitMix(spec.seed);
    let hotspots: Vec<[f64; 2]> = (0..3)
        .map(|_| [15.0 + 70.0 * rng.next_f64(), 15.0 + 70.0 * rng.next_f64()])
        .collect();
    let mut users: Vec<[f64; 2]> = (0..spec.n_users)
        .map(|m| {
            let h = hotspots[m % hotspots.len()];
            [
                (h[0] + 24.0 * (rng.next_f64() - 0.5)).clamp(0.0, area),
                (h[1] + 24.0 * (rng.next_f64() - 0.5)).clamp(0.0, area),
            ]
        })
        .collect();
    let mut drones: Vec<[f64; 2]> = (0..spec.n_drones)
        .map(|i| [8.0 + 6.0 * i as f64, 8.0])
        .collect();
    let mut alive = vec![true; spec.n_drones];
    let mut frames = Vec::with_capacity(spec.t_max + 1);
    for t in 0..=spec.t_max {
        let mut newly_failed = Vec::new();
        let mut actions = vec![None; spec.n_drones];
        if t > 0 {
            if let Some((d, at)) = spec.failure
                && at == t
                && d < spec.n_drones
                && alive[d]
            {
                alive[d] = false;
                newly_failed.push(d);
            }
            for (i, p) in drones.iter_mut().enumerate() {
                if !alive[i] {
                    continue;
                }
                let target = hotspots[i % hotspots.len()];
                let (dx, dy) = (target[0] - p[0], target[1] - p[1]);
                let a = if dx.abs() > dy.abs() {
                    if dx > 0.0 { 1 } else { 3 }
                } else if dy > 0.0 {
                    0
                } else {
                    2
                };
                actions[i] = Some(a);
                let step = 3.0;
                p[0] = (p[0]
                    + step * dx.signum() * (dx.abs() > 1.0) as u8 as f64
                    + 2.0 * (rng.next_f64() - 0.5))
                    .clamp(0.0, area);
                p[1] = (p[1]
                    + step * dy.signum() * (dy.abs() > 1.0) as u8 as f64
                    + 2.0 * (rng.next_f64() - 0.5))
                    .clamp(0.0, area);
            }
            for u in users.iter_mut() {
                u[0] = (u[0] + 1.5 * (rng.next_f64() - 0.5)).clamp(0.0, area);
                u[1] = (u[1] + 1.5 * (rng.next_f64() - 0.5)).clamp(0.0, area);
            }
        }
        let serving: Vec<Option<usize>> = users
            .iter()
            .map(|u| {
                (0..spec.n_drones)
                    .filter(|&i| alive[i])
                    .map(|i| (i, (drones[i][0] - u[0]).hypot(drones[i][1] - u[1])))
                    .filter(|&(_, d)| d <= radius)
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map(|(i, _)| i)
            })
            .collect();
        let served = serving.iter().flatten().count();
        let support = if spec.n_users == 0 {
            0.0
        } else {
            served as f64 / spec.n_users as f64
        };
        let qos = 0.8 * support;
        let rewards = if t == 0 {
            vec![0.0; spec.n_drones]
        } else {
            alive.iter().map(|&a| if a { qos } else { 0.0 }).collect()
        };
        frames.push(Frame {
            t,
            drones: drones.clone(),
            users: users.clone(),
            actions,
            serving,
            alive: alive.clone(),
            newly_failed,
            rewards,
            metrics: StepMetrics {
                support_rate: support,
                qos,
                served_qos: if served > 0 { 0.8 } else { 0.0 },
                mean_rate_gbps: 1.0,
                coverage_overlap: 0,
            },
        });
    }
    EpisodeRecord {
        world: WorldInfo {
            area_m: area,
            altitude_m: 50.0,
            coverage_radius_m: radius,
            hotspots,
            n_drones: spec.n_drones,
            n_users: spec.n_users,
        },
        seed: Some(spec.seed),
        frames,
    }
}

/// Synthetic decisions for `record` (deterministic in `seed`): at every step, for every drone
/// alive before it, an observation row of the environment's width in `[0, 1)`, a readout in
/// `[−1, 1)` and random values under which the recorded action (the arg-max when the frame
/// records none, as for a drone failing at that step) is the greedy one; probabilities sum to 1.
pub fn decisions(record: &EpisodeRecord, values: ValueKind, seed: u64) -> DecisionRecord {
    let mut rng = SplitMix(seed);
    let n = record.world.n_drones;
    let obs_dim = ObservationLayout::of(n).served + 1;
    let mut out = DecisionRecord::new(values);
    for pair in record.frames.windows(2) {
        let (before, after) = (&pair[0], &pair[1]);
        let step = (0..n)
            .filter(|&i| before.alive[i])
            .map(|i| {
                let obs: Vec<f64> = (0..obs_dim).map(|_| rng.next_f64()).collect();
                let readout: Vec<f64> = (0..ACTION_COUNT)
                    .map(|_| 2.0 * rng.next_f64() - 1.0)
                    .collect();
                let mut v: Vec<f64> = (0..ACTION_COUNT).map(|_| rng.next_f64()).collect();
                let action = after.actions[i].unwrap_or(0) % ACTION_COUNT;
                v[action] = 1.0 + rng.next_f64();
                if values == ValueKind::Probabilities {
                    let sum: f64 = v.iter().sum();
                    v.iter_mut().for_each(|x| *x /= sum);
                } else {
                    v.iter_mut().for_each(|x| *x = 3.0 * *x - 2.0);
                }
                Decision::new(i, &obs, &v, &readout, action)
            })
            .collect();
        out.steps.push(step);
    }
    out
}

/// Synthetic learning curves of one policy: `n_seeds` runs of `epochs` epochs rising
/// towards `plateau` (support rate) with seed-dependent noise, evaluated every
/// `eval_every` epochs. Deterministic in the arguments.
pub fn policy_curves(
    policy: &str,
    n_seeds: usize,
    epochs: usize,
    eval_every: usize,
    plateau: f64,
    seed: u64,
) -> crate::PolicyCurves {
    let runs = (0..n_seeds as u64)
        .map(|s| {
            let mut rng = SplitMix(seed.wrapping_mul(1000).wrapping_add(s));
            let rate = 0.02 + 0.02 * rng.next_f64();
            let point = |rng: &mut SplitMix, e: usize, noise: f64| {
                let base = plateau * (1.0 - libm::exp(-(rate) * e as f64));
                let support = (base + noise * (rng.next_f64() - 0.5)).clamp(0.0, 1.0);
                let qos = (0.8 * support + 0.5 * noise * (rng.next_f64() - 0.5)).clamp(0.0, 1.0);
                crate::EpochPoint {
                    epoch: e,
                    reward: 40.0 * qos,
                    support_rate: support,
                    qos,
                }
            };
            let train = (0..epochs).map(|e| point(&mut rng, e, 0.25)).collect();
            let eval = (0..epochs)
                .step_by(eval_every.max(1))
                .map(|e| point(&mut rng, e, 0.05))
                .collect();
            crate::RunCurve {
                seed: s,
                train,
                eval,
            }
        })
        .collect();
    crate::PolicyCurves {
        policy: policy.to_string(),
        runs,
    }
}
