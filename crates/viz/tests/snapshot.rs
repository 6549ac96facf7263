//! The scene renderer: determinism (golden file), what the pixels mean, and its errors.
//! Regenerate the golden image with `UPDATE_GOLDEN=1 cargo test --release -p viz`.

use drone_env::EpisodeRecord;
use std::path::PathBuf;
use viz::snapshot::{
    AREA_BG, FAILED_CROSS, UNSERVED, drone_colour, scene_to_pixel, trajectories_image,
};
use viz::synthetic::{SyntheticSpec, episode};
use viz::{RgbImage, VizError, render_snapshot, snapshot_steps, trajectories_png};

fn golden(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name)
}

fn ep() -> EpisodeRecord {
    episode(&SyntheticSpec::default())
}

#[test]
fn rendering_is_deterministic_and_matches_the_golden_image() {
    let a = render_snapshot(&ep(), 20, 96).expect("render");
    let b = render_snapshot(&ep(), 20, 96).expect("render");
    assert_eq!(a, b, "two renders of one record differ");
    let path = golden("snapshot_t20_96.png");
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        a.save_png(&path).expect("write golden");
    }
    let bytes = std::fs::read(&path)
        .expect("golden file missing: run UPDATE_GOLDEN=1 cargo test --release -p viz");
    let want = RgbImage::from_png(&bytes).expect("decode golden");
    assert_eq!((a.width, a.height), (want.width, want.height));
    let differing = a
        .pixels
        .chunks(3)
        .zip(want.pixels.chunks(3))
        .filter(|(x, y)| x != y)
        .count();
    assert_eq!(
        differing,
        0,
        "{differing} pixels differ from {}",
        path.display()
    );
}

#[test]
fn pixels_mean_what_the_record_says() {
    let rec = ep();
    let size = 400u32;
    for t in [0usize, 10, 25, 40] {
        let img = render_snapshot(&rec, t, size).expect("render");
        let f = &rec.frames[t];
        let px = |p: [f64; 2]| scene_to_pixel(size, size, rec.world.area_m, p);
        let drone_px: Vec<(i32, i32)> = f.drones.iter().map(|p| px(*p)).collect();
        let user_px: Vec<(i32, i32)> = f.users.iter().map(|p| px(*p)).collect();
        let near =
            |a: (i32, i32), b: (i32, i32), d: i32| (a.0 - b.0).abs() <= d && (a.1 - b.1).abs() <= d;
        let mut checked = 0;
        for (m, &u) in user_px.iter().enumerate() {
            // Skip users hidden under a drone marker or touching another user.
            if drone_px.iter().any(|&d| near(u, d, 20))
                || user_px
                    .iter()
                    .enumerate()
                    .any(|(k, &v)| k != m && near(u, v, 7))
            {
                continue;
            }
            let want = f.serving[m].map(drone_colour).unwrap_or(UNSERVED);
            let got = img
                .pixel(u.0 as u32, u.1 as u32)
                .expect("user inside image");
            assert_eq!(got, want, "t={t}, user {m} at {u:?}");
            checked += 1;
        }
        assert!(checked >= 5, "t={t}: only {checked} users were checkable");
        for (i, &d) in drone_px.iter().enumerate() {
            let got = img
                .pixel(d.0 as u32, d.1 as u32)
                .expect("drone inside image");
            let want = if f.alive[i] {
                drone_colour(i)
            } else {
                FAILED_CROSS
            };
            // A drone may sit on another drone; the last drawn wins.
            if drone_px
                .iter()
                .enumerate()
                .any(|(k, &e)| k > i && near(d, e, 20))
            {
                continue;
            }
            assert_eq!(got, want, "t={t}, drone {i} (alive {})", f.alive[i]);
        }
    }
}

