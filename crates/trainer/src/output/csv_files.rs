//! Every CSV file of a run folder — `metrics.csv`, `eval.csv`, `timing.csv`,
//! `deployed-{label}.csv`, `eval-{overrides}.csv` and the [`CsvRecorder`]'s file — read and
//! written through the `csv` crate, in one configuration: comma-separated, `\n`-terminated,
//! fields quoted only where they must be (none of the numbers this workspace writes is).
//!
//! Numbers are formatted here ([`fmt_f64`], Rust's shortest round-trip `Display`) and handed to
//! the writer as text, never through serde's float serialisation (which formats differently):
//! the files stay byte-identical to the ones written before the crate was used. Reading goes
//! through serde (`Option<f64>` for a field that may be empty).
//!
//! **Appendable logs and resume.** `metrics.csv`, `eval.csv` and `timing.csv` are appended row
//! by row ([`CsvFile`]) and fsynced before every checkpoint, which records their byte lengths
//! ([`CsvFile::sync`] returns the length made durable). On resume ([`RunDir::open_csv`]) the
//! csv reader's positions find the row boundaries: the file is cut back to the recorded length
//! when that length is the end of the header or of a whole row (rows with strictly increasing
//! epochs below the checkpoint's) — dropping rows a crashed later process appended and a torn
//! last line. A file shorter than recorded, or whose recorded bytes are not whole rows, is an
//! error ([`CsvError::Short`], [`CsvError::NotAsRecorded`]) naming the missing epochs; it is
//! never silently kept shorter.

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::{RunDir, io, write_atomic};
use crate::TrainError;
use crate::checkpoint::{CsvLengths, TrainState};
use crate::recorder::{Recorder, RecorderError};

/// Columns of `timing.csv`: `wall_s` is the whole epoch, `eval_s` its evaluation (0 when none
/// ran), `steps_per_s` the training steps over the training time `wall_s − eval_s`.
pub const TIMING_HEADER: [&str; 4] = ["epoch", "wall_s", "steps_per_s", "eval_s"];

/// A CSV file that does not read as it must.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CsvError {
    /// A row or header does not parse (wrong field count, not a number, bad UTF-8, …).
    #[error("{}: line {line}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// The 1-based line.
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// A log is shorter than the checkpoint recorded: rows it counted are gone.
    #[error(
        "{}: {found} bytes, but the checkpoint after epoch {epoch} recorded {recorded}: the rows \
         of epochs {missing} are missing",
        path.display()
    )]
    Short {
        /// The file.
        path: PathBuf,
        /// Its length.
        found: u64,
        /// The length the checkpoint recorded.
        recorded: u64,
        /// The checkpoint's epoch (completed epochs).
        epoch: usize,
        /// The epochs whose rows are missing, as `a–b`.
        missing: String,
    },
    /// A log's first `recorded` bytes are not the header and whole rows below the checkpoint's
    /// epoch (the file was rewritten or corrupted).
    #[error(
        "{}: its first {recorded} bytes, the length the checkpoint after epoch {epoch} recorded, \
         are not the header and whole rows: {reason}",
        path.display()
    )]
    NotAsRecorded {
        /// The file.
        path: PathBuf,
        /// The length the checkpoint recorded.
        recorded: u64,
        /// The checkpoint's epoch.
        epoch: usize,
        /// Where and why scanning stopped.
        reason: String,
    },
}

/// A csv-crate error while reading `path`, as a typed error with its line (an I/O error stays
/// an I/O error).
fn read_error(path: &Path, e: csv::Error) -> TrainError {
    if e.is_io_error() {
        return write_error(path, e);
    }
    CsvError::Parse {
        path: path.to_path_buf(),
        line: e.position().map_or(0, |p| p.line()),
        message: e.to_string(),
    }
    .into()
}

/// A csv-crate error while writing `path` (only I/O can fail there).
fn write_error(path: &Path, e: csv::Error) -> TrainError {
    let message = e.to_string();
    match e.into_kind() {
        csv::ErrorKind::Io(e) => io(path, e),
        _ => TrainError::Io {
            path: path.to_path_buf(),
            message,
        },
    }
}

