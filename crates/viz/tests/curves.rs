//! Figure 5: smoothing and seed statistics against naive/closed forms, and the PNG itself.

use viz::curves::{Metric, aggregate, curves_image, policy_colour};
use viz::synthetic::policy_curves;
use viz::{
    CurveOptions, EpochPoint, PolicyCurves, ReferenceLevel, RgbImage, RunCurve, VizError,
    curves_png, mean_std, moving_average,
};

/// The definition, written the slow way: mean of values[i - w/2 ..= i + (w-1)/2] ∩ [0, n).
fn naive_moving_average(v: &[f64], w: usize) -> Vec<f64> {
    let w = w.max(1) as isize;
    (0..v.len() as isize)
        .map(|i| {
            let window: Vec<f64> = (i - w / 2..=i + (w - 1) / 2)
                .filter(|&j| j >= 0 && j < v.len() as isize)
                .map(|j| v[j as usize])
                .collect();
            window.iter().sum::<f64>() / window.len() as f64
        })
        .collect()
}

#[test]
fn moving_average_matches_its_definition() {
    let values: Vec<f64> = (0..37)
        .map(|i| ((i * 7919) % 101) as f64 / 10.0 - 3.0)
        .collect();
    for n in [0usize, 1, 2, 5, 19, 20, 21, 37] {
        for w in [0usize, 1, 2, 3, 4, 7, 20, 21, 50] {
            let got = moving_average(&values[..n], w);
            let want = naive_moving_average(&values[..n], w);
            assert_eq!(got.len(), n);
            for (g, e) in got.iter().zip(&want) {
                assert!((g - e).abs() < 1e-12, "n={n} w={w}: {g} vs {e}");
            }
        }
    }
}

#[test]
fn moving_average_hand_cases() {
    let check = |v: &[f64], w, want: &[f64]| assert_eq!(moving_average(v, w), want, "{v:?}, w={w}");
    // Window 3 over 1..5: edges average two samples, e.g. (1+2)/2 = 1.5.
    check(&[1.0, 2.0, 3.0, 4.0, 5.0], 3, &[1.5, 2.0, 3.0, 4.0, 4.5]);
    // Window 2: sample i averages i-1 and i, the first has only itself.
    check(&[2.0, 4.0, 6.0], 2, &[2.0, 3.0, 5.0]);
    check(&[3.0, 3.0, 3.0, 3.0], 20, &[3.0, 3.0, 3.0, 3.0]);
    check(&[], 20, &[]);
}

#[test]
fn mean_and_sample_std_closed_forms() {
    // Σ(x-5)² = 32 over 8 values, so the sample variance is 32/7.
    let (m, s) = mean_std(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]).expect("non-empty");
    assert_eq!(m, 5.0);
    assert!((s.expect("two or more") - (32.0f64 / 7.0).sqrt()).abs() < 1e-12);
    assert_eq!(mean_std(&[3.5]), Some((3.5, None)));
    assert_eq!(mean_std(&[]), None);
}

fn run(seed: u64, train: &[(usize, f64)]) -> RunCurve {
    let train = train
        .iter()
        .map(|&(epoch, v)| EpochPoint {
            epoch,
            reward: 10.0 * v,
            support_rate: v,
            qos: v / 2.0,
        })
        .collect();
    RunCurve {
        seed,
        train,
        eval: vec![],
    }
}

#[test]
fn aggregate_smooths_each_seed_then_reduces_over_seeds() {
    // Seed 0 lacks epoch 2; epochs arrive out of order and are sorted first.
    let runs = [
        run(0, &[(1, 0.4), (0, 0.2)]),
        run(1, &[(0, 0.4), (1, 0.6), (2, 0.8)]),
    ];
    let agg = aggregate(&runs, Metric::SupportRate, 1, false);
    let got: Vec<(usize, f64, usize)> = agg.iter().map(|a| (a.epoch, a.mean, a.n)).collect();
    let want = [(0, 0.30000000000000004, 2), (1, 0.5, 2), (2, 0.8, 1)];
    for (g, w) in got.iter().zip(&want) {
        assert_eq!((g.0, g.2), (w.0, w.2));
        assert!((g.1 - w.1).abs() < 1e-12, "{g:?} vs {w:?}");
    }
    // Sample std of {0.2, 0.4} is 0.1·√2; one seed has none.
    assert!((agg[0].std.expect("two seeds") - 0.1 * 2f64.sqrt()).abs() < 1e-12);
    assert_eq!(agg[2].std, None);
    // Window 2 on seed 1: [0.4, 0.5, 0.7]; on seed 0: [0.2, 0.3] -> means 0.3, 0.4, 0.7.
    let smoothed = aggregate(&runs, Metric::SupportRate, 2, false);
    for (a, w) in smoothed.iter().zip([0.3, 0.4, 0.7]) {
        assert!((a.mean - w).abs() < 1e-12, "{a:?} vs {w}");
    }
    let reward = aggregate(&runs, Metric::Reward, 1, false);
    assert!((reward[1].mean - 5.0).abs() < 1e-12);
}