#[test]
fn the_area_is_drawn_square_and_the_image_has_the_asked_size() {
    let rec = ep();
    let img = render_snapshot(&rec, 0, 128).expect("render");
    assert_eq!(
        (img.width, img.height, img.pixels.len()),
        (128, 128, 3 * 128 * 128)
    );
    // The far corner of the area (no drone or user there at t = 0 in this episode) shows
    // the area background, just inside the frame.
    let (x, y) = scene_to_pixel(
        128,
        128,
        rec.world.area_m,
        [rec.world.area_m, rec.world.area_m],
    );
    assert_eq!(img.pixel(x as u32 - 2, y as u32 + 2), Some(AREA_BG));
    let (x0, y0) = scene_to_pixel(128, 128, rec.world.area_m, [0.0, 0.0]);
    assert_eq!(x - x0, y0 - y, "the area is not square on screen");
}

#[test]
fn different_steps_give_different_images() {
    let rec = ep();
    let imgs: Vec<RgbImage> = [0, 5, 40]
        .iter()
        .map(|&t| render_snapshot(&rec, t, 96).expect("render"))
        .collect();
    assert_ne!(imgs[0], imgs[1]);
    assert_ne!(imgs[1], imgs[2]);
}

fn check_err(rec: &EpisodeRecord, t: usize, size: u32, want: fn(&VizError) -> bool, what: &str) {
    match render_snapshot(rec, t, size) {
        Err(e) if want(&e) => {}
        other => panic!("{what}: expected the right error, got {other:?}"),
    }
}

#[test]
fn bad_arguments_and_records_are_typed_errors() {
    let good = ep();
    let input = |e: &VizError| matches!(e, VizError::InvalidInput(_));
    let record = |e: &VizError| matches!(e, VizError::InvalidRecord(_));
    check_err(&good, 41, 96, input, "step past the end");
    check_err(&good, 0, 16, input, "image too small");
    check_err(&good, 0, 5000, input, "image too large");
    let mut r = good.clone();
    r.frames.clear();
    check_err(&r, 0, 96, record, "no frames");
    let mut r = good.clone();
    r.frames[3].drones.pop();
    check_err(&r, 5, 96, record, "missing drone position");
    // ... but frames after `t` are not needed to draw `t`.
    assert!(render_snapshot(&r, 2, 96).is_ok());
    let mut r = good.clone();
    r.frames[1].serving[0] = Some(99);
    check_err(&r, 1, 96, record, "serving drone out of range");
    let mut r = good.clone();
    r.world.area_m = 0.0;
    check_err(&r, 0, 96, record, "zero area");
    let mut r = good.clone();
    r.frames[2].t = 7;
    check_err(&r, 2, 96, record, "frame counter out of order");
    let mut r = good;
    r.frames[0].users[0][0] = f64::NAN;
    check_err(&r, 0, 96, record, "NaN position");
}

#[test]
fn snapshot_steps_cases() {
    let check = |t_max, every, want: &[usize]| {
        assert_eq!(snapshot_steps(t_max, every), want, "({t_max}, {every})")
    };
    check(40, 5, &[0, 5, 10, 15, 20, 25, 30, 35, 40]);
    check(12, 5, &[0, 5, 10, 12]);
    check(0, 5, &[0]);
    check(3, 0, &[0, 1, 2, 3]);
}

#[test]
fn trajectories_png_writes_a_grid_atomically() {
    let dir = tempfile::tempdir().expect("tmp");
    let rec = ep();
    let path = dir.path().join("sub/trajectories.png");
    let steps = snapshot_steps(40, 5);
    trajectories_png(&rec, &path, &steps).expect("write");
    let img = RgbImage::from_png(&std::fs::read(&path).expect("read")).expect("decode");
    assert_eq!(img, trajectories_image(&rec, &steps).expect("image"));
    // 9 panels: 3 × 3 of PANEL_PX, plus the header and per-row spacing.
    assert_eq!(img.width, 3 * viz::snapshot::PANEL_PX);
    let names: Vec<String> = std::fs::read_dir(dir.path().join("sub"))
        .expect("list")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["trajectories.png"], "temporary files left behind");

    let bad = dir.path().join("bad.png");
    assert!(matches!(
        trajectories_png(&rec, &bad, &[]),
        Err(VizError::InvalidInput(_))
    ));
    assert!(matches!(
        trajectories_png(&rec, &bad, &[0, 99]),
        Err(VizError::InvalidInput(_))
    ));
    assert!(!bad.exists());
}
