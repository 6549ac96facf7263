//! Agreement with the Python `rliable` library (Agarwal et al., NeurIPS 2021) on fixed arrays.
//!
//! Point estimates must be equal to the last bit. The arrays are multiples of 1/256, so every
//! sum is exact and numpy's pairwise summation, scipy's partition order and this crate's
//! left-to-right sums give the same bits; one array of ordinary decimals checks the point
//! estimates to 1e-15 relative, the difference summation order can make.
//!
//! Interval ends are Monte Carlo estimates on both sides (numpy's global `RandomState` there,
//! seeded ChaCha8 here), 10 000 resamples each, so they cannot be equal. The tolerance is
//! principled: for these small arrays the exact bootstrap distribution is enumerated
//! ([`stats::exact`]), and both libraries' ends must lie between its quantiles at levels α ∓ ε,
//! with ε from Bernstein's inequality at failure probability 10⁻⁶ (see
//! `support::level_tolerance`; ε ≈ 0.013 at α = 0.025). Both inside one band means they agree
//! within its width, and neither is biased beyond Monte Carlo error.
//!
//! Runs a Python with `rliable` (`$QMDRL_PYTHON`, `.venv/bin/python` or `python3`); skips with a
//! message when there is none, fails when `CI=true`.

mod support;

use serde_json::{Value, json};
use stats::{Aggregate, Bootstrap, Interval, Key, Sample, Strata, exact};
use std::collections::BTreeMap;
use support::assert_in_band;

const SCRIPT: &str = r#"
import sys, json
import numpy as np
from rliable import library as rly, metrics

case = json.load(sys.stdin)
reps = case["reps"]
out = {}

def matrix(strata):
    # rliable's layout: runs x tasks, one column per stratum
    return np.array(strata, dtype=float).T

def triple(point, ci):
    return [float(np.asarray(point).ravel()[0]), float(ci[0, 0]), float(ci[1, 0])]

for name, strata in case["aggregates"].items():
    m = matrix(strata)
    for agg, f in [("iqm", metrics.aggregate_iqm), ("mean", metrics.aggregate_mean)]:
        np.random.seed(0)  # rliable's bootstrap draws from numpy's global generator
        points, cis = rly.get_interval_estimates(
            {"c": m}, lambda s: np.array([f(s)]), reps=reps)
        out[name + "/" + agg] = triple(points["c"], cis["c"])

for name, (xs, ys) in case["improvements"].items():
    np.random.seed(0)
    points, cis = rly.get_interval_estimates(
        {"c": [matrix(xs), matrix(ys)]},
        lambda x, y: np.array([metrics.probability_of_improvement(x, y)]), reps=reps)
    out[name + "/poi"] = triple(points["c"], cis["c"])

for name, p in case["profiles"].items():
    np.random.seed(0)
    profiles, cis = rly.create_performance_profile(
        {"c": matrix(p["strata"])}, p["taus"], reps=reps)
    out[name + "/profile"] = [[float(v) for v in profiles["c"]],
                              [float(v) for v in cis["c"][0]],
                              [float(v) for v in cis["c"][1]]]

for name, strata in case["points"].items():
    m = matrix(strata)
    out[name + "/iqm"] = float(metrics.aggregate_iqm(m))
    out[name + "/mean"] = float(metrics.aggregate_mean(m))

print(json.dumps(out))
"#;

/// Multiples of 1/256 (support rates of about 0.6–0.83).
fn dyadic(ks: &[u32]) -> Vec<f64> {
    ks.iter().map(|&k| f64::from(k) / 256.0).collect()
}

fn strata(parts: &[(&str, Vec<f64>)]) -> Strata {
    Strata::new(
        parts
            .iter()
            .map(|(n, v)| (*n, Sample::from_ordered(v.clone()).expect("valid sample"))),
    )
    .expect("valid strata")
}

fn as_json(x: &Strata) -> Value {
    json!(x.samples())
}

fn run_rliable(case: &Value) -> Option<BTreeMap<String, Value>> {
    let python = support::python_with_rliable()?;
    let dir = tempfile::tempdir().expect("temp dir");
    let script = dir.path().join("rliable_case.py");
    std::fs::write(&script, SCRIPT).expect("write the script");
    let mut child = std::process::Command::new(&python)
        .arg(&script)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("start python");
    {
        use std::io::Write;
        let mut stdin = child.stdin.take().expect("stdin");
        stdin
            .write_all(case.to_string().as_bytes())
            .expect("send the case");
    }
    let out = child.wait_with_output().expect("python finishes");
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(serde_json::from_slice(&out.stdout).expect("python prints JSON"))
}

fn triple(v: &Value) -> Interval {
    let a = v.as_array().expect("array");
    let f = |i: usize| a[i].as_f64().expect("number");
    Interval {
        estimate: f(0),
        lower: f(1),
        upper: f(2),
    }
}

