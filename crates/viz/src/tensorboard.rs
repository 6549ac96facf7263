//! TensorBoard event files, written with `tensorboard-rs` 0.5.9's encoders.
//!
//! How its known limits are kept away from the user:
//! - **I/O panics.** `tensorboard-rs`'s `SummaryWriter` writes from a background thread and
//!   `expect`s every I/O result (a full disk or a vanished folder panics, and its `Drop`
//!   panics after that). We therefore do not use its writer: the folder is created and
//!   checked here, the event file is opened here (`create_new`, never clobbering another
//!   file), and records are framed with `tensorboard_rs::record_writer::RecordWriter`
//!   (which *returns* `io::Result`) on our own buffered file. Every I/O error is a
//!   [`VizError`], and `flush` really reaches the operating system when it returns.
//! - **Panicking encoders and stubs.** Summaries are built with
//!   `tensorboard_rs::summary::{scalar, image}` inside `std::panic::catch_unwind`; image
//!   dimensions are checked before the call. `add_text`, `add_hparams`, `add_histogram`
//!   and `add_images` (all `unimplemented!()`) are never called.
//! - **Swapped image dimensions.** `summary::image` takes `dim = [3, width, height]` and
//!   stores height and width swapped in the header, so every image logged here is square.
//! - **No text summaries**: the resolved configuration is written next to the event file
//!   by [`write_config`] (`config.toml`). `add_hparams` is replaced by the HParams plugin's
//!   records built from `tensorboard-proto`'s types ([`crate::hparams`]).
//!
//! **Restarts and resumes** ([`TensorBoardRecorder::open_run`]): a run folder's TensorBoard
//! folder holds exactly one value per (tag, step). A run restarted from epoch 0 removes the
//! event files of earlier attempts; a run resumed at epoch `k` keeps their events before step
//! `k` — copied into its own new event file, the old files then removed — and drops the rest,
//! which it is about to log again (a process killed after its last checkpoint logged some of
//! them already). Every record is handed to the operating system as it is logged, so the
//! events before a checkpoint are on file whatever the order in which the training loop
//! writes its checkpoint and flushes its recorders. A torn last record of a killed writer is
//! dropped, and events repeated by a process killed while it was compacting are kept once. The
//! rest of an event file from its first undecodable or corrupt record on (a checksum mismatch,
//! an event that does not decode) is not copied and not deleted: it is kept aside in
//! `kept-aside.<event file's suffix>.from-byte-<offset>` next to the event files (a name
//! TensorBoard does not read), with a warning ([`TensorBoardRecorder::kept_aside`]).

use crate::{RgbImage, VizError, image::write_atomic, snapshot::render_snapshot};
use drone_env::EpisodeRecord;
use protobuf::Message;
use std::fs::{File, OpenOptions};
use std::io::BufWriter;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::SystemTime;
use tensorboard_proto::event::Event;
use tensorboard_proto::summary::Summary;
use tensorboard_rs::record_writer::RecordWriter;
use trainer::{Recorder, RecorderError};

/// Default side of the trajectory image logged per evaluation, pixels.
pub const DEFAULT_IMAGE_PX: u32 = 256;

/// A [`Recorder`] writing one TensorBoard event file into a folder.
///
/// Scalars are logged as `f32` (TensorBoard's `simple_value`) at `step = epoch`. For each
/// evaluation episode with `index < images_per_eval` (default: only index 0), the final frame
/// of the episode — drones, coverage disks, their whole paths — is logged as a square PNG image under `eval/trajectory` (`eval/trajectory_{index}` for `index ≥ 1`).
pub struct TensorBoardRecorder {
    dir: PathBuf,
    path: PathBuf,
    writer: RecordWriter<BufWriter<File>>,
    file: File,
    image_px: u32,
    images_per_eval: usize,
    kept_aside: Vec<PathBuf>,
    /// The (tag, step) pairs copied from earlier event files by [`TensorBoardRecorder::open_run`].
    copied: std::collections::BTreeSet<(String, i64)>,
}

