//! Metric-against-level figures: sizes, determinism, typed errors, and pixel geometry
//! (points, lines, error bars) located through the public plot areas.

use viz::curves::policy_colour;
use viz::levels::PAD;
use viz::studies::{MIN_HEIGHT_PX, PANEL_PX, PlotArea};
use viz::{
    LevelPanel, LevelPoint, LevelSeries, RgbImage, VizError, YScale, levels_image,
    levels_image_captioned, levels_layout, levels_png,
};

fn pt(level: f64, mean: f64, std: f64) -> LevelPoint {
    LevelPoint { level, mean, std }
}

fn series(label: &str, points: Vec<LevelPoint>) -> LevelSeries {
    LevelSeries {
        label: label.into(),
        points,
    }
}

fn panel(y_title: &str, series: Vec<LevelSeries>) -> LevelPanel {
    LevelPanel {
        y_title: y_title.into(),
        x_title: "depolarizing probability p".into(),
        series,
        y_scale: YScale::Linear,
    }
}

/// A noise sweep as the experiments run it: support rate falls with p.
fn sweep(label: &str, start: f64) -> LevelSeries {
    let levels = [0.0, 0.003, 0.01, 0.03];
    series(
        label,
        levels
            .iter()
            .enumerate()
            .map(|(k, &p)| pt(p, start - 0.1 * k as f64, 0.02 + 0.01 * k as f64))
            .collect(),
    )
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

/// Whether colour `c` appears in columns `xs` and rows `ys`.
fn any_in(
    img: &RgbImage,
    xs: std::ops::RangeInclusive<i32>,
    ys: std::ops::RangeInclusive<i32>,
    c: [u8; 3],
) -> bool {
    xs.into_iter().any(|x| {
        ys.clone()
            .any(|y| x >= 0 && y >= 0 && img.pixel(x as u32, y as u32) == Some(c))
    })
}

/// Whether colour `c` appears within `r` pixels of `(x, y)`.
fn near(img: &RgbImage, x: i32, y: i32, r: i32, c: [u8; 3]) -> bool {
    any_in(img, x - r..=x + r, y - r..=y + r, c)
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
fn level_png_decodes_at_its_layout_size_and_is_deterministic() {
    let dir = tempfile::tempdir().expect("tmp");
    let panels = [
        panel(
            "final support rate",
            vec![sweep("quantum", 0.9), sweep("mlp", 0.8)],
        ),
        panel("final QoS", vec![sweep("quantum", 0.7)]),
    ];
    let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
    levels_png(&a, "noise sweep", &panels).expect("draw a");
    levels_png(&b, "noise sweep", &panels).expect("draw b");
    let (bytes_a, bytes_b) = (
        std::fs::read(&a).expect("read a"),
        std::fs::read(&b).expect("read b"),
    );
    assert_eq!(bytes_a, bytes_b, "same input, different bytes");
    let layout = levels_layout(&panels).expect("layout");
    assert_eq!(
        decode(&bytes_a),
        (layout.width, layout.height, png::ColorType::Rgb)
    );
    assert!(layout.width > 2 * PANEL_PX && layout.height >= MIN_HEIGHT_PX);
    let img = levels_image("noise sweep", &panels).expect("image");
    assert_eq!(RgbImage::from_png(&bytes_a).expect("decode"), img);
    // One colour per label across panels: quantum (first label) in both plot areas, mlp
    // (second) only in the first.
    let (blue, red) = (
        rgb(policy_colour("quantum", 0)),
        rgb(policy_colour("mlp", 1)),
    );
    let inside = |p: &PlotArea, c| any_in(&img, p.left..=p.right, p.top..=p.bottom, c);
    assert!(inside(&layout.plots[0], blue) && inside(&layout.plots[1], blue));
    assert!(inside(&layout.plots[0], red) && !inside(&layout.plots[1], red));
    // A second panel adds exactly one panel width (the legend column is shared).
    let one = levels_layout(&panels[..1]).expect("one panel");
    assert_eq!(layout.width - one.width, PANEL_PX);
}

#[test]
fn ranges_cover_levels_and_error_bars_with_padding() {
    let check = |s: Vec<LevelSeries>, x: (f64, f64), y: (f64, f64)| {
        let l = levels_layout(&[panel("m", s.clone())]).expect("layout");
        assert_close(l.plots[0].x_range, x, &format!("x of {s:?}"));
        assert_close(l.plots[0].y_range, y, &format!("y of {s:?}"));
    };
    // Levels 0 ..= 0.03: span 0.03, pad 0.05 · 0.03 = 0.0015. Means ± sds 0.2 ..= 0.8:
    // span 0.6, pad 0.03.
    check(
        vec![series("a", vec![pt(0.03, 0.7, 0.1), pt(0.0, 0.3, 0.1)])],
        (-0.0015, 0.0315),
        (0.17, 0.83),
    );
    // Over two series: levels [0, 1], y from 0.5 − 0.45 = 0.05 to 0.95; pad 0.05 and 0.045.
    check(
        vec![
            series("a", vec![pt(1.0, 0.5, 0.2)]),
            series("b", vec![pt(0.0, 0.5, 0.45)]),
        ],
        (-0.05, 1.05),
        (0.005, 0.995),
    );
    // All equal: ± 0.05 on both axes.
    check(
        vec![series("a", vec![pt(0.01, 0.5, 0.0)])],
        (-0.04, 0.06),
        (0.45, 0.55),
    );
    // A non-finite mean keeps its level on x but not its value on y (nor its std, even
    // a NaN one); no finite mean at all: y is [0, 1].
    check(
        vec![series(
            "a",
            vec![pt(0.0, 0.5, 0.0), pt(1.0, f64::NAN, f64::NAN)],
        )],
        (-0.05, 1.05),
        (0.45, 0.55),
    );
    check(
        vec![series(
            "a",
            vec![pt(0.0, f64::INFINITY, 0.0), pt(1.0, f64::NAN, 0.1)],
        )],
        (-0.05, 1.05),
        (0.0, 1.0),
    );
    assert_eq!(PAD, 0.05, "the hand-computed ranges above assume a 5 % pad");
}

#[test]
fn line_joins_its_points_and_stays_out_of_the_upper_left() {
    let panels = [panel(
        "final support rate",
        vec![series(
            "quantum",
            vec![pt(1.0, 0.8, 0.0), pt(0.0, 0.2, 0.0)],
        )],
    )];
    let img = levels_image("geometry", &panels).expect("image");
    let plot = levels_layout(&panels).expect("layout").plots[0];
    // Levels [0, 1] and means [0.2, 0.8], each padded by 5 % of the span.
    assert_close(plot.x_range, (-0.05, 1.05), "x");
    assert_close(plot.y_range, (0.17, 0.83), "y");
    let c = rgb(policy_colour("quantum", 0));
    for (x, y) in [(0.0, 0.2), (1.0, 0.8)] {
        let (px, py) = (x_px(&plot, x), y_px(&plot, y));
        assert!(near(&img, px, py, 2, c), "no marker at ({x}, {y})");
    }
    // Along the straight line y = 0.2 + 0.6 x.
    for k in 1..20 {
        let x = f64::from(k) / 20.0;
        let (px, py) = (x_px(&plot, x), y_px(&plot, 0.2 + 0.6 * x));
        assert!(near(&img, px, py, 2, c), "line missing at x = {x}");
    }
    // The upper-left third of the plot area holds x < 0.32, y > 0.61, where the line
    // (y <= 0.2 + 0.6 · 0.32 < 0.4) never goes.
    let (w, h) = (plot.right - plot.left, plot.bottom - plot.top);
    assert!(!any_in(
        &img,
        plot.left..=plot.left + w / 3,
        plot.top..=plot.top + h / 3,
        c
    ));
    // std 0 draws no bar: nothing straight above the first marker or below the second.
    let (x0, x1) = (x_px(&plot, 0.0), x_px(&plot, 1.0));
    assert!(!any_in(
        &img,
        x0 - 1..=x0 + 1,
        plot.top..=y_px(&plot, 0.3),
        c
    ));
    assert!(!any_in(
        &img,
        x1 - 1..=x1 + 1,
        y_px(&plot, 0.7)..=plot.bottom,
        c
    ));
}

#[test]
fn error_bar_spans_mean_plus_minus_std_and_no_further() {
    // "a" at level 1 with std 0.2; "b" at level 0 with a wider bar, so the y range
    // (0.005, 0.995, see `ranges_cover_levels_and_error_bars_with_padding`) leaves room
    // above and below a's bar.
    let panels = [panel(
        "final support rate",
        vec![
            series("a", vec![pt(1.0, 0.5, 0.2)]),
            series("b", vec![pt(0.0, 0.5, 0.45)]),
        ],
    )];
    let img = levels_image("error bars", &panels).expect("image");
    let plot = levels_layout(&panels).expect("layout").plots[0];
    let c = rgb(policy_colour("a", 0));
    let x = x_px(&plot, 1.0);
    assert!(near(&img, x, y_px(&plot, 0.5), 2, c), "no marker");
    for v in [0.35, 0.4, 0.6, 0.65] {
        assert!(
            any_in(&img, x - 1..=x + 1, y_px(&plot, v)..=y_px(&plot, v), c),
            "bar missing at y = {v}"
        );
    }
    // Caps at mean ± std, wider than the bar.
    for v in [0.3, 0.7] {
        let y = y_px(&plot, v);
        assert!(any_in(&img, x - 4..=x - 3, y - 1..=y + 1, c), "cap at {v}");
        assert!(any_in(&img, x + 3..=x + 4, y - 1..=y + 1, c), "cap at {v}");
    }
    // Nothing of a's colour beyond mean ± 0.25, anywhere near its column.
    let cols = x - 10..=x + 10;
    assert!(!any_in(&img, cols.clone(), plot.top..=y_px(&plot, 0.75), c));
    assert!(!any_in(&img, cols, y_px(&plot, 0.25)..=plot.bottom, c));
    // And b's wider bar reaches 0.5 ± 0.4 in its own column.
    let (xb, cb) = (x_px(&plot, 0.0), rgb(policy_colour("b", 1)));
    for v in [0.1, 0.9] {
        assert!(
            any_in(&img, xb - 1..=xb + 1, y_px(&plot, v)..=y_px(&plot, v), cb),
            "b's bar missing at y = {v}"
        );
    }
}

#[test]
fn a_non_finite_mean_breaks_the_line_and_draws_nothing() {
    let panels = [panel(
        "m",
        vec![series(
            "q",
            vec![
                pt(0.0, 0.2, 0.0),
                pt(0.5, f64::NAN, f64::NAN),
                pt(1.0, 0.8, 0.0),
            ],
        )],
    )];
    let img = levels_image("gap", &panels).expect("image");
    let plot = levels_layout(&panels).expect("layout").plots[0];
    let c = rgb(policy_colour("q", 0));
    assert!(near(&img, x_px(&plot, 0.0), y_px(&plot, 0.2), 2, c));
    assert!(near(&img, x_px(&plot, 1.0), y_px(&plot, 0.8), 2, c));
    // Without the gap the line would cross (0.5, 0.5); between the markers there is
    // nothing at all.
    let between = x_px(&plot, 0.0) + 8..=x_px(&plot, 1.0) - 8;
    assert!(!any_in(&img, between, plot.top..=plot.bottom, c));
}

#[test]
fn level_errors_are_typed() {
    let check = |panels: &[LevelPanel]| {
        assert!(
            matches!(levels_image("x", panels), Err(VizError::InvalidInput(_))),
            "{panels:?}"
        );
        assert!(matches!(
            levels_layout(panels),
            Err(VizError::InvalidInput(_))
        ));
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("x.png");
        assert!(matches!(
            levels_png(&path, "x", panels),
            Err(VizError::InvalidInput(_))
        ));
        assert!(!path.exists(), "a failed figure left a file");
    };
    let ok = series("q", vec![pt(0.0, 0.5, 0.1), pt(0.01, 0.4, 0.1)]);
    check(&[]);
    check(&[panel("m", vec![])]);
    check(&[panel("m", vec![ok.clone()]), panel("n", vec![])]);
    check(&[panel("m", vec![ok.clone(), series("e", vec![])])]);
    for bad in [
        pt(0.0, 0.5, -0.1),
        pt(0.0, 0.5, f64::NAN),
        pt(0.0, 0.5, f64::INFINITY),
        pt(f64::NAN, 0.5, 0.1),
        pt(f64::NEG_INFINITY, 0.5, 0.1),
    ] {
        check(&[panel("m", vec![ok.clone(), series("b", vec![bad])])]);
    }
    // 17 panels are 17 · 480 > 8000 px wide.
    check(&vec![panel("m", vec![ok.clone()]); 17]);
    // Edge cases that still draw: every mean non-finite, a single point, repeated levels.
    for s in [
        series("q", vec![pt(0.0, f64::NAN, f64::NAN)]),
        series("q", vec![pt(0.5, 0.5, 0.0)]),
        series("q", vec![pt(0.5, 0.5, 0.1), pt(0.5, 0.6, 0.0)]),
    ] {
        assert!(
            levels_image("x", &[panel("m", vec![s.clone()])]).is_ok(),
            "{s:?}"
        );
    }
}

/// Row of `v` on a logarithmic panel: `log10` mapped as [`y_px`] maps values.
fn y_px_log(p: &PlotArea, v: f64) -> i32 {
    let (lo, hi) = (p.y_range.0.log10(), p.y_range.1.log10());
    let t = (v.log10() - lo) / (hi - lo);
    p.bottom - (t * f64::from(p.bottom - p.top)).round() as i32
}

/// A benchmark's µs against qubits on a logarithmic axis: the range is padded in decades
/// (values 1 ..= 1000 span 3 decades, pad 0.15 each side), every marker sits at the row of
/// its `log10` (a decade per equal step: 1, 10, 100, 1000 evenly spaced), not where a linear
/// axis would put it; the caption is the caller's; a value ≤ 0 is refused.
#[test]
fn log_axis_places_decades_evenly_and_refuses_non_positive_values() {
    let values = [1.0, 10.0, 100.0, 1000.0];
    let s = series(
        "forward",
        values
            .iter()
            .enumerate()
            .map(|(k, &v)| pt(2.0 + k as f64, v, 0.0))
            .collect(),
    );
    let log = |s: LevelSeries| LevelPanel {
        y_title: "µs per sample".into(),
        x_title: "qubits".into(),
        series: vec![s],
        y_scale: YScale::Log,
    };
    let panels = [log(s.clone())];
    let layout = levels_layout(&panels).expect("layout");
    let p = &layout.plots[0];
    assert_close(
        p.y_range,
        (10f64.powf(-0.15), 10f64.powf(3.15)),
        "log y range",
    );
    let img = levels_image_captioned("bench", "best of 5 repeats", &panels).expect("image");
    let blue = rgb(policy_colour("forward", 0));
    let rows: Vec<i32> = values.iter().map(|&v| y_px_log(p, v)).collect();
    for (k, (&v, &y)) in values.iter().zip(&rows).enumerate() {
        let x = x_px(p, 2.0 + k as f64);
        assert!(near(&img, x, y, 2, blue), "marker of {v} at ({x}, {y})");
    }
    // equal steps per decade (to the pixel)
    let steps: Vec<i32> = rows.windows(2).map(|w| w[0] - w[1]).collect();
    assert!(steps.iter().all(|d| (d - steps[0]).abs() <= 1), "{steps:?}");
    // the value 10 is not at the row a linear axis over the same range would give it
    let linear_row = y_px(p, 10.0);
    assert!(
        (linear_row - rows[1]).abs() > 50,
        "log and linear rows of 10 coincide"
    );
    // a different caption, a different picture; the same caption, the same bytes
    let again = levels_image_captioned("bench", "best of 5 repeats", &panels).expect("again");
    assert_eq!(img, again);
    let other = levels_image_captioned("bench", "mean over seeds", &panels).expect("other");
    assert_ne!(img, other);
    let mut bad = s;
    bad.points[1].mean = 0.0;
    assert!(matches!(
        levels_layout(&[log(bad)]),
        Err(VizError::InvalidInput(m)) if m.contains("logarithmic")
    ));
}
