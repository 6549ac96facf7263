//! `decisions.png`: pixel geometry located through the public layout — every alive drone's
//! cell has its chosen action's colour, a failed drone's cells are grey from its failure step,
//! the failure is marked, each margin bar has the height its margin asks for — determinism and
//! typed errors.

use plotters::style::RGBColor;
use trainer::{DecisionRecord, ValueKind};
use viz::decisions::{
    ACTION_COLOURS, DecisionsLayout, FAILED, FAILURE_MARK, MARGIN_BAR, MARGIN_PX, STRIP_PX,
};
use viz::synthetic::{SyntheticSpec, decisions, episode};
use viz::{RgbImage, VizError, decisions_image, decisions_layout, decisions_png};

fn rgb(c: RGBColor) -> [u8; 3] {
    [c.0, c.1, c.2]
}

fn px(img: &RgbImage, x: i32, y: i32) -> [u8; 3] {
    img.pixel(x as u32, y as u32).expect("inside the image")
}

fn figure(
    values: ValueKind,
) -> (
    drone_env::EpisodeRecord,
    DecisionRecord,
    RgbImage,
    DecisionsLayout,
) {
    let rec = episode(&SyntheticSpec::default()); // 4 drones, 40 steps, drone 1 fails at 20
    let d = decisions(&rec, values, 5);
    let img = decisions_image(&rec, &d, "malfunction — quantum").expect("image");
    let layout = decisions_layout(&rec, &d).expect("layout");
    (rec, d, img, layout)
}

#[test]
fn cells_bars_and_failure_marks_sit_where_the_layout_says() {
    for values in [ValueKind::QValues, ValueKind::Probabilities] {
        let (rec, d, img, layout) = figure(values);
        assert_eq!((img.width, img.height), (layout.width, layout.height));
        assert_eq!(layout.rows.len(), 4);
        assert_eq!(layout.rows[1].failed_at, Some(20));
        let largest = d
            .steps
            .iter()
            .flatten()
            .map(|x| x.margin())
            .fold(0.0, f64::max);
        assert_eq!(layout.max_margin, largest);
        for (i, row) in layout.rows.iter().enumerate() {
            let bars_bottom = row.top + STRIP_PX + MARGIN_PX;
            for t in 1..rec.frames.len() {
                let cols = layout.cell_columns(t);
                // the middle column, away from a failure mark on the cell's left edge
                let x = cols.start + layout.cell_px / 2 + 1;
                let strip = px(&img, x, row.top + STRIP_PX / 2);
                if !rec.frames[t].alive[i] {
                    assert_eq!(strip, rgb(FAILED), "drone {i} step {t}: failed is grey");
                    continue;
                }
                let dec = d.steps[t - 1]
                    .iter()
                    .find(|x| x.agent == i)
                    .expect("decided");
                assert_eq!(strip, rgb(ACTION_COLOURS[dec.action]), "drone {i} step {t}");
                let h = layout.bar_px(dec.margin());
                assert_eq!(
                    h,
                    ((dec.margin() / largest) * f64::from(MARGIN_PX)).round() as i32
                );
                if h > 0 {
                    assert_eq!(
                        px(&img, x, bars_bottom - 1),
                        rgb(MARGIN_BAR),
                        "bar foot {i} {t}"
                    );
                    assert_eq!(
                        px(&img, x, bars_bottom - h),
                        rgb(MARGIN_BAR),
                        "bar top {i} {t}"
                    );
                }
                if h < MARGIN_PX {
                    assert_ne!(
                        px(&img, x, bars_bottom - h - 1),
                        rgb(MARGIN_BAR),
                        "above bar {i} {t}"
                    );
                }
            }
        }
        // drone 1's failure at step 20: a red mark on the cell's left edge
        let row = layout.rows[1];
        let x = layout.cell_columns(20).start;
        for y in [row.top, row.top + STRIP_PX + MARGIN_PX / 2] {
            assert_eq!(px(&img, x, y), rgb(FAILURE_MARK));
        }
        // no other drone failed, so no other row carries the mark
        for (i, row) in layout.rows.iter().enumerate().filter(|(i, _)| *i != 1) {
            let red = (layout.left..layout.width as i32)
                .any(|x| px(&img, x, row.top + STRIP_PX / 2) == rgb(FAILURE_MARK));
            assert!(!red, "drone {i} is marked as failed");
        }
    }
}

#[test]
fn the_figure_is_deterministic_and_written_as_png() {
    let (rec, d, img, _) = figure(ValueKind::QValues);
    assert_eq!(
        img,
        decisions_image(&rec, &d, "malfunction — quantum").expect("again")
    );
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("decisions.png");
    decisions_png(&rec, &d, "malfunction — quantum", &path).expect("png");
    let back = RgbImage::from_png(&std::fs::read(&path).expect("read")).expect("decode");
    assert_eq!(back, img);
}

#[test]
fn decisions_that_do_not_fit_the_episode_are_refused() {
    let rec = episode(&SyntheticSpec::default());
    let mut d = decisions(&rec, ValueKind::QValues, 5);
    d.steps.truncate(10);
    assert!(matches!(
        decisions_image(&rec, &d, "x"),
        Err(VizError::InvalidRecord(m)) if m.contains("10 steps for an episode of 40")
    ));
}
