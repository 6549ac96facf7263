//! What a summary pays per cell and metric: a 10 000-resample IQM and mean interval (10 seeds on
//! one scenario, and 2 scenarios × 10 seeds stratified), a probability of improvement (10 vs 10
//! seeds), and a 101-threshold performance profile with intervals (`cargo bench -p stats`).

use divan::black_box;
use stats::{Aggregate, Bootstrap, Key, Sample, Strata};

fn main() {
    divan::main();
}

/// Ten support-rate-like values per stratum, fixed.
fn cell(offset: f64, strata: &[&str]) -> Strata {
    Strata::new(strata.iter().enumerate().map(|(s, name)| {
        let values: Vec<f64> = (0..10)
            .map(|i| offset + 0.01 * ((i * 7 + s * 3) % 10) as f64)
            .collect();
        (*name, Sample::from_ordered(values).expect("finite"))
    }))
    .expect("distinct names")
}

#[divan::bench(args = [Aggregate::Mean, Aggregate::Iqm])]
fn interval_10_seeds(agg: Aggregate) -> stats::Interval {
    let x = cell(0.75, &["nominal"]);
    Bootstrap::default().aggregate(black_box(&x), agg, &Key::new(["bench", agg.name()]))
}

#[divan::bench(args = [Aggregate::Mean, Aggregate::Iqm])]
fn interval_2x10_stratified(agg: Aggregate) -> stats::Interval {
    let x = cell(0.75, &["malfunction", "nominal"]);
    Bootstrap::default().aggregate(black_box(&x), agg, &Key::new(["bench", agg.name()]))
}

#[divan::bench]
fn improvement_10_vs_10() -> stats::Interval {
    let (x, y) = (cell(0.75, &["nominal"]), cell(0.76, &["nominal"]));
    Bootstrap::default()
        .improvement(black_box(&x), black_box(&y), &Key::new(["bench", "poi"]))
        .expect("same strata")
}

#[divan::bench]
fn profile_101_thresholds() -> Vec<stats::Interval> {
    let x = cell(0.75, &["nominal"]);
    let taus: Vec<f64> = (0..=100).map(|i| i as f64 / 100.0).collect();
    Bootstrap::default()
        .profile(black_box(&x), &taus, &Key::new(["bench", "profile"]))
        .expect("finite thresholds")
}