/// The writer every CSV file goes through (records are written whole, no header of its own).
fn writer<W: Write>(w: W) -> csv::Writer<W> {
    csv::WriterBuilder::new().has_headers(false).from_writer(w)
}

/// A reader over a file's bytes, its first line the header; every row must have the header's
/// field count.
fn reader(bytes: &[u8]) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(false)
        .from_reader(bytes)
}

/// `records` as the bytes of a CSV file.
fn to_bytes<I, R>(path: &Path, records: I) -> Result<Vec<u8>, TrainError>
where
    I: IntoIterator<Item = R>,
    R: IntoIterator,
    R::Item: AsRef<[u8]>,
{
    let mut w = writer(Vec::new());
    for r in records {
        w.write_record(r).map_err(|e| write_error(path, e))?;
    }
    w.into_inner().map_err(|e| io(path, e.into_error()))
}

/// Format a float for the CSV files: shortest round-trip form, `NaN` for "none".
pub fn fmt_f64(v: f64) -> String {
    format!("{v}")
}

/// The header of a CSV with `epoch` and `columns`.
pub fn csv_header(columns: &[String]) -> Vec<String> {
    std::iter::once("epoch".to_string())
        .chain(columns.iter().cloned())
        .collect()
}

/// A file counting the bytes written through it.
#[derive(Debug)]
struct Counted {
    file: File,
    bytes: u64,
}

impl Write for Counted {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.bytes += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

/// An append-only CSV log (`metrics.csv`, `eval.csv`, `timing.csv`).
#[derive(Debug)]
pub struct CsvFile {
    path: PathBuf,
    w: csv::Writer<Counted>,
}

impl CsvFile {
    /// Append one row (fields already formatted).
    pub fn row(&mut self, fields: &[String]) -> Result<(), TrainError> {
        self.w
            .write_record(fields)
            .map_err(|e| write_error(&self.path, e))
    }

