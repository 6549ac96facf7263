//! The scene drawing shared by `trajectories.png`, the TensorBoard images and (in
//! JavaScript, with the same colours) the replay page: the area, hotspots, users coloured by
//! their serving drone (unserved grey), drones with coverage disks and their paths so far,
//! failed drones crossed out, and the step, support rate and QoS in the title.

use crate::{RgbImage, VizError, font};
use drone_env::{EpisodeRecord, Frame};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Drone colours (Tableau 10 without its grey), cycled when there are more drones.
pub const DRONE_COLOURS: [[u8; 3]; 9] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [188, 189, 34],
    [23, 190, 207],
];
/// Colour of unserved users and failed drones.
pub const UNSERVED: [u8; 3] = [165, 165, 165];
/// Colour of the cross over a failed drone.
pub const FAILED_CROSS: [u8; 3] = [120, 0, 0];
/// Background inside the area.
pub const AREA_BG: [u8; 3] = [250, 250, 250];

/// The colour of drone `i`.
pub fn drone_colour(i: usize) -> [u8; 3] {
    DRONE_COLOURS[i % DRONE_COLOURS.len()]
}

fn rgb(c: [u8; 3]) -> RGBColor {
    RGBColor(c[0], c[1], c[2])
}

/// Check that frames `0..=t` are consistent with the world and with each other.
pub(crate) fn validate(record: &EpisodeRecord, t: usize) -> Result<(), VizError> {
    let w = &record.world;
    if !(w.area_m.is_finite() && w.area_m > 0.0) {
        return Err(VizError::InvalidRecord(format!(
            "area side {} m is not positive",
            w.area_m
        )));
    }
    if !(w.coverage_radius_m.is_finite() && w.coverage_radius_m >= 0.0) {
        return Err(VizError::InvalidRecord(format!(
            "coverage radius {} m is not a non-negative number",
            w.coverage_radius_m
        )));
    }
    if record.frames.is_empty() {
        return Err(VizError::InvalidRecord("the episode has no frames".into()));
    }
    let last = record.frames.len() - 1;
    if t > last {
        return Err(VizError::InvalidInput(format!(
            "step {t} is past the episode's last step {last}"
        )));
    }
    for (i, f) in record.frames[..=t].iter().enumerate() {
        check_frame(record, i, f)?;
    }
    Ok(())
}

fn check_frame(record: &EpisodeRecord, i: usize, f: &Frame) -> Result<(), VizError> {
    let w = &record.world;
    let bad = |what: String| Err(VizError::InvalidRecord(format!("frame {i}: {what}")));
    if f.t != i {
        return bad(format!("has t = {}, expected {i}", f.t));
    }
    if f.drones.len() != w.n_drones || f.alive.len() != w.n_drones {
        return bad(format!(
            "{} drone positions and {} alive flags for {} drones",
            f.drones.len(),
            f.alive.len(),
            w.n_drones
        ));
    }
    if f.users.len() != w.n_users || f.serving.len() != w.n_users {
        return bad(format!(
            "{} user positions and {} serving entries for {} users",
            f.users.len(),
            f.serving.len(),
            w.n_users
        ));
    }
    if let Some(d) = f.serving.iter().flatten().find(|&&d| d >= w.n_drones) {
        return bad(format!(
            "a user is served by drone {d}, but there are {} drones",
            w.n_drones
        ));
    }
    let finite = |p: &[f64; 2]| p[0].is_finite() && p[1].is_finite();
    if !f.drones.iter().chain(f.users.iter()).all(finite) {
        return bad("a position is not finite".into());
    }
    Ok(())
}

/// Pixel geometry of one panel: a title strip and a square area below it.
struct Layout {
    x0: f64,
    y0: f64,
    side: f64,
    area_m: f64,
    title_px: f64,
}

