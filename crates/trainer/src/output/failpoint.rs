//! Test-only pause points, compiled only with the `failpoints` cargo feature.
//!
//! With the feature, [`test_pause`] reads `QMDRL_TEST_PAUSE=point` (or `point@n`, the n-th
//! time): a process reaching `point` creates the file named by `QMDRL_TEST_PAUSE_MARKER` and
//! sleeps, so a test can `kill -9` it exactly there. Points: `checkpoint-temp` and
//! `summary-temp` (the temporary file of the atomic write is written and fsynced, not yet
//! renamed), `checkpoint-done` (the checkpoint is in place; the loop has not yet flushed its
//! recorders) and `after-summary` (between the two final writes).
//!
//! Without the feature — every build a user runs — `test_pause` is an empty function: no
//! environment lookup, no sleep, and the variable names are not in the binary.
//! `xtask/tests/crash.rs` builds its own `xtask --features failpoints` in `target/failpoints`.

/// Environment variable naming the test-only pause point: `point` or `point@n` (the n-th time
/// the point is reached in this process, 1-based).
#[cfg(feature = "failpoints")]
pub const TEST_PAUSE_ENV: &str = "QMDRL_TEST_PAUSE";
/// Environment variable naming the marker file a paused process creates.
#[cfg(feature = "failpoints")]
pub const TEST_PAUSE_MARKER_ENV: &str = "QMDRL_TEST_PAUSE_MARKER";
/// How long a paused process sleeps before it goes on (the test kills it long before).
#[cfg(feature = "failpoints")]
const TEST_PAUSE_SECONDS: u64 = 120;

/// Test-only: when [`TEST_PAUSE_ENV`] selects `point` (and this is its selected occurrence),
/// create the marker file named by [`TEST_PAUSE_MARKER_ENV`] (holding the point's name), then
/// sleep so that a test can `kill -9` the process at exactly this point. Does nothing when the
/// variable is unset or names another point.
#[cfg(feature = "failpoints")]
pub fn test_pause(point: &str) {
    static HITS: std::sync::Mutex<std::collections::BTreeMap<String, usize>> =
        std::sync::Mutex::new(std::collections::BTreeMap::new());
    let Ok(spec) = std::env::var(TEST_PAUSE_ENV) else {
        return;
    };
    let (name, nth) = match spec.split_once('@') {
        Some((n, k)) => (n, k.trim().parse::<usize>().unwrap_or(1)),
        None => (spec.as_str(), 1),
    };
    if name.trim() != point {
        return;
    }
    let hit = match HITS.lock() {
        Ok(mut hits) => {
            let c = hits.entry(point.to_string()).or_insert(0);
            *c += 1;
            *c
        }
        Err(_) => return,
    };
    if hit != nth {
        return;
    }
    if let Some(marker) = std::env::var_os(TEST_PAUSE_MARKER_ENV) {
        let _ = std::fs::write(&marker, point);
    }
    eprintln!("test hook: paused at `{point}` (occurrence {hit}) for {TEST_PAUSE_SECONDS} s");
    std::thread::sleep(std::time::Duration::from_secs(TEST_PAUSE_SECONDS));
}

/// Without the `failpoints` feature: nothing.
#[cfg(not(feature = "failpoints"))]
#[inline(always)]
pub fn test_pause(_point: &str) {}
