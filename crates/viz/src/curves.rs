//! Figure 5: cumulative reward, support rate and QoS per epoch, several policies × seeds.
//!
//! Pure data in, PNG out. Per run, the training metrics are smoothed with a centred moving
//! average ([`moving_average`]); per epoch, the smoothed values of all seeds that have that
//! epoch are reduced to a mean and a **sample** standard deviation ([`mean_std`]), drawn as
//! a line with a ± 1 σ band (no band with a single seed). Evaluation points (greedy, not
//! smoothed) are the seed means, drawn as markers. Scripted controllers (random, greedy)
//! are dashed horizontal levels.

use crate::{VizError, font, image::RgbImage, snapshot::render_into};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// The three metrics of one epoch.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpochPoint {
    /// Epoch number.
    pub epoch: usize,
    /// Cumulative (episode) reward.
    pub reward: f64,
    /// Support rate in [0, 1].
    pub support_rate: f64,
    /// QoS in [0, 1].
    pub qos: f64,
}

/// One training run (one seed).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunCurve {
    /// The run's seed (only used for the legend count and messages).
    pub seed: u64,
    /// Training metrics per epoch (smoothed before plotting).
    pub train: Vec<EpochPoint>,
    /// Evaluation metrics at the evaluation epochs (plotted as markers, not smoothed).
    pub eval: Vec<EpochPoint>,
}

/// All runs of one policy in one scenario.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PolicyCurves {
    /// Policy name; `quantum` is drawn blue, `mlp` red, `mlp-small` orange.
    pub policy: String,
    /// The runs, one per seed.
    pub runs: Vec<RunCurve>,
}

/// A constant level (a scripted controller such as `random` or `greedy`), drawn dashed.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReferenceLevel {
    /// Legend label.
    pub label: String,
    /// Cumulative reward level.
    pub reward: f64,
    /// Support rate level.
    pub support_rate: f64,
    /// QoS level.
    pub qos: f64,
}

/// Drawing options of [`curves_png`].
#[derive(Debug, Clone, PartialEq)]
pub struct CurveOptions {
    /// Window of the centred moving average over training epochs (1 = no smoothing).
    pub smoothing_window: usize,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

impl Default for CurveOptions {
    fn default() -> Self {
        CurveOptions {
            smoothing_window: 20,
            width: 1800,
            height: 560,
        }
    }
}

/// Centred moving average with a window of `window` samples: output `i` is the mean of
/// `values[i - window/2 ..= i + (window-1)/2]`, truncated at both ends (so the output has
/// the input's length and its edges average fewer samples). `window <= 1` copies.
pub fn moving_average(values: &[f64], window: usize) -> Vec<f64> {
    let n = values.len();
    if window <= 1 || n == 0 {
        return values.to_vec();
    }
    let (left, right) = (window / 2, (window - 1) / 2);
    let mut prefix = Vec::with_capacity(n + 1);
    prefix.push(0.0);
    for v in values {
        prefix.push(prefix[prefix.len() - 1] + v);
    }
    (0..n)
        .map(|i| {
            let lo = i.saturating_sub(left);
            let hi = (i + right).min(n - 1);
            (prefix[hi + 1] - prefix[lo]) / (hi + 1 - lo) as f64
        })
        .collect()
}

/// Mean and sample standard deviation (divisor `n − 1`; `None` for fewer than two values).
/// `None` mean for an empty slice.
pub fn mean_std(values: &[f64]) -> Option<(f64, Option<f64>)> {
    if values.is_empty() {
        return None;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let std = (values.len() >= 2)
        .then(|| (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt());
    Some((mean, std))
}

/// Which of the three metrics.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Metric {
    /// Cumulative reward.
    Reward,
    /// Support rate.
    SupportRate,
    /// QoS.
    Qos,
}

impl Metric {
    /// The three, in panel order.
    pub const ALL: [Metric; 3] = [Metric::Reward, Metric::SupportRate, Metric::Qos];

    fn of(self, p: &EpochPoint) -> f64 {
        match self {
            Metric::Reward => p.reward,
            Metric::SupportRate => p.support_rate,
            Metric::Qos => p.qos,
        }
    }

    fn of_ref(self, r: &ReferenceLevel) -> f64 {
        match self {
            Metric::Reward => r.reward,
            Metric::SupportRate => r.support_rate,
            Metric::Qos => r.qos,
        }
    }

    fn caption(self) -> &'static str {
        match self {
            Metric::Reward => "(a) Cumulative reward",
            Metric::SupportRate => "(b) Support rate",
            Metric::Qos => "(c) Quality of service",
        }
    }

    fn axis(self) -> &'static str {
        match self {
            Metric::Reward => "cumulative reward",
            Metric::SupportRate => "support rate",
            Metric::Qos => "QoS",
        }
    }
}