impl Layout {
    fn new(w: u32, h: u32, area_m: f64) -> Layout {
        let (w, h) = (w as f64, h as f64);
        let title_px = (h * 0.075).clamp(9.0, 26.0);
        let pad = (w.min(h) * 0.02).max(2.0);
        // Whole pixels, so the area is exactly square on screen.
        let side = (w - 2.0 * pad)
            .min(h - title_px - 2.0 * pad)
            .max(1.0)
            .floor();
        let x0 = ((w - side) / 2.0).floor();
        let y0 = (title_px + (h - title_px - side) / 2.0).floor();
        Layout {
            x0,
            y0,
            side,
            area_m,
            title_px,
        }
    }

    fn px(&self, p: [f64; 2]) -> (i32, i32) {
        let x = self.x0 + p[0].clamp(0.0, self.area_m) / self.area_m * self.side;
        let y = self.y0 + (1.0 - p[1].clamp(0.0, self.area_m) / self.area_m) * self.side;
        (x.round() as i32, y.round() as i32)
    }
}

/// Where the scene point `p` (metres) lands in a `width × height` panel drawn by this
/// module (the scene is a centred square below the title strip; `y` points up).
pub fn scene_to_pixel(width: u32, height: u32, area_m: f64, p: [f64; 2]) -> (i32, i32) {
    Layout::new(width, height, area_m).px(p)
}

/// Draw frame `t` of `record` onto `area` (any size; the scene is kept square).
/// Frames `0..=t` must have been validated.
pub(crate) fn draw_scene<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    record: &EpisodeRecord,
    t: usize,
) -> Result<(), VizError> {
    font::ensure()?;
    let (w, h) = area.dim_in_pixel();
    let world = &record.world;
    let lay = Layout::new(w, h, world.area_m);
    let frame = &record.frames[t];
    let side = lay.side;
    let line_w = ((side / 180.0).round() as u32).max(1);

    // Title: step, support rate, QoS.
    let title = format!(
        "t = {t}   support {:.2}   QoS {:.2}",
        frame.metrics.support_rate, frame.metrics.qos
    );
    let font_px = (lay.title_px * 0.78).max(8.0);
    let style = TextStyle::from((font::FAMILY, font_px).into_font())
        .color(&BLACK)
        .pos(plotters::style::text_anchor::Pos::new(
            plotters::style::text_anchor::HPos::Center,
            plotters::style::text_anchor::VPos::Center,
        ));
    area.draw(&Text::new(
        title,
        ((w / 2) as i32, (lay.title_px / 2.0) as i32),
        style,
    ))
    .map_err(VizError::draw)?;

    // The area.
    let (ax0, ay1) = lay.px([0.0, 0.0]);
    let (ax1, ay0) = lay.px([world.area_m, world.area_m]);
    area.draw(&Rectangle::new(
        [(ax0, ay0), (ax1, ay1)],
        rgb(AREA_BG).filled(),
    ))
    .map_err(VizError::draw)?;

    // Hotspots: faint rings.
    let hot_r = (side * 0.03).max(2.0) as i32;
    for h in &world.hotspots {
        area.draw(&Circle::new(
            lay.px(*h),
            hot_r,
            RGBColor(215, 215, 215).stroke_width(line_w),
        ))
        .map_err(VizError::draw)?;
    }

    // Coverage disks of alive drones, clipped to the area.
    let r = world.coverage_radius_m;
    let n_poly = 72;
    for (i, (p, &alive)) in frame.drones.iter().zip(&frame.alive).enumerate() {
        if !alive || r <= 0.0 {
            continue;
        }
        let c = drone_colour(i);
        let pts: Vec<(i32, i32)> = (0..n_poly)
            .map(|k| {
                let a = k as f64 / n_poly as f64 * std::f64::consts::TAU;
                lay.px([p[0] + r * libm::cos(a), p[1] + r * libm::sin(a)])
            })
            .collect();
        area.draw(&Polygon::new(pts.clone(), rgb(c).mix(0.14).filled()))
            .map_err(VizError::draw)?;
        let mut ring = pts;
        ring.push(ring[0]);
        polyline(area, &ring, rgb(c).mix(0.6), line_w)?;
    }

    // Paths so far.
    for i in 0..world.n_drones {
        let path: Vec<(i32, i32)> = record.frames[..=t]
            .iter()
            .map(|f| lay.px(f.drones[i]))
            .collect();
        let c = if frame.alive[i] {
            drone_colour(i)
        } else {
            UNSERVED
        };
        polyline(area, &path, rgb(c).to_rgba(), line_w + 1)?;
    }

    // Users.
    let user_r = (side * 0.008).max(1.5).round() as i32;
    for (u, s) in frame.users.iter().zip(&frame.serving) {
        let c = s.map(drone_colour).unwrap_or(UNSERVED);
        area.draw(&Circle::new(lay.px(*u), user_r, rgb(c).filled()))
            .map_err(VizError::draw)?;
    }

    // Drones on top; failed ones grey and crossed out.
    let dr = (side * 0.022).max(3.0).round() as i32;
    for (i, (p, &alive)) in frame.drones.iter().zip(&frame.alive).enumerate() {
        let (x, y) = lay.px(*p);
        let fill = if alive { drone_colour(i) } else { UNSERVED };
        area.draw(&Circle::new((x, y), dr, rgb(fill).filled()))
            .map_err(VizError::draw)?;
        area.draw(&Circle::new((x, y), dr, BLACK.stroke_width(1)))
            .map_err(VizError::draw)?;
        if !alive {
            let k = (dr as f64 * 1.6).round() as i32;
            let cross = rgb(FAILED_CROSS).stroke_width(line_w + 2);
            area.draw(&PathElement::new(
                vec![(x - k, y - k), (x + k, y + k)],
                cross,
            ))
            .map_err(VizError::draw)?;
            area.draw(&PathElement::new(
                vec![(x - k, y + k), (x + k, y - k)],
                cross,
            ))
            .map_err(VizError::draw)?;
        }
    }

    // Frame around the area.
    area.draw(&Rectangle::new(
        [(ax0, ay0), (ax1, ay1)],
        RGBColor(60, 60, 60).stroke_width(1),
    ))
    .map_err(VizError::draw)?;
    Ok(())
}