    /// Flush to the OS and fsync; returns the file's length, now durable (what a checkpoint
    /// records).
    pub fn sync(&mut self) -> Result<u64, TrainError> {
        self.w.flush().map_err(|e| io(&self.path, e))?;
        let counted = self.w.get_ref();
        counted.file.sync_data().map_err(|e| io(&self.path, e))?;
        Ok(counted.bytes)
    }
}

/// How far a log reads as the header and whole rows ([`scan`]).
#[derive(Debug, Default)]
struct Scan {
    /// The byte position after the header line (`None`: no whole, matching header).
    header_end: Option<u64>,
    /// Each whole row's epoch and the byte position after it.
    rows: Vec<(usize, u64)>,
    /// Where scanning stopped before the end, and why.
    stopped: Option<String>,
}

impl Scan {
    /// Whether `len` is the end of the header or of a whole row.
    fn is_boundary(&self, len: u64) -> bool {
        self.header_end == Some(len) || self.rows.iter().any(|&(_, end)| end == len)
    }
}

/// Read `bytes` with the csv reader as `header` then rows, each ending with a newline, with
/// the header's field count and an epoch (first field) strictly above the previous row's and
/// below `below`; stops at the first record that is not.
fn scan(bytes: &[u8], header: &[String], below: usize) -> Scan {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .from_reader(bytes);
    let mut out = Scan::default();
    let mut record = csv::StringRecord::new();
    let mut last: Option<usize> = None;
    loop {
        let line = rdr.position().line();
        match rdr.read_record(&mut record) {
            Ok(false) => return out,
            Ok(true) => {}
            Err(e) => {
                out.stopped = Some(format!("line {line}: {e}"));
                return out;
            }
        }
        let end = rdr.position().byte();
        let stop = |why: String| Some(format!("line {line}: {why}"));
        let whole = end > 0 && bytes.get(end as usize - 1) == Some(&b'\n');
        if !whole {
            out.stopped = stop("a torn last line (no newline)".into());
            return out;
        }
        if out.header_end.is_none() {
            if record.iter().ne(header.iter().map(String::as_str)) {
                out.stopped = stop(format!("the header is not `{}`", header.join(",")));
                return out;
            }
            out.header_end = Some(end);
            continue;
        }
        if record.len() != header.len() {
            out.stopped = stop(format!("{} fields, not {}", record.len(), header.len()));
            return out;
        }
        match record.get(0).and_then(|f| f.parse::<usize>().ok()) {
            Some(e) if e < below && last.is_none_or(|l| e > l) => {
                last = Some(e);
                out.rows.push((e, end));
            }
            _ => {
                out.stopped = stop(format!(
                    "epoch `{}` is not above the previous row's and below {below}",
                    record.get(0).unwrap_or_default()
                ));
                return out;
            }
        }
    }
}

/// Whether the log `bytes` of `path` can be cut back to the `len` bytes the checkpoint after
/// `epoch` recorded: `len` must be the end of the header or of a whole row.
pub(crate) fn check_log(
    path: &Path,
    bytes: &[u8],
    header: &[String],
    len: u64,
    epoch: usize,
) -> Result<(), CsvError> {
    let s = scan(bytes, header, epoch);
    if s.is_boundary(len) {
        return Ok(());
    }
    if (bytes.len() as u64) < len {
        let from = s.rows.last().map_or(0, |&(e, _)| e + 1);
        return Err(CsvError::Short {
            path: path.to_path_buf(),
            found: bytes.len() as u64,
            recorded: len,
            epoch,
            missing: format!("{from}–{}", epoch.saturating_sub(1)),
        });
    }
    Err(CsvError::NotAsRecorded {
        path: path.to_path_buf(),
        recorded: len,
        epoch,
        reason: s
            .stopped
            .unwrap_or_else(|| format!("byte {len} is not the end of a row")),
    })
}

/// Whether `bytes` is `header` and whole rows, each with the header's field count and an
/// epoch (first field) strictly above the previous row's and below `below`.
pub fn valid_csv_prefix(bytes: &[u8], header: &[String], below: usize) -> bool {
    let s = scan(bytes, header, below);
    s.stopped.is_none() && s.is_boundary(bytes.len() as u64)
}

impl RunDir {
    /// Open a CSV log for appending.
    ///
    /// `resume = None` (a run starting at epoch 0) creates it with `header`. `resume =
    /// Some((len, epoch))` continues a checkpointed run: the file is cut back to the `len`
    /// bytes it had when the checkpoint after `epoch` completed epochs was written, which must
    /// be the header and whole rows ([`CsvError::Short`] when the file lost rows the
    /// checkpoint counted, [`CsvError::NotAsRecorded`] when they are not rows).
    pub fn open_csv(
        &self,
        path: &Path,
        header: &[String],
        resume: Option<(u64, usize)>,
    ) -> Result<CsvFile, TrainError> {
        if let Some((len, epoch)) = resume {
            let old = self.read_optional(path)?.unwrap_or_default();
            check_log(path, &old, header, len, epoch)?;
        } else {
            write_atomic(path, &to_bytes(path, [header])?)?;
        }
        let file = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| io(path, e))?;
        if let Some((len, _)) = resume {
            file.set_len(len).map_err(|e| io(path, e))?;
            file.sync_data().map_err(|e| io(path, e))?;
        }
        let bytes = file.metadata().map_err(|e| io(path, e))?.len();
        Ok(CsvFile {
            path: path.to_path_buf(),
            w: writer(Counted { file, bytes }),
        })
    }
}

/// The headers of a run's three logs, whose lengths a checkpoint records.
#[derive(Debug, Clone, PartialEq)]
pub struct LogHeaders {
    /// `metrics.csv`: `epoch` and the training columns.
    pub metrics: Vec<String>,
    /// `eval.csv`: `epoch` and the evaluation columns.
    pub eval: Vec<String>,
    /// `timing.csv`: [`TIMING_HEADER`].
    pub timing: Vec<String>,
}

impl LogHeaders {
    /// The headers of logs with these `metrics.csv` and `eval.csv` columns.
    pub fn new(metrics_columns: &[String], eval_columns: &[String]) -> Self {
        Self {
            metrics: csv_header(metrics_columns),
            eval: csv_header(eval_columns),
            timing: TIMING_HEADER.map(String::from).to_vec(),
        }
    }
}

