//! Study summaries (interval estimates, performance profiles): sizes, determinism, typed
//! errors, and pixel geometry located through the public plot areas.

use viz::curves::policy_colour;
use viz::studies::{
    MIN_HEIGHT_PX, PANEL_PX, PlotArea, ROW_PX, StudyLayout, intervals_layout, profiles_layout,
};
use viz::{
    IntervalPanel, IntervalRow, ProfileCurve, ProfilePanel, RgbImage, VizError, intervals_image,
    intervals_png, profiles_image, profiles_png,
};

fn row(label: &str, estimate: f64, lower: f64, upper: f64) -> IntervalRow {
    IntervalRow {
        label: label.into(),
        estimate,
        lower,
        upper,
    }
}

fn ipanel(title: &str, rows: Vec<IntervalRow>) -> IntervalPanel {
    IntervalPanel {
        title: title.into(),
        rows,
    }
}

/// `n` rows labelled like a sweep's variants, intervals around 0.1·k.
fn rows(n: usize) -> Vec<IntervalRow> {
    (0..n)
        .map(|k| {
            let m = 0.1 * k as f64;
            row(
                &format!("quantum lr=0.003,n_blocks={k}"),
                m,
                m - 0.05,
                m + 0.1,
            )
        })
        .collect()
}

fn curve(label: &str, pts: &[(f64, f64)]) -> ProfileCurve {
    ProfileCurve {
        label: label.into(),
        thresholds: pts.iter().map(|p| p.0).collect(),
        fraction: pts.iter().map(|p| p.1).collect(),
    }
}

fn ppanel(title: &str, curves: Vec<ProfileCurve>) -> ProfilePanel {
    ProfilePanel {
        title: title.into(),
        curves,
    }
}

/// Column of `v`: the linear map of `x_range` onto `left..=right` (plotters rounds down).
fn x_px(p: &PlotArea, v: f64) -> i32 {
    let t = (v - p.x_range.0) / (p.x_range.1 - p.x_range.0);
    p.left + (t * f64::from(p.right - p.left)).floor() as i32
}

/// Row of `v`: `y_range.0` at `bottom`, `y_range.1` at `top`.
fn y_px(p: &PlotArea, v: f64) -> i32 {
    let t = (v - p.y_range.0) / (p.y_range.1 - p.y_range.0);
    p.bottom - (t * f64::from(p.bottom - p.top)).round() as i32
}

fn rgb(c: plotters::style::RGBColor) -> [u8; 3] {
    [c.0, c.1, c.2]
}

fn is(img: &RgbImage, x: i32, y: i32, c: [u8; 3]) -> bool {
    x >= 0 && y >= 0 && img.pixel(x as u32, y as u32) == Some(c)
}

/// Whether colour `c` appears in columns `xs` and rows `ys`.
fn any_in(
    img: &RgbImage,
    xs: std::ops::RangeInclusive<i32>,
    ys: std::ops::RangeInclusive<i32>,
    c: [u8; 3],
) -> bool {
    xs.into_iter().any(|x| ys.clone().any(|y| is(img, x, y, c)))
}

fn count(img: &RgbImage, c: [u8; 3]) -> usize {
    img.pixels.chunks(3).filter(|p| *p == c).count()
}

/// Decode with the `png` crate directly (not through our own decoder).
fn decode(bytes: &[u8]) -> (u32, u32, png::ColorType) {
    let reader = png::Decoder::new(bytes).read_info().expect("png header");
    let info = reader.info();
    (info.width, info.height, info.color_type)
}

fn assert_close(got: (f64, f64), want: (f64, f64), what: &str) {
    assert!(
        (got.0 - want.0).abs() < 1e-12 && (got.1 - want.1).abs() < 1e-12,
        "{what}: {got:?} vs {want:?}"
    );
}

#[test]
fn interval_png_decodes_at_its_layout_size_and_is_deterministic() {
    let dir = tempfile::tempdir().expect("tmp");
    let panels = [
        ipanel("support rate (training layout)", rows(5)),
        ipanel("support rate (held-out layouts)", rows(5)),
    ];
    let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
    intervals_png(&a, "interval estimates", &panels).expect("draw a");
    intervals_png(&b, "interval estimates", &panels).expect("draw b");
    let (bytes_a, bytes_b) = (
        std::fs::read(&a).expect("read a"),
        std::fs::read(&b).expect("read b"),
    );
    assert_eq!(bytes_a, bytes_b, "same input, different bytes");
    let layout = intervals_layout(&panels).expect("layout");
    assert_eq!(
        decode(&bytes_a),
        (layout.width, layout.height, png::ColorType::Rgb)
    );
    let img = intervals_image("interval estimates", &panels).expect("image");
    assert_eq!(RgbImage::from_png(&bytes_a).expect("decode"), img);
}

