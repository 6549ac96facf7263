//! `decisions.png`: who hesitates, and when. For one evaluation episode, one row per drone: a
//! strip of cells, one per step, coloured by the action the drone's network chose (grey once
//! the drone has failed, white where it made no decision), and beneath it a bar per step whose
//! height is the margin between the best and the second-best value of that decision (scaled to
//! the episode's largest margin); a red line marks the step at which the drone failed.
//!
//! Where every cell lies is public ([`decisions_layout`]), so a reader (or a test) can locate
//! each step of each drone in the pixels.

use crate::curves::{HEADER_PX, check_figure_size, draw_header};
use crate::replay::check_decisions;
use crate::{VizError, font, image::RgbImage, snapshot::render_into, snapshot::validate};
use drone_env::{ACTION_NAMES, EpisodeRecord};
use plotters::prelude::*;
use std::path::Path;
use trainer::{Decision, DecisionRecord};

/// Colour of each action's cells, by action id (hover, north, south, east, west).
pub const ACTION_COLOURS: [RGBColor; 5] = [
    RGBColor(200, 200, 90),
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];
/// Colour of a failed drone's cells.
pub const FAILED: RGBColor = RGBColor(170, 170, 170);
/// Colour of the margin bars.
pub const MARGIN_BAR: RGBColor = RGBColor(60, 60, 60);
/// Colour of the failure marks.
pub const FAILURE_MARK: RGBColor = RGBColor(220, 0, 0);

/// Width of the drone labels' column, pixels.
const LABEL_PX: i32 = 80;
/// Height of an action strip, pixels.
pub const STRIP_PX: i32 = 18;
/// Height of the margin area under a strip (a full bar is the episode's largest margin).
pub const MARGIN_PX: i32 = 30;
/// Vertical gap between drones' rows, pixels.
const GAP_PX: i32 = 12;
/// Height of the legend and step axis under the rows, pixels.
const FOOTER_PX: i32 = 60;

/// One drone's row: its strip and its margin area (rows `top..top + STRIP_PX` and
/// `top + STRIP_PX..top + STRIP_PX + MARGIN_PX`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DroneRow {
    /// First pixel row of the strip.
    pub top: i32,
    /// The step at which the drone failed, if it did.
    pub failed_at: Option<usize>,
}

/// Where everything of [`decisions_image`] lies.
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionsLayout {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// First pixel column of step 1's cells.
    pub left: i32,
    /// Width of one step's cell, pixels.
    pub cell_px: i32,
    /// One row per drone, in id order.
    pub rows: Vec<DroneRow>,
    /// The largest margin of the episode (what a full bar stands for; 1 when every margin
    /// is 0).
    pub max_margin: f64,
}

impl DecisionsLayout {
    /// Columns of step `t`'s cell (`t ≥ 1`).
    pub fn cell_columns(&self, t: usize) -> std::ops::Range<i32> {
        let x = self.left + (t as i32 - 1) * self.cell_px;
        x..x + self.cell_px
    }

    /// Height in pixels of the bar of a decision with margin `m`.
    pub fn bar_px(&self, m: f64) -> i32 {
        ((m / self.max_margin).clamp(0.0, 1.0) * f64::from(MARGIN_PX)).round() as i32
    }
}

/// The layout of the figure of `decisions` in `record`, after validating both (the record's
/// frames, the decisions against it).
pub fn decisions_layout(
    record: &EpisodeRecord,
    decisions: &DecisionRecord,
) -> Result<DecisionsLayout, VizError> {
    let steps = record.frames.len().saturating_sub(1);
    validate(record, steps)?;
    check_decisions(record, decisions)?;
    if steps == 0 {
        return Err(VizError::InvalidRecord("the episode has no steps".into()));
    }
    let cell_px = (900 / steps as i32).clamp(2, 16);
    let rows: Vec<DroneRow> = (0..record.world.n_drones)
        .map(|i| DroneRow {
            top: HEADER_PX as i32 + 10 + i as i32 * (STRIP_PX + MARGIN_PX + GAP_PX),
            failed_at: record.frames.iter().position(|f| !f.alive[i]),
        })
        .collect();
    let max_margin = decisions
        .steps
        .iter()
        .flatten()
        .map(Decision::margin)
        .fold(0.0, f64::max);
    let width = (LABEL_PX + cell_px * steps as i32 + 30).max(620) as u32;
    let height = (HEADER_PX as i32 + 10 + rows.len() as i32 * (STRIP_PX + MARGIN_PX + GAP_PX))
        as u32
        + FOOTER_PX as u32;
    check_figure_size("decisions figure", width, height)?;
    Ok(DecisionsLayout {
        width,
        height,
        left: LABEL_PX,
        cell_px,
        rows,
        max_margin: if max_margin > 0.0 { max_margin } else { 1.0 },
    })
}

