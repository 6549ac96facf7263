//! The bootstrap against references: the exact distribution for n = 3 enumerated by hand, the
//! enumeration against brute force over index tuples, the Monte Carlo bootstrap against the
//! exact distribution, stratification, equivariance, and determinism.

mod support;

use rand_chacha::rand_core::{RngCore, impls};
use stats::bootstrap::index_below;
use stats::{Aggregate, Bootstrap, Interval, Key, Sample, Strata, exact};
use support::assert_in_band;

fn one(values: &[f64]) -> Strata {
    Strata::from(Sample::from_ordered(values.to_vec()).expect("valid sample"))
}

fn strata(parts: &[(&str, &[f64])]) -> Strata {
    Strata::new(
        parts
            .iter()
            .map(|(n, v)| (*n, Sample::from_ordered(v.to_vec()).expect("valid sample"))),
    )
    .expect("valid strata")
}

/// The exact bootstrap distribution of the mean of 0, 3, 9, enumerated by hand: the 27 equally
/// likely index triples fall into 10 multisets (weights 1 for aaa, bbb, ccc; 6 for abc; 3 for
/// the rest). Means: aaa 0 (1), aab 1 (3), abb 2 (3), aac 3 (3) and bbb 3 (1), abc 4 (6),
/// bbc 5 (3), acc 6 (3), bcc 7 (3), ccc 9 (1).
const HAND_N3: [(f64, f64); 9] = [
    (0.0, 1.0),
    (1.0, 3.0),
    (2.0, 3.0),
    (3.0, 4.0),
    (4.0, 6.0),
    (5.0, 3.0),
    (6.0, 3.0),
    (7.0, 3.0),
    (9.0, 1.0),
];

#[test]
fn exact_distribution_for_n3_matches_hand_enumeration() {
    let x = one(&[0.0, 3.0, 9.0]);
    // for n = 3 the IQM trims nothing, so it is the mean
    for agg in [Aggregate::Mean, Aggregate::Iqm] {
        let dist = exact::aggregate(&x, agg).expect("small");
        let got = dist.atoms();
        assert_eq!(got.len(), HAND_N3.len(), "{agg:?}: {got:?}");
        for (&(v, p), &(hv, hw)) in got.iter().zip(&HAND_N3) {
            assert_eq!(v, hv, "{agg:?}");
            assert!((p - hw / 27.0).abs() < 1e-15, "{agg:?} at {v}: {p}");
        }
    }
}

#[test]
fn monte_carlo_bootstrap_for_n3_matches_the_hand_enumeration() {
    let x = one(&[0.0, 3.0, 9.0]);
    let bs = Bootstrap::default();
    let b = bs.resamples() as f64;
    let reps = bs.aggregate_replicates(&x, Aggregate::Mean, &Key::new(["n3", "mean"]));
    assert_eq!(reps.len(), 10_000);
    for &(v, w) in &HAND_N3 {
        let p = w / 27.0;
        let freq = reps.iter().filter(|&&r| r == v).count() as f64 / b;
        // 5 binomial standard deviations
        let tol = 5.0 * (p * (1.0 - p) / b).sqrt();
        assert!(
            (freq - p).abs() <= tol,
            "P(mean = {v}): {freq} vs {p} ± {tol}"
        );
    }
    assert!(reps.iter().all(|r| HAND_N3.iter().any(|(v, _)| v == r)));
    // 95 %: P(mean = 0) = P(mean = 9) = 1/27 ≈ 3.7 % > 2.5 %, so the interval is [min, max].
    let ci = bs.aggregate(&x, Aggregate::Mean, &Key::new(["n3", "mean"]));
    assert_eq!(
        ci,
        Interval {
            estimate: 4.0,
            lower: 0.0,
            upper: 9.0
        }
    );
    // 80 %: the 10 % quantile is 1 (CDF 1/27 at 0, 4/27 ≈ 14.8 % at 1) and the 90 % quantile
    // is 7 (CDF 23/27 ≈ 85.2 % at 6, 26/27 at 7); the replicate counts sit ≫ 5σ from the
    // order-statistic positions 999.9 and 8999.1, so interpolation sees equal neighbours.
    let ci80 = Bootstrap::new(10_000, 0.8).expect("valid").aggregate(
        &x,
        Aggregate::Mean,
        &Key::new(["n3", "mean"]),
    );
    assert_eq!((ci80.lower, ci80.upper), (1.0, 7.0));
}

