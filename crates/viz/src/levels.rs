//! A metric against a swept level: e.g. final support rate against the depolarizing noise
//! probability `p`, one line per series, mean over seeds ± one sample standard deviation.
//!
//! Pure data in, PNG out, drawn like the study summaries ([`crate::studies`]): the same
//! backend, embedded font, header, grid, legend column and colours. Panels (e.g. support
//! rate and QoS) sit side by side, [`PANEL_PX`](crate::studies::PANEL_PX) wide each, with
//! one legend for the whole figure; where each plot area lies and which ranges it maps is
//! public ([`levels_layout`]), so a reader (or a test) can locate any value in the pixels.
//!
//! x is linear, y linear or logarithmic ([`YScale`], per panel). x covers the panel's levels,
//! y every drawn `mean ± std`; both are widened by [`PAD`] of their span each side (± 0.05
//! when the span is zero; a logarithmic y by [`PAD`] of its span in decades, ×/÷ 10^0.05
//! when that is zero). The caption under the title says what marks and bars mean: by default
//! [`SEEDS_CAPTION`] (means over seeds), or the caller's ([`levels_image_captioned`]). Tick
//! labels print as many decimals as the axis span needs and no trailing zeros, so levels
//! such as `0, 0.003, 0.01, 0.03` read `0, 0.005, 0.01, …` rather than `0.000, 0.005, …`.
//!
//! Colours: a label has one colour in the whole figure,
//! [`policy_colour`](crate::curves::policy_colour)`(label, k)` where `k` is the label's
//! position among the figure's distinct labels in first-appearance order (panels left to
//! right, series in order).

use crate::curves::{GRID, HEADER_PX, draw_header};
use crate::studies::{
    LABEL_FONT, StudyLayout, Y_AXIS_PX, chart_on, chart_with_y, distinct_labels, draw_legend_of,
    label_colour, legend_layout, padded,
};
use crate::{VizError, font, image::RgbImage, snapshot::render_into};
use plotters::coord::Shift;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;

/// One point: the level (x), the mean over seeds and the sample std (error bar
/// half-length; 0 for none).
///
/// A point with a non-finite `mean` is skipped: no marker, no bar, and the line breaks
/// there; its `std` is then not looked at (a level where no seed finished may carry NaN
/// for both).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LevelPoint {
    /// The swept level, e.g. a noise probability (finite).
    pub level: f64,
    /// Mean of the metric over seeds at this level.
    pub mean: f64,
    /// Sample standard deviation over seeds (finite, `>= 0`), drawn as a vertical bar
    /// `mean ± std`; 0 draws no bar.
    pub std: f64,
}

/// One line: a label for the legend and its points (drawn in the given order after
/// sorting by level).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LevelSeries {
    /// Legend label, e.g. `quantum`; one colour per label across panels.
    pub label: String,
    /// The points (at least one), in any order: drawn sorted by level (a stable sort, so
    /// points with equal levels keep their given order).
    pub points: Vec<LevelPoint>,
}

/// One panel: y-axis title (e.g. "final support rate"), x-axis title (e.g.
/// "depolarizing probability p"), its series and its y scale.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LevelPanel {
    /// The metric, written along the y axis.
    pub y_title: String,
    /// The swept level, written under the x axis.
    pub x_title: String,
    /// The series (at least one).
    pub series: Vec<LevelSeries>,
    /// Linear (the default) or logarithmic y axis.
    #[serde(default)]
    pub y_scale: YScale,
}

/// How a level panel maps its values to rows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum YScale {
    /// Rows linear in the value.
    #[default]
    Linear,
    /// Rows linear in `log10` of the value (ticks labelled in the values themselves); every
    /// drawn `mean − std` must be above 0.
    Log,
}

/// The caption of [`levels_png`]: marks are means over seeds, bars one sample sd.
pub const SEEDS_CAPTION: &str = "lines and markers: mean over seeds at each level;   bars: \u{b1}1 \
     sample sd;   gap: no finite mean at that level";

