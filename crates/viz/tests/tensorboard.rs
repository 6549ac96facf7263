//! The TensorBoard recorder: its event file read back by Python TensorBoard's own
//! `EventAccumulator` (values equal to f32 precision, images decode to the rendered pixels),
//! an independent framing/CRC check in Rust, and its typed errors.

mod support;

use protobuf::Message;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tensorboard_proto::event::Event;
use trainer::Recorder;
use viz::synthetic::{SyntheticSpec, episode};
use viz::{RgbImage, TensorBoardRecorder, VizError, render_snapshot, write_config};

/// A metrics.csv in the trainer's shape (epoch first, one column per metric), made up by a
/// deterministic formula whose values are not exactly representable in f32.
fn write_metrics_csv(path: &Path, epochs: usize) {
    let mut s = String::from("epoch,reward,support_rate,qos,epsilon,td_loss,grad_norm\n");
    for e in 0..epochs {
        let x = e as f64;
        s += &format!(
            "{e},{},{},{},{},{},{}\n",
            30.0 * (1.0 - (-x / 7.0).exp()) + 0.1 / 3.0,
            0.8 * (1.0 - (-x / 9.0).exp()),
            0.6 * (1.0 - (-x / 11.0).exp()) + 1e-9,
            (1.0 - x / epochs as f64).max(0.05),
            1.0 / (1.0 + x) + std::f64::consts::PI * 1e-4,
            (x + 0.5).sqrt() * 1.1,
        );
    }
    std::fs::write(path, s).expect("write metrics.csv");
}

const TAGS: [&str; 6] = [
    "charts/reward",
    "charts/support_rate",
    "charts/qos",
    "charts/epsilon",
    "losses/td",
    "losses/grad_norm",
];

/// Parse the CSV back into tag → (epoch, value).
fn read_metrics_csv(path: &Path) -> BTreeMap<String, Vec<(usize, f64)>> {
    let text = std::fs::read_to_string(path).expect("read metrics.csv");
    let mut out: BTreeMap<String, Vec<(usize, f64)>> = BTreeMap::new();
    for line in text.lines().skip(1) {
        let cols: Vec<&str> = line.split(',').collect();
        let epoch: usize = cols[0].parse().expect("epoch");
        for (tag, v) in TAGS.iter().zip(&cols[1..]) {
            out.entry(tag.to_string())
                .or_default()
                .push((epoch, v.parse().expect("value")));
        }
    }
    out
}

/// Log a run the way the trainer does: scalars per epoch, an evaluation every 5 epochs
/// (eval/* scalars and episodes), flush.
fn log_run(dir: &Path, metrics: &BTreeMap<String, Vec<(usize, f64)>>) -> Vec<(usize, EpisodeAt)> {
    let mut rec = TensorBoardRecorder::new(dir).expect("recorder");
    let rec_dyn: &mut dyn Recorder = &mut rec;
    let mut evals = Vec::new();
    let n = metrics["charts/reward"].len();
    for e in 0..n {
        for (tag, series) in metrics {
            rec_dyn.scalar(tag, e, series[e].1).expect("scalar");
        }
        if e % 5 == 4 {
            let spec = SyntheticSpec {
                seed: e as u64,
                t_max: 12,
                ..SyntheticSpec::default()
            };
            let ep = episode(&spec);
            rec_dyn
                .scalar("eval/support_rate", e, ep.frames[12].metrics.support_rate)
                .expect("eval");
            rec_dyn.episode(e, 0, &ep).expect("episode 0");
            rec_dyn
                .episode(e, 1, &ep)
                .expect("episode 1 (no image by default)");
            evals.push((e, EpisodeAt { spec }));
        }
    }
    rec_dyn.flush().expect("flush");
    evals
}

struct EpisodeAt {
    spec: SyntheticSpec,
}

#[derive(serde::Deserialize)]
struct PyOut {
    scalars: BTreeMap<String, Vec<(i64, f64)>>,
    images: BTreeMap<String, Vec<(i64, i64, i64, String)>>,
}