/// Brute force: every one of the ∏ nₛ^nₛ index tuples, equally likely.
fn brute_force(samples: &[Vec<f64>], stat: &dyn Fn(&[Vec<f64>]) -> f64) -> Vec<(f64, f64)> {
    let total: usize = samples
        .iter()
        .map(|s| s.len().pow(s.len() as u32))
        .product();
    let mut atoms: Vec<(f64, f64)> = Vec::new();
    for mut code in 0..total {
        let resample: Vec<Vec<f64>> = samples
            .iter()
            .map(|s| {
                (0..s.len())
                    .map(|_| {
                        let i = code % s.len();
                        code /= s.len();
                        s[i]
                    })
                    .collect()
            })
            .collect();
        let v = stat(&resample);
        match atoms.iter_mut().find(|(a, _)| (*a - v).abs() < 1e-12) {
            Some(a) => a.1 += 1.0 / total as f64,
            None => atoms.push((v, 1.0 / total as f64)),
        }
    }
    atoms.sort_by(|a, b| a.0.total_cmp(&b.0));
    atoms
}

fn assert_same_distribution(got: &exact::Distribution, want: &[(f64, f64)], what: &str) {
    assert_eq!(got.atoms().len(), want.len(), "{what}");
    for (&(v, p), &(wv, wp)) in got.atoms().iter().zip(want) {
        assert!(
            (v - wv).abs() < 1e-12 && (p - wp).abs() < 1e-12,
            "{what}: {v} {p} vs {wv} {wp}"
        );
    }
}

/// IQM written out from the definition, independently of the crate.
fn naive_iqm(strata: &[Vec<f64>]) -> f64 {
    let mut all: Vec<f64> = strata.iter().flatten().copied().collect();
    all.sort_by(f64::total_cmp);
    let cut = all.len() / 4;
    let kept = &all[cut..all.len() - cut];
    kept.iter().sum::<f64>() / kept.len() as f64
}

#[test]
fn enumeration_over_multisets_equals_brute_force_over_index_tuples() {
    let x = [vec![0.5, 2.0, 3.25, 7.0]];
    assert_same_distribution(
        &exact::aggregate(&one(&x[0]), Aggregate::Iqm).expect("small"),
        &brute_force(&x, &naive_iqm),
        "IQM, n = 4",
    );
    let two = [vec![1.0, 4.0, 6.0], vec![10.0, 30.0]];
    let mean_of_means = |s: &[Vec<f64>]| {
        s.iter()
            .map(|v| v.iter().sum::<f64>() / v.len() as f64)
            .sum::<f64>()
            / s.len() as f64
    };
    let st = strata(&[("a", &two[0]), ("b", &two[1])]);
    assert_same_distribution(
        &exact::aggregate(&st, Aggregate::Mean).expect("small"),
        &brute_force(&two, &mean_of_means),
        "mean over 2 strata",
    );
    assert_same_distribution(
        &exact::aggregate(&st, Aggregate::Iqm).expect("small"),
        &brute_force(&two, &naive_iqm),
        "IQM over 2 strata",
    );
    // improvement: x and y resampled independently — brute force over both as two "strata"
    let xy = [vec![1.0, 2.0, 5.0], vec![2.0, 3.0]];
    let poi = |s: &[Vec<f64>]| {
        let mut u = 0.0;
        for a in &s[0] {
            for b in &s[1] {
                u += if a > b {
                    1.0
                } else if a == b {
                    0.5
                } else {
                    0.0
                };
            }
        }
        u / (s[0].len() * s[1].len()) as f64
    };
    assert_same_distribution(
        &exact::improvement(&one(&xy[0]), &one(&xy[1])).expect("small"),
        &brute_force(&xy, &poi),
        "probability of improvement",
    );
}

