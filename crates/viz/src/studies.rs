//! Statistical study summaries: rliable's *interval estimates* and *performance profiles*.
//!
//! Pure data in, PNG out, drawn like figure 5 ([`crate::curves`]): the same backend,
//! embedded font, header, grid and colours. The numbers (point estimates, bootstrap
//! intervals, profile fractions) are computed elsewhere (the `stats` crate); this module
//! only draws them.
//!
//! Both figures size themselves: panels sit side by side, [`PANEL_PX`] wide each, plus a
//! column for the row labels (intervals) or the legend (profiles), measured with the
//! embedded font so long labels such as `quantum lr=0.003,n_blocks=2` fit. An interval
//! figure grows by [`ROW_PX`] per row; no figure is lower than [`MIN_HEIGHT_PX`]. Where a
//! panel's plot area lies, and which data ranges it maps, is public ([`intervals_layout`],
//! [`profiles_layout`]) so a reader (or a test) can locate any value in the pixels.
//!
//! Colours: a label has one colour in the whole figure, [`policy_colour`]`(label, k)`
//! where `k` is the label's position among the figure's distinct labels in first-appearance
//! order (panels left to right, rows or curves in order).

use crate::curves::{GRID, HEADER_PX, check_figure_size, draw_header, policy_colour};
use crate::{VizError, font, image::RgbImage, snapshot::render_into};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// One row of an interval-estimates panel: a labelled point estimate with its confidence
/// interval. A row with a non-finite `estimate`, `lower` or `upper` is drawn as "—" (its
/// label still shown) and does not count towards the panel's x range.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IntervalRow {
    /// Row label (left of the panel), e.g. `quantum lr=0.003,n_blocks=2`.
    pub label: String,
    /// Point estimate, drawn as a black tick.
    pub estimate: f64,
    /// Lower end of the confidence interval.
    pub lower: f64,
    /// Upper end of the confidence interval (`lower <= upper`).
    pub upper: f64,
}

/// One panel: a metric (x axis title, e.g. "support rate (training layout)") and its rows,
/// top to bottom.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IntervalPanel {
    /// The metric, written under the x axis.
    pub title: String,
    /// The rows, top to bottom (at least one).
    pub rows: Vec<IntervalRow>,
}

/// One curve of a performance profile: fraction of runs whose score exceeds each threshold.
///
/// Drawn as a step function continuous from the right: `fraction[k]` holds on
/// `[thresholds[k], thresholds[k + 1])`, so thresholds must be non-decreasing.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProfileCurve {
    /// Legend label.
    pub label: String,
    /// Thresholds τ, non-decreasing and finite.
    pub thresholds: Vec<f64>,
    /// Fraction of runs with score > τ, one per threshold, each in `[0, 1]`.
    pub fraction: Vec<f64>,
}

/// One panel (x axis title e.g. "support rate τ", y "fraction of runs > τ", y in `[0, 1]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProfilePanel {
    /// The score, written under the x axis.
    pub title: String,
    /// The curves (at least one).
    pub curves: Vec<ProfileCurve>,
}

/// Width of one panel, pixels (the label or legend column comes on top).
pub const PANEL_PX: u32 = 480;
/// Height of one interval row, pixels.
pub const ROW_PX: u32 = 28;
/// No study figure is lower than this, pixels.
pub const MIN_HEIGHT_PX: u32 = 300;

/// Where one panel's plot area lies in the picture and which data ranges it maps, so that
/// value `x` is drawn in pixel column `left + (x − x_range.0) / (x_range.1 − x_range.0) ·
/// (right − left)` (rounded down) and `y` in row `bottom − (y − y_range.0) / (y_range.1 −
/// y_range.0) · (bottom − top)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotArea {
    /// First pixel column of the plot area (where `x_range.0` is drawn).
    pub left: i32,
    /// Last pixel column of the plot area (where `x_range.1` is drawn).
    pub right: i32,
    /// First pixel row of the plot area (where `y_range.1` is drawn).
    pub top: i32,
    /// Last pixel row of the plot area (where `y_range.0` is drawn).
    pub bottom: i32,
    /// Data range along x.
    pub x_range: (f64, f64),
    /// Data range along y. Interval panels use `(0, n)` for `n` rows, row `i` (from the
    /// top) centred at `y = n − i − ½`; profile panels cover `[0, 1]` with a small margin.
    pub y_range: (f64, f64),
}