impl TensorBoardRecorder {
    /// Create `dir` if needed, check it is a writable folder, and open a new event file
    /// `events.out.tfevents.<unix secs>.qmdrl.<pid>.<n>` in it (`n` chosen so no existing
    /// file is touched). Writes the `brain.Event:2` file-version record.
    pub fn new(dir: &Path) -> Result<Self, VizError> {
        std::fs::create_dir_all(dir).map_err(|e| VizError::io("create folder", dir, e))?;
        let meta = std::fs::metadata(dir).map_err(|e| VizError::io("inspect", dir, e))?;
        if !meta.is_dir() {
            return Err(VizError::io(
                "use as a folder",
                dir,
                std::io::Error::new(std::io::ErrorKind::NotADirectory, "not a folder"),
            ));
        }
        let secs = SystemTime::now()
            .duration_since(SystemTime::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        let pid = std::process::id();
        let mut n = 0u32;
        let (path, file) = loop {
            let path = dir.join(format!("events.out.tfevents.{secs:010}.qmdrl.{pid}.{n}"));
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(f) => break (path, f),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && n < 1000 => n += 1,
                Err(e) => return Err(VizError::io("create event file", path, e)),
            }
        };
        let clone = file
            .try_clone()
            .map_err(|e| VizError::io("open", &path, e))?;
        let mut rec = TensorBoardRecorder {
            dir: dir.to_path_buf(),
            path,
            writer: RecordWriter::new(BufWriter::new(clone)),
            file,
            image_px: DEFAULT_IMAGE_PX,
            images_per_eval: 1,
            kept_aside: Vec::new(),
            copied: std::collections::BTreeSet::new(),
        };
        let mut ev = Event::new();
        ev.set_wall_time(wall_time());
        ev.set_file_version("brain.Event:2".to_string());
        rec.write_event(&ev)?;
        rec.flush_os()?;
        Ok(rec)
    }

    /// Open `dir` for a run whose first record is at `first_step` (see the module docs):
    /// event files already in `dir` are replaced by one new event file holding their events at
    /// steps below `first_step`, each (tag, step) once — none when `first_step` is 0, as for a
    /// run starting from scratch. The unreadable rest of an old file is kept aside
    /// ([`TensorBoardRecorder::kept_aside`]).
    pub fn open_run(dir: &Path, first_step: usize) -> Result<Self, VizError> {
        let old = event_files(dir)?;
        let mut rec = Self::new(dir)?;
        if first_step > 0 {
            let mut seen = std::collections::BTreeSet::new();
            for file in &old {
                rec.copy_events_before(file, first_step, &mut seen)?;
            }
            rec.copied = seen;
        }
        rec.sync()?;
        for file in old {
            std::fs::remove_file(&file).map_err(|e| VizError::io("remove", &file, e))?;
        }
        Ok(rec)
    }

    /// Copy the events of `file` at steps below `first_step` not yet in `seen` into this
    /// recorder's file. From an undecodable or corrupt record on, the rest of `file` is kept
    /// aside ([`KEPT_ASIDE_PREFIX`]) with a warning; a torn last record is dropped.
    fn copy_events_before(
        &mut self,
        file: &Path,
        first_step: usize,
        seen: &mut std::collections::BTreeSet<(String, i64)>,
    ) -> Result<(), VizError> {
        let read = read_records(file)?;
        let mut unreadable = read.unreadable_from.map(|at| (at, read.why.clone()));
        for (offset, bytes) in &read.records {
            let ev = match Event::parse_from_bytes(bytes) {
                Ok(ev) => ev,
                Err(e) => {
                    unreadable = Some((*offset, format!("undecodable event: {e}")));
                    break;
                }
            };
            let Some(tag) = ev.get_summary().get_value().first().map(|v| v.get_tag()) else {
                continue; // the file-version record, written anew by `new`
            };
            let step = ev.get_step();
            if step >= 0
                && (step as u64) < first_step as u64
                && seen.insert((tag.to_string(), step))
            {
                self.writer
                    .write(bytes)
                    .map_err(|e| VizError::io("write", &self.path, e))?;
            }
        }
        if let Some((offset, why)) = unreadable {
            self.keep_aside(file, &read.bytes[offset..], offset, &why)?;
        }
        Ok(())
    }

    /// Write `rest` (the bytes of `file` from `offset` on) to a sibling file that TensorBoard
    /// does not read, and warn.
    fn keep_aside(
        &mut self,
        file: &Path,
        rest: &[u8],
        offset: usize,
        why: &str,
    ) -> Result<(), VizError> {
        let name = file
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let stem = name.strip_prefix(EVENT_FILE_PREFIX).unwrap_or(&name);
        let aside = self
            .dir
            .join(format!("{KEPT_ASIDE_PREFIX}{stem}.from-byte-{offset}"));
        write_atomic(&aside, rest)?;
        tracing::warn!(
            "{}: {why} at byte {offset}; the {} bytes from there on are not in the resumed \
             TensorBoard log but kept aside in {}",
            file.display(),
            rest.len(),
            aside.display()
        );
        self.kept_aside.push(aside);
        Ok(())
    }

    /// The files [`TensorBoardRecorder::open_run`] kept aside: the unreadable rest of an earlier
    /// event file (from its first undecodable or corrupt record on), one file per event file.
    pub fn kept_aside(&self) -> &[PathBuf] {
        &self.kept_aside
    }