#[test]
fn monte_carlo_intervals_lie_in_the_exact_band() {
    let bs = Bootstrap::default();
    let b = bs.resamples();
    let (lo, hi) = bs.levels();
    let check = |dist: &exact::Distribution, ci: &Interval, what: &str| {
        assert_in_band(dist, ci.lower, lo, b, &format!("{what} lower"));
        assert_in_band(dist, ci.upper, hi, b, &format!("{what} upper"));
    };
    let x = one(&[0.61, 0.72, 0.70, 0.55, 0.81, 0.77, 0.64]);
    for agg in [Aggregate::Mean, Aggregate::Iqm] {
        let ci = bs.aggregate(&x, agg, &Key::new(["n7", agg.name()]));
        check(&exact::aggregate(&x, agg).expect("small"), &ci, agg.name());
    }
    let st = strata(&[
        ("nominal", &[0.78, 0.80, 0.79, 0.83, 0.76]),
        ("malfunction", &[0.61, 0.66, 0.58, 0.70, 0.64]),
    ]);
    for agg in [Aggregate::Mean, Aggregate::Iqm] {
        let ci = bs.aggregate(&st, agg, &Key::new(["2x5", agg.name()]));
        check(&exact::aggregate(&st, agg).expect("small"), &ci, agg.name());
    }
    let y = one(&[0.66, 0.69, 0.58, 0.74, 0.70]);
    let x5 = one(&[0.61, 0.72, 0.70, 0.55, 0.81]);
    let ci = bs
        .improvement(&x5, &y, &Key::new(["poi"]))
        .expect("same strata");
    check(
        &exact::improvement(&x5, &y).expect("small"),
        &ci,
        "improvement",
    );
    let taus = [0.6, 0.7, 0.8];
    let profile = bs
        .profile(&st, &taus, &Key::new(["profile"]))
        .expect("valid");
    for (tau, ci) in taus.iter().zip(&profile) {
        check(
            &exact::profile_at(&st, *tau).expect("small"),
            ci,
            &format!("profile at {tau}"),
        );
    }
}

#[test]
fn resampling_is_stratified() {
    // Every stratified resample keeps 5 zeros and 5 ones, so the mean and the IQM (middle 6 of
    // 0,0,0,0,0,1,1,1,1,1 → 0,0,0,1,1,1) are 0.5 in every replicate; pooled resampling would not.
    let st = strata(&[("a", &[0.0; 5]), ("b", &[1.0; 5])]);
    let bs = Bootstrap::default();
    for agg in [Aggregate::Mean, Aggregate::Iqm] {
        let reps = bs.aggregate_replicates(&st, agg, &Key::new(["strat"]));
        assert!(reps.iter().all(|&r| r == 0.5), "{agg:?}");
        let ci = bs.aggregate(&st, agg, &Key::new(["strat"]));
        assert_eq!((ci.estimate, ci.lower, ci.upper), (0.5, 0.5, 0.5));
    }
}

fn affine(x: &Strata, a: f64, b: f64) -> Strata {
    Strata::new(x.names().iter().zip(x.samples()).map(|(n, v)| {
        let moved: Vec<f64> = v.iter().map(|t| a * t + b).collect();
        (n.clone(), Sample::from_ordered(moved).expect("finite"))
    }))
    .expect("same names")
}

/// `got` is `(a·want + b)` with the ends swapped when `a < 0`, within `tol`.
fn assert_equivariant(got: &Interval, want: &Interval, a: f64, b: f64, tol: f64, what: &str) {
    let map = |t: f64| a * t + b;
    let (lo, hi) = if a > 0.0 {
        (map(want.lower), map(want.upper))
    } else {
        (map(want.upper), map(want.lower))
    };
    for (g, w, end) in [
        (got.estimate, map(want.estimate), "estimate"),
        (got.lower, lo, "lower"),
        (got.upper, hi, "upper"),
    ] {
        assert!(
            (g - w).abs() <= tol,
            "{what} {end} under ({a}, {b}): {g} vs {w}"
        );
    }
}