/// The size of a study figure and its panels' plot areas, left to right.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyLayout {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// One plot area per panel.
    pub plots: Vec<PlotArea>,
}

/// Below the header, above the plot areas.
const TOP_GAP_PX: u32 = 8;
/// Tick labels and axis title under each plot area.
const X_AXIS_PX: u32 = 56;
const BOTTOM_PAD_PX: u32 = 8;
/// Left of an interval plot area inside its panel.
const INTERVAL_LEFT_PX: u32 = 12;
/// Right of every plot area inside its panel (room for the last tick label).
const RIGHT_PAD_PX: u32 = 28;
/// Tick labels and axis title left of a profile plot area, inside its panel.
pub(crate) const Y_AXIS_PX: u32 = 64;
/// Left of the first profile panel (plotters draws the rotated y axis title slightly left
/// of its label area).
const PROFILE_LEFT_PX: u32 = 16;
/// Space between a row label and the plot area (and at the picture's left edge).
const LABEL_GAP_PX: u32 = 10;
pub(crate) const LABEL_FONT: u32 = 14;
/// Bar half-height and estimate-tick half-height, pixels.
const BAR_HALF_PX: i32 = 5;
const TICK_HALF_PX: i32 = 9;
/// Legend of the profiles: line swatch, gap, label; one entry per this many pixels.
const SWATCH_PX: u32 = 24;
const LEGEND_ENTRY_PX: u32 = 20;
/// A profile plot area is at least this high.
const PROFILE_PLOT_MIN_PX: u32 = 240;
/// The margin around `[0, 1]` on a profile's y axis, so lines at 0 and 1 stay visible.
const PROFILE_Y_PAD: f64 = 0.03;

/// rliable's "interval estimates" plot: per panel, one horizontal line segment
/// [lower, upper] per row with a marker at the estimate, row labels on the left (shared
/// across panels when panels have the same labels; else each its own), panels side by
/// side. Written atomically as a PNG.
///
/// Errors ([`VizError::InvalidInput`]): no panels, a panel without rows, a row with finite
/// `lower > upper`, a figure outside `300..=8000 × 200..=8000` pixels; I/O.
pub fn intervals_png(path: &Path, title: &str, panels: &[IntervalPanel]) -> Result<(), VizError> {
    intervals_image(title, panels)?.save_png(path)
}

/// The figure of [`intervals_png`] as pixels (size and plot areas: [`intervals_layout`]).
pub fn intervals_image(title: &str, panels: &[IntervalPanel]) -> Result<RgbImage, VizError> {
    let layout = intervals_layout(panels)?;
    let shared = labels_shared(panels);
    let labels = distinct_labels(panels.iter().flat_map(|p| p.rows.iter().map(|r| &r.label)));
    render_into(layout.width, layout.height, |root| {
        let (head, _) = root.split_vertically(HEADER_PX);
        draw_header(
            &head,
            title,
            "bar: confidence interval;   black tick: point estimate;   \u{2014}: no finite estimate",
        )?;
        for (i, (panel, plot)) in panels.iter().zip(&layout.plots).enumerate() {
            draw_interval_panel(root, panel, plot, &labels, !shared || i == 0)?;
        }
        Ok(())
    })
}

