//! `cargo xtask bench scale`: the cost model, measured. One thread unless said otherwise.
//!
//! - `peak`: this CPU's floating-point peak, from a loop of fused multiply-adds on 12
//!   independent vector accumulators (f64 × 4 and f32 × 8 lanes), in Gflop/s (an FMA = 2 flops).
//! - `state_vector`: forward and forward + adjoint µs per sample at B = 32 of the Q-policy
//!   circuit shape (RY(π·x) re-uploads, a U3 layer and a CU3 ring per re-upload, 4 re-uploads,
//!   D = 4q inputs) for q = 4 … 12, with the flop count per sample of the model below and the
//!   fraction of the peak reached, with f64 kernels (`state_vector`) and f32 kernels
//!   (`state_vector_f32`, against the f32 peak).
//! - `density_matrix`: the same circuit with depolarizing noise (p = 0.01) after every gate,
//!   on the Pauli-transfer simulator the Q-policy uses, q = 2 … 6, with the flops its compiled
//!   passes execute per sample (`TransferSimulator::flop_count`) and the fraction of the f64
//!   peak reached.
//! - `runs`: whole-run time per epoch of the quantum policy on `nominal` with 4, 8 and 16
//!   drones (5 qubits, observation 3N + 4), 60 epochs.
//! - `sweep`: throughput of a 4-run sweep (nominal, quantum, 100 epochs) with 1 and 2 workers.
//!
//! Flop model (state vector, per sample; a complex multiply = 6 flops, a complex add = 2, as
//! an FMA = 2): a one-qubit gate = 2^(q−1) 2×2 complex mat-vecs = 14·2^q; a controlled
//! one-qubit gate = 7·2^q; ⟨Z_k⟩ for all k ≈ (3 + q)·2^q. The adjoint pass per gate un-applies
//! it from the state and applies it to the co-state (2× its cost) and, per variable angle,
//! applies the derivative generator and takes an inner product (its cost + 8 flops per touched
//! amplitude); forward + adjoint = the forward, then that.

use qsim::{Batch, Channel, GateKind, Real, Simulate, SimulatorIn, TransferSimulator};
use std::path::Path;
use std::time::Instant;

use crate::bench_qsim::{bench_data, passes, qpolicy_circuit_with};

const BATCH: usize = 32;

/// Flops of one sample's forward pass, and of its adjoint pass, by the model of the module doc.
fn flop_model(c: &qsim::Circuit) -> (f64, f64) {
    let q = c.n_qubits();
    let dim = (1u64 << q) as f64;
    let mut forward = (3.0 + q as f64) * dim;
    let mut adjoint = 0.0;
    for op in c.ops() {
        let (cost, touched) = match op.kind() {
            GateKind::CNOT | GateKind::CZ | GateKind::SWAP => (0.0, 0.0),
            k if op.wires().len() == 2 && !matches!(k, GateKind::SWAP) => (7.0 * dim, dim / 2.0),
            _ => (14.0 * dim, dim),
        };
        let variable = op.angles().iter().filter(|a| a.is_variable()).count() as f64;
        forward += cost;
        adjoint += 2.0 * cost + variable * (cost + 8.0 * touched);
    }
    (forward, forward + adjoint)
}

/// Gflop/s of `lanes × 12` independent FMA chains run `iters` times.
fn fma_peak<T: Real, const L: usize>(iters: u64) -> f64 {
    let mut acc = [[T::from_f64(0.5); L]; 12];
    let a = [T::from_f64(0.999_999); L];
    let b = [T::from_f64(1e-7); L];
    let start = Instant::now();
    for _ in 0..iters {
        for chain in acc.iter_mut() {
            for (x, (&m, &p)) in chain.iter_mut().zip(a.iter().zip(b.iter())) {
                *x = x.mul_add(m, p);
            }
        }
    }
    let secs = start.elapsed().as_secs_f64();
    std::hint::black_box(&acc);
    (2 * 12 * L) as f64 * iters as f64 / secs / 1e9
}

/// µs per sample of `sim`'s forward, and of forward + adjoint, at B = 32 on circuit `c` with
/// `d` inputs, each timed for about `budget` seconds.
fn time_passes(
    sim: &mut impl Simulate,
    c: &qsim::Circuit,
    d: usize,
    budget: f64,
) -> anyhow::Result<(f64, f64)> {
    let (params, x) = bench_data(c, d, BATCH);
    let (fwd, both) = passes(sim, Batch::new(&params, &x, BATCH), budget)?;
    Ok((fwd / BATCH as f64, both / BATCH as f64))
}

