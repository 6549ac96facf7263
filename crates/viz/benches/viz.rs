//! Per-call costs of the visualization layer (run: `cargo bench -p viz`).
//! A default training run is ~20 s with ~40 evaluations; the budget is 5 % of it.

use divan::black_box;
use viz::synthetic::{SyntheticSpec, episode};

fn main() {
    divan::main();
}

#[divan::bench]
fn tensorboard_scalar(b: divan::Bencher) {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut rec = viz::TensorBoardRecorder::new(dir.path()).expect("recorder");
    let mut step = 0usize;
    b.bench_local(|| {
        step += 1;
        rec.add_scalar("charts/support_rate", step, black_box(0.5))
            .expect("scalar");
    });
}

#[divan::bench]
fn tensorboard_episode_image_256(b: divan::Bencher) {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut rec = viz::TensorBoardRecorder::new(dir.path()).expect("recorder");
    let ep = episode(&SyntheticSpec::default());
    b.bench_local(|| {
        rec.add_episode_image("eval/trajectory", 1, black_box(&ep))
            .expect("image")
    });
}

#[divan::bench]
fn render_snapshot_256(b: divan::Bencher) {
    let ep = episode(&SyntheticSpec::default());
    b.bench(|| viz::render_snapshot(black_box(&ep), 40, 256).expect("render"));
}

#[divan::bench]
fn trajectories_png_9_panels(b: divan::Bencher) {
    let dir = tempfile::tempdir().expect("temp dir");
    let ep = episode(&SyntheticSpec::default());
    let steps = viz::snapshot_steps(40, 5);
    let path = dir.path().join("trajectories.png");
    b.bench_local(|| viz::trajectories_png(black_box(&ep), &path, &steps).expect("png"));
}

#[divan::bench]
fn replay_page(b: divan::Bencher) {
    let ep = episode(&SyntheticSpec::default());
    b.bench(|| viz::replay_html(black_box(&ep), "bench").expect("html"));
}