/// Fraction of an axis' data span added on each side.
pub const PAD: f64 = 0.05;
/// Radius of the marker at each point, pixels.
const MARKER_PX: i32 = 4;
/// Half-width of the caps at the ends of an error bar, pixels.
const CAP_HALF_PX: i32 = 4;

/// Panels side by side (e.g. support rate and QoS), shared legend, a title line; lines
/// with markers at the points and vertical error bars mean ± std. Written atomically as a
/// PNG.
///
/// Errors ([`VizError::InvalidInput`]): no panels, a panel without series, a series
/// without points, a non-finite level, a non-finite or negative `std` on a point with a
/// finite mean, a figure outside `300..=8000 × 200..=8000` pixels; I/O.
pub fn levels_png(path: &Path, title: &str, panels: &[LevelPanel]) -> Result<(), VizError> {
    levels_image(title, panels)?.save_png(path)
}

/// [`levels_png`] with `caption` under the title instead of [`SEEDS_CAPTION`] (for values
/// that are not means over seeds, such as a benchmark's best-of-repeats times).
pub fn levels_png_captioned(
    path: &Path,
    title: &str,
    caption: &str,
    panels: &[LevelPanel],
) -> Result<(), VizError> {
    levels_image_captioned(title, caption, panels)?.save_png(path)
}

/// The figure of [`levels_png`] as pixels (size and plot areas: [`levels_layout`]).
pub fn levels_image(title: &str, panels: &[LevelPanel]) -> Result<RgbImage, VizError> {
    levels_image_captioned(title, SEEDS_CAPTION, panels)
}

/// The figure of [`levels_png_captioned`] as pixels.
pub fn levels_image_captioned(
    title: &str,
    caption: &str,
    panels: &[LevelPanel],
) -> Result<RgbImage, VizError> {
    let layout = levels_layout(panels)?;
    let labels = figure_labels(panels);
    render_into(layout.width, layout.height, |root| {
        let (head, _) = root.split_vertically(HEADER_PX);
        draw_header(&head, title, caption)?;
        for (panel, plot) in panels.iter().zip(&layout.plots) {
            draw_level_panel(root, panel, plot, &labels)?;
        }
        draw_legend_of(root, &layout, &labels)
    })
}

/// Size and plot areas of [`levels_image`], after validating `panels` (same errors).
///
/// Width: per panel [`PANEL_PX`](crate::studies::PANEL_PX) plus one legend column (as
/// wide as the longest label) and a 16 px left margin. Height: header, a plot area of at
/// least 240 px (taller when the legend needs it) and the axis, at least
/// [`MIN_HEIGHT_PX`](crate::studies::MIN_HEIGHT_PX). A panel's x range is its levels'
/// range and its y range that of `mean − std ..= mean + std` over points with a finite
/// mean, each widened by [`PAD`] of its span per side (± 0.05 when the span is zero; y is
/// `[0, 1]` when no mean is finite). A [`YScale::Log`] panel's `y_range` is in the values
/// too, padded in decades; its rows are linear in `log10`.
pub fn levels_layout(panels: &[LevelPanel]) -> Result<StudyLayout, VizError> {
    validate(panels)?;
    font::ensure()?;
    let labels = figure_labels(panels);
    let ranges = panels.iter().map(|p| {
        let y = match p.y_scale {
            YScale::Linear => y_range(p),
            YScale::Log => log_y_range(p),
        };
        (x_range(p), y)
    });
    legend_layout("level figure", &labels, ranges)
}

fn validate(panels: &[LevelPanel]) -> Result<(), VizError> {
    if panels.is_empty() {
        return Err(VizError::InvalidInput(
            "a level figure needs at least one panel".into(),
        ));
    }
    for p in panels {
        if p.series.is_empty() {
            return Err(VizError::InvalidInput(format!(
                "level panel `{}` has no series",
                p.y_title
            )));
        }
        for s in &p.series {
            check_series(&p.y_title, s, p.y_scale == YScale::Log)?;
        }
    }
    Ok(())
}