/// Equal point estimates; both libraries' interval ends inside the exact distribution's band.
fn compare(what: &str, ours: &Interval, theirs: &Interval, dist: &exact::Distribution) {
    let bs = Bootstrap::default();
    let (lo, hi) = bs.levels();
    let b = bs.resamples();
    assert_eq!(
        ours.estimate.to_bits(),
        theirs.estimate.to_bits(),
        "{what}: point estimate {} vs rliable {}",
        ours.estimate,
        theirs.estimate
    );
    assert_in_band(dist, ours.lower, lo, b, &format!("{what}: our lower end"));
    assert_in_band(
        dist,
        theirs.lower,
        lo,
        b,
        &format!("{what}: rliable's lower end"),
    );
    assert_in_band(dist, ours.upper, hi, b, &format!("{what}: our upper end"));
    assert_in_band(
        dist,
        theirs.upper,
        hi,
        b,
        &format!("{what}: rliable's upper end"),
    );
    eprintln!(
        "{what}: {:.6} [{:.6}, {:.6}] vs rliable [{:.6}, {:.6}]; exact [{:.6}, {:.6}]",
        ours.estimate,
        ours.lower,
        ours.upper,
        theirs.lower,
        theirs.upper,
        dist.quantile(lo),
        dist.quantile(hi)
    );
}

#[test]
fn point_estimates_and_intervals_agree_with_rliable() {
    let ten = strata(&[(
        "nominal",
        dyadic(&[204, 207, 199, 212, 195, 208, 202, 206, 190, 210]),
    )]);
    let two = strata(&[
        ("malfunction", dyadic(&[160, 171, 150, 178, 166])),
        ("nominal", dyadic(&[204, 207, 199, 212, 195])),
    ]);
    let (x6, y6) = (
        strata(&[("nominal", dyadic(&[204, 207, 199, 212, 195, 208]))]),
        strata(&[("nominal", dyadic(&[206, 201, 207, 200, 197, 209]))]),
    );
    let (x44, y44) = (
        strata(&[
            ("malfunction", dyadic(&[160, 171, 150, 178])),
            ("nominal", dyadic(&[204, 207, 199, 212])),
        ]),
        strata(&[
            ("malfunction", dyadic(&[165, 171, 158, 170])),
            ("nominal", dyadic(&[206, 201, 207, 200])),
        ]),
    );
    let taus = [0.6, 0.7, 0.75, 0.8];
    let decimals = strata(&[
        (
            "malfunction",
            vec![0.611, 0.664, 0.583, 0.702, 0.640, 0.655],
        ),
        ("nominal", vec![0.781, 0.802, 0.795, 0.833, 0.760, 0.811]),
    ]);
    let bs = Bootstrap::default();
    let case = json!({
        "reps": bs.resamples(),
        "aggregates": {"ten": as_json(&ten), "two": as_json(&two)},
        "improvements": {"six": [as_json(&x6), as_json(&y6)], "strata": [as_json(&x44), as_json(&y44)]},
        "profiles": {"two": {"strata": as_json(&two), "taus": taus}},
        "points": {"decimals": as_json(&decimals)},
    });
    let Some(got) = run_rliable(&case) else {
        return;
    };

    for (name, x) in [("ten", &ten), ("two", &two)] {
        for agg in [Aggregate::Iqm, Aggregate::Mean] {
            let what = format!("{name}/{}", agg.name());
            let ours = bs.aggregate(x, agg, &Key::new(["rliable", &what]));
            let dist = exact::aggregate(x, agg).expect("small enough to enumerate");
            compare(&what, &ours, &triple(&got[&what]), &dist);
        }
    }
    for (name, x, y) in [("six", &x6, &y6), ("strata", &x44, &y44)] {
        let what = format!("{name}/poi");
        let ours = bs
            .improvement(x, y, &Key::new(["rliable", &what]))
            .expect("same strata");
        let dist = exact::improvement(x, y).expect("small enough to enumerate");
        compare(&what, &ours, &triple(&got[&what]), &dist);
    }
    let ours = bs
        .profile(&two, &taus, &Key::new(["rliable", "profile"]))
        .expect("valid thresholds");
    let theirs = got["two/profile"].as_array().expect("three rows");
    let row = |i: usize, j: usize| theirs[i][j].as_f64().expect("number");
    for (j, (tau, ci)) in taus.iter().zip(&ours).enumerate() {
        let dist = exact::profile_at(&two, *tau).expect("small enough to enumerate");
        let rl = Interval {
            estimate: row(0, j),
            lower: row(1, j),
            upper: row(2, j),
        };
        compare(&format!("profile at {tau}"), ci, &rl, &dist);
    }
    for agg in [Aggregate::Iqm, Aggregate::Mean] {
        let what = format!("decimals/{}", agg.name());
        let (ours, theirs) = (agg.of(&decimals), got[&what].as_f64().expect("number"));
        assert!(
            (ours - theirs).abs() <= 1e-15 * theirs.abs(),
            "{what}: {ours} vs rliable {theirs}"
        );
    }
}