/// State-vector rows with kernels in `T`, the fraction taken of `peak` (that precision's).
fn state_vector_rows<T: Real>(peak: f64) -> anyhow::Result<Vec<serde_json::Value>> {
    let mut rows = Vec::new();
    for q in 4usize..=12 {
        let d = 4 * q;
        let c = qpolicy_circuit_with(q, d, None)?;
        let budget = if q >= 11 { 1.5 } else { 0.5 };
        let (fwd, both) = time_passes(&mut SimulatorIn::<T>::new(&c, BATCH)?, &c, d, budget)?;
        let (f_fwd, f_both) = flop_model(&c);
        let gflops = f_both / (both * 1e3);
        rows.push(serde_json::json!({
            "precision": T::NAME,
            "qubits": q,
            "inputs": d,
            "gates": c.len(),
            "params": c.n_params(),
            "forward_us_per_sample": fwd,
            "forward_adjoint_us_per_sample": both,
            "forward_flops_per_sample": f_fwd,
            "forward_adjoint_flops_per_sample": f_both,
            "forward_adjoint_gflops": gflops,
            "fraction_of_peak": gflops / peak,
        }));
    }
    Ok(rows)
}

/// Pauli-transfer rows: time per sample, the flops the compiled passes execute
/// (`TransferSimulator::flop_count`, not a model) and the fraction of the f64 `peak` reached.
fn density_rows(peak: f64) -> anyhow::Result<Vec<serde_json::Value>> {
    let mut rows = Vec::new();
    for q in 2usize..=6 {
        let d = 4 * q;
        let c = qpolicy_circuit_with(q, d, Some(Channel::Depolarizing(0.01)))?;
        let mut sim = TransferSimulator::new(&c, BATCH)?;
        let (f_fwd, f_both) = sim.flop_count();
        let (fwd, both) = time_passes(&mut sim, &c, d, 0.5)?;
        let gflops = |flops: u64, us: f64| flops as f64 / (us * 1e3);
        rows.push(serde_json::json!({
            "qubits": q,
            "inputs": d,
            "channels": c.channels().len(),
            "pauli_vector_reals": 1u64 << (2 * q),
            "forward_us_per_sample": fwd,
            "forward_adjoint_us_per_sample": both,
            "forward_flops_per_sample": f_fwd,
            "forward_adjoint_flops_per_sample": f_both,
            "forward_fraction_of_peak": gflops(f_fwd, fwd) / peak,
            "forward_adjoint_fraction_of_peak": gflops(f_both, both) / peak,
        }));
    }
    Ok(rows)
}

/// Wall seconds of one quantum run on `nominal` with `overrides`, in a temporary folder.
fn run_seconds(overrides: &[(&str, &str)], seed: u64) -> anyhow::Result<f64> {
    let cfg = nominal_config(overrides)?;
    let tmp = tempfile::tempdir()?;
    let start = Instant::now();
    drone_run::run_one(drone_run::RunRequest {
        config: &cfg,
        policy: drone_run::PolicyKind::QUANTUM,
        seed,
        dir: tmp.path().join("run"),
        resume: false,
        stop: Default::default(),
        threads: Some(1),
        cell: String::new(),
        grid: Vec::new(),
        progress: None,
    })?;
    Ok(start.elapsed().as_secs_f64())
}

fn nominal_config(overrides: &[(&str, &str)]) -> anyhow::Result<drone_run::RunConfig> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/nominal.toml");
    let o = overrides
        .iter()
        .map(|(k, v)| drone_run::Override::parse_cli(&format!("{k}={v}")))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(drone_run::RunConfig::load(&path, &o)?)
}

fn run_rows() -> anyhow::Result<Vec<serde_json::Value>> {
    let epochs = 60;
    let mut rows = Vec::new();
    for drones in [4usize, 8, 16] {
        let n = drones.to_string();
        let e = epochs.to_string();
        let secs = run_seconds(
            &[
                ("env.drones.count", &n),
                ("train.epochs", &e),
                ("eval.held_out_layouts", "0"),
            ],
            0,
        )?;
        rows.push(serde_json::json!({
            "drones": drones,
            "qubits": 5,
            "observation": 3 * drones + 4,
            "epochs": epochs,
            "seconds": secs,
            "seconds_per_epoch": secs / epochs as f64,
        }));
    }
    Ok(rows)
}

