//! Point estimates on hand-computed cases (the arithmetic is in the comments), input
//! validation, and the typed errors.

use stats::{
    Aggregate, Bootstrap, Key, Sample, StatsError, Strata, iqm, mean, performance_profile,
    probability_of_improvement,
};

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

#[test]
fn iqm_has_scipy_trim_mean_quarter_semantics() {
    // scipy.stats.trim_mean(x, 0.25): cut int(0.25·n) values at each end of the sorted list.
    // Each expected value is the arithmetic in its comment (scipy 1.17.1 gives the same).
    let check = |x: &[f64], want: f64| {
        assert_eq!(iqm(x), Some(want), "{x:?}");
        assert_eq!(Aggregate::Iqm.of(&one(x)), want, "{x:?}");
    };
    check(&[7.0], 7.0); // n = 1: cut 0
    check(&[1.0, 3.0], 2.0); // n = 2: cut 0
    check(&[9.0, 0.0, 3.0], 4.0); // n = 3: cut 0, (0 + 3 + 9)/3
    check(&[4.0, 1.0, 3.0, 2.0], 2.5); // n = 4: cut 1, (2 + 3)/2
    check(&[5.0, 1.0, 4.0, 2.0, 3.0], 3.0); // n = 5: middle 3, (2 + 3 + 4)/3
    check(&[0.0, 60.0, 1.0, 2.0, 3.0, 4.0, 5.0], 3.0); // n = 7: cut 1, (1 + … + 5)/5
    check(&[8.0, 1.0, 7.0, 2.0, 6.0, 3.0, 5.0, 4.0], 4.5); // n = 8: cut 2, (3 + 4 + 5 + 6)/4
    // n = 10: middle 6 of −100, 1, 1, 2, 2, 3, 3, 4, 4, 100 → (1 + 2 + 2 + 3 + 3 + 4)/6
    check(
        &[100.0, -100.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0],
        2.5,
    );
    assert_eq!(iqm(&[]), None);
    assert_eq!(mean(&[]), None);
    assert_eq!(mean(&[1.0, 2.0, 6.0]), Some(3.0));
}

#[test]
fn aggregates_over_strata() {
    // A: 1, 2, 3 (mean 2); B: 10, 20 (mean 15).
    let x = strata(&[("b", &[10.0, 20.0]), ("a", &[1.0, 2.0, 3.0])]);
    assert_eq!(x.names(), ["a", "b"], "sorted by name");
    // mean of the stratum means (rliable.metrics.aggregate_mean): (2 + 15)/2, not 36/5
    assert_eq!(Aggregate::Mean.of(&x), 8.5);
    // IQM of the pooled values 1, 2, 3, 10, 20: cut 1 → (2 + 3 + 10)/3
    assert_eq!(Aggregate::Iqm.of(&x), 5.0);
}

#[test]
fn probability_of_improvement_by_hand() {
    let check = |x: &Strata, y: &Strata, want: f64| {
        assert_eq!(probability_of_improvement(x, y), Ok(want), "{x:?} > {y:?}");
    };
    // x = 1, 2, 3 vs y = 2, 2, 4: 1 beats none; 2 ties two (½ + ½); 3 beats two → 3 of 9 pairs
    check(&one(&[1.0, 2.0, 3.0]), &one(&[2.0, 2.0, 4.0]), 3.0 / 9.0);
    // the other way: 2 beats 1 and ties 2 (1.5, twice); 4 beats all three → 6 of 9
    check(&one(&[2.0, 2.0, 4.0]), &one(&[1.0, 2.0, 3.0]), 6.0 / 9.0);
    // all pairs tied
    check(&one(&[2.0, 2.0]), &one(&[2.0]), 0.5);
    // per stratum, then averaged: A: 1, 2 vs 0, 3 → 2 of 4; B: 5 vs 4 → 1; (0.5 + 1)/2
    check(
        &strata(&[("A", &[1.0, 2.0]), ("B", &[5.0])]),
        &strata(&[("A", &[0.0, 3.0]), ("B", &[4.0])]),
        0.75,
    );
    // unequal sizes: 3 vs 1, 2, 4, 5 → 2 of 4
    check(&one(&[3.0]), &one(&[1.0, 2.0, 4.0, 5.0]), 0.5);
}

#[test]
fn identical_samples_give_one_half() {
    for x in [
        &[0.3][..],
        &[1.0, 1.0, 2.0],
        &[1.0, 2.0, 3.0, 4.0, 5.0],
        &[0.7, 0.7, 0.7, 0.1, 0.9, 0.9],
    ] {
        assert_eq!(
            probability_of_improvement(&one(x), &one(x)),
            Ok(0.5),
            "{x:?}"
        );
    }
}