/// The figure as pixels (see the module documentation; layout: [`decisions_layout`]).
pub fn decisions_image(
    record: &EpisodeRecord,
    decisions: &DecisionRecord,
    title: &str,
) -> Result<RgbImage, VizError> {
    let layout = decisions_layout(record, decisions)?;
    font::ensure()?;
    render_into(layout.width, layout.height, |root| {
        let (head, _) = root.split_vertically(HEADER_PX);
        let what = match decisions.values {
            trainer::ValueKind::QValues => "Q-values",
            trainer::ValueKind::Probabilities => "probabilities",
        };
        draw_header(
            &head,
            title,
            &format!(
                "strip: action chosen per step;  bars: best \u{2212} second-best {what} \
                 (full bar = {:.3});  red: failure",
                layout.max_margin
            ),
        )?;
        for (i, row) in layout.rows.iter().enumerate() {
            draw_drone_row(root, &layout, record, decisions, i, row)?;
        }
        draw_footer(root, &layout, record.frames.len() - 1)
    })
}

/// Write [`decisions_image`] as a PNG to `path` (atomically).
pub fn decisions_png(
    record: &EpisodeRecord,
    decisions: &DecisionRecord,
    title: &str,
    path: &Path,
) -> Result<(), VizError> {
    decisions_image(record, decisions, title)?.save_png(path)
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

/// Fill columns `x` and rows `y.0..y.1` (plotters fills a rectangle's corners half-open).
fn fill(
    root: &Area<'_>,
    x: std::ops::Range<i32>,
    y: (i32, i32),
    c: RGBColor,
) -> Result<(), VizError> {
    root.draw(&Rectangle::new([(x.start, y.0), (x.end, y.1)], c.filled()))
        .map_err(VizError::draw)
}

fn draw_drone_row(
    root: &Area<'_>,
    layout: &DecisionsLayout,
    record: &EpisodeRecord,
    decisions: &DecisionRecord,
    i: usize,
    row: &DroneRow,
) -> Result<(), VizError> {
    let strip = (row.top, row.top + STRIP_PX);
    let bars_bottom = row.top + STRIP_PX + MARGIN_PX;
    root.draw(&Text::new(
        format!("drone {i}"),
        (8, row.top + 2),
        (font::FAMILY, 14).into_font().color(&BLACK),
    ))
    .map_err(VizError::draw)?;
    for (k, step) in decisions.steps.iter().enumerate() {
        let t = k + 1;
        let cols = layout.cell_columns(t);
        let decision = step.iter().find(|d| d.agent == i);
        if !record.frames[t].alive[i] {
            fill(root, cols, strip, FAILED)?;
            continue;
        }
        let Some(d) = decision else { continue };
        fill(root, cols.clone(), strip, ACTION_COLOURS[d.action])?;
        let h = layout.bar_px(d.margin());
        if h > 0 {
            fill(root, cols, (bars_bottom - h, bars_bottom), MARGIN_BAR)?;
        }
    }
    if let Some(s) = row.failed_at.filter(|&s| s >= 1) {
        let x = layout.cell_columns(s).start;
        fill(root, x..x + 2, (row.top - 3, bars_bottom + 3), FAILURE_MARK)?;
    }
    Ok(())
}

fn draw_footer(root: &Area<'_>, layout: &DecisionsLayout, steps: usize) -> Result<(), VizError> {
    let y = layout.height as i32 - FOOTER_PX + 4;
    let label = (font::FAMILY, 12).into_font().color(&BLACK);
    for t in (0..=steps).step_by(10).map(|t| t.max(1)) {
        let x = layout.cell_columns(t).start;
        root.draw(&Text::new(format!("t={t}"), (x, y), label.clone()))
            .map_err(VizError::draw)?;
    }
    let mut x = 8;
    let legend_y = y + 22;
    let swatches = ACTION_NAMES
        .iter()
        .zip(ACTION_COLOURS)
        .chain([(&"failed", FAILED)]);
    for (name, colour) in swatches {
        fill(root, x..x + 14, (legend_y, legend_y + 14), colour)?;
        root.draw(&Text::new(
            name.to_string(),
            (x + 18, legend_y),
            label.clone(),
        ))
        .map_err(VizError::draw)?;
        x += 90;
    }
    Ok(())
}