/// Size and plot areas of [`intervals_image`], after validating `panels` (same errors).
///
/// Width: per panel [`PANEL_PX`], plus one label column (as wide as the longest label)
/// when every panel has the same labels in the same order, else one per panel. Height:
/// [`ROW_PX`] per row of the longest panel plus header and axis, at least
/// [`MIN_HEIGHT_PX`]. The x range of a panel spans its finite rows' lower ends, upper ends
/// and estimates, padded by 5 % of that span on each side (± 0.05 when the span is 0, and
/// `[0, 1]` when no row is finite).
pub fn intervals_layout(panels: &[IntervalPanel]) -> Result<StudyLayout, VizError> {
    if panels.is_empty() {
        return Err(VizError::InvalidInput(
            "an interval figure needs at least one panel".into(),
        ));
    }
    for p in panels {
        if p.rows.is_empty() {
            return Err(VizError::InvalidInput(format!(
                "interval panel `{}` has no rows",
                p.title
            )));
        }
        if let Some(r) = p.rows.iter().find(|r| r.lower > r.upper) {
            return Err(VizError::InvalidInput(format!(
                "interval panel `{}`, row `{}`: lower {} > upper {}",
                p.title, r.label, r.lower, r.upper
            )));
        }
    }
    font::ensure()?;
    let label_col = |p: &IntervalPanel| -> Result<u32, VizError> {
        let widest = max_text_width(p.rows.iter().map(|r| r.label.as_str()))?;
        Ok(widest + 2 * LABEL_GAP_PX)
    };
    let shared = labels_shared(panels);
    let max_rows = panels.iter().map(|p| p.rows.len()).max().unwrap_or(1) as u32;
    let fixed = HEADER_PX + TOP_GAP_PX + X_AXIS_PX + BOTTOM_PAD_PX;
    let height = (fixed + ROW_PX * max_rows).max(MIN_HEIGHT_PX);
    let (top, bottom) = (
        (HEADER_PX + TOP_GAP_PX) as i32,
        (height - X_AXIS_PX - BOTTOM_PAD_PX) as i32 - 1,
    );
    let mut plots = Vec::with_capacity(panels.len());
    let mut x = if shared { label_col(&panels[0])? } else { 0 };
    for p in panels {
        if !shared {
            x += label_col(p)?;
        }
        plots.push(PlotArea {
            left: (x + INTERVAL_LEFT_PX) as i32,
            right: (x + PANEL_PX - RIGHT_PAD_PX) as i32 - 1,
            top,
            bottom,
            x_range: interval_x_range(&p.rows),
            y_range: (0.0, p.rows.len() as f64),
        });
        x += PANEL_PX;
    }
    check_figure_size("interval figure", x, height)?;
    Ok(StudyLayout {
        width: x,
        height,
        plots,
    })
}

/// Performance profiles (rliable's plot_performance_profiles): step-like lines per curve,
/// legend, panels side by side. Written atomically as a PNG.
///
/// Errors ([`VizError::InvalidInput`]): no panels, a panel without curves, a curve whose
/// `thresholds` and `fraction` differ in length, a non-finite or decreasing threshold, a
/// fraction outside `[0, 1]`, a figure outside `300..=8000 × 200..=8000` pixels; I/O.
pub fn profiles_png(path: &Path, title: &str, panels: &[ProfilePanel]) -> Result<(), VizError> {
    profiles_image(title, panels)?.save_png(path)
}

/// The figure of [`profiles_png`] as pixels (size and plot areas: [`profiles_layout`]).
pub fn profiles_image(title: &str, panels: &[ProfilePanel]) -> Result<RgbImage, VizError> {
    let layout = profiles_layout(panels)?;
    let labels = distinct_labels(
        panels
            .iter()
            .flat_map(|p| p.curves.iter().map(|c| &c.label)),
    );
    render_into(layout.width, layout.height, |root| {
        let (head, _) = root.split_vertically(HEADER_PX);
        draw_header(
            &head,
            title,
            "fraction of runs whose score exceeds the threshold \u{3c4} (a step function, continuous from the right)",
        )?;
        for (panel, plot) in panels.iter().zip(&layout.plots) {
            draw_profile_panel(root, panel, plot, &labels)?;
        }
        draw_legend_of(root, &layout, &labels)
    })
}

/// The legend of a [`legend_layout`] figure, right of its last plot area.
pub(crate) fn draw_legend_of(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    layout: &StudyLayout,
    labels: &[String],
) -> Result<(), VizError> {
    let right = layout.plots.last().map_or(0, |p| p.right);
    let top = layout.plots.first().map_or(0, |p| p.top);
    draw_legend(root, labels, right + RIGHT_PAD_PX as i32, top)
}