    /// Whether the events copied by [`TensorBoardRecorder::open_run`] hold `tag` at `step`.
    pub(crate) fn holds(&self, tag: &str, step: i64) -> bool {
        self.copied.contains(&(tag.to_string(), step))
    }

    /// Side of the logged trajectory images (square; clamped to `32..=4096` when rendered).
    pub fn with_image_size(mut self, px: u32) -> Self {
        self.image_px = px.clamp(32, 4096);
        self
    }

    /// How many episodes per evaluation get an image (0 = none).
    pub fn with_images_per_eval(mut self, n: usize) -> Self {
        self.images_per_eval = n;
        self
    }

    /// The folder given to [`TensorBoardRecorder::new`].
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The event file being written.
    pub fn event_file(&self) -> &Path {
        &self.path
    }

    /// Log one scalar (stored as `f32`) at `step`.
    pub fn add_scalar(&mut self, tag: &str, step: usize, value: f64) -> Result<(), VizError> {
        let v = value as f32;
        let summary = guarded(|| tensorboard_rs::summary::scalar(tag, v))?;
        self.write_summary(summary, step)
    }

    /// Log a **square** RGB image at `step` (non-square images are refused: tensorboard-rs
    /// would store their width and height swapped).
    pub fn add_image(&mut self, tag: &str, step: usize, img: &RgbImage) -> Result<(), VizError> {
        if img.width != img.height || img.width == 0 {
            return Err(VizError::InvalidInput(format!(
                "TensorBoard images must be square and non-empty, got {}×{}",
                img.width, img.height
            )));
        }
        if img.pixels.len() != 3 * img.width as usize * img.height as usize {
            return Err(VizError::InvalidInput(format!(
                "{} bytes for a {}×{} RGB image",
                img.pixels.len(),
                img.width,
                img.height
            )));
        }
        let dim = [3, img.width as usize, img.height as usize];
        let summary = guarded(|| tensorboard_rs::summary::image(tag, &img.pixels, &dim))?;
        self.write_summary(summary, step)
    }

    /// Render the last frame of `record` and log it under `tag`.
    pub fn add_episode_image(
        &mut self,
        tag: &str,
        step: usize,
        record: &EpisodeRecord,
    ) -> Result<(), VizError> {
        let t = record.frames.len().saturating_sub(1);
        let img = render_snapshot(record, t, self.image_px)?;
        self.add_image(tag, step, &img)
    }

    /// Push buffered records to the operating system (visible to a running TensorBoard and
    /// safe against a crash of this process).
    pub fn flush_os(&mut self) -> Result<(), VizError> {
        self.writer
            .flush()
            .map_err(|e| VizError::io("flush", &self.path, e))
    }

    /// Flush and `fsync` the event file (safe against a crash of the machine).
    pub fn sync(&mut self) -> Result<(), VizError> {
        self.flush_os()?;
        self.file
            .sync_data()
            .map_err(|e| VizError::io("sync", &self.path, e))
    }

    pub(crate) fn write_summary(&mut self, summary: Summary, step: usize) -> Result<(), VizError> {
        let mut ev = Event::new();
        ev.set_wall_time(wall_time());
        ev.set_step(step as i64);
        ev.set_summary(summary);
        self.write_event(&ev)
    }

    fn write_event(&mut self, ev: &Event) -> Result<(), VizError> {
        let bytes = ev
            .write_to_bytes()
            .map_err(|e| VizError::TensorBoard(format!("encode event: {e}")))?;
        self.writer
            .write(&bytes)
            .map_err(|e| VizError::io("write", &self.path, e))?;
        // each record reaches the operating system as it is logged (one write per record):
        // a process killed at any point loses at most the record it was writing, never
        // records of epochs that a checkpoint written afterwards covers
        self.flush_os()
    }
}

impl std::fmt::Debug for TensorBoardRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TensorBoardRecorder")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

/// Prefix of the event files TensorBoard reads.
const EVENT_FILE_PREFIX: &str = "events.out.tfevents.";

/// The event files in `dir`, sorted by name (their second field is the creation time, so this
/// is the order they were written in); none when `dir` does not exist.
fn event_files(dir: &Path) -> Result<Vec<PathBuf>, VizError> {
    let entries = match std::fs::read_dir(dir) {
        Ok(d) => d,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(VizError::io("list", dir, e)),
    };
    let mut files: Vec<PathBuf> = entries
        .flatten()
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with(EVENT_FILE_PREFIX)
        })
        .map(|e| e.path())
        .collect();
    files.sort();
    Ok(files)
}