/// Draw a polyline segment by segment (plotters' thick `PathElement` mitres spike out at
/// sharp reversals, which jittering drone paths have), with round joints.
fn polyline<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pts: &[(i32, i32)],
    colour: RGBAColor,
    width: u32,
) -> Result<(), VizError> {
    let style = colour.stroke_width(width);
    let mut prev: Option<(i32, i32)> = None;
    for &p in pts {
        match prev {
            Some(q) if q == p => continue,
            Some(q) => {
                area.draw(&PathElement::new(vec![q, p], style))
                    .map_err(VizError::draw)?;
                if width > 2 {
                    area.draw(&Circle::new(p, (width / 2) as i32, colour.filled()))
                        .map_err(VizError::draw)?;
                }
            }
            None => {}
        }
        prev = Some(p);
    }
    Ok(())
}

/// Render frame `t` of `record` as a square `size_px × size_px` RGB image (the TensorBoard
/// image and the panels of `trajectories.png` use this drawing).
///
/// Errors: `size_px < 32`, `t` past the last frame, or an inconsistent record.
pub fn render_snapshot(
    record: &EpisodeRecord,
    t: usize,
    size_px: u32,
) -> Result<RgbImage, VizError> {
    if !(32..=4096).contains(&size_px) {
        return Err(VizError::InvalidInput(format!(
            "snapshot size {size_px} px is outside 32..=4096"
        )));
    }
    validate(record, t)?;
    render_into(size_px, size_px, |root| draw_scene(root, record, t))
}

/// Allocate a white `w × h` canvas, let `draw` paint it, return the pixels.
pub(crate) fn render_into(
    w: u32,
    h: u32,
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), VizError>,
) -> Result<RgbImage, VizError> {
    let mut pixels = vec![255u8; 3 * w as usize * h as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, (w, h)).into_drawing_area();
        draw(&root)?;
        root.present().map_err(VizError::draw)?;
    }
    Ok(RgbImage {
        width: w,
        height: h,
        pixels,
    })
}