#[test]
fn interval_figure_size_follows_panels_and_rows() {
    let size = |panels: &[IntervalPanel]| {
        let l: StudyLayout = intervals_layout(panels).expect("layout");
        (l.width, l.height)
    };
    let one = |n| size(&[ipanel("m", rows(n))]);
    // Few rows: the minimum height; past it, ROW_PX per row.
    assert_eq!(one(1).1, MIN_HEIGHT_PX);
    assert_eq!(one(20).1 - one(10).1, 10 * ROW_PX);
    assert!(one(20).1 > MIN_HEIGHT_PX);
    // Same labels: one shared label column, so a second panel adds exactly PANEL_PX.
    let p = ipanel("m", rows(4));
    let shared = size(&[p.clone(), p.clone()]);
    assert_eq!(shared.0 - one(4).0, PANEL_PX);
    // Different labels: each panel its own column (at least as wide as the first's).
    let other = ipanel("m", rows(5));
    let own = size(&[p.clone(), other]);
    assert!(
        own.0 - shared.0 >= one(4).0 - PANEL_PX,
        "{own:?} vs {shared:?}"
    );
    // Long labels widen the label column: 60 more characters are well over 200 px.
    let short = size(&[ipanel("m", vec![row("q", 0.5, 0.4, 0.6)])]);
    let long = size(&[ipanel("m", vec![row(&"q".repeat(61), 0.5, 0.4, 0.6)])]);
    assert!(long.0 > short.0 + 200, "{long:?} vs {short:?}");
}

#[test]
fn interval_x_range_is_padded_over_finite_rows() {
    let check = |rows: Vec<IntervalRow>, want: (f64, f64)| {
        let l = intervals_layout(&[ipanel("m", rows.clone())]).expect("layout");
        assert_close(l.plots[0].x_range, want, &format!("{rows:?}"));
        assert_close(l.plots[0].y_range, (0.0, rows.len() as f64), "rows");
    };
    // Span 0.6, 5 % pad = 0.03 each side.
    check(vec![row("a", 0.5, 0.2, 0.8)], (0.17, 0.83));
    // Span over two rows [-1, 3] = 4, pad 0.2.
    check(
        vec![row("a", 0.0, -1.0, 1.0), row("b", 2.0, 1.5, 3.0)],
        (-1.2, 3.2),
    );
    // All equal: ± 0.05.
    check(vec![row("a", 0.5, 0.5, 0.5)], (0.45, 0.55));
    // Non-finite rows do not count; none finite: [0, 1].
    check(
        vec![row("a", 0.5, 0.2, 0.8), row("b", f64::NAN, 0.0, 9.0)],
        (0.17, 0.83),
    );
    check(vec![row("b", 0.5, f64::NEG_INFINITY, 0.6)], (0.0, 1.0));
}

#[test]
fn interval_bar_covers_exactly_its_mapped_columns() {
    let panels = [ipanel("metric", vec![row("a", 0.5, 0.2, 0.8)])];
    let img = intervals_image("geometry", &panels).expect("image");
    let plot = intervals_layout(&panels).expect("layout").plots[0];
    let c = rgb(policy_colour("a", 0));
    // One row of n = 1: centred at y = 0.5 of (0, 1), the middle of the plot area.
    let y = y_px(&plot, 0.5);
    let (x_lo, x_hi, x_est) = (x_px(&plot, 0.2), x_px(&plot, 0.8), x_px(&plot, 0.5));
    assert!(x_hi - x_lo > 200, "bar only {x_lo}..{x_hi}");
    for x in x_lo + 2..=x_hi - 2 {
        if (x - x_est).abs() <= 3 {
            continue;
        }
        assert!(
            is(&img, x, y, c),
            "bar missing at column {x} (bar {x_lo}..{x_hi})"
        );
    }
    // The estimate tick is black, and taller than the bar.
    assert!(is(&img, x_est, y, [0, 0, 0]));
    assert!(is(&img, x_est, y - 8, [0, 0, 0]) && is(&img, x_est, y + 8, [0, 0, 0]));
    // No bar colour outside [lower, upper], anywhere in the plot area's rows.
    let rows = plot.top..=plot.bottom;
    assert!(!any_in(&img, plot.left..=x_lo - 2, rows.clone(), c));
    assert!(!any_in(&img, x_hi + 2..=plot.right, rows.clone(), c));
    // And none far from the row.
    assert!(!any_in(&img, x_lo..=x_hi, plot.top..=y - 12, c));
    assert!(!any_in(&img, x_lo..=x_hi, y + 12..=plot.bottom, c));
}