fn sweep_rows() -> anyhow::Result<Vec<serde_json::Value>> {
    let tmp = tempfile::tempdir()?;
    let file = tmp.path().join("throughput.toml");
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/nominal.toml");
    std::fs::write(
        &file,
        format!(
            "[sweep]\nname = \"throughput\"\nscenarios = [{:?}]\npolicies = [\"quantum\"]\n\
             seeds = [0, 1, 2, 3]\n\n[set]\n\"train.epochs\" = 100\n",
            scenario.to_string_lossy()
        ),
    )?;
    let s = sweep::load_sweep(&file, &[])?;
    let mut rows = Vec::new();
    for jobs in [1usize, 2] {
        let mut opts = sweep::SweepOptions::new(tmp.path().join(format!("jobs-{jobs}")));
        opts.jobs = jobs;
        let start = Instant::now();
        sweep::run_sweep(&s, opts)?;
        let secs = start.elapsed().as_secs_f64();
        rows.push(serde_json::json!({
            "jobs": jobs,
            "runs": s.jobs.len(),
            "epochs_per_run": 100,
            "seconds": secs,
            "runs_per_minute": 60.0 * s.jobs.len() as f64 / secs,
        }));
    }
    Ok(rows)
}

/// `runs/bench/scaling.png`: µs per sample against qubits on a logarithmic axis, both
/// simulators.
fn draw(
    sv: &[serde_json::Value],
    sv32: &[serde_json::Value],
    dm: &[serde_json::Value],
) -> anyhow::Result<std::path::PathBuf> {
    let series = |rows: &[serde_json::Value], key: &str, label: &str| viz::LevelSeries {
        label: label.into(),
        points: rows
            .iter()
            .filter_map(|r| {
                Some(viz::LevelPoint {
                    level: r["qubits"].as_f64()?,
                    mean: r[key].as_f64()?,
                    std: 0.0,
                })
            })
            .collect(),
    };
    let panels = [viz::LevelPanel {
        y_title: "µs per sample (B = 32, one thread)".into(),
        x_title: "qubits".into(),
        series: vec![
            series(sv, "forward_us_per_sample", "state vector, forward"),
            series(
                sv,
                "forward_adjoint_us_per_sample",
                "state vector, forward + adjoint",
            ),
            series(
                sv32,
                "forward_adjoint_us_per_sample",
                "state vector f32, forward + adjoint",
            ),
            series(
                dm,
                "forward_us_per_sample",
                "density (Pauli transfer), forward",
            ),
            series(
                dm,
                "forward_adjoint_us_per_sample",
                "density (Pauli transfer), forward + adjoint",
            ),
        ],
        y_scale: viz::YScale::Log,
    }];
    let dir = Path::new("runs/bench");
    std::fs::create_dir_all(dir)?;
    let path = dir.join("scaling.png");
    viz::levels_png_captioned(
        &path,
        "Q-policy circuit cost against qubits",
        "best of 5 timed repeats, \u{b5}s per sample at B = 32, one thread;   density: \
         depolarizing 0.01 after every gate",
        &panels,
    )?;
    Ok(path)
}

/// Runs the scaling benchmarks and returns their figures as JSON (and draws the figure).
pub fn run() -> anyhow::Result<serde_json::Value> {
    let peak_f64 = fma_peak::<f64, 4>(50_000_000);
    let peak_f32 = fma_peak::<f32, 8>(50_000_000);
    let sv = state_vector_rows::<f64>(peak_f64)?;
    let sv32 = state_vector_rows::<f32>(peak_f32)?;
    let dm = density_rows(peak_f64)?;
    let figure = draw(&sv, &sv32, &dm)?;
    Ok(serde_json::json!({
        "threads": 1,
        "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
        "batch": BATCH,
        "peak_gflops": { "f64": peak_f64, "f32": peak_f32, "how": "FMA on 12 independent vector accumulators" },
        "state_vector": sv,
        "state_vector_f32": sv32,
        "density_matrix": dm,
        "runs": run_rows()?,
        "sweep": sweep_rows()?,
        "figure": figure.display().to_string(),
    }))
}
