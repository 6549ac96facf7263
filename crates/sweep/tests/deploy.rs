//! `[deploy]`: trained runs evaluated under other values of one key after training, carried by
//! shards and merges, summarised, and refused when malformed.

use std::path::{Path, PathBuf};
use sweep::{Shard, SweepOptions};

fn smoke() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/smoke.toml")
        .to_string_lossy()
        .into_owned()
}

fn sweep_file(dir: &Path, tables: &str) -> PathBuf {
    let text = format!(
        "[sweep]\nname = \"d\"\nscenarios = [{:?}]\npolicies = [\"quantum\", \"greedy\"]\n\
         seeds = [0, 1]\n\n[set]\n\"train.epochs\" = 6\n\"train.eval_every\" = 3\n\n{tables}",
        smoke()
    );
    let path = dir.join("d.toml");
    std::fs::write(&path, text).expect("write the sweep file");
    path
}

const DEPLOY: &str = "[deploy]\n\"policy.quantum.noise.depolarizing\" = { label = \"noise\", values = [0.0, 0.2] }\n";

#[test]
fn runs_are_deployed_under_each_value_and_the_trained_value_reproduces_the_final_evaluation() {
    let tmp = tempfile::tempdir().expect("tmp");
    let s = sweep::load_sweep(&sweep_file(tmp.path(), DEPLOY), &[]).expect("sweep");
    let deploys: Vec<(String, Vec<usize>)> = s
        .jobs
        .iter()
        .map(|j| (j.folder_name(), j.deploy.clone()))
        .collect();
    assert_eq!(
        deploys,
        [
            ("smoke__quantum__s0".to_string(), vec![0]),
            ("smoke__quantum__s1".to_string(), vec![0]),
            // the noise key is not in the greedy controller's configuration
            ("smoke__greedy__s0".to_string(), vec![]),
            ("smoke__greedy__s1".to_string(), vec![]),
        ]
    );
    let out = tmp.path().join("out");
    let report = sweep::run_sweep(&s, SweepOptions::new(out.clone())).expect("sweep");
    let run = out.join("smoke__quantum__s1");
    let d = trainer::read_deployed(&run).expect("read");
    assert_eq!(d.len(), 1);
    assert_eq!(
        (d[0].label.as_str(), d[0].key.as_str()),
        ("noise", "policy.quantum.noise.depolarizing")
    );
    let values: Vec<&str> = d[0].rows.iter().map(|(v, _)| v.as_str()).collect();
    assert_eq!(values, ["0", "0.2"]);
    // deployed at the value it was trained at (noiseless), the policy gives its final
    // evaluation bit for bit: same parameters, seeds and episodes
    let eval = trainer::read_eval(&run).expect("eval.csv");
    let last = eval.last().expect("a final evaluation");
    assert_eq!(d[0].rows[0].1.values, last.values);
    assert_eq!(d[0].rows[0].1.epoch, last.epoch);
    assert!(
        trainer::read_deployed(&out.join("smoke__greedy__s0"))
            .expect("read")
            .is_empty()
    );
    for f in ["deployed.csv", "noise-smoke.png"] {
        assert!(
            report.written.contains(&out.join(f)),
            "{f}: {:?}",
            report.written
        );
    }
    let csv = std::fs::read_to_string(out.join("deployed.csv")).expect("deployed.csv");
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{csv}");
    assert!(
        rows[0].starts_with("smoke,quantum,,noise,policy.quantum.noise.depolarizing,0,2,"),
        "{csv}"
    );
    assert!(
        rows[1].starts_with("smoke,quantum,,noise,policy.quantum.noise.depolarizing,0.2,2,"),
        "{csv}"
    );
    let md = std::fs::read_to_string(out.join("summary.md")).expect("summary.md");
    assert!(
        md.contains("deployed under `policy.quantum.noise.depolarizing`"),
        "{md}"
    );
    assert!(md.contains("| noise=0 | noise=0.2 |"), "{md}");

    // run again: nothing is trained or evaluated again (the files stay as they are)
    let before = std::fs::read(run.join("deployed-noise.csv")).expect("r");
    let again = sweep::run_sweep(&s, SweepOptions::new(out.clone())).expect("again");
    assert_eq!((again.finished, again.skipped), (0, 4));
    assert_eq!(
        std::fs::read(run.join("deployed-noise.csv")).expect("r"),
        before
    );

    // shards deploy their own runs; the merge reproduces deployed.csv
    let mut shards = Vec::new();
    for k in 1..=2 {
        let dir = tmp.path().join(format!("shard-{k}"));
        let mut opts = SweepOptions::new(dir.clone());
        opts.jobs = 1;
        opts.shard = Some(Shard { k, n: 2 });
        sweep::run_sweep(&s, opts).expect("shard");
        shards.push(dir);
    }
    let merged = tmp.path().join("merged");
    sweep::merge(&shards, &merged).expect("merge");
    assert_eq!(
        std::fs::read_to_string(merged.join("deployed.csv")).expect("merged"),
        csv
    );
}