#[test]
fn non_finite_rows_keep_their_label_and_draw_no_bar() {
    let panels = [ipanel(
        "metric",
        vec![
            row("a", 0.5, 0.2, 0.8),
            row("b", f64::NAN, 0.2, 0.8),
            row("c", 0.5, 0.2, f64::INFINITY),
        ],
    )];
    let img = intervals_image("missing", &panels).expect("image");
    let plot = intervals_layout(&panels).expect("layout").plots[0];
    assert!(count(&img, rgb(policy_colour("a", 0))) > 1000);
    assert_eq!(count(&img, rgb(policy_colour("b", 1))), 0);
    assert_eq!(count(&img, rgb(policy_colour("c", 2))), 0);
    // Rows from the top: a at y = 2.5, b at 1.5, c at 0.5 of (0, 3).
    let dark = |xs: std::ops::RangeInclusive<i32>, y: i32| {
        xs.into_iter().any(|x| {
            (y - 5..=y + 5).any(|yy| {
                img.pixel(x as u32, yy as u32)
                    .is_some_and(|p| p.iter().all(|&v| v < 160))
            })
        })
    };
    let centre = x_px(&plot, 0.5);
    for v in [2.5, 1.5, 0.5] {
        let y = y_px(&plot, v);
        assert!(dark(0..=plot.left - 4, y), "label missing at y = {v}");
    }
    for v in [1.5, 0.5] {
        let y = y_px(&plot, v);
        assert!(dark(centre - 10..=centre + 10, y), "no dash at y = {v}");
    }
}

#[test]
fn interval_errors_are_typed() {
    let check = |panels: &[IntervalPanel]| {
        assert!(
            matches!(intervals_image("x", panels), Err(VizError::InvalidInput(_))),
            "{panels:?}"
        );
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("x.png");
        assert!(matches!(
            intervals_png(&path, "x", panels),
            Err(VizError::InvalidInput(_))
        ));
        assert!(!path.exists(), "a failed figure left a file");
    };
    check(&[]);
    check(&[ipanel("m", vec![])]);
    check(&[ipanel("m", rows(2)), ipanel("n", vec![])]);
    check(&[ipanel("m", vec![row("a", 0.5, 0.8, 0.2)])]);
    // 17 panels are 17 · 480 > 8000 px wide; 300 rows are 300 · 28 > 8000 px high.
    check(&vec![ipanel("m", rows(2)); 17]);
    check(&[ipanel("m", rows(300))]);
}

#[test]
fn profile_png_decodes_at_its_layout_size_and_is_deterministic() {
    let dir = tempfile::tempdir().expect("tmp");
    let panels = [
        ppanel(
            "support rate \u{3c4}",
            vec![
                curve("quantum", &[(0.0, 1.0), (0.3, 0.8), (0.6, 0.2), (1.0, 0.0)]),
                curve("mlp", &[(0.0, 1.0), (0.3, 0.5), (0.6, 0.1), (1.0, 0.0)]),
            ],
        ),
        ppanel(
            "QoS \u{3c4}",
            vec![curve("quantum", &[(0.0, 1.0), (0.5, 0.5), (1.0, 0.0)])],
        ),
    ];
    let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
    profiles_png(&a, "performance profiles", &panels).expect("draw a");
    profiles_png(&b, "performance profiles", &panels).expect("draw b");
    let (bytes_a, bytes_b) = (
        std::fs::read(&a).expect("read a"),
        std::fs::read(&b).expect("read b"),
    );
    assert_eq!(bytes_a, bytes_b, "same input, different bytes");
    let layout = profiles_layout(&panels).expect("layout");
    assert_eq!(
        decode(&bytes_a),
        (layout.width, layout.height, png::ColorType::Rgb)
    );
    assert!(layout.width > 2 * PANEL_PX && layout.height >= MIN_HEIGHT_PX);
    // One colour per label across panels: quantum (first label) in both plot areas.
    let img = RgbImage::from_png(&bytes_a).expect("decode");
    let blue = rgb(policy_colour("quantum", 0));
    for p in &layout.plots {
        assert!(any_in(&img, p.left..=p.right, p.top..=p.bottom, blue));
    }
    assert!(any_in(
        &img,
        layout.plots[0].left..=layout.plots[0].right,
        layout.plots[0].top..=layout.plots[0].bottom,
        rgb(policy_colour("mlp", 1))
    ));
}