/// One aggregated point: epoch, mean over seeds, sample std (when ≥ 2 seeds).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aggregate {
    /// Epoch.
    pub epoch: usize,
    /// Mean over the seeds that have this epoch.
    pub mean: f64,
    /// Sample standard deviation over those seeds.
    pub std: Option<f64>,
    /// How many seeds contributed.
    pub n: usize,
}

/// Smooth every run's training `metric` (window `window`, after sorting by epoch), then
/// reduce per epoch over runs. `smooth = false` (evaluation points) skips the smoothing.
pub fn aggregate(runs: &[RunCurve], metric: Metric, window: usize, eval: bool) -> Vec<Aggregate> {
    let mut by_epoch: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
    for run in runs {
        let mut pts: Vec<&EpochPoint> = if eval {
            run.eval.iter()
        } else {
            run.train.iter()
        }
        .filter(|p| metric.of(p).is_finite())
        .collect();
        pts.sort_by_key(|p| p.epoch);
        let raw: Vec<f64> = pts.iter().map(|p| metric.of(p)).collect();
        let vals = if eval {
            raw
        } else {
            moving_average(&raw, window)
        };
        for (p, v) in pts.iter().zip(vals) {
            by_epoch.entry(p.epoch).or_default().push(v);
        }
    }
    by_epoch
        .into_iter()
        .filter_map(|(epoch, v)| {
            mean_std(&v).map(|(mean, std)| Aggregate {
                epoch,
                mean,
                std,
                n: v.len(),
            })
        })
        .collect()
}

/// Colour of a policy: quantum blue, mlp red, mlp-small orange (as in the paper), others
/// from a fixed palette by position.
pub fn policy_colour(name: &str, index: usize) -> RGBColor {
    match name {
        "quantum" => RGBColor(31, 90, 200),
        "mlp" => RGBColor(214, 39, 40),
        "mlp-small" => RGBColor(255, 140, 0),
        _ => {
            const OTHERS: [RGBColor; 8] = [
                RGBColor(44, 160, 44),
                RGBColor(148, 103, 189),
                RGBColor(140, 86, 75),
                RGBColor(23, 190, 207),
                RGBColor(227, 119, 194),
                RGBColor(188, 189, 34),
                RGBColor(127, 127, 127),
                RGBColor(0, 0, 128),
            ];
            OTHERS[index % OTHERS.len()]
        }
    }
}

fn reference_colour(index: usize) -> RGBColor {
    const REFS: [RGBColor; 3] = [
        RGBColor(90, 90, 90),
        RGBColor(0, 0, 0),
        RGBColor(120, 60, 160),
    ];
    REFS[index % REFS.len()]
}

/// Draw figure 5 for one scenario and write it atomically as a PNG.
///
/// Errors: no policy with at least one data point, a zero-sized image, I/O.
pub fn curves_png(
    path: &Path,
    title: &str,
    series: &[PolicyCurves],
    references: &[ReferenceLevel],
    opts: &CurveOptions,
) -> Result<(), VizError> {
    curves_image(title, series, references, opts)?.save_png(path)
}