#[test]
fn estimates_and_intervals_are_translation_and_scale_equivariant() {
    let x = strata(&[
        (
            "nominal",
            &[
                0.781, 0.802, 0.795, 0.833, 0.760, 0.811, 0.790, 0.801, 0.777, 0.820,
            ],
        ),
        (
            "malfunction",
            &[
                0.611, 0.664, 0.583, 0.702, 0.640, 0.655, 0.621, 0.690, 0.633, 0.648,
            ],
        ),
    ]);
    let bs = Bootstrap::default();
    for agg in [Aggregate::Mean, Aggregate::Iqm] {
        let key = Key::new(["equivariance", agg.name()]);
        let base = bs.aggregate(&x, agg, &key);
        // a power of two scales every sum, quotient and interpolation exactly
        let doubled = bs.aggregate(&affine(&x, 2.0, 0.0), agg, &key);
        assert_eq!(doubled.estimate, 2.0 * base.estimate, "{agg:?}");
        assert_eq!(
            (doubled.lower, doubled.upper),
            (2.0 * base.lower, 2.0 * base.upper)
        );
        // otherwise equal up to rounding (a few ulps of the largest magnitude involved)
        for (a, b) in [(1.0, 100.0), (3.7, -12.5), (-1.0, 0.0), (-0.3, 1.0)] {
            let got = bs.aggregate(&affine(&x, a, b), agg, &key);
            let tol = 1e-13 * (a.abs() + b.abs());
            assert_equivariant(&got, &base, a, b, tol, agg.name());
        }
    }

    // P(X > Y) only compares values: a common increasing map leaves every replicate unchanged,
    // a decreasing one maps p to 1 − p.
    let y = strata(&[
        (
            "nominal",
            &[0.79, 0.81, 0.80, 0.80, 0.78, 0.82, 0.80, 0.79, 0.81, 0.80],
        ),
        (
            "malfunction",
            &[0.60, 0.65, 0.66, 0.70, 0.62, 0.63, 0.61, 0.69, 0.64, 0.64],
        ),
    ]);
    let key = Key::new(["equivariance", "poi"]);
    let base = bs.improvement(&x, &y, &key).expect("same strata");
    let up = bs
        .improvement(&affine(&x, 4.0, 0.0), &affine(&y, 4.0, 0.0), &key)
        .expect("same strata");
    assert_eq!(up, base);
    let down = bs
        .improvement(&affine(&x, -1.0, 0.0), &affine(&y, -1.0, 0.0), &key)
        .expect("same strata");
    assert_equivariant(&down, &base, -1.0, 1.0, 1e-14, "improvement");

    // profiles: thresholds mapped with the values give the same fractions
    let taus = [0.6, 0.65, 0.7, 0.8];
    let key = Key::new(["equivariance", "profile"]);
    let base = bs.profile(&x, &taus, &key).expect("valid");
    let moved: Vec<f64> = taus.iter().map(|t| 2.0 * t + 0.5).collect();
    assert_eq!(
        bs.profile(&affine(&x, 2.0, 0.5), &moved, &key)
            .expect("valid"),
        base
    );
}

#[test]
fn identical_samples_give_one_half_and_a_symmetric_distribution() {
    let x = one(&[0.61, 0.72, 0.72, 0.55, 0.81]);
    let bs = Bootstrap::default();
    let ci = bs
        .improvement(&x, &x, &Key::new(["same"]))
        .expect("same strata");
    assert_eq!(ci.estimate, 0.5);
    assert!(ci.lower < 0.5 && 0.5 < ci.upper, "{ci:?}");
    // x and its copy are resampled independently: P and 1 − P are equally likely
    let dist = exact::improvement(&x, &x).expect("small");
    for p in [0.025, 0.1, 0.3] {
        let sum = dist.quantile(p) + dist.quantile(1.0 - p);
        assert!((sum - 1.0).abs() < 1e-12, "quantiles at {p}: sum {sum}");
    }
}