const READER: &str = r#"
import sys, json, base64
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
ea = EventAccumulator(sys.argv[1], size_guidance={"scalars": 0, "images": 0})
ea.Reload()
tags = ea.Tags()
print(json.dumps({
    "scalars": {t: [[e.step, e.value] for e in ea.Scalars(t)] for t in tags["scalars"]},
    "images": {t: [[e.step, e.width, e.height, base64.b64encode(e.encoded_image_string).decode()]
                   for e in ea.Images(t)] for t in tags["images"]},
}))
"#;

fn b64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("bad base64 {c}"),
    } as u32;
    let bytes: Vec<u8> = s.bytes().filter(|&c| c != b'=').collect();
    let mut out = Vec::new();
    for chunk in bytes.chunks(4) {
        let mut acc = 0u32;
        for (i, &c) in chunk.iter().enumerate() {
            acc |= val(c) << (18 - 6 * i);
        }
        out.extend_from_slice(&acc.to_be_bytes()[1..chunk.len()]);
    }
    out
}

#[test]
fn python_tensorboard_reads_back_exactly_what_was_logged() {
    let Some(python) = support::python_with_tensorboard() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    let csv = dir.path().join("metrics.csv");
    write_metrics_csv(&csv, 23);
    let metrics = read_metrics_csv(&csv);
    let tb = dir.path().join("tb");
    let evals = log_run(&tb, &metrics);

    let script = dir.path().join("read.py");
    std::fs::write(&script, READER).expect("script");
    let out = std::process::Command::new(&python)
        .arg(&script)
        .arg(&tb)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "python failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let got: PyOut = serde_json::from_slice(&out.stdout).expect("python output");

    for (tag, series) in &metrics {
        let read = &got.scalars[tag];
        assert_eq!(read.len(), series.len(), "{tag}");
        for (&(step, v), &(e, want)) in read.iter().zip(series) {
            assert_eq!(step, e as i64, "{tag}");
            // Python's protobuf (upb) hands float fields out rounded to 15 significant
            // digits, so the read value is the logged f32 up to that rounding: it must round
            // back to the very same f32.
            assert_eq!(
                v as f32, want as f32,
                "{tag} at epoch {e}: f32 of {want}, read {v}"
            );
            assert!(
                (v - (want as f32) as f64).abs() <= 1e-14 * want.abs().max(1e-30),
                "{tag}: {v}"
            );
        }
    }
    assert_eq!(got.scalars["eval/support_rate"].len(), evals.len());

    let images = &got.images["eval/trajectory"];
    assert!(
        !got.images.contains_key("eval/trajectory_1"),
        "index 1 gets no image by default"
    );
    assert_eq!(images.len(), evals.len());
    for ((step, w, h, b64), (e, at)) in images.iter().zip(&evals) {
        assert_eq!(*step, *e as i64);
        assert_eq!(
            (*w, *h),
            (256, 256),
            "square, so the swapped header is harmless"
        );
        let img = RgbImage::from_png(&b64_decode(b64)).expect("image decodes");
        let ep = episode(&at.spec);
        assert_eq!(
            img,
            render_snapshot(&ep, 12, 256).expect("render"),
            "epoch {e}: image differs from the render"
        );
    }
}

/// CRC-32C (Castagnoli), bit by bit, and TensorFlow's mask — written from the TFRecord
/// format description, independently of tensorboard-rs.
fn masked_crc32c(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= b as u32;
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0x82F6_3B78
            } else {
                crc >> 1
            };
        }
    }
    let crc = !crc;
    ((crc >> 15) | (crc << 17)).wrapping_add(0xa282_ead8)
}

fn read_events(path: &Path) -> Vec<Event> {
    let bytes = std::fs::read(path).expect("read event file");
    let mut events = Vec::new();
    let mut rest = &bytes[..];
    while !rest.is_empty() {
        let len = u64::from_le_bytes(rest[..8].try_into().expect("8")) as usize;
        let len_crc = u32::from_le_bytes(rest[8..12].try_into().expect("4"));
        assert_eq!(len_crc, masked_crc32c(&rest[..8]), "length CRC");
        let data = &rest[12..12 + len];
        let data_crc = u32::from_le_bytes(rest[12 + len..16 + len].try_into().expect("4"));
        assert_eq!(data_crc, masked_crc32c(data), "data CRC");
        events.push(Event::parse_from_bytes(data).expect("event"));
        rest = &rest[16 + len..];
    }
    events
}