/// The snapshot steps of figure 6 for an episode of `t_max` steps: `0, every, 2·every, …`
/// up to `t_max`, with `t_max` appended when it is not a multiple (`every = 0` is taken
/// as 1). For `t_max = 40, every = 5`: `[0, 5, …, 40]`.
pub fn snapshot_steps(t_max: usize, every: usize) -> Vec<usize> {
    let every = every.max(1);
    let mut steps: Vec<usize> = (0..=t_max).step_by(every).collect();
    if steps.last() != Some(&t_max) {
        steps.push(t_max);
    }
    steps
}

/// Side of one panel of `trajectories.png`, pixels.
pub const PANEL_PX: u32 = 360;

/// Draw the figure-6 grid: one panel per step of `steps` (in that order), a header with the
/// episode's facts and a legend, `ceil(√n)` columns. Written atomically as a PNG.
///
/// Errors: no steps, a step past the last frame, an inconsistent record, I/O.
pub fn trajectories_png(
    record: &EpisodeRecord,
    path: &Path,
    steps: &[usize],
) -> Result<(), VizError> {
    trajectories_image(record, steps)?.save_png(path)
}

/// The `trajectories.png` image without writing it (for tests and embedding).
pub fn trajectories_image(record: &EpisodeRecord, steps: &[usize]) -> Result<RgbImage, VizError> {
    let Some(&t_hi) = steps.iter().max() else {
        return Err(VizError::InvalidInput("no snapshot steps given".into()));
    };
    validate(record, t_hi)?;
    font::ensure()?;
    let n = steps.len();
    let cols = (n as f64).sqrt().ceil() as usize;
    let rows = n.div_ceil(cols);
    let header = 56u32;
    let w = cols as u32 * PANEL_PX;
    let h = header + rows as u32 * (PANEL_PX + 20);
    render_into(w, h, |root| {
        let (head, body) = root.split_vertically(header);
        let world = &record.world;
        let seed = record
            .seed
            .map(|s| format!(", seed {s}"))
            .unwrap_or_default();
        let t_max = record.frames.len() - 1;
        let title = format!(
            "Drone trajectories: {} drones, {} users, {:.0} m area, T = {t_max}{seed}",
            world.n_drones, world.n_users, world.area_m
        );
        head.draw(&Text::new(
            title,
            (10, 6),
            (font::FAMILY, 20).into_font().color(&BLACK),
        ))
        .map_err(VizError::draw)?;
        draw_legend(&head, 10, 34)?;
        let panels = body.split_evenly((rows, cols));
        for (panel, &t) in panels.iter().zip(steps) {
            draw_scene(panel, record, t)?;
        }
        Ok(())
    })
}

fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    x: i32,
    y: i32,
) -> Result<(), VizError> {
    let font = (font::FAMILY, 14).into_font().color(&BLACK);
    let mut cx = x;
    let items: [(&str, [u8; 3], u8); 4] = [
        ("user (colour of its drone)", drone_colour(0), 0),
        ("unserved user", UNSERVED, 0),
        ("drone, coverage disk, path", drone_colour(1), 1),
        ("failed drone", UNSERVED, 2),
    ];
    for (label, c, kind) in items {
        let cy = y + 8;
        match kind {
            0 => area.draw(&Circle::new((cx + 5, cy), 4, rgb(c).filled())),
            1 => area.draw(&Circle::new((cx + 5, cy), 6, rgb(c).filled())),
            _ => {
                area.draw(&Circle::new((cx + 5, cy), 6, rgb(c).filled()))
                    .map_err(VizError::draw)?;
                let s = rgb(FAILED_CROSS).stroke_width(2);
                area.draw(&PathElement::new(
                    vec![(cx - 3, cy - 8), (cx + 13, cy + 8)],
                    s,
                ))
                .map_err(VizError::draw)?;
                area.draw(&PathElement::new(
                    vec![(cx - 3, cy + 8), (cx + 13, cy - 8)],
                    s,
                ))
            }
        }
        .map_err(VizError::draw)?;
        area.draw(&Text::new(label, (cx + 16, y), font.clone()))
            .map_err(VizError::draw)?;
        cx += 34 + 8 * label.len() as i32;
    }
    Ok(())
}