/// The figure of [`curves_png`] as pixels.
pub fn curves_image(
    title: &str,
    series: &[PolicyCurves],
    references: &[ReferenceLevel],
    opts: &CurveOptions,
) -> Result<RgbImage, VizError> {
    check_figure_size("curve image", opts.width, opts.height)?;
    let has_data = series
        .iter()
        .flat_map(|s| &s.runs)
        .any(|r| !r.train.is_empty() || !r.eval.is_empty());
    if !has_data {
        return Err(VizError::InvalidInput(
            "no policy has any epoch to plot".into(),
        ));
    }
    font::ensure()?;
    render_into(opts.width, opts.height, |root| {
        let (head, body) = root.split_vertically(HEADER_PX);
        let sub = format!(
            "lines: training, centred moving average (window {}), mean over seeds with \u{b1}1 sample sd band;   \
             dots: greedy evaluation, mean over seeds;   dashed: scripted controllers",
            opts.smoothing_window.max(1)
        );
        draw_header(&head, title, &sub)?;
        let panels = body.split_evenly((1, 3));
        for (panel, metric) in panels.iter().zip(Metric::ALL) {
            draw_panel(
                panel,
                metric,
                series,
                references,
                opts,
                metric == Metric::Reward,
            )?;
        }
        Ok(())
    })
}

/// Height of a figure's header (title and one subtitle line), pixels.
pub(crate) const HEADER_PX: u32 = 46;

/// Colour of the grid lines at the axis ticks.
pub(crate) const GRID: RGBColor = RGBColor(225, 225, 225);

/// The size rule every figure of this module and of [`crate::studies`] obeys:
/// `300..=8000 × 200..=8000` pixels, else [`VizError::InvalidInput`] naming `what`.
pub(crate) fn check_figure_size(what: &str, width: u32, height: u32) -> Result<(), VizError> {
    if !(300..=8000).contains(&width) || !(200..=8000).contains(&height) {
        return Err(VizError::InvalidInput(format!(
            "{what} {width}×{height} px is outside 300..=8000 × 200..=8000"
        )));
    }
    Ok(())
}

/// Draw a figure's header into `head` (the top [`HEADER_PX`] of the picture): the title
/// in 20 px black, a subtitle line in 13 px grey below it.
pub(crate) fn draw_header<DB: DrawingBackend>(
    head: &DrawingArea<DB, Shift>,
    title: &str,
    subtitle: &str,
) -> Result<(), VizError> {
    head.draw(&Text::new(
        title.to_string(),
        (14, 4),
        (font::FAMILY, 20).into_font().color(&BLACK),
    ))
    .map_err(VizError::draw)?;
    head.draw(&Text::new(
        subtitle.to_string(),
        (14, 26),
        (font::FAMILY, 13).into_font().color(&RGBColor(70, 70, 70)),
    ))
    .map_err(VizError::draw)?;
    Ok(())
}