#[test]
fn crc32c_reference_value() {
    // RFC 3720 appendix B.4: CRC-32C of 32 zero bytes is 0x8A9136AA.
    let mut crc = !0u32;
    for _ in 0..32 {
        for _ in 0..8 {
            crc = if crc & 1 != 0 {
                (crc >> 1) ^ 0x82F6_3B78
            } else {
                crc >> 1
            };
        }
    }
    assert_eq!(!crc, 0x8A91_36AA);
}

#[test]
fn event_file_framing_and_contents_in_rust() {
    let dir = tempfile::tempdir().expect("tmp");
    let path: PathBuf;
    {
        let mut rec = TensorBoardRecorder::new(dir.path())
            .expect("recorder")
            .with_image_size(64)
            .with_images_per_eval(2);
        path = rec.event_file().to_path_buf();
        assert!(
            path.file_name()
                .expect("name")
                .to_string_lossy()
                .starts_with("events.out.tfevents.")
        );
        rec.add_scalar("charts/qos", 3, 0.1).expect("scalar");
        let ep = episode(&SyntheticSpec {
            t_max: 6,
            ..SyntheticSpec::default()
        });
        Recorder::episode(&mut rec, 3, 1, &ep).expect("image");
        rec.sync().expect("sync");
    }
    let events = read_events(&path);
    assert_eq!(events.len(), 3);
    assert_eq!(events[0].get_file_version(), "brain.Event:2");
    let v = &events[1].get_summary().get_value()[0];
    assert_eq!(
        (events[1].get_step(), v.get_tag(), v.get_simple_value()),
        (3, "charts/qos", 0.1f32)
    );
    let im = &events[2].get_summary().get_value()[0];
    assert_eq!(im.get_tag(), "eval/trajectory_1");
    let img = RgbImage::from_png(im.get_image().get_encoded_image_string()).expect("png");
    let ep = episode(&SyntheticSpec {
        t_max: 6,
        ..SyntheticSpec::default()
    });
    assert_eq!(img, render_snapshot(&ep, 6, 64).expect("render"));
}

#[test]
fn two_recorders_in_one_folder_never_share_a_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let a = TensorBoardRecorder::new(dir.path()).expect("a");
    let b = TensorBoardRecorder::new(dir.path()).expect("b");
    assert_ne!(a.event_file(), b.event_file());
}

#[test]
fn errors_are_values_not_panics() {
    let dir = tempfile::tempdir().expect("tmp");
    let file = dir.path().join("not-a-folder");
    std::fs::write(&file, "x").expect("file");
    assert!(matches!(
        TensorBoardRecorder::new(&file),
        Err(VizError::Io { .. })
    ));
    assert!(matches!(
        TensorBoardRecorder::new(&file.join("below")),
        Err(VizError::Io { .. })
    ));

    let mut rec = TensorBoardRecorder::new(&dir.path().join("tb")).expect("recorder");
    let wide = RgbImage::filled(4, 2, [1, 2, 3]);
    assert!(matches!(
        rec.add_image("x", 0, &wide),
        Err(VizError::InvalidInput(_))
    ));
    let broken = RgbImage {
        width: 4,
        height: 4,
        pixels: vec![0; 5],
    };
    assert!(matches!(
        rec.add_image("x", 0, &broken),
        Err(VizError::InvalidInput(_))
    ));
    // A bad record is the recorder's error, not a panic.
    let mut ep = episode(&SyntheticSpec {
        t_max: 3,
        ..SyntheticSpec::default()
    });
    ep.frames[2].alive.clear();
    let err = Recorder::episode(&mut rec, 0, 0, &ep).expect_err("bad record");
    assert_eq!(err.recorder, "tensorboard");
    assert!(err.message.contains("frame 2"), "{}", err.message);
}

#[test]
fn config_is_written_next_to_the_event_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let rec = TensorBoardRecorder::new(dir.path()).expect("recorder");
    let toml = "[train]\nepochs = 300\n";
    let path = write_config(rec.dir(), toml).expect("config");
    assert_eq!(path.parent(), rec.event_file().parent());
    assert_eq!(std::fs::read_to_string(&path).expect("read"), toml);
}