/// Prefix of the files holding the unreadable rest of an event file
/// ([`TensorBoardRecorder::kept_aside`]); the name holds no `tfevents`, so TensorBoard skips it.
pub const KEPT_ASIDE_PREFIX: &str = "kept-aside.";

/// A TFRecord file read up to its first unreadable record.
struct Records {
    /// The whole file.
    bytes: Vec<u8>,
    /// Each readable record's data, with the byte offset of the record in the file.
    records: Vec<(usize, Vec<u8>)>,
    /// Offset of the first corrupt record (a CRC mismatch), when reading stopped there; `None`
    /// at the end of the file or at a torn last record (a length header whose data runs past
    /// the end, or fewer bytes than a header: a writer killed mid-record), which is dropped.
    unreadable_from: Option<usize>,
    /// What made that record unreadable.
    why: String,
}

/// The records of a TFRecord file (`u64` length, masked CRC-32C of the length, data, masked
/// CRC-32C of the data, little-endian), up to the first torn or corrupt one ([`Records`]).
fn read_records(path: &Path) -> Result<Records, VizError> {
    use tensorboard_rs::masked_crc32c::masked_crc32c;
    let bytes = std::fs::read(path).map_err(|e| VizError::io("read", path, e))?;
    let word = |b: &[u8]| u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    let mut records = Vec::new();
    let mut at = 0;
    let mut unreadable = None;
    while bytes.len() - at >= 12 {
        let rest = &bytes[at..];
        let len_bytes = &rest[..8];
        if masked_crc32c(len_bytes) != word(&rest[8..12]) {
            unreadable = Some("a record length whose checksum does not match");
            break;
        }
        let mut len8 = [0u8; 8];
        len8.copy_from_slice(len_bytes);
        let Some(end) = usize::try_from(u64::from_le_bytes(len8))
            .ok()
            .and_then(|len| len.checked_add(16))
            .filter(|&e| e <= rest.len())
        else {
            break; // torn: the record runs past the end of the file
        };
        let data = &rest[12..end - 4];
        if masked_crc32c(data) != word(&rest[end - 4..end]) {
            unreadable = Some("a record whose data checksum does not match");
            break;
        }
        records.push((at, data.to_vec()));
        at += end;
    }
    Ok(Records {
        unreadable_from: unreadable.map(|_| at),
        why: unreadable.unwrap_or_default().to_string(),
        records,
        bytes,
    })
}

pub(crate) fn wall_time() -> f64 {
    SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// Run a `tensorboard-rs` encoder, turning a panic into an error.
fn guarded<T>(f: impl FnOnce() -> T) -> Result<T, VizError> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|p| {
        let msg = p
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| p.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "panic".to_string());
        VizError::TensorBoard(format!("tensorboard-rs panicked: {msg}"))
    })
}

fn rec_err(e: VizError) -> RecorderError {
    RecorderError {
        recorder: "tensorboard".to_string(),
        message: e.to_string(),
    }
}

impl Recorder for TensorBoardRecorder {
    fn scalar(&mut self, tag: &str, epoch: usize, value: f64) -> Result<(), RecorderError> {
        self.add_scalar(tag, epoch, value).map_err(rec_err)
    }

    fn episode(
        &mut self,
        epoch: usize,
        index: usize,
        record: &dyn std::any::Any,
    ) -> Result<(), RecorderError> {
        // trajectory pictures exist for the drone environment's records only
        let Some(record) = record.downcast_ref::<EpisodeRecord>() else {
            return Ok(());
        };
        if index >= self.images_per_eval {
            return Ok(());
        }
        let tag = if index == 0 {
            "eval/trajectory".to_string()
        } else {
            format!("eval/trajectory_{index}")
        };
        self.add_episode_image(&tag, epoch, record).map_err(rec_err)
    }

    fn flush(&mut self) -> Result<(), RecorderError> {
        self.flush_os().map_err(rec_err)
    }
}

impl Drop for TensorBoardRecorder {
    fn drop(&mut self) {
        if let Err(e) = self.flush_os() {
            tracing::warn!("TensorBoard event file not flushed on close: {e}");
        }
    }
}

/// File name of the resolved configuration written by [`write_config`].
pub const CONFIG_FILE: &str = "config.toml";

/// Write the resolved configuration as `dir/config.toml` (atomically), next to the event
/// file — TensorBoard's text and hparams plugins cannot be written with tensorboard-rs.
/// Returns the path written.
pub fn write_config(dir: &Path, toml_text: &str) -> Result<PathBuf, VizError> {
    let path = dir.join(CONFIG_FILE);
    write_atomic(&path, toml_text.as_bytes())?;
    Ok(path)
}