/// A run's three logs, open for appending.
#[derive(Debug)]
pub struct Logs {
    /// `metrics.csv`.
    pub metrics: CsvFile,
    /// `eval.csv`.
    pub eval: CsvFile,
    /// `timing.csv`.
    pub timing: CsvFile,
}

impl Logs {
    /// Create the logs (a fresh run, `state = None`) or cut them back to the lengths the
    /// checkpoint `state` recorded ([`RunDir::open_csv`]).
    pub fn open(
        dir: &RunDir,
        h: &LogHeaders,
        state: Option<&TrainState>,
    ) -> Result<Self, TrainError> {
        let at = |len: fn(&CsvLengths) -> u64| state.map(|s| (len(&s.csv), s.epoch));
        Ok(Self {
            metrics: dir.open_csv(&dir.metrics_path(), &h.metrics, at(|l| l.metrics))?,
            eval: dir.open_csv(&dir.eval_path(), &h.eval, at(|l| l.eval))?,
            timing: dir.open_csv(&dir.timing_path(), &h.timing, at(|l| l.timing))?,
        })
    }

    /// Make every row appended so far durable; returns the lengths a checkpoint records.
    pub fn sync(&mut self) -> Result<CsvLengths, TrainError> {
        Ok(CsvLengths {
            metrics: self.metrics.sync()?,
            eval: self.eval.sync()?,
            timing: self.timing.sync()?,
        })
    }
}

/// A [`Recorder`] writing scalars as `tag,epoch,value` rows to one CSV file (episodes are
/// counted, not stored: the run folder's `episodes/` holds the chosen ones).
#[derive(Debug)]
pub struct CsvRecorder {
    path: PathBuf,
    w: csv::Writer<File>,
    /// Episodes seen.
    pub episodes_seen: usize,
}

impl CsvRecorder {
    /// Create (truncate) `path` and write the header.
    pub fn create(path: &Path) -> Result<Self, RecorderError> {
        let err = |e: std::io::Error| csv_recorder_error(path, &e);
        if let Some(d) = path.parent() {
            fs::create_dir_all(d).map_err(err)?;
        }
        let mut w = writer(File::create(path).map_err(err)?);
        w.write_record(["tag", "epoch", "value"])
            .map_err(|e| csv_recorder_error(path, &e))?;
        Ok(Self {
            path: path.to_path_buf(),
            w,
            episodes_seen: 0,
        })
    }
}

fn csv_recorder_error(path: &Path, e: &dyn std::fmt::Display) -> RecorderError {
    RecorderError {
        recorder: "csv".into(),
        message: format!("{}: {e}", path.display()),
    }
}

impl Recorder for CsvRecorder {
    fn scalar(&mut self, tag: &str, epoch: usize, value: f64) -> Result<(), RecorderError> {
        self.w
            .write_record([tag, &epoch.to_string(), &fmt_f64(value)])
            .map_err(|e| csv_recorder_error(&self.path, &e))
    }
    fn episode(
        &mut self,
        _epoch: usize,
        _index: usize,
        _record: &dyn std::any::Any,
    ) -> Result<(), RecorderError> {
        self.episodes_seen += 1;
        Ok(())
    }
    fn flush(&mut self) -> Result<(), RecorderError> {
        self.w
            .flush()
            .map_err(|e| csv_recorder_error(&self.path, &e))
    }
}

/// One row of `metrics.csv` or `eval.csv`: the epoch and named values, in column order. The
/// names are the environment's declared metrics (and, in `metrics.csv`, the algorithm's
/// statistics); a `None` value is an empty field (e.g. a post-failure metric in an episode
/// without failure).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Epoch (for an evaluation: the epoch after which it ran).
    pub epoch: usize,
    /// Column names after `epoch`.
    pub columns: Arc<[String]>,
    /// One value per column.
    pub values: Vec<Option<f64>>,
}

