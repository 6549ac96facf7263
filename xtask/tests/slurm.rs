//! The documented Slurm path, for real (docs/cluster.md, scripts/slurm/): a single-node cluster
//! from the distribution's packages (munged, slurmctld, slurmd) started in a temporary folder,
//! a shortened sweep submitted with `scripts/slurm/submit.sh` as a 3-task array plus its merge
//! job, one running task cancelled mid-run the way pre-emption does it (plain `scancel`:
//! SIGTERM to every process of the task, SIGKILL after `KillWait`), the scripts bringing it back
//! (the merge job, `afterany`, finds the shard incomplete and resubmits it), and the merged
//! `summary.csv` compared byte for byte with an unsharded local sweep.
//!
//! Installs nothing. Needs root and the Slurm and MUNGE daemons and clients on the PATH or in
//! /usr/sbin (Debian: `apt-get install slurmctld slurmd slurm-client munge`); skips with a
//! message without them, fails when `CI=true`. The daemons it started are stopped by pid at the
//! end, after every job is cancelled. Progress lines go to stderr (`-- --nocapture` shows them).

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};
use testkit::skip_or_fail;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn log(line: &str) {
    eprintln!("slurm test: {line}");
}

/// Absolute paths of the programs the test drives.
struct Tools {
    munged: PathBuf,
    slurmctld: PathBuf,
    slurmd: PathBuf,
    squeue: PathBuf,
    scancel: PathBuf,
    sinfo: PathBuf,
}

fn find_program(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain(["/usr/sbin", "/usr/bin", "/sbin"].map(PathBuf::from))
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

fn tools() -> Option<Tools> {
    // the order of the fields of `Tools`; sbatch, which the scripts call, last
    let names = [
        "munged",
        "slurmctld",
        "slurmd",
        "squeue",
        "scancel",
        "sinfo",
        "sbatch",
    ];
    let found: Vec<Option<PathBuf>> = names.iter().map(|n| find_program(n)).collect();
    let missing: Vec<&str> = names
        .iter()
        .zip(&found)
        .filter(|(_, p)| p.is_none())
        .map(|(n, _)| *n)
        .collect();
    if !missing.is_empty() {
        return skip_or_fail(&format!(
            "Slurm is not installed (missing {missing:?}; Debian: apt-get install slurmctld slurmd slurm-client munge)"
        ));
    }
    let uid = Command::new("id").arg("-u").output().ok()?;
    if String::from_utf8_lossy(&uid.stdout).trim() != "0" {
        return skip_or_fail("the single-node Slurm cluster needs root (slurmd runs jobs as root)");
    }
    let mut it = found.into_iter().flatten();
    let mut next = || it.next().expect("checked above");
    Some(Tools {
        munged: next(),
        slurmctld: next(),
        slurmd: next(),
        squeue: next(),
        scancel: next(),
        sinfo: next(),
    })
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free local port")
        .port()
}

fn short_hostname() -> String {
    let full = std::fs::read_to_string("/proc/sys/kernel/hostname").expect("the host name");
    full.trim()
        .split('.')
        .next()
        .unwrap_or("localhost")
        .to_string()
}

fn set_mode(path: &Path, mode: u32) {
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(mode))
        .unwrap_or_else(|e| panic!("chmod {mode:o} {}: {e}", path.display()));
}