struct PolicyData<'a> {
    name: &'a str,
    colour: RGBColor,
    n_seeds: usize,
    train: Vec<Aggregate>,
    eval: Vec<Aggregate>,
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    metric: Metric,
    series: &[PolicyCurves],
    references: &[ReferenceLevel],
    opts: &CurveOptions,
    legend: bool,
) -> Result<(), VizError> {
    let data: Vec<PolicyData> = series
        .iter()
        .enumerate()
        .map(|(i, s)| PolicyData {
            name: &s.policy,
            colour: policy_colour(&s.policy, i),
            n_seeds: s.runs.len(),
            train: aggregate(&s.runs, metric, opts.smoothing_window, false),
            eval: aggregate(&s.runs, metric, 1, true),
        })
        .collect();

    // Ranges over everything drawn.
    let (mut x0, mut x1) = (usize::MAX, 0usize);
    let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
    for d in &data {
        for a in d.train.iter().chain(&d.eval) {
            x0 = x0.min(a.epoch);
            x1 = x1.max(a.epoch);
            let s = a.std.unwrap_or(0.0);
            y0 = y0.min(a.mean - s);
            y1 = y1.max(a.mean + s);
        }
    }
    for r in references {
        let v = metric.of_ref(r);
        if v.is_finite() {
            y0 = y0.min(v);
            y1 = y1.max(v);
        }
    }
    if x0 > x1 {
        (x0, x1) = (0, 1);
    }
    let (x0, x1) = (x0 as f64, if x1 > x0 { x1 as f64 } else { x0 as f64 + 1.0 });
    if !(y0.is_finite() && y1.is_finite()) {
        (y0, y1) = (0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.06).max(1e-3 * (1.0 + y1.abs()));
    let (y0, y1) = (y0 - pad, y1 + pad);

    let mut chart = ChartBuilder::on(area)
        .caption(metric.caption(), (font::FAMILY, 20))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(VizError::draw)?;
    chart
        .configure_mesh()
        .x_desc("epoch")
        .y_desc(metric.axis())
        .label_style((font::FAMILY, 14))
        .axis_desc_style((font::FAMILY, 16))
        .light_line_style(TRANSPARENT)
        .bold_line_style(GRID)
        .x_label_formatter(&|x| format!("{x:.0}"))
        .draw()
        .map_err(VizError::draw)?;

    // Bands first, so every line lies on top of every band.
    for d in &data {
        let upper: Vec<(f64, f64)> = d
            .train
            .iter()
            .filter_map(|a| a.std.map(|s| (a.epoch as f64, a.mean + s)))
            .collect();
        let lower: Vec<(f64, f64)> = d
            .train
            .iter()
            .filter_map(|a| a.std.map(|s| (a.epoch as f64, a.mean - s)))
            .collect();
        if upper.len() >= 2 {
            let poly: Vec<(f64, f64)> = upper.into_iter().chain(lower.into_iter().rev()).collect();
            chart
                .draw_series(std::iter::once(Polygon::new(
                    poly,
                    d.colour.mix(0.18).filled(),
                )))
                .map_err(VizError::draw)?;
        }
    }
    for (i, r) in references.iter().enumerate() {
        let v = metric.of_ref(r);
        if !v.is_finite() {
            continue;
        }
        let c = reference_colour(i);
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x0, v), (x1, v)],
                10,
                6,
                c.stroke_width(2),
            ))
            .map_err(VizError::draw)?
            .label(r.label.clone())
            .legend(move |(x, y)| {
                EmptyElement::at((x, y))
                    + PathElement::new(vec![(0, 0), (7, 0)], c.stroke_width(2))
                    + PathElement::new(vec![(12, 0), (19, 0)], c.stroke_width(2))
            });
    }
    for d in &data {
        let c = d.colour;
        let line: Vec<(f64, f64)> = d.train.iter().map(|a| (a.epoch as f64, a.mean)).collect();
        let seeds = if d.n_seeds == 1 {
            "1 seed".to_string()
        } else {
            format!("{} seeds", d.n_seeds)
        };
        let label = format!("{} ({seeds})", d.name);
        if line.is_empty() {
            chart
                .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
                .map_err(VizError::draw)?
                .label(label)
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
        } else {
            chart
                .draw_series(LineSeries::new(line, c.stroke_width(2)))
                .map_err(VizError::draw)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
                });
        }
        let marks = d.eval.iter().map(|a| (a.epoch as f64, a.mean));
        chart
            .draw_series(marks.map(|p| Circle::new(p, 4, c.filled())))
            .map_err(VizError::draw)?;
        chart
            .draw_series(
                d.eval
                    .iter()
                    .map(|a| Circle::new((a.epoch as f64, a.mean), 4, BLACK.stroke_width(1))),
            )
            .map_err(VizError::draw)?;
    }
    if legend {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .label_font((font::FAMILY, 14))
            .draw()
            .map_err(VizError::draw)?;
    }
    Ok(())
}