impl Row {
    /// The value of column `name` (`None`: no such column, or an empty field).
    pub fn get(&self, name: &str) -> Option<f64> {
        let i = self.columns.iter().position(|c| c == name)?;
        self.values.get(i).copied().flatten()
    }

    /// The CSV fields: the epoch, then every value (`NaN` as `NaN`, `None` empty).
    pub fn fields(&self) -> Vec<String> {
        std::iter::once(self.epoch.to_string())
            .chain(
                self.values
                    .iter()
                    .map(|v| v.map(fmt_f64).unwrap_or_default()),
            )
            .collect()
    }
}

/// The header fields of a file.
fn header_of(path: &Path, rdr: &mut csv::Reader<&[u8]>) -> Result<Vec<String>, TrainError> {
    let h = rdr.headers().map_err(|e| read_error(path, e))?;
    Ok(h.iter().map(str::to_string).collect())
}

fn bad_header(path: &Path, expected: &str, found: &[String]) -> TrainError {
    CsvError::Parse {
        path: path.to_path_buf(),
        line: 1,
        message: format!("expected a header {expected}, found `{}`", found.join(",")),
    }
    .into()
}

/// A row of the file whose header named `columns`.
fn make_row(columns: &Arc<[String]>, epoch: usize, values: Vec<Option<f64>>) -> Row {
    Row {
        epoch,
        columns: columns.clone(),
        values,
    }
}

/// Read a `metrics.csv` / `eval.csv`-shaped file: its header names the columns.
fn read_rows(path: &Path) -> Result<Vec<Row>, TrainError> {
    let bytes = fs::read(path).map_err(|e| io(path, e))?;
    let mut rdr = reader(&bytes);
    let header = header_of(path, &mut rdr)?;
    if header.first().map(String::as_str) != Some("epoch") {
        return Err(bad_header(path, "starting with `epoch`", &header));
    }
    let columns: Arc<[String]> = header[1..].into();
    rdr.deserialize::<(usize, Vec<Option<f64>>)>()
        .map(|r| {
            let (epoch, values) = r.map_err(|e| read_error(path, e))?;
            Ok(make_row(&columns, epoch, values))
        })
        .collect()
}

/// Read `metrics.csv` of a run folder.
pub fn read_metrics(run_dir: &Path) -> Result<Vec<Row>, TrainError> {
    read_rows(&RunDir::new(run_dir).metrics_path())
}

/// Read `eval.csv` of a run folder.
pub fn read_eval(run_dir: &Path) -> Result<Vec<Row>, TrainError> {
    read_rows(&RunDir::new(run_dir).eval_path())
}

/// One row of `timing.csv`.
#[derive(Debug, serde::Deserialize)]
struct TimingRow {
    wall_s: f64,
    steps_per_s: f64,
    eval_s: f64,
}

/// Totals of a run folder's `timing.csv`: `(wall seconds, training seconds, training steps)`,
/// where training seconds are `wall_s − eval_s` and steps `steps_per_s ×` training seconds.
pub fn read_timing_totals(run_dir: &Path) -> Result<(f64, f64, f64), TrainError> {
    let path = RunDir::new(run_dir).timing_path();
    let bytes = fs::read(&path).map_err(|e| io(&path, e))?;
    let mut rdr = reader(&bytes);
    let header = header_of(&path, &mut rdr)?;
    if header != TIMING_HEADER {
        let expected = format!("`{}`", TIMING_HEADER.join(","));
        return Err(bad_header(&path, &expected, &header));
    }
    let mut totals = (0.0, 0.0, 0.0);
    for r in rdr.deserialize::<TimingRow>() {
        let t = r.map_err(|e| read_error(&path, e))?;
        let train = (t.wall_s - t.eval_s).max(0.0);
        totals.0 += t.wall_s;
        totals.1 += train;
        totals.2 += t.steps_per_s * train;
    }
    Ok(totals)
}

