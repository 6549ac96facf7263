//! The TensorBoard recorder: its event file read back by Python TensorBoard's own
//! `EventAccumulator` (values equal to f32 precision, images decode to the rendered pixels),
//! an independent framing/CRC check in Rust, and its typed errors.

mod support;

use support::{masked_crc32c, read_events};

use protobuf::Message;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use tensorboard_proto::event::Event;
use trainer::Recorder;
use viz::synthetic::{SyntheticSpec, episode};
use viz::{RgbImage, TensorBoardRecorder, VizError, render_snapshot, write_config};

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
}, allow_nan=False))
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

/// Python's protobuf (upb) hands float fields out rounded to 15 significant digits, so a
/// read value is the logged f32 up to that rounding: it must round back to the same f32.
fn assert_f32_equal(read: &[(i64, f64)], logged: &[(usize, f64)], tag: &str) {
    assert_eq!(read.len(), logged.len(), "{tag}: number of points");
    for (&(step, v), &(e, want)) in read.iter().zip(logged) {
        assert_eq!(step, e as i64, "{tag}");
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

/// A real short training run (the smoke scenario, MLP policy) logged through the
/// TensorBoard recorder; Python TensorBoard's `EventAccumulator` must read back every
/// scalar equal — to f32 precision — to the run's own `metrics.csv` and `eval.csv`, and one
/// decodable square trajectory image per evaluation.
#[test]
fn python_tensorboard_reads_back_a_training_runs_metrics() {
    let Some(python) = support::python_with_tensorboard() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    let run_dir = dir.path().join("run");
    let tb = dir.path().join("tb");
    let scenario = support::workspace().join("scenarios/smoke.toml");
    let overrides = ["train.epochs=60", "train.eval_every=10"]
        .map(|s| drone_run::Override::parse_cli(s).expect("override"));
    let cfg = drone_run::RunConfig::load(&scenario, &overrides).expect("smoke scenario");
    {
        let mut rec = TensorBoardRecorder::new(&tb).expect("recorder");
        write_config(&tb, &cfg.to_toml_string().expect("toml")).expect("config");
        let opts = trainer::RunOptions {
            threads: Some(1),
            ..Default::default()
        };
        let outcome = drone_run::run_training(
            &cfg,
            drone_run::PolicyKind::MLP,
            3,
            &run_dir,
            opts,
            &mut [&mut rec],
        )
        .expect("training run");
        assert!(matches!(outcome, trainer::RunOutcome::Finished(_)));
        Recorder::flush(&mut rec).expect("flush");
    }
    let metrics = trainer::read_metrics(&run_dir).expect("metrics.csv");
    let evals = trainer::read_eval(&run_dir).expect("eval.csv");
    assert_eq!((metrics.len(), evals.len()), (60, 6));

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

    let column = |name: &str| -> Vec<(usize, f64)> {
        metrics
            .iter()
            .filter_map(|m| m.get(name).filter(|v| v.is_finite()).map(|v| (m.epoch, v)))
            .collect()
    };
    assert_f32_equal(
        &got.scalars["charts/reward"],
        &column("reward"),
        "charts/reward",
    );
    assert_f32_equal(
        &got.scalars["charts/support_rate"],
        &column("support_rate"),
        "charts/support_rate",
    );
    assert_f32_equal(&got.scalars["charts/qos"], &column("qos"), "charts/qos");
    assert_f32_equal(
        &got.scalars["charts/epsilon"],
        &column("epsilon"),
        "charts/epsilon",
    );
    let td = column("td_loss");
    assert!(!td.is_empty(), "the smoke run took no gradient step");
    assert_f32_equal(&got.scalars["losses/td"], &td, "losses/td");
    let grad_tag = got
        .scalars
        .keys()
        .find(|k| k.ends_with("grad_norm"))
        .expect("a grad_norm tag")
        .clone();
    assert_f32_equal(&got.scalars[&grad_tag], &column("grad_norm"), &grad_tag);
    let eval_col = |name: &str| -> Vec<(usize, f64)> {
        evals
            .iter()
            .filter_map(|e| e.get(name).map(|v| (e.epoch, v)))
            .collect()
    };
    assert_f32_equal(
        &got.scalars["eval/support_rate"],
        &eval_col("support_rate"),
        "eval/support_rate",
    );
    assert_f32_equal(&got.scalars["eval/qos"], &eval_col("qos"), "eval/qos");
    assert_f32_equal(
        &got.scalars["eval/reward"],
        &eval_col("reward"),
        "eval/reward",
    );

    let images = &got.images["eval/trajectory"];
    assert_eq!(images.len(), evals.len(), "one image per evaluation");
    for ((step, w, h, b64), e) in images.iter().zip(&evals) {
        assert_eq!(*step, e.epoch as i64);
        assert_eq!(
            (*w, *h),
            (256, 256),
            "square, so the swapped header is harmless"
        );
        let img = RgbImage::from_png(&b64_decode(b64)).expect("image decodes");
        assert_eq!((img.width, img.height), (256, 256));
        let first = &img.pixels[..3];
        assert!(
            img.pixels.chunks(3).filter(|p| *p != first).count() > 1000,
            "blank image"
        );
    }
    // The last evaluation's image is the render of the episode the run kept.
    let kept = trainer::load_episodes::<drone_env::EpisodeRecord>(&run_dir).expect("episodes");
    let (_, last) = kept
        .iter()
        .find(|(n, _)| n == "final_eval_0")
        .expect("final_eval_0");
    let t = last.frames.len() - 1;
    let img = RgbImage::from_png(&b64_decode(&images[images.len() - 1].3)).expect("decode");
    assert_eq!(img, render_snapshot(last, t, 256).expect("render"));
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

/// The (tag, step) pairs of the scalar and image events of every event file in `dir`, read
/// with the independent reader above, and the number of event files.
fn tagged_steps(dir: &Path) -> (Vec<(String, i64)>, usize) {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("ls")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.to_string_lossy().contains("tfevents"))
        .collect();
    files.sort();
    let mut out = Vec::new();
    for f in &files {
        for ev in read_events(f) {
            for v in ev.get_summary().get_value() {
                out.push((v.get_tag().to_string(), ev.get_step()));
            }
        }
    }
    (out, files.len())
}

/// A run resumed at step k: the events of earlier attempts (one killed after logging past its
/// checkpoint, its last record torn) are kept below k, once, and dropped from k on; a run
/// restarted from 0 drops them all. Read back by Rust and by Python's `EventAccumulator`.
#[test]
fn open_run_keeps_one_value_per_tag_and_step_across_restarts() {
    let dir = tempfile::tempdir().expect("tmp");
    let tb = dir.path().join("tb");
    let img = RgbImage {
        width: 32,
        height: 32,
        pixels: vec![200; 3 * 32 * 32],
    };
    let log = |rec: &mut TensorBoardRecorder, steps: std::ops::Range<usize>| {
        for s in steps {
            rec.add_scalar("x", s, s as f64).expect("scalar");
            if s % 5 == 0 {
                rec.add_image("img", s, &img).expect("image");
            }
        }
        rec.sync().expect("sync");
    };
    // attempt 1 logs 0..10 (checkpoint at 6, say); attempt 2, resumed at 6 by an older
    // version that kept every file, logs 6..12 and is killed in the middle of a record
    let mut a = TensorBoardRecorder::new(&tb).expect("a");
    log(&mut a, 0..10);
    drop(a);
    let mut b = TensorBoardRecorder::new(&tb).expect("b");
    log(&mut b, 6..12);
    let torn = b.event_file().to_path_buf();
    drop(b);
    let mut bytes = std::fs::read(&torn).expect("r");
    bytes.extend_from_slice(&[9, 0, 0, 0, 0, 0, 0, 0, 1, 2]);
    std::fs::write(&torn, bytes).expect("w");
    let (before, n_files) = tagged_steps_lenient(&tb);
    assert_eq!(n_files, 2);
    assert!(
        before.len() > 12 + 3,
        "duplicates before the fix: {before:?}"
    );

    // resumed at 9 (its checkpoint): 0..9 kept once, 9.. logged again
    let mut c = TensorBoardRecorder::open_run(&tb, 9).expect("resume");
    log(&mut c, 9..14);
    drop(c);
    let (steps, n_files) = tagged_steps(&tb);
    assert_eq!(n_files, 1, "the old event files are replaced");
    let mut want: Vec<(String, i64)> = (0..14).map(|s| ("x".to_string(), s)).collect();
    want.extend([0, 5, 10].map(|s| ("img".to_string(), s)));
    let mut got = steps.clone();
    got.sort();
    want.sort();
    assert_eq!(got, want);

    if let Some(python) = support::python_with_tensorboard() {
        let script = dir.path().join("read.py");
        std::fs::write(&script, READER).expect("script");
        let out = std::process::Command::new(&python)
            .arg(&script)
            .arg(&tb)
            .output()
            .expect("run python");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let got: PyOut = serde_json::from_slice(&out.stdout).expect("python output");
        let x: Vec<(i64, f64)> = (0..14).map(|s| (s, s as f64)).collect();
        assert_eq!(got.scalars["x"], x);
        let img_steps: Vec<i64> = got.images["img"].iter().map(|i| i.0).collect();
        assert_eq!(img_steps, [0, 5, 10]);
    }

    // restarted from scratch: nothing of the earlier attempts remains
    let d = TensorBoardRecorder::open_run(&tb, 0).expect("restart");
    drop(d);
    assert_eq!(tagged_steps(&tb), (Vec::new(), 1));
}

/// [`tagged_steps`] for files that may end in a torn record: reads up to it.
fn tagged_steps_lenient(dir: &Path) -> (Vec<(String, i64)>, usize) {
    let mut n = 0;
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).expect("ls") {
        let p = e.expect("entry").path();
        if !p.to_string_lossy().contains("tfevents") {
            continue;
        }
        n += 1;
        let bytes = std::fs::read(&p).expect("r");
        let mut rest = &bytes[..];
        while rest.len() >= 12 {
            let len = u64::from_le_bytes(rest[..8].try_into().expect("8")) as usize;
            if rest.len() < 16 + len {
                break;
            }
            let ev = Event::parse_from_bytes(&rest[12..12 + len]).expect("event");
            for v in ev.get_summary().get_value() {
                out.push((v.get_tag().to_string(), ev.get_step()));
            }
            rest = &rest[16 + len..];
        }
    }
    (out, n)
}

/// Byte offsets of the records of a well-framed event file.
fn record_offsets(bytes: &[u8]) -> Vec<usize> {
    let mut offsets = Vec::new();
    let mut at = 0;
    while at < bytes.len() {
        offsets.push(at);
        let len = u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8")) as usize;
        at += 16 + len;
    }
    offsets
}

/// One TFRecord: length, masked CRC of the length, data, masked CRC of the data.
fn framed(data: &[u8]) -> Vec<u8> {
    let len = (data.len() as u64).to_le_bytes();
    let mut out = len.to_vec();
    out.extend_from_slice(&masked_crc32c(&len).to_le_bytes());
    out.extend_from_slice(data);
    out.extend_from_slice(&masked_crc32c(data).to_le_bytes());
    out
}

/// An earlier attempt's event file, steps 0..10 of `x`, whose record of step 5 is spoiled by
/// `spoil` (given the file and the record's offset): resumed at step 9, the steps before the
/// spoiled record are kept, and the file's bytes from that record on are kept aside — byte for
/// byte, in a file TensorBoard does not read — rather than deleted.
fn check_unreadable_rest_is_kept_aside(spoil: fn(&mut Vec<u8>, usize)) {
    let dir = tempfile::tempdir().expect("tmp");
    let tb = dir.path().join("tb");
    let mut a = TensorBoardRecorder::new(&tb).expect("a");
    for s in 0..10 {
        a.add_scalar("x", s, s as f64).expect("scalar");
    }
    a.sync().expect("sync");
    let old = a.event_file().to_path_buf();
    drop(a);
    let mut bytes = std::fs::read(&old).expect("r");
    // record 0 is the file-version record, record 1 + s the scalar of step s
    let at = record_offsets(&bytes)[1 + 5];
    spoil(&mut bytes, at);
    std::fs::write(&old, &bytes).expect("w");

    let mut c = TensorBoardRecorder::open_run(&tb, 9).expect("resume");
    c.add_scalar("x", 9, 9.0).expect("scalar");
    drop(c);
    let (steps, n_files) = tagged_steps(&tb);
    assert_eq!(n_files, 1, "one event file");
    let want: Vec<(String, i64)> = [0, 1, 2, 3, 4, 9].map(|s| ("x".to_string(), s)).into();
    assert_eq!(steps, want);
    let aside: Vec<PathBuf> = std::fs::read_dir(&tb)
        .expect("ls")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.to_string_lossy().contains("kept-aside"))
        .collect();
    assert_eq!(
        aside.len(),
        1,
        "the unreadable rest is kept aside: {aside:?}"
    );
    let name = aside[0].file_name().expect("name").to_string_lossy();
    assert!(!name.contains("tfevents"), "TensorBoard would read {name}");
    assert!(name.ends_with(&format!(".from-byte-{at}")), "{name}");
    assert_eq!(std::fs::read(&aside[0]).expect("r"), bytes[at..]);
}

#[test]
fn the_rest_after_an_undecodable_event_is_kept_aside() {
    // a well-framed record whose data is no protobuf Event (a varint cut short)
    check_unreadable_rest_is_kept_aside(|bytes, at| {
        let len = u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8")) as usize;
        let garbage = framed(&[0xff, 0xff, 0xff]);
        bytes.splice(at..at + 16 + len, garbage);
    });
}

#[test]
fn the_rest_after_a_corrupt_record_is_kept_aside() {
    // one flipped bit in the record's data: its checksum no longer matches
    check_unreadable_rest_is_kept_aside(|bytes, at| bytes[at + 14] ^= 0x10);
}
