//! What a drone run shows in TensorBoard's HParams dashboard: its hyperparameters (scenario,
//! policy, algorithm, seed, and each `[grid]` axis of its sweep cell) and the metrics — the
//! final evaluation's scalar tags, whose last value is `summary.json`'s final value.

use trainer::TrainError;
use viz::{HParamValue, HParams, HParamsMetric};

use crate::config::RunConfig;
use crate::spec::PolicyKind;

/// The hyperparameters every run has, before its grid axes; a `[grid]` axis may not be
/// labelled with one of them.
pub const RUN_HPARAMS: [&str; 4] = ["scenario", "policy", "algorithm", "seed"];

/// The metrics of the HParams dashboard: (scalar tag, column title). Each is a column of the
/// final evaluation logged at the last epoch (`eval/{column}`), so its latest value equals
/// `summary.json`'s `final_metrics.support_rate`, `final_metrics.qos` and
/// `held_out.mean.support_rate` (to `f32` precision, as every TensorBoard scalar).
pub const HPARAMS_METRICS: [(&str, &str); 3] = [
    ("eval/support_rate", "final support rate"),
    ("eval/qos", "final QoS"),
    ("eval/held_out_support_rate", "held-out support rate"),
];

/// [`HPARAMS_METRICS`] as the experiment declares them.
pub fn hparams_metrics() -> Vec<HParamsMetric> {
    HPARAMS_METRICS
        .iter()
        .map(|(tag, name)| HParamsMetric {
            tag: tag.to_string(),
            display_name: name.to_string(),
        })
        .collect()
}

/// The hyperparameters of the run of `policy` on `cfg` with `seed` in the grid cell `grid`
/// (its axes as (label, value); empty outside a grid): `scenario` (the configuration's
/// `name`), `policy`, `algorithm` (as in `summary.json`), `seed` (a string: an identifier,
/// exact for every `u64`), then the axes in order.
pub fn run_hparams(
    cfg: &RunConfig,
    policy: PolicyKind,
    seed: u64,
    grid: &HParams,
) -> Result<HParams, TrainError> {
    let spec = cfg.resolve(policy)?;
    let text = |s: &str| HParamValue::Text(s.to_string());
    let mut hparams = vec![
        ("scenario".to_string(), text(&cfg.name)),
        ("policy".to_string(), text(spec.policy.name())),
        ("algorithm".to_string(), text(spec.algorithm_name())),
        ("seed".to_string(), HParamValue::Text(seed.to_string())),
    ];
    for (label, value) in grid {
        if hparams.iter().any(|(k, _)| k == label) {
            return Err(TrainError::InvalidArgument {
                argument: "grid",
                expected: "axis labels other than scenario, policy, algorithm, seed and each other",
                found: label.clone(),
            });
        }
        hparams.push((label.clone(), value.clone()));
    }
    Ok(hparams)
}