/// Write an evaluation under changed settings (`cargo xtask eval RUN --set …`) to its own file
/// in the run folder, `eval-{overrides}.csv` (`key=value` pairs joined by `,`, characters
/// outside `[A-Za-z0-9._=,+-]` as `-`), atomically: the header and the one row in `eval.csv`'s
/// format. Never touches `eval.csv`. Returns the path.
pub fn write_eval_under(
    run_dir: &Path,
    overrides: &[(String, String)],
    row: &Row,
) -> Result<PathBuf, TrainError> {
    let name: String = overrides
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(",")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=,+-".contains(c) {
                c
            } else {
                '-'
            }
        })
        .collect();
    let path = run_dir.join(format!("eval-{name}.csv"));
    let bytes = to_bytes(&path, [csv_header(&row.columns), row.fields()])?;
    write_atomic(&path, &bytes)?;
    Ok(path)
}

/// A run's trained policy evaluated with one configuration key set to other values
/// (`deployed-{label}.csv`, written by [`write_deployed`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Deployed {
    /// The short name of the key (the file is `deployed-{label}.csv`).
    pub label: String,
    /// The dotted configuration key (the file's first column header).
    pub key: String,
    /// Each value as written in the sweep file, and the evaluation's row.
    pub rows: Vec<(String, Row)>,
}

/// Write `deployed-{label}.csv` of a run folder, atomically. Header `{key},epoch,<columns>`;
/// one row per value (a value holding a comma or quote is quoted; `label` is one path
/// component).
pub fn write_deployed(run_dir: &Path, d: &Deployed) -> Result<(), TrainError> {
    let path = RunDir::new(run_dir).deployed_path(&d.label);
    let bad = |message: String| TrainError::Io {
        path: path.clone(),
        message,
    };
    let Some((_, first)) = d.rows.first() else {
        return Err(bad("no evaluation to write".into()));
    };
    if d.label.contains(['/', '\\']) || d.label.is_empty() {
        return Err(bad(format!("label `{}` cannot name the file", d.label)));
    }
    if let Some((value, _)) = d.rows.iter().find(|(_, r)| r.columns != first.columns) {
        return Err(bad(format!(
            "value `{value}`: columns unlike the first row's"
        )));
    }
    let header = std::iter::once(d.key.clone()).chain(csv_header(&first.columns));
    let rows = d
        .rows
        .iter()
        .map(|(value, row)| std::iter::once(value.clone()).chain(row.fields()).collect());
    let bytes = to_bytes(
        &path,
        std::iter::once(header.collect::<Vec<_>>()).chain(rows),
    )?;
    write_atomic(&path, &bytes)
}

/// Every `deployed-{label}.csv` of a run folder, by label.
pub fn read_deployed(run_dir: &Path) -> Result<Vec<Deployed>, TrainError> {
    let mut labels: Vec<String> = fs::read_dir(run_dir)
        .map_err(|e| io(run_dir, e))?
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let label = name.strip_prefix("deployed-")?.strip_suffix(".csv")?;
            Some(label.to_string())
        })
        .collect();
    labels.sort();
    labels
        .into_iter()
        .map(|label| read_one_deployed(run_dir, label))
        .collect()
}

fn read_one_deployed(run_dir: &Path, label: String) -> Result<Deployed, TrainError> {
    let path = RunDir::new(run_dir).deployed_path(&label);
    let bytes = fs::read(&path).map_err(|e| io(&path, e))?;
    let mut rdr = reader(&bytes);
    let header = header_of(&path, &mut rdr)?;
    let key = match header.as_slice() {
        [key, epoch, ..] if !key.is_empty() && epoch == "epoch" => key.clone(),
        _ => return Err(bad_header(&path, "`<key>,epoch,…`", &header)),
    };
    let columns: Arc<[String]> = header[2..].into();
    let rows = rdr
        .deserialize::<(String, usize, Vec<Option<f64>>)>()
        .map(|r| {
            let (value, epoch, values) = r.map_err(|e| read_error(&path, e))?;
            Ok((value, make_row(&columns, epoch, values)))
        })
        .collect::<Result<Vec<_>, TrainError>>()?;
    Ok(Deployed { label, key, rows })
}

#[cfg(test)]
#[path = "csv_files_tests.rs"]
mod tests;