/// Size and plot areas of [`profiles_image`], after validating `panels` (same errors).
///
/// Width: per panel [`PANEL_PX`] plus one legend column (as wide as the longest label) and
/// a 16 px left margin.
/// Height: header, a plot area of at least 240 px (taller when the legend needs it) and
/// the axis, at least [`MIN_HEIGHT_PX`]. The x range of a panel is its thresholds' range
/// (± 0.05 when all are equal, `[0, 1]` when it has none); y is `[0, 1]` with a 0.03 margin.
pub fn profiles_layout(panels: &[ProfilePanel]) -> Result<StudyLayout, VizError> {
    if panels.is_empty() {
        return Err(VizError::InvalidInput(
            "a profile figure needs at least one panel".into(),
        ));
    }
    for p in panels {
        if p.curves.is_empty() {
            return Err(VizError::InvalidInput(format!(
                "profile panel `{}` has no curves",
                p.title
            )));
        }
        for c in &p.curves {
            check_profile_curve(&p.title, c)?;
        }
    }
    font::ensure()?;
    let labels = distinct_labels(
        panels
            .iter()
            .flat_map(|p| p.curves.iter().map(|c| &c.label)),
    );
    let ranges = panels.iter().map(|p| {
        (
            profile_x_range(&p.curves),
            (-PROFILE_Y_PAD, 1.0 + PROFILE_Y_PAD),
        )
    });
    legend_layout("profile figure", &labels, ranges)
}

/// The layout of a figure of panels side by side, each with a y axis on its left, and one
/// legend column on the right listing `labels`: per panel [`PANEL_PX`], a 16 px left
/// margin, the legend as wide as the longest label; height: header, a plot area of at
/// least 240 px (taller when the legend needs it) and the axis, at least
/// [`MIN_HEIGHT_PX`]. One plot area per `(x_range, y_range)`. The font must be registered.
pub(crate) fn legend_layout(
    what: &str,
    labels: &[String],
    ranges: impl ExactSizeIterator<Item = ((f64, f64), (f64, f64))>,
) -> Result<StudyLayout, VizError> {
    let n = ranges.len() as u32;
    let legend_w =
        SWATCH_PX + 3 * LABEL_GAP_PX + max_text_width(labels.iter().map(|s| s.as_str()))?;
    let legend_h = LEGEND_ENTRY_PX * (labels.len() as u32 + 1);
    let plot_h = PROFILE_PLOT_MIN_PX.max(legend_h);
    let height = (HEADER_PX + TOP_GAP_PX + plot_h + X_AXIS_PX + BOTTOM_PAD_PX).max(MIN_HEIGHT_PX);
    let (top, bottom) = (
        (HEADER_PX + TOP_GAP_PX) as i32,
        (height - X_AXIS_PX - BOTTOM_PAD_PX) as i32 - 1,
    );
    let plots: Vec<PlotArea> = (0..n)
        .zip(ranges)
        .map(|(i, (x_range, y_range))| PlotArea {
            left: (PROFILE_LEFT_PX + i * PANEL_PX + Y_AXIS_PX) as i32,
            right: (PROFILE_LEFT_PX + (i + 1) * PANEL_PX - RIGHT_PAD_PX) as i32 - 1,
            top,
            bottom,
            x_range,
            y_range,
        })
        .collect();
    let width = PROFILE_LEFT_PX + n * PANEL_PX + legend_w;
    check_figure_size(what, width, height)?;
    Ok(StudyLayout {
        width,
        height,
        plots,
    })
}

fn check_profile_curve(panel: &str, c: &ProfileCurve) -> Result<(), VizError> {
    let bad = |what: String| {
        Err(VizError::InvalidInput(format!(
            "profile panel `{panel}`, curve `{}`: {what}",
            c.label
        )))
    };
    if c.thresholds.len() != c.fraction.len() {
        return bad(format!(
            "{} thresholds but {} fractions",
            c.thresholds.len(),
            c.fraction.len()
        ));
    }
    if let Some(t) = c.thresholds.iter().find(|t| !t.is_finite()) {
        return bad(format!("threshold {t} is not finite"));
    }
    if let Some(w) = c.thresholds.windows(2).find(|w| w[1] < w[0]) {
        return bad(format!("thresholds decrease ({} then {})", w[0], w[1]));
    }
    if let Some(f) = c.fraction.iter().find(|f| !(0.0..=1.0).contains(*f)) {
        return bad(format!("fraction {f} is outside [0, 1]"));
    }
    Ok(())
}

