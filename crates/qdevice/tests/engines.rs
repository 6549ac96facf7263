//! The device model on both of qsim's density engines: `DeviceEngine::Transfer` (the
//! default, the Pauli-transfer form with the two-qubit depolarizing channel folded into its
//! gate's pass) against `DeviceEngine::Density` (complex density matrices) on the default
//! Q-policy compiled for every shipped device — `⟨Z⟩` and adjoint gradients with both readout
//! models, the transfer engine's adjoint against its parameter shift and finite differences,
//! `forward_each`, `backward` and shot estimates.

use qdevice::{
    DeviceCircuit, DeviceEngine, DeviceSimulator, LayoutChoice, ReadoutModel, SHIPPED, shipped,
};
use qpolicy::QuantumConfig;
use qpolicy::quantum::build_circuit;
use qsim::GradMethod;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Samples per call: a 4-lane block and a 3-lane one.
const BATCH: usize = 7;

fn max_abs(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// The default Q-policy (5 qubits, 16 observation entries) on `name` with Aer's noise and
/// `readout`, on both engines.
fn both_engines(name: &str, readout: ReadoutModel) -> [DeviceSimulator; 2] {
    let logical = build_circuit(&QuantumConfig::default(), 16, 5).expect("policy circuit");
    let dev = shipped(name).expect(name);
    let dc =
        DeviceCircuit::new(&logical, &dev, &LayoutChoice::Auto, Some(readout)).expect("compiles");
    assert!(!dc.lowered.circuit.pair_channels().is_empty(), "{name}");
    [DeviceEngine::Transfer, DeviceEngine::Density].map(|e| {
        let sim = DeviceSimulator::with_engine(dc.clone(), BATCH, e).expect("simulator");
        assert_eq!(sim.engine(), e);
        sim
    })
}

/// Random logical parameters, observations and cotangents.
fn call_data(sim: &DeviceSimulator, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let np = sim.circuit().lowered.n_logical_params;
    let n = sim.circuit().n_qubits();
    let params = (0..np).map(|_| rng.random_range(-3.0..3.0)).collect();
    let inputs = (0..BATCH * 16)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let d = (0..BATCH * n)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    (params, inputs, d)
}

/// `⟨Z⟩`, parameter and input gradients of one `vjp` by `m`.
fn vjp(
    sim: &mut DeviceSimulator,
    m: GradMethod,
    (params, inputs, d): &(Vec<f64>, Vec<f64>, Vec<f64>),
) -> [Vec<f64>; 3] {
    let (mut z, mut gp, mut gi) = (
        vec![0.0; d.len()],
        vec![0.0; params.len()],
        vec![0.0; inputs.len()],
    );
    sim.vjp(m, params, inputs, BATCH, d, &mut z, &mut gp, Some(&mut gi))
        .expect("vjp");
    [z, gp, gi]
}

#[test]
fn both_engines_agree_on_every_shipped_device() {
    for (k, &(name, _)) in SHIPPED.iter().enumerate() {
        for readout in [ReadoutModel::Aer, ReadoutModel::Asymmetric] {
            let [mut tr, mut dm] = both_engines(name, readout);
            let data = call_data(&tr, k as u64);
            let what = format!("{name}, {readout:?}");
            let [za, ga, ia] = vjp(&mut tr, GradMethod::Adjoint, &data);
            let [zb, gb, ib] = vjp(&mut dm, GradMethod::Adjoint, &data);
            assert!(max_abs(&za, &zb) < 1e-12, "{what}: ⟨Z⟩");
            assert!(max_abs(&ga, &gb) < 1e-10, "{what}: params");
            assert!(max_abs(&ia, &ib) < 1e-10, "{what}: inputs");
            // the transfer engine's adjoint against its parameter shift and differences
            let [_, gs, is] = vjp(&mut tr, GradMethod::ParameterShift, &data);
            let fd = GradMethod::FiniteDifference { step: 1e-5 };
            let [_, gf, i_f] = vjp(&mut tr, fd, &data);
            assert!(max_abs(&ga, &gs) < 1e-10, "{what}: adjoint vs shift");
            assert!(
                max_abs(&ia, &is) < 1e-10,
                "{what}: inputs, adjoint vs shift"
            );
            assert!(max_abs(&ga, &gf) < 1e-7, "{what}: adjoint vs differences");
            assert!(
                max_abs(&ia, &i_f) < 1e-7,
                "{what}: inputs, adjoint vs differences"
            );
        }
    }
}

#[test]
fn forward_each_backward_and_shots_agree_across_engines() {
    for (k, &(name, _)) in SHIPPED.iter().enumerate() {
        let [mut tr, mut dm] = both_engines(name, ReadoutModel::Aer);
        let (params, inputs, d) = call_data(&tr, 10 + k as u64);
        let n = tr.circuit().n_qubits();
        let np = params.len();
        // one parameter row per sample: the rows differ
        let rows: Vec<f64> = (0..BATCH)
            .flat_map(|b| params.iter().map(move |p| p + 0.1 * b as f64))
            .collect();
        let mut each = [vec![0.0; BATCH * n], vec![0.0; BATCH * n]];
        for (sim, z) in [&mut tr, &mut dm].into_iter().zip(&mut each) {
            sim.forward_each(&rows, &inputs, BATCH, z)
                .expect("forward_each");
        }
        assert!(max_abs(&each[0], &each[1]) < 1e-12, "{name}: forward_each");
        // shots after forward_each: the same distribution to rounding, the same draws
        let mut shots = [vec![0.0; BATCH * n], vec![0.0; BATCH * n]];
        for (sim, s) in [&mut tr, &mut dm].into_iter().zip(&mut shots) {
            let mut rng = ChaCha8Rng::seed_from_u64(7);
            sim.sample_expval_z(500, &mut rng, s).expect("shots");
        }
        assert_eq!(shots[0], shots[1], "{name}: shots");
        // forward then backward (gradients added into what is there)
        let mut out = [vec![0.5; np], vec![0.5; np]];
        let mut gi = [vec![0.0; BATCH * 16], vec![0.0; BATCH * 16]];
        for ((sim, g), x) in [&mut tr, &mut dm].into_iter().zip(&mut out).zip(&mut gi) {
            let mut z = vec![0.0; BATCH * n];
            sim.forward(&params, &inputs, BATCH, &mut z)
                .expect("forward");
            sim.backward(&d, g, Some(x)).expect("backward");
        }
        assert!(max_abs(&out[0], &out[1]) < 1e-10, "{name}: backward params");
        assert!(max_abs(&gi[0], &gi[1]) < 1e-10, "{name}: backward inputs");
        let [_, ga, _] = vjp(&mut tr, GradMethod::Adjoint, &(params.clone(), inputs, d));
        let added: Vec<f64> = ga.iter().map(|g| g + 0.5).collect();
        assert!(max_abs(&out[0], &added) < 1e-12, "{name}: backward = vjp");
    }
}

/// Shots under the snapshot's asymmetric readout (`P(1|0)` ≠ `P(0|1)`): every shot's bits
/// flipped by qsim's readout on the measured positions, so the estimates average to the
/// exact measured `⟨Z_k⟩` (within 5 standard errors over 2 000 repetitions), which differ
/// from Aer's symmetric model's; the two engines draw the same estimates.
#[test]
fn asymmetric_readout_shots_are_unbiased() {
    let [mut tr, mut dm] = both_engines("manila", ReadoutModel::Asymmetric);
    let [mut aer, _] = both_engines("manila", ReadoutModel::Aer);
    let (params, inputs, _) = call_data(&tr, 3);
    let n = tr.circuit().n_qubits();
    let (mut z, mut z_aer) = (vec![0.0; BATCH * n], vec![0.0; BATCH * n]);
    tr.forward(&params, &inputs, BATCH, &mut z)
        .expect("forward");
    aer.forward(&params, &inputs, BATCH, &mut z_aer)
        .expect("forward");
    assert!(max_abs(&z, &z_aer) > 1e-3, "the readout models differ");
    let (shots, reps) = (256u32, 2000);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut sum = vec![0.0; BATCH * n];
    let mut est = vec![0.0; BATCH * n];
    for _ in 0..reps {
        tr.sample_expval_z(shots, &mut rng, &mut est)
            .expect("shots");
        for (s, e) in sum.iter_mut().zip(&est) {
            *s += e;
        }
    }
    for i in 0..BATCH * n {
        let mean = sum[i] / reps as f64;
        let se = ((1.0 - z[i] * z[i]) / (shots as f64 * reps as f64)).sqrt();
        assert!(
            (mean - z[i]).abs() <= 5.0 * se + 1e-12,
            "{i}: mean {mean} vs {} (se {se})",
            z[i]
        );
    }
    let mut zd = vec![0.0; BATCH * n];
    dm.forward(&params, &inputs, BATCH, &mut zd)
        .expect("forward");
    let mut draws = [vec![0.0; BATCH * n], vec![0.0; BATCH * n]];
    for (sim, d) in [&mut tr, &mut dm].into_iter().zip(&mut draws) {
        sim.sample_expval_z(64, &mut ChaCha8Rng::seed_from_u64(8), d)
            .expect("shots");
    }
    assert_eq!(draws[0], draws[1], "the same draws on both engines");
}