fn check_series(panel: &str, s: &LevelSeries, log: bool) -> Result<(), VizError> {
    let bad = |what: String| {
        Err(VizError::InvalidInput(format!(
            "level panel `{panel}`, series `{}`: {what}",
            s.label
        )))
    };
    if s.points.is_empty() {
        return bad("no points".into());
    }
    for pt in &s.points {
        if !pt.level.is_finite() {
            return bad(format!("level {} is not finite", pt.level));
        }
        if pt.mean.is_finite() && !(pt.std.is_finite() && pt.std >= 0.0) {
            return bad(format!(
                "std {} at level {} is not finite and >= 0",
                pt.std, pt.level
            ));
        }
        if log && pt.mean.is_finite() && pt.mean - pt.std <= 0.0 {
            return bad(format!(
                "mean − std {} at level {} is not above 0 on a logarithmic axis",
                pt.mean - pt.std,
                pt.level
            ));
        }
    }
    Ok(())
}

/// Distinct labels in first-appearance order (panels left to right, series in order).
fn figure_labels(panels: &[LevelPanel]) -> Vec<String> {
    distinct_labels(
        panels
            .iter()
            .flat_map(|p| p.series.iter().map(|s| &s.label)),
    )
}

fn x_range(p: &LevelPanel) -> (f64, f64) {
    let (lo, hi) = p
        .series
        .iter()
        .flat_map(|s| &s.points)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), pt| {
            (lo.min(pt.level), hi.max(pt.level))
        });
    padded(lo, hi, PAD)
}

fn y_range(p: &LevelPanel) -> (f64, f64) {
    let (lo, hi) = p
        .series
        .iter()
        .flat_map(|s| &s.points)
        .filter(|pt| pt.mean.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), pt| {
            (lo.min(pt.mean - pt.std), hi.max(pt.mean + pt.std))
        });
    padded(lo, hi, PAD)
}

/// [`y_range`] of a logarithmic panel: padded by [`PAD`] of its span in decades.
fn log_y_range(p: &LevelPanel) -> (f64, f64) {
    let (lo, hi) = p
        .series
        .iter()
        .flat_map(|s| &s.points)
        .filter(|pt| pt.mean.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), pt| {
            (
                lo.min((pt.mean - pt.std).log10()),
                hi.max((pt.mean + pt.std).log10()),
            )
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return (1.0, 10.0);
    }
    let (lo, hi) = padded(lo, hi, PAD);
    (10f64.powf(lo), 10f64.powf(hi))
}

/// A tick label on an axis spanning `span`: enough decimals to tell ticks about a sixth of
/// the span apart (at most 6), trailing zeros and a negative zero dropped.
fn tick_label(v: f64, span: f64) -> String {
    let decimals = if span > 0.0 {
        (2.0 - span.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        2
    };
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" { "0".to_string() } else { s }
}

/// Runs of consecutive points with a finite mean, sorted by level (stable).
fn finite_runs(points: &[LevelPoint]) -> Vec<Vec<LevelPoint>> {
    let mut sorted = points.to_vec();
    sorted.sort_by(|a, b| a.level.total_cmp(&b.level));
    sorted
        .split(|pt| !pt.mean.is_finite())
        .filter(|run| !run.is_empty())
        .map(<[LevelPoint]>::to_vec)
        .collect()
}

fn draw_level_panel(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &LevelPanel,
    plot: &crate::studies::PlotArea,
    labels: &[String],
) -> Result<(), VizError> {
    let (lo, hi) = plot.y_range;
    match panel.y_scale {
        YScale::Linear => {
            let span = hi - lo;
            let chart = chart_on(root, plot, Y_AXIS_PX)?;
            draw_on(root, chart, panel, plot, labels, &|y| tick_label(*y, span))
        }
        YScale::Log => {
            let chart = chart_with_y(root, plot, Y_AXIS_PX, (lo..hi).log_scale())?;
            draw_on(root, chart, panel, plot, labels, &|y| {
                tick_label(*y, y.abs())
            })
        }
    }
}

/// The mesh (x ticks by the axis span, y ticks by `y_label`) and every series of `panel` on
/// `chart`, whatever its y coordinate.
fn draw_on<Y>(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    mut chart: Chart<'_, '_, Y>,
    panel: &LevelPanel,
    plot: &crate::studies::PlotArea,
    labels: &[String],
    y_label: &dyn Fn(&f64) -> String,
) -> Result<(), VizError>
where
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let x_span = plot.x_range.1 - plot.x_range.0;
    chart
        .configure_mesh()
        .x_desc(panel.x_title.as_str())
        .y_desc(panel.y_title.as_str())
        .x_labels(6)
        .y_labels(6)
        .label_style((font::FAMILY, LABEL_FONT))
        .axis_desc_style((font::FAMILY, 16))
        .light_line_style(TRANSPARENT)
        .bold_line_style(GRID)
        .x_label_formatter(&|x| tick_label(*x, x_span))
        .y_label_formatter(y_label)
        .draw()
        .map_err(VizError::draw)?;
    for s in &panel.series {
        let colour = label_colour(labels, &s.label);
        for run in finite_runs(&s.points) {
            draw_run(root, &mut chart, &run, colour)?;
        }
    }
    Ok(())
}

