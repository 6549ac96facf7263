//! Helpers shared by the integration tests: finding external tools, under the workspace's skip
//! rule (`testkit`: skip with a clear message on a developer's machine, fail when `CI=true`).

#![allow(dead_code)]

use protobuf::Message;
use std::path::{Path, PathBuf};
use tensorboard_proto::event::Event;

/// The workspace root ([`testkit::workspace`]).
pub fn workspace() -> PathBuf {
    testkit::workspace()
}

/// A Python interpreter that can `import tensorboard` ([`testkit::python_with`]).
pub fn python_with_tensorboard() -> Option<PathBuf> {
    testkit::python_with(
        "tensorboard.backend.event_processing.event_accumulator",
        "set up: python3 -m venv .venv && .venv/bin/pip install tensorboard",
    )
}

/// Headless Chromium: `$CHROMIUM`, else `chromium`, `chromium-browser` on the PATH.
pub fn chromium() -> Option<PathBuf> {
    let mut candidates = Vec::new();
    if let Some(p) = std::env::var_os("CHROMIUM") {
        candidates.push(PathBuf::from(p));
    }
    candidates.extend(["chromium", "chromium-browser"].map(PathBuf::from));
    testkit::program_with_version(
        "headless Chromium",
        &candidates,
        "Debian: apt-get install -y chromium",
    )
}

/// CRC-32C (Castagnoli), bit by bit, and TensorFlow's mask — written from the TFRecord
/// format description, independently of tensorboard-rs.
pub fn masked_crc32c(data: &[u8]) -> u32 {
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
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// Every event of a TFRecord event file, each record's two checksums asserted.
pub fn read_events(path: &Path) -> Vec<Event> {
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