fn count_colour(img: &RgbImage, c: (u8, u8, u8)) -> usize {
    img.pixels
        .chunks(3)
        .filter(|p| (p[0], p[1], p[2]) == c)
        .count()
}

#[test]
fn curves_png_draws_every_policy_band_and_reference() {
    let dir = tempfile::tempdir().expect("tmp");
    let series = [
        policy_curves("quantum", 3, 120, 10, 0.85, 1),
        policy_curves("mlp", 3, 120, 10, 0.7, 2),
    ];
    let refs = [ReferenceLevel {
        label: "random".into(),
        reward: 5.0,
        support_rate: 0.2,
        qos: 0.15,
    }];
    let opts = CurveOptions {
        smoothing_window: 20,
        width: 1200,
        height: 420,
    };
    let path = dir.path().join("curves-nominal.png");
    curves_png(&path, "nominal", &series, &refs, &opts).expect("draw");
    let img = RgbImage::from_png(&std::fs::read(&path).expect("read")).expect("decode");
    assert_eq!((img.width, img.height), (1200, 420));
    assert_eq!(
        img,
        curves_image("nominal", &series, &refs, &opts).expect("again"),
        "not deterministic"
    );
    let blue = policy_colour("quantum", 0);
    let red = policy_colour("mlp", 1);
    assert!(
        count_colour(&img, (blue.0, blue.1, blue.2)) > 500,
        "quantum line missing"
    );
    assert!(
        count_colour(&img, (red.0, red.1, red.2)) > 500,
        "mlp line missing"
    );
    // The first reference is drawn in (90, 90, 90); dashed, in three panels.
    assert!(
        count_colour(&img, (90, 90, 90)) > 300,
        "reference level missing"
    );
    // Without references that colour is (almost) absent: the count above came from them.
    let bare = curves_image("nominal", &series, &[], &opts).expect("bare");
    assert!(count_colour(&bare, (90, 90, 90)) < 50);
    // The band: a translucent tint of the policy colour must appear somewhere.
    let one_seed = [policy_curves("quantum", 1, 120, 10, 0.85, 1)];
    let banded = curves_image("t", &series[..1], &[], &opts).expect("banded");
    let unbanded = curves_image("t", &one_seed, &[], &opts).expect("one seed");
    let tinted = |img: &RgbImage| {
        img.pixels
            .chunks(3)
            .filter(|p| p[2] > 200 && p[0] > 180 && p[0] < 240 && p[1] > 190 && p[1] < 240)
            .count()
    };
    assert!(
        tinted(&banded) > tinted(&unbanded) + 1000,
        "no ±1 sd band with 3 seeds"
    );
}

#[test]
fn curves_errors_are_typed() {
    let opts = CurveOptions::default();
    let empty = [PolicyCurves {
        policy: "quantum".into(),
        runs: vec![],
    }];
    assert!(matches!(
        curves_image("x", &empty, &[], &opts),
        Err(VizError::InvalidInput(_))
    ));
    assert!(matches!(
        curves_image("x", &[], &[], &opts),
        Err(VizError::InvalidInput(_))
    ));
    let small = CurveOptions {
        width: 10,
        ..CurveOptions::default()
    };
    let series = [policy_curves("mlp", 2, 10, 5, 0.5, 0)];
    assert!(matches!(
        curves_image("x", &series, &[], &small),
        Err(VizError::InvalidInput(_))
    ));
    // A single epoch and NaN values still draw.
    let odd = [PolicyCurves {
        policy: "quantum".into(),
        runs: vec![RunCurve {
            seed: 0,
            train: vec![EpochPoint {
                epoch: 3,
                reward: f64::NAN,
                support_rate: 0.5,
                qos: 0.4,
            }],
            eval: vec![],
        }],
    }];
    assert!(curves_image("x", &odd, &[], &opts).is_ok());
}