/// A level chart whose y coordinate is `Y` (linear or logarithmic).
type Chart<'a, 'b, Y> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, Y>>;

/// One unbroken stretch of a series: the line through its points, then per point the
/// error bar (with caps, in pixel coordinates of the whole picture) and the marker.
fn draw_run<Y: Ranged<ValueType = f64>>(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    chart: &mut Chart<'_, '_, Y>,
    run: &[LevelPoint],
    colour: RGBColor,
) -> Result<(), VizError> {
    if run.len() > 1 {
        chart
            .draw_series(LineSeries::new(
                run.iter().map(|pt| (pt.level, pt.mean)),
                colour.stroke_width(2),
            ))
            .map_err(VizError::draw)?;
    }
    for pt in run {
        if pt.std > 0.0 {
            let (x, y_lo) = chart.backend_coord(&(pt.level, pt.mean - pt.std));
            let (_, y_hi) = chart.backend_coord(&(pt.level, pt.mean + pt.std));
            for (a, b) in [
                ((x, y_lo), (x, y_hi)),
                ((x - CAP_HALF_PX, y_lo), (x + CAP_HALF_PX, y_lo)),
                ((x - CAP_HALF_PX, y_hi), (x + CAP_HALF_PX, y_hi)),
            ] {
                root.draw(&PathElement::new(vec![a, b], colour.stroke_width(2)))
                    .map_err(VizError::draw)?;
            }
        }
        chart
            .draw_series(std::iter::once(Circle::new(
                (pt.level, pt.mean),
                MARKER_PX,
                colour.filled(),
            )))
            .map_err(VizError::draw)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{LevelPoint, finite_runs, tick_label};

    #[test]
    fn tick_labels_are_short_and_exact() {
        let check = |v: f64, span: f64, want: &str| assert_eq!(tick_label(v, span), want);
        // A noise sweep 0 ..= 0.03 padded 5 %: span 0.033, 4 decimals, zeros trimmed.
        check(0.005, 0.033, "0.005");
        check(0.01, 0.033, "0.01");
        check(0.0, 0.033, "0");
        check(-1e-18, 0.033, "0");
        // A rate axis: span 1.1, 2 decimals.
        check(0.2, 1.1, "0.2");
        check(0.85, 1.1, "0.85");
        check(-0.25, 1.1, "-0.25");
        // A wide axis: span 200, no decimals.
        check(150.0, 200.0, "150");
    }

    #[test]
    fn runs_are_sorted_and_broken_at_non_finite_means() {
        let pt = |level, mean| LevelPoint {
            level,
            mean,
            std: 0.0,
        };
        let runs = finite_runs(&[
            pt(0.03, 1.0),
            pt(0.0, 2.0),
            pt(0.01, f64::NAN),
            pt(0.003, 3.0),
        ]);
        let levels: Vec<Vec<f64>> = runs
            .iter()
            .map(|r| r.iter().map(|p| p.level).collect())
            .collect();
        assert_eq!(levels, vec![vec![0.0, 0.003], vec![0.03]]);
    }
}