fn read_or_empty(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

/// The cluster: its folder, configuration and the daemons this test started.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    tools: Tools,
    daemons: Vec<(&'static str, Child)>,
}

impl Cluster {
    /// A minimal slurm.conf: this host as controller and only node (2 CPUs), MUNGE on a socket
    /// of our own, proctrack/pgid, select/cons_tres, state and spool in `dir`, no accounting.
    fn write_conf(dir: &Path, host: &str) -> PathBuf {
        let d = dir.display();
        let cpus = std::thread::available_parallelism().map_or(2, |n| n.get());
        let (ctld_port, slurmd_port) = (free_port(), free_port());
        let conf = format!(
            "ClusterName=qmdrltest\n\
             SlurmctldHost={host}(127.0.0.1)\n\
             SlurmctldPort={ctld_port}\n\
             SlurmdPort={slurmd_port}\n\
             SlurmUser=root\n\
             SlurmdUser=root\n\
             AuthType=auth/munge\n\
             AuthInfo=socket={d}/run/munge.socket\n\
             CredType=cred/munge\n\
             StateSaveLocation={d}/state\n\
             SlurmdSpoolDir={d}/spool\n\
             SlurmctldPidFile={d}/run/slurmctld.pid\n\
             SlurmdPidFile={d}/run/slurmd.pid\n\
             SlurmctldLogFile={d}/log/slurmctld.log\n\
             SlurmdLogFile={d}/log/slurmd.log\n\
             PlugStackConfig={d}/plugstack.conf\n\
             ProctrackType=proctrack/pgid\n\
             TaskPlugin=task/none\n\
             SelectType=select/cons_tres\n\
             SelectTypeParameters=CR_Core\n\
             SlurmdParameters=config_overrides\n\
             JobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\n\
             JobCompType=jobcomp/none\n\
             MpiDefault=none\n\
             ReturnToService=2\n\
             KillWait=10\n\
             MinJobAge=600\n\
             InactiveLimit=0\n\
             NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} State=UNKNOWN\n\
             PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP\n"
        );
        let path = dir.join("slurm.conf");
        std::fs::write(&path, conf).expect("write slurm.conf");
        std::fs::write(dir.join("plugstack.conf"), "").expect("write plugstack.conf");
        path
    }

    fn start(dir: &Path, tools: Tools) -> Cluster {
        // munged wants every folder on the way to its socket searchable by all, its key private.
        std::fs::create_dir_all(dir).expect("cluster folder");
        for d in dir
            .ancestors()
            .take_while(|d| d.starts_with(std::env::temp_dir()))
        {
            if d != std::env::temp_dir() {
                set_mode(d, 0o755);
            }
        }
        for sub in ["state", "spool", "log", "run", "munge"] {
            std::fs::create_dir_all(dir.join(sub)).expect("cluster folders");
        }
        set_mode(&dir.join("munge"), 0o700);
        let key = dir.join("munge/munge.key");
        let mut bytes = vec![0u8; 1024];
        use std::io::Read;
        std::fs::File::open("/dev/urandom")
            .and_then(|mut f| f.read_exact(&mut bytes))
            .expect("random bytes for the MUNGE key");
        std::fs::write(&key, &bytes).expect("write the MUNGE key");
        set_mode(&key, 0o600);
        let host = short_hostname();
        let conf = Self::write_conf(dir, &host);
        let mut cluster = Cluster {
            dir: dir.to_path_buf(),
            conf: conf.clone(),
            tools,
            daemons: Vec::new(),
        };
        let d = dir.display().to_string();
        cluster.spawn(
            "munged",
            Command::new(&cluster.tools.munged).args([
                "--foreground".to_string(),
                format!("--socket={d}/run/munge.socket"),
                format!("--key-file={d}/munge/munge.key"),
                format!("--pid-file={d}/run/munged.pid"),
                format!("--log-file={d}/log/munged.log"),
                format!("--seed-file={d}/munge/munged.seed"),
            ]),
        );
        cluster.wait_for("munged's socket", Duration::from_secs(30), |c| {
            c.dir.join("run/munge.socket").exists()
        });
        let conf_arg = conf.to_string_lossy().to_string();
        cluster.spawn(
            "slurmctld",
            Command::new(&cluster.tools.slurmctld).args(["-D", "-f", &conf_arg]),
        );
        cluster.wait_for("slurmctld", Duration::from_secs(60), |c| {
            c.client(&c.tools.sinfo)
                .arg("-h")
                .output()
                .is_ok_and(|o| o.status.success())
        });
        cluster.spawn(
            "slurmd",
            Command::new(&cluster.tools.slurmd).args(["-D", "-f", &conf_arg, "-N", &host]),
        );
        cluster.wait_for("the node to be idle", Duration::from_secs(60), |c| {
            c.client(&c.tools.sinfo)
                .args(["-h", "-o", "%T"])
                .output()
                .is_ok_and(|o| String::from_utf8_lossy(&o.stdout).trim() == "idle")
        });
        log(&format!(
            "cluster up: munged, slurmctld, slurmd on {host} (pids {:?}), config {}",
            cluster
                .daemons
                .iter()
                .map(|(_, c)| c.id())
                .collect::<Vec<_>>(),
            conf.display()
        ));
        cluster
    }

    fn spawn(&mut self, name: &'static str, cmd: &mut Command) {
        let out = std::fs::File::create(self.dir.join(format!("log/{name}.out"))).expect("log");
        let err = out.try_clone().expect("log");
        let child = cmd
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name}: {e}"));
        self.daemons.push((name, child));
    }

    /// Poll `ready` every 200 ms; panic with the daemons' logs after `limit` (a guard against a
    /// hang, not a measurement).
    fn wait_for(&mut self, what: &str, limit: Duration, mut ready: impl FnMut(&Cluster) -> bool) {
        let start = Instant::now();
        while !ready(self) {
            let exited = self
                .daemons
                .iter_mut()
                .find_map(|(name, child)| match child.try_wait() {
                    Ok(Some(status)) => Some((*name, status)),
                    _ => None,
                });
            if let Some((name, status)) = exited {
                panic!(
                    "{name} exited ({status}) while waiting for {what}:\n{}",
                    self.logs_of_daemons()
                );
            }
            if start.elapsed() > limit {
                panic!("gave up waiting for {what}:\n{}", self.logs_of_daemons());
            }
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    fn logs_of_daemons(&self) -> String {
        [
            "munged.out",
            "slurmctld.out",
            "slurmctld.log",
            "slurmd.out",
            "slurmd.log",
        ]
        .iter()
        .map(|f| format!("== {f}\n{}", read_or_empty(&self.dir.join("log").join(f))))
        .collect()
    }

    /// A client command against this cluster only (whatever Slurm variables the test inherited).
    fn client(&self, program: &Path) -> Command {
        let mut cmd = Command::new(program);
        for (k, _) in std::env::vars_os() {
            let k = k.to_string_lossy().to_string();
            if k.starts_with("SLURM_") || k.starts_with("SBATCH_") {
                cmd.env_remove(k);
            }
        }
        cmd.env("SLURM_CONF", &self.conf);
        cmd
    }

    /// `(job id, state)` of every job in the queue, e.g. `("7_2", "RUNNING")`.
    fn queue(&self) -> Vec<(String, String)> {
        let out = self
            .client(&self.tools.squeue)
            .args(["-h", "-o", "%i %T"])
            .output()
            .expect("squeue runs");
        String::from_utf8_lossy(&out.stdout)
            .lines()
            .filter_map(|l| l.split_once(' '))
            .map(|(a, b)| (a.to_string(), b.trim().to_string()))
            .collect()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        // every job first (a job outlives slurmd), then the daemons, by pid, newest first
        let jobs: Vec<String> = self.queue().into_iter().map(|(id, _)| id).collect();
        if !jobs.is_empty() {
            let _ = self.client(&self.tools.scancel).args(&jobs).output();
            let start = Instant::now();
            while !self.queue().is_empty() && start.elapsed() < Duration::from_secs(60) {
                std::thread::sleep(Duration::from_millis(500));
            }
        }
        for (_, child) in self.daemons.iter_mut().rev() {
            let _ = Command::new("kill")
                .args(["-TERM", &child.id().to_string()])
                .output();
            let start = Instant::now();
            while matches!(child.try_wait(), Ok(None)) && start.elapsed() < Duration::from_secs(15)
            {
                std::thread::sleep(Duration::from_millis(100));
            }
            if matches!(child.try_wait(), Ok(None)) {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

/// 2 policies × 3 seeds on the smoke scenario, long enough (1500 epochs, a checkpoint every 100)
/// that a run can be caught mid-way.
fn sweep_file(dir: &Path) -> PathBuf {
    let smoke = repo().join("scenarios/smoke.toml");
    let text = format!(
        "[sweep]\nname = \"slurm\"\nscenarios = [{:?}]\npolicies = [\"quantum\", \"mlp\"]\nseeds = [0, 1, 2]\n\n\
         [set]\n\"train.epochs\" = 1500\n\"train.eval_every\" = 250\n\"train.checkpoint_every\" = 100\n",
        smoke.to_string_lossy()
    );
    let path = dir.join("slurm-sweep.toml");
    std::fs::write(&path, text).expect("write the sweep file");
    path
}

fn all_logs(out: &Path) -> String {
    let mut files: Vec<PathBuf> = std::fs::read_dir(out.join("logs"))
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
        .unwrap_or_default();
    files.sort();
    files
        .iter()
        .map(|f| format!("== {}\n{}", f.display(), read_or_empty(f)))
        .collect()
}

/// Epochs a run folder has logged (rows of metrics.csv).
fn epochs_logged(run: &Path) -> usize {
    read_or_empty(&run.join("metrics.csv"))
        .lines()
        .count()
        .saturating_sub(1)
}

/// A run folder of `shard` caught mid-way: a checkpoint, at least 300 of its 1500 epochs logged,
/// no summary yet.
fn run_in_progress(shard: &Path) -> Option<PathBuf> {
    std::fs::read_dir(shard)
        .ok()?
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .find(|p| {
            p.join("checkpoint").is_dir()
                && !p.join("summary.json").exists()
                && epochs_logged(p) >= 300
        })
}

fn ok(out: Output, what: &str) -> String {
    assert!(
        out.status.success(),
        "{what} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

#[test]
fn a_preempted_array_task_comes_back_and_the_merge_equals_an_unsharded_sweep() {
    let Some(tools) = tools() else { return };
    let tmp = tempfile::tempdir().expect("temp dir");
    let mut cluster = Cluster::start(&tmp.path().join("cluster"), tools);
    let file = sweep_file(tmp.path());
    let out = tmp.path().join("sharded");
    let started = Instant::now();

    let submitted = ok(
        cluster
            .client(&repo().join("scripts/slurm/submit.sh"))
            .arg(&file)
            .arg(&out)
            .arg("3")
            .env("QMDRL_XTASK", env!("CARGO_BIN_EXE_xtask"))
            .env("QMDRL_SLURM_CPUS", "1")
            .env("QMDRL_SLURM_TIME", "00:30:00")
            .env("QMDRL_SLURM_ROUNDS", "3")
            .output()
            .expect("submit.sh runs"),
        "scripts/slurm/submit.sh",
    );
    log(&format!(
        "submit: {}",
        submitted.lines().next().unwrap_or_default()
    ));
    let array = submitted
        .split("array job ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .expect("submit.sh names the array job")
        .to_string();

    // pre-empt task 2 once it is running and one of its runs is past epoch 300 with a checkpoint
    let task = format!("{array}_2");
    let shard2 = out.join("shard-2");
    cluster.wait_for("shard 2 to be mid-run", Duration::from_secs(300), |c| {
        let running = c
            .queue()
            .iter()
            .any(|(id, st)| *id == task && st == "RUNNING");
        running && run_in_progress(&shard2).is_some()
    });
    let run = run_in_progress(&shard2).expect("still mid-run");
    let epochs_done = epochs_logged(&run);
    ok(
        cluster
            .client(&cluster.tools.scancel)
            .arg(&task)
            .output()
            .expect("scancel runs"),
        "scancel",
    );
    log(&format!(
        "pre-empt: scancel {task} (SIGTERM to its processes, SIGKILL after KillWait = 10 s) \
         while {} was at epoch ~{epochs_done} of 1500",
        run.file_name().unwrap_or_default().to_string_lossy()
    ));

    // the scripts bring it back: the merge job resubmits the incomplete shard, then merges
    cluster.wait_for("the queue to drain", Duration::from_secs(600), |c| {
        c.queue().is_empty()
    });
    let logs = all_logs(&out);
    let resubmitted = logs
        .lines()
        .find(|l| l.contains("resubmitted as array job"))
        .unwrap_or_else(|| panic!("no merge job resubmitted the pre-empted shard:\n{logs}"));
    log(&format!("resubmit: {resubmitted}"));
    let merged = out.join("merged/summary.csv");
    assert!(
        merged.is_file(),
        "no merged summary.csv after the queue drained:\n{logs}"
    );
    let merged = std::fs::read(&merged).expect("read the merged summary");
    log(&format!(
        "merge: {} written ({} bytes), {:.0} s after submission",
        out.join("merged/summary.csv").display(),
        merged.len(),
        started.elapsed().as_secs_f64()
    ));

    let local = tmp.path().join("local");
    ok(
        Command::new(env!("CARGO_BIN_EXE_xtask"))
            .arg("sweep")
            .arg(&file)
            .args(["--jobs", "2", "--out"])
            .arg(&local)
            .current_dir(repo())
            .output()
            .expect("the local sweep runs"),
        "the unsharded local sweep",
    );
    let expected = std::fs::read(local.join("summary.csv")).expect("the local summary");
    assert!(
        merged == expected,
        "the merged summary.csv differs from the unsharded sweep's:\n--- merged\n{}\n--- local\n{}\n{logs}",
        String::from_utf8_lossy(&merged),
        String::from_utf8_lossy(&expected)
    );
    log(&format!(
        "compare: merged summary.csv equals the unsharded sweep's byte for byte ({} bytes)",
        expected.len()
    ));
}