/// Whether every panel has the same labels, in the same order, as the first.
fn labels_shared(panels: &[IntervalPanel]) -> bool {
    let labels = |p: &IntervalPanel| p.rows.iter().map(|r| r.label.clone()).collect::<Vec<_>>();
    panels.windows(2).all(|w| labels(&w[0]) == labels(&w[1]))
}

/// Distinct labels in first-appearance order; a label's position is its colour index.
pub(crate) fn distinct_labels<'a>(labels: impl Iterator<Item = &'a String>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for l in labels {
        if !out.contains(l) {
            out.push(l.clone());
        }
    }
    out
}

pub(crate) fn label_colour(labels: &[String], label: &str) -> RGBColor {
    let k = labels.iter().position(|l| l == label).unwrap_or(0);
    policy_colour(label, k)
}

/// Widest of `texts` in the label font, pixels (the font must be registered).
fn max_text_width<'a>(texts: impl Iterator<Item = &'a str>) -> Result<u32, VizError> {
    let f = (font::FAMILY, LABEL_FONT).into_font();
    let mut widest = 0;
    for t in texts {
        widest = widest.max(f.box_size(t).map_err(VizError::draw)?.0);
    }
    Ok(widest)
}

fn finite_row(r: &IntervalRow) -> bool {
    r.estimate.is_finite() && r.lower.is_finite() && r.upper.is_finite()
}

fn interval_x_range(rows: &[IntervalRow]) -> (f64, f64) {
    let (lo, hi) = rows.iter().filter(|r| finite_row(r)).fold(
        (f64::INFINITY, f64::NEG_INFINITY),
        |(lo, hi), r| {
            (
                lo.min(r.lower).min(r.estimate),
                hi.max(r.upper).max(r.estimate),
            )
        },
    );
    padded(lo, hi, 0.05)
}

fn profile_x_range(curves: &[ProfileCurve]) -> (f64, f64) {
    let (lo, hi) = curves
        .iter()
        .flat_map(|c| &c.thresholds)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &t| {
            (lo.min(t), hi.max(t))
        });
    padded(lo, hi, 0.0)
}

/// `[lo, hi]` widened by `frac` of its span each side; ± 0.05 around a single value;
/// `[0, 1]` for an empty range.
pub(crate) fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    if span > 0.0 {
        (lo - frac * span, hi + frac * span)
    } else {
        (lo - 0.05, hi + 0.05)
    }
}

pub(crate) type Chart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A chart whose plotting area is exactly `plot`, with `y_axis_px` of y labels on its left
/// and the x axis (ticks, labels, `x_desc`) below it.
pub(crate) fn chart_on<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    plot: &PlotArea,
    y_axis_px: u32,
) -> Result<Chart<'a, 'b>, VizError> {
    chart_with_y(root, plot, y_axis_px, plot.y_range.0..plot.y_range.1)
}

/// [`chart_on`] with the y coordinate given (e.g. `(lo..hi).log_scale()`).
pub(crate) fn chart_with_y<'a, 'b, Y: plotters::coord::ranged1d::AsRangedCoord>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    plot: &PlotArea,
    y_axis_px: u32,
    y: Y,
) -> Result<
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, Y::CoordDescType>>,
    VizError,
> {
    let w = (plot.right - plot.left + 1) as u32;
    let h = (plot.bottom - plot.top + 1) as u32;
    let area = root.clone().shrink(
        (plot.left - y_axis_px as i32, plot.top),
        (w + y_axis_px, h + X_AXIS_PX),
    );
    ChartBuilder::on(&area)
        .x_label_area_size(X_AXIS_PX)
        .y_label_area_size(y_axis_px)
        .build_cartesian_2d(plot.x_range.0..plot.x_range.1, y)
        .map_err(VizError::draw)
}