#[test]
fn profile_step_is_high_left_of_the_drop_and_low_right_of_it() {
    // All runs exceed τ below 0.5, none from 0.5 on.
    let panels = [ppanel(
        "score \u{3c4}",
        vec![curve("q", &[(0.0, 1.0), (0.5, 0.0), (1.0, 0.0)])],
    )];
    let img = profiles_image("step", &panels).expect("image");
    let plot = profiles_layout(&panels).expect("layout").plots[0];
    assert_close(plot.x_range, (0.0, 1.0), "thresholds' range");
    assert!(
        plot.y_range.0 < 0.0 && plot.y_range.1 > 1.0,
        "0 and 1 inside"
    );
    let c = rgb(policy_colour("q", 0));
    let (y1, y0) = (y_px(&plot, 1.0), y_px(&plot, 0.0));
    let x_drop = x_px(&plot, 0.5);
    let left = x_px(&plot, 0.0) + 3..=x_drop - 3;
    let right = x_drop + 3..=x_px(&plot, 1.0) - 3;
    for x in left.clone() {
        assert!(any_in(&img, x..=x, y1 - 2..=y1 + 2, c), "not high at {x}");
    }
    for x in right.clone() {
        assert!(any_in(&img, x..=x, y0 - 2..=y0 + 2, c), "not low at {x}");
    }
    // Nowhere else: not low on the left, not high on the right, nothing in between
    // except the vertical drop at τ = 0.5.
    let middle = y_px(&plot, 0.9)..=y_px(&plot, 0.1);
    assert!(!any_in(&img, left.clone(), y0 - 6..=plot.bottom, c));
    assert!(!any_in(&img, right.clone(), plot.top..=y1 + 6, c));
    assert!(!any_in(&img, left, middle.clone(), c));
    assert!(!any_in(&img, right, middle.clone(), c));
    assert!(any_in(&img, x_drop - 2..=x_drop + 2, middle, c), "no drop");
}

#[test]
fn profile_errors_are_typed() {
    let check = |panels: &[ProfilePanel]| {
        assert!(
            matches!(profiles_image("x", panels), Err(VizError::InvalidInput(_))),
            "{panels:?}"
        );
    };
    let ok = curve("q", &[(0.0, 1.0), (1.0, 0.0)]);
    check(&[]);
    check(&[ppanel("m", vec![])]);
    check(&[ppanel("m", vec![ok.clone()]), ppanel("n", vec![])]);
    let mismatch = ProfileCurve {
        fraction: vec![1.0],
        ..ok.clone()
    };
    check(&[ppanel("m", vec![mismatch])]);
    for bad in [
        curve("q", &[(0.0, 1.5)]),
        curve("q", &[(0.0, -0.1)]),
        curve("q", &[(0.0, f64::NAN)]),
        curve("q", &[(f64::NAN, 0.5)]),
        curve("q", &[(f64::INFINITY, 0.5)]),
        curve("q", &[(1.0, 0.5), (0.0, 0.5)]),
    ] {
        check(&[ppanel("m", vec![ok.clone(), bad])]);
    }
    // Edge cases that still draw: one point, no points, a repeated threshold, fractions
    // exactly 0 and 1.
    let edge = [ppanel(
        "m",
        vec![
            curve("one", &[(0.5, 0.5)]),
            curve("none", &[]),
            curve("tie", &[(0.0, 1.0), (0.5, 1.0), (0.5, 0.0), (1.0, 0.0)]),
        ],
    )];
    assert!(profiles_image("x", &edge).is_ok());
    let single = [ppanel("m", vec![curve("one", &[(0.5, 0.5)])])];
    let l = profiles_layout(&single).expect("layout");
    assert_close(l.plots[0].x_range, (0.45, 0.55), "single threshold ± 0.05");
}