#[test]
fn intervals_are_deterministic_and_follow_the_seed_order() {
    let pairs = [(4, 0.70), (0, 0.61), (3, 0.55), (1, 0.72), (2, 0.64)];
    let a = Strata::from(Sample::from_seeded(pairs).expect("valid"));
    let mut shuffled = pairs;
    shuffled.reverse();
    let b = Strata::from(Sample::from_seeded(shuffled).expect("valid"));
    let bs = Bootstrap::default();
    let key = Key::new(["nominal", "quantum", "support_rate"]);
    let first = bs.aggregate_replicates(&a, Aggregate::Iqm, &key);
    assert_eq!(first, bs.aggregate_replicates(&a, Aggregate::Iqm, &key));
    assert_eq!(first, bs.aggregate_replicates(&b, Aggregate::Iqm, &key));
    let other = bs.aggregate_replicates(
        &a,
        Aggregate::Iqm,
        &Key::new(["nominal", "mlp", "support_rate"]),
    );
    assert_ne!(first, other, "another key draws other resamples");
    // parts are length-prefixed
    assert_ne!(Key::new(["a/b", "c"]), Key::new(["a", "b/c"]));
    assert_ne!(Key::new(["ab"]), Key::new(["a", "b"]));
}

/// A generator that replays fixed words.
struct Replay(Vec<u64>);

impl RngCore for Replay {
    fn next_u32(&mut self) -> u32 {
        self.next_u64() as u32
    }
    fn next_u64(&mut self) -> u64 {
        self.0.remove(0)
    }
    fn fill_bytes(&mut self, dest: &mut [u8]) {
        impls::fill_bytes_via_next(self, dest)
    }
}

#[test]
fn index_draws_are_lemire_multiply_shift_with_rejection() {
    // n = 3: index = ⌊w·3 / 2⁶⁴⌋; a low word (w·3 mod 2⁶⁴) below 2⁶⁴ mod 3 = 1 is rejected.
    let check = |words: &[u64], n: usize, want: usize| {
        let mut rng = Replay(words.to_vec());
        assert_eq!(index_below(&mut rng, n), want, "{words:?} mod {n}");
        assert!(rng.0.is_empty(), "every word consumed");
    };
    check(&[1 << 63], 3, 1); // 3·2⁶³ = 2⁶⁴ + 2⁶³ → 1
    check(&[u64::MAX], 3, 2); // 3·(2⁶⁴ − 1) → high 2, low 2⁶⁴ − 3
    check(&[0, u64::MAX], 3, 2); // w = 0: low 0 < 1, rejected; then as above
    check(&[u64::MAX / 2], 2, 0); // 2·(2⁶³ − 1) < 2⁶⁴ → 0
    check(&[12345], 1, 0);
    // uniform over 0..5 (10⁵ draws, each count within 5σ of 2·10⁴)
    let mut rng = Key::new(["uniform"]).rng();
    let mut counts = [0usize; 5];
    for _ in 0..100_000 {
        counts[index_below(&mut rng, 5)] += 1;
    }
    let sd = (100_000.0f64 * 0.2 * 0.8).sqrt();
    assert!(
        counts
            .iter()
            .all(|&c| (c as f64 - 20_000.0).abs() < 5.0 * sd),
        "{counts:?}"
    );
}

#[test]
fn enumeration_refuses_what_would_take_too_long() {
    // C(25, 13) = 5 200 300 distinct resamples of 13 values, above the 5 000 000 limit
    let x = one(&(0..13).map(f64::from).collect::<Vec<_>>());
    let e = exact::aggregate(&x, Aggregate::Mean).expect_err("too many");
    assert!(e.to_string().contains("exact"), "{e}");
}
