//! `[deploy]` over device models (`policy.quantum.device.name`): one evaluation per device,
//! the noiseless one ("none") equal to the run's own final evaluation, the device rows the
//! device model's; summarised per device with interval estimates and drawn as
//! `device-{scenario}.png`; and the grids of `scenarios/devices.toml` and
//! `devices-train.toml`.

use std::path::{Path, PathBuf};
use sweep::SweepOptions;

fn scenarios() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios")
}

const DEVICES: [&str; 4] = ["none", "manila", "brisbane", "torino"];

#[test]
fn deploying_over_devices_gives_one_row_per_device_and_none_is_the_plain_evaluation() {
    let tmp = tempfile::tempdir().expect("tmp");
    let text = format!(
        "[sweep]\nname = \"dev\"\nscenarios = [{:?}]\npolicies = [\"quantum\", \"greedy\"]\n\
         seeds = [0]\n\n[set]\n\"train.epochs\" = 2\n\n[deploy]\n\
         \"policy.quantum.device.name\" = {{ label = \"device\", values = {DEVICES:?} }}\n",
        scenarios().join("smoke.toml").to_string_lossy()
    );
    let file = tmp.path().join("dev.toml");
    std::fs::write(&file, text).expect("write");
    let s = sweep::load_sweep(&file, &[]).expect("sweep");
    let deploys: Vec<(String, usize)> = s
        .jobs
        .iter()
        .map(|j| (j.folder_name(), j.deploy.len()))
        .collect();
    // the device key is in the quantum policy's configuration only
    assert_eq!(
        deploys,
        [
            ("smoke__quantum__s0".to_string(), 1),
            ("smoke__greedy__s0".to_string(), 0)
        ]
    );
    let out = tmp.path().join("out");
    let mut opts = SweepOptions::new(out.clone());
    opts.jobs = 1;
    let report = sweep::run_sweep(&s, opts).expect("sweep");
    let run = out.join("smoke__quantum__s0");
    let d = trainer::read_deployed(&run).expect("read");
    assert_eq!(d.len(), 1);
    assert_eq!(d[0].key, "policy.quantum.device.name");
    let values: Vec<&str> = d[0].rows.iter().map(|(v, _)| v.as_str()).collect();
    assert_eq!(values, DEVICES);
    // "none": the trained policy as it was evaluated after training, bit for bit
    let eval = trainer::read_eval(&run).expect("eval.csv");
    let last = eval.last().expect("a final evaluation");
    assert_eq!(d[0].rows[0].1.values, last.values);
    // the device models change what the policy does (a 2-epoch smoke policy may act alike on
    // one of them, but not on all: the override is not silently ignored)
    assert!(
        d[0].rows[1..]
            .iter()
            .any(|(_, row)| row.values != last.values),
        "{:?}",
        d[0].rows
    );
    let csv = std::fs::read_to_string(out.join("deployed.csv")).expect("deployed.csv");
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 4, "{csv}");
    for (row, name) in rows.iter().zip(DEVICES) {
        assert!(
            row.starts_with(&format!(
                "smoke,quantum,,device,policy.quantum.device.name,{name},1,"
            )),
            "{csv}"
        );
    }
    let md = std::fs::read_to_string(out.join("summary.md")).expect("summary.md");
    assert!(
        md.contains("| device=none | device=manila | device=brisbane | device=torino |"),
        "{md}"
    );
    assert!(
        md.contains("deployed under `policy.quantum.device.name`, IQM of the final support rate"),
        "{md}"
    );
    let figure = out.join("device-smoke.png");
    assert!(report.written.contains(&figure), "{:?}", report.written);
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&figure).expect("open"),
    ));
    assert!(decoder.read_info().expect("a PNG").info().width >= 480);
}

/// `scenarios/devices.toml`: the default sweep's quantum runs (2 scenarios × 5 seeds, 1 000
/// epochs, noiseless), each deployed on the four device values; `devices-train.toml`: nominal ×
/// seeds 0–4 × (none, manila) at 1 000 epochs, deployed on none and manila.
#[test]
fn the_device_sweeps_hold_the_runs_their_files_promise() {
    let s = sweep::load_sweep(&scenarios().join("devices.toml"), &[]).expect("devices.toml");
    assert_eq!(s.jobs.len(), 10);
    assert!(s.jobs.iter().all(|j| j.policy.name() == "quantum"
        && j.config.train.epochs == 1000
        && j.config.policy.quantum.active_device().is_none()
        && j.deploy == [0]));
    assert_eq!(s.deploy.len(), 1);
    let values: Vec<String> = s.deploy[0]
        .values
        .iter()
        .map(|v| v.as_str().unwrap_or("?").to_string())
        .collect();
    assert_eq!(values, DEVICES);

    let t = sweep::load_sweep(&scenarios().join("devices-train.toml"), &[])
        .expect("devices-train.toml");
    assert_eq!(t.jobs.len(), 10);
    let trained: Vec<(String, u64, Option<String>)> = t
        .jobs
        .iter()
        .map(|j| {
            (
                j.cell.clone(),
                j.seed,
                j.config
                    .policy
                    .quantum
                    .active_device()
                    .map(|d| d.name.clone()),
            )
        })
        .collect();
    let none = |seed| ("device=none".to_string(), seed, None);
    let manila = |seed| {
        (
            "device=manila".to_string(),
            seed,
            Some("manila".to_string()),
        )
    };
    assert_eq!(
        trained,
        (0..5)
            .map(none)
            .chain((0..5).map(manila))
            .collect::<Vec<_>>()
    );
    assert!(
        t.jobs
            .iter()
            .all(|j| j.config.train.epochs == 1000 && j.deploy == [0])
    );
    let values: Vec<&str> = t.deploy[0]
        .values
        .iter()
        .filter_map(|v| v.as_str())
        .collect();
    assert_eq!(values, ["none", "manila"]);
}