#[test]
fn a_grid_and_a_deployment_over_the_same_key_draw_both_lines() {
    let tmp = tempfile::tempdir().expect("tmp");
    let tables = format!(
        "[grid]\n\"policy.quantum.noise.depolarizing\" = {{ label = \"noise\", values = [0.0, 0.2] }}\n\n{DEPLOY}"
    );
    let s = sweep::load_sweep(&sweep_file(tmp.path(), &tables), &[]).expect("sweep");
    let names: Vec<String> = s.jobs.iter().map(|j| j.folder_name()).collect();
    assert_eq!(names[0], "smoke__quantum__noise=0__s0");
    assert_eq!(names[2], "smoke__quantum__noise=0.2__s0");
    let out = tmp.path().join("out");
    sweep::run_sweep(&s, SweepOptions::new(out.clone())).expect("sweep");
    let csv = std::fs::read_to_string(out.join("deployed.csv")).expect("deployed.csv");
    // both trained cells were deployed at both values
    assert_eq!(csv.lines().count(), 1 + 4, "{csv}");
    let png = out.join("noise-smoke.png");
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&png).expect("open"),
    ));
    assert!(decoder.read_info().is_ok());
}

#[test]
fn malformed_deployments_are_refused_before_anything_runs() {
    let tmp = tempfile::tempdir().expect("tmp");
    let check = |tables: &str, want: &[&str]| {
        let e = sweep::load_sweep(&sweep_file(tmp.path(), tables), &[])
            .expect_err(tables)
            .to_string();
        for w in want {
            assert!(e.contains(w), "`{e}` lacks `{w}`");
        }
    };
    check(
        "[deploy]\n\"policy.quantum.noise.depolarizing\" = [0.1]\n\"policy.quantum.noise\" = [{}]\n",
        &[
            "[deploy] line 13",
            "overlaps key `policy.quantum.noise.depolarizing`",
        ],
    );
    check(
        "[deploy]\n\"policy.quantum.noise.depolarizing\" = [1.5]\n",
        &["[deploy] line 12", "depolarizing"],
    );
    check(
        "[deploy]\n\"policy.quantum.noise.depolarising\" = [0.1]\n",
        &["[deploy] line 12", "depolarising"],
    );
    check(
        "[deploy]\n\"policy.quantum.noise.depolarizing\" = 0.1\n",
        &["[deploy] line 12", "expected an array"],
    );
    assert!(!tmp.path().join("out").exists());
}

/// `scenarios/nisq.toml`: nominal × seeds 0–4 × training noise p ∈ {0, 0.003, 0.01, 0.03} at
/// 1 000 epochs, every run deployed under each p and under 16–1 024 shots.
#[test]
fn the_nisq_sweep_holds_the_runs_its_file_promises() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/nisq.toml");
    let s = sweep::load_sweep(&file, &[]).expect("nisq.toml");
    let ps = [0.0, 0.003, 0.01, 0.03];
    let trained: Vec<(u64, f64)> = s
        .jobs
        .iter()
        .map(|j| (j.seed, j.config.policy.quantum.noise.depolarizing))
        .collect();
    let want: Vec<(u64, f64)> = ps
        .iter()
        .flat_map(|&p| (0..5).map(move |seed| (seed, p)))
        .collect();
    assert_eq!(trained, want);
    assert!(s.jobs.iter().all(|j| j.policy.name() == "quantum"
        && j.config.train.epochs == 1000
        && j.config.policy.quantum.shots == 0
        && j.deploy == [0, 1]));
    let axes: Vec<(&str, Vec<f64>)> = s
        .deploy
        .iter()
        .map(|a| {
            let v = a
                .values
                .iter()
                .map(|x| x.as_float().or(x.as_integer().map(|i| i as f64)));
            (a.key.as_str(), v.map(|x| x.unwrap_or(f64::NAN)).collect())
        })
        .collect();
    assert_eq!(
        axes,
        [
            ("policy.quantum.noise.depolarizing", ps.to_vec()),
            ("policy.quantum.shots", vec![16.0, 64.0, 256.0, 1024.0]),
        ]
    );
}