fn draw_interval_panel(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &IntervalPanel,
    plot: &PlotArea,
    labels: &[String],
    with_labels: bool,
) -> Result<(), VizError> {
    let mut chart = chart_on(root, plot, 0)?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .x_desc(panel.title.as_str())
        .x_labels(6)
        .label_style((font::FAMILY, LABEL_FONT))
        .axis_desc_style((font::FAMILY, 16))
        .light_line_style(TRANSPARENT)
        .bold_line_style(GRID)
        .draw()
        .map_err(VizError::draw)?;
    let n = panel.rows.len() as f64;
    let label_style = (font::FAMILY, LABEL_FONT)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Right, VPos::Center));
    let missing_style = (font::FAMILY, LABEL_FONT)
        .into_font()
        .color(&RGBColor(90, 90, 90))
        .pos(Pos::new(HPos::Center, VPos::Center));
    let centre_x = (plot.x_range.0 + plot.x_range.1) / 2.0;
    for (i, row) in panel.rows.iter().enumerate() {
        let yc = n - i as f64 - 0.5;
        let (_, y) = chart.backend_coord(&(centre_x, yc));
        if with_labels {
            root.draw(&Text::new(
                row.label.clone(),
                (plot.left - LABEL_GAP_PX as i32, y),
                label_style.clone(),
            ))
            .map_err(VizError::draw)?;
        }
        if !finite_row(row) {
            root.draw(&Text::new(
                "\u{2014}".to_string(),
                chart.backend_coord(&(centre_x, yc)),
                missing_style.clone(),
            ))
            .map_err(VizError::draw)?;
            continue;
        }
        let (x_lo, _) = chart.backend_coord(&(row.lower, yc));
        let (x_hi, _) = chart.backend_coord(&(row.upper, yc));
        let (x_est, _) = chart.backend_coord(&(row.estimate, yc));
        let colour = label_colour(labels, &row.label);
        root.draw(&Rectangle::new(
            [(x_lo, y - BAR_HALF_PX), (x_hi, y + BAR_HALF_PX)],
            colour.filled(),
        ))
        .map_err(VizError::draw)?;
        root.draw(&Rectangle::new(
            [(x_est - 1, y - TICK_HALF_PX), (x_est + 1, y + TICK_HALF_PX)],
            BLACK.filled(),
        ))
        .map_err(VizError::draw)?;
    }
    Ok(())
}

fn draw_profile_panel(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    panel: &ProfilePanel,
    plot: &PlotArea,
    labels: &[String],
) -> Result<(), VizError> {
    let mut chart = chart_on(root, plot, Y_AXIS_PX)?;
    chart
        .configure_mesh()
        .x_desc(panel.title.as_str())
        .y_desc("fraction of runs > \u{3c4}")
        .x_labels(6)
        .y_labels(6)
        .label_style((font::FAMILY, LABEL_FONT))
        .axis_desc_style((font::FAMILY, 16))
        .light_line_style(TRANSPARENT)
        .bold_line_style(GRID)
        .y_label_formatter(&|y| format!("{y:.1}"))
        .draw()
        .map_err(VizError::draw)?;
    for c in &panel.curves {
        let colour = label_colour(labels, &c.label);
        let pts: Vec<(f64, f64)> = c
            .thresholds
            .iter()
            .copied()
            .zip(c.fraction.iter().copied())
            .collect();
        if let [p] = pts[..] {
            chart
                .draw_series(std::iter::once(Circle::new(p, 3, colour.filled())))
                .map_err(VizError::draw)?;
            continue;
        }
        chart
            .draw_series(LineSeries::new(steps(&pts), colour.stroke_width(2)))
            .map_err(VizError::draw)?;
    }
    Ok(())
}

/// The corners of the right-continuous step function through `pts`: each value holds
/// until the next threshold, where the line drops (or rises) vertically.
fn steps(pts: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(2 * pts.len());
    for (k, &(t, f)) in pts.iter().enumerate() {
        if k > 0 {
            out.push((t, pts[k - 1].1));
        }
        out.push((t, f));
    }
    out
}

fn draw_legend(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    labels: &[String],
    left: i32,
    top: i32,
) -> Result<(), VizError> {
    let style = (font::FAMILY, LABEL_FONT)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for (k, label) in labels.iter().enumerate() {
        let y = top + (LEGEND_ENTRY_PX as i32) * (k as i32) + LEGEND_ENTRY_PX as i32 / 2;
        let colour = policy_colour(label, k);
        root.draw(&PathElement::new(
            vec![(left, y), (left + SWATCH_PX as i32, y)],
            colour.stroke_width(3),
        ))
        .map_err(VizError::draw)?;
        root.draw(&Text::new(
            label.clone(),
            (left + (SWATCH_PX + LABEL_GAP_PX) as i32, y),
            style.clone(),
        ))
        .map_err(VizError::draw)?;
    }
    Ok(())
}