#[test]
fn performance_profile_by_hand() {
    // values 0.1, 0.5, 0.5, 0.9, fraction strictly above each threshold
    let x = one(&[0.5, 0.1, 0.9, 0.5]);
    let taus = [0.0, 0.1, 0.5, 0.7, 0.9, 1.0];
    let want = [1.0, 0.75, 0.25, 0.25, 0.0, 0.0];
    assert_eq!(performance_profile(&x, &taus), Ok(want.to_vec()));
    // pooled over strata: A = 0, 1; B = 1, 1, 1 → above 0.5: 4 of 5
    let s = strata(&[("A", &[0.0, 1.0]), ("B", &[1.0, 1.0, 1.0])]);
    assert_eq!(performance_profile(&s, &[0.5]), Ok(vec![0.8]));
}

#[test]
fn samples_are_sorted_by_seed() {
    let s = Sample::from_seeded([(2, 0.3), (0, 0.1), (7, 0.4), (1, 0.2)]).expect("valid");
    assert_eq!(s.values(), [0.1, 0.2, 0.3, 0.4]);
    assert_eq!(s.len(), 4);
    assert!(!s.is_empty());
}

#[test]
fn bad_input_is_a_typed_error_with_a_clear_message() {
    let check = |got: StatsError, want: StatsError, words: &[&str]| {
        assert_eq!(got, want);
        let msg = got.to_string();
        for w in words {
            assert!(msg.contains(w), "`{msg}` lacks `{w}`");
        }
    };
    let err = |r: Result<Sample, StatsError>| r.expect_err("must be rejected");
    check(
        err(Sample::from_seeded([])),
        StatsError::EmptySample,
        &["empty"],
    );
    check(
        err(Sample::from_seeded([(3, 0.1), (3, 0.2)])),
        StatsError::DuplicateSeed(3),
        &["seed 3", "twice"],
    );
    let nan = err(Sample::from_seeded([(0, 0.1), (5, f64::NAN)]));
    assert!(
        matches!(nan, StatsError::NonFiniteSeed { seed: 5, .. }),
        "{nan:?}"
    );
    assert!(nan.to_string().contains("seed 5"), "{nan}");
    check(
        err(Sample::from_ordered(vec![0.0, f64::INFINITY])),
        StatsError::NonFiniteValue {
            index: 1,
            value: f64::INFINITY,
        },
        &["#1", "inf"],
    );
    check(
        err(Sample::from_ordered(Vec::new())),
        StatsError::EmptySample,
        &["empty"],
    );

    let s = || Sample::from_ordered(vec![1.0]).expect("valid");
    check(
        Strata::new(Vec::<(String, Sample)>::new()).expect_err("no strata"),
        StatsError::NoStrata,
        &["no stratum"],
    );
    check(
        Strata::new([("nominal", s()), ("nominal", s())]).expect_err("twice"),
        StatsError::DuplicateStratum("nominal".into()),
        &["nominal", "twice"],
    );
    let a = Strata::new([("nominal", s())]).expect("valid");
    let b = Strata::new([("malfunction", s())]).expect("valid");
    let differ = StatsError::StrataDiffer {
        x: vec!["nominal".into()],
        y: vec!["malfunction".into()],
    };
    check(
        probability_of_improvement(&a, &b).expect_err("differ"),
        differ.clone(),
        &["nominal", "malfunction"],
    );
    let bs = Bootstrap::default();
    let key = Key::new(["k"]);
    assert_eq!(bs.improvement(&a, &b, &key), Err(differ.clone()));
    assert_eq!(stats::exact::improvement(&a, &b), Err(differ));

    check(
        Bootstrap::new(1, 0.95).expect_err("one resample"),
        StatsError::Resamples(1),
        &["1 bootstrap resamples"],
    );
    for c in [0.0, 1.0, f64::NAN, 95.0] {
        let e = Bootstrap::new(100, c).expect_err("bad level");
        assert!(matches!(e, StatsError::Confidence(_)), "{c}: {e:?}");
    }
    let e = performance_profile(&a, &[0.5, f64::NAN]).expect_err("NaN threshold");
    assert!(matches!(e, StatsError::Threshold(t) if t.is_nan()), "{e:?}");
    assert!(e.to_string().contains("threshold NaN"), "{e}");
    assert!(bs.profile(&a, &[f64::INFINITY], &key).is_err());
}

#[test]
fn quantiles_interpolate_like_numpy_percentile() {
    // np.percentile([1, 2, 4, 8], q): position 3·q/100 between order statistics
    let x = [1.0, 2.0, 4.0, 8.0];
    for (p, want) in [
        (0.0, 1.0),
        (1.0 / 3.0, 2.0), // position 1
        (0.5, 3.0),       // position 1.5: 2 + 0.5·(4 − 2)
        (0.75, 5.0),      // position 2.25: 4 + 0.25·(8 − 4)
        (1.0, 8.0),
        (1.5, 8.0), // clamped
    ] {
        let got = stats::quantile_sorted(&x, p).expect("values");
        assert!((got - want).abs() < 1e-15, "p = {p}: {got}");
    }
    assert_eq!(stats::quantile_sorted(&[], 0.5), None);
    assert_eq!(stats::quantile_sorted(&[7.0], 0.9), Some(7.0));
}
