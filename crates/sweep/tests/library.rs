//! The sweep library used directly, as a front end other than `xtask` would: progress through
//! the trait, typed errors, and the failure count of a shard.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use sweep::{Progress, RunProgress, Shard, SweepError, SweepOptions};

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// quantum and random on the smoke scenario, seeds 0 and 1, 10 epochs: grid order
/// quantum s0, quantum s1, random s0, random s1.
fn sweep_file(dir: &Path) -> PathBuf {
    let smoke = workspace().join("scenarios/smoke.toml");
    let text = format!(
        "[sweep]\nname = \"lib\"\nscenarios = [{:?}]\npolicies = [\"quantum\", \"random\"]\n\
         seeds = [0, 1]\n\n[set]\n\"train.epochs\" = 10\n\"train.eval_every\" = 5\n",
        smoke.to_string_lossy()
    );
    let path = dir.join("lib.toml");
    std::fs::write(&path, text).expect("write the sweep file");
    path
}

/// Records every call.
#[derive(Default, Clone)]
struct Log(Arc<Mutex<Vec<String>>>);

impl Log {
    fn push(&self, line: String) {
        if let Ok(mut l) = self.0.lock() {
            l.push(line);
        }
    }
    fn lines(&self) -> Vec<String> {
        self.0.lock().expect("lock").clone()
    }
}

struct Epochs(Log, String);

impl RunProgress for Epochs {
    fn epoch(&mut self, p: &trainer::Progress) {
        self.0
            .push(format!("epoch {} {}/{}", self.1, p.epoch, p.total));
    }
}

impl Progress for Log {
    fn note(&self, line: &str) {
        self.push(format!("note {line}"));
    }
    fn run_started(&self, name: &str, epochs: usize) -> Box<dyn RunProgress> {
        self.push(format!("start {name} {epochs}"));
        Box::new(Epochs(self.clone(), name.to_string()))
    }
    fn run_settled(&self, status: &sweep::SweepStatus) {
        self.push(format!(
            "settled {}/{} eta {}",
            status.settled,
            status.total,
            status.eta_seconds.is_some()
        ));
    }
}

#[test]
fn a_shards_failures_are_counted_among_the_shards_runs() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = sweep::load_sweep(&sweep_file(tmp.path()), &[]).expect("sweep");
    assert_eq!(s.jobs.len(), 4);
    let out = tmp.path().join("out");
    // the shard's first run folder holds something that is not a run: that run fails
    std::fs::create_dir_all(out.join("smoke__quantum__s0")).expect("mkdir");
    std::fs::write(out.join("smoke__quantum__s0/notes.txt"), "mine").expect("w");
    let log = Log::default();
    let mut opts = SweepOptions::new(out.clone());
    opts.jobs = 1;
    opts.shard = Some("1/2".parse::<Shard>().expect("shard"));
    opts.progress = &log;
    match sweep::run_sweep(&s, opts) {
        Err(e @ SweepError::RunsFailed { .. }) => {
            let msg = e.to_string();
            let SweepError::RunsFailed {
                failed,
                total,
                scope,
            } = e
            else {
                unreachable!()
            };
            assert_eq!((failed.len(), total, scope.as_str()), (1, 2, "shard 1/2"));
            assert_eq!(failed[0].0, "smoke__quantum__s0");
            assert!(
                msg.starts_with("1 of the 2 runs of shard 1/2 failed"),
                "{msg}"
            );
        }
        other => panic!("expected RunsFailed, got {other:?}"),
    }
    // the other run of the shard ran to the end, reporting its epochs through the trait
    assert!(out.join("smoke__random__s0/summary.json").is_file());
    let l = log.lines();
    assert!(
        l.contains(&"start smoke__random__s0 10".to_string()),
        "{l:?}"
    );
    assert!(
        l.contains(&"epoch smoke__random__s0 10/10".to_string()),
        "{l:?}"
    );
    // one worker: the failed run first (nothing measured yet, no estimate), then the finished one
    let settled: Vec<&String> = l.iter().filter(|x| x.starts_with("settled")).collect();
    assert_eq!(settled, ["settled 1/2 eta false", "settled 2/2 eta true"]);
}

#[test]
fn run_sweep_then_again_skips_and_merge_equals_the_sweeps_summary() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = sweep::load_sweep(&sweep_file(tmp.path()), &[]).expect("sweep");
    let out = tmp.path().join("out");
    let mut opts = SweepOptions::new(out.clone());
    opts.jobs = 2;
    let report = sweep::run_sweep(&s, opts).expect("sweep runs");
    assert!(!report.interrupted);
    assert_eq!((report.runs, report.finished, report.skipped), (4, 4, 0));
    assert!(report.written.contains(&out.join("summary.csv")));

    let log = Log::default();
    let mut opts = SweepOptions::new(out.clone());
    opts.progress = &log;
    let again = sweep::run_sweep(&s, opts).expect("sweep runs");
    assert_eq!((again.finished, again.skipped), (0, 4));
    assert!(
        log.lines()
            .iter()
            .any(|l| l == "note smoke__quantum__s1: finished earlier, skipped")
    );

    let merged = tmp.path().join("merged");
    sweep::merge(std::slice::from_ref(&out), &merged).expect("merge");
    assert_eq!(
        std::fs::read(merged.join("summary.csv")).expect("r"),
        std::fs::read(out.join("summary.csv")).expect("r")
    );
    assert!(matches!(
        sweep::merge(&[tmp.path().join("merged")], &tmp.path().join("m2")),
        Err(SweepError::NoRuns)
    ));
}
