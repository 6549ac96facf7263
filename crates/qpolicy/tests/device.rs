//! The quantum policy on a device model (`[policy.quantum.device]`): its values are
//! `qdevice::DeviceSimulator`'s on the same compiled circuit with the policy's head, bit for
//! bit, on every shipped device; its adjoint gradient (parameters and observations) matches
//! central finite differences of its own forward and the simulator's finite-difference vjp;
//! the acting paths equal one forward each; shots are seeded estimates around the exact
//! value; `name = "none"` is the plain policy bit for bit; a serialised device policy comes
//! back with the same values; what a device excludes is an error naming its key.

mod common;

use common::{Loss, analytic_grad, fd_grad, rel_err, rng, uniform};
use qdevice::{DeviceCircuit, DeviceSimulator, IdleNoise, LayoutChoice, ReadoutModel, shipped};
use qpolicy::quantum::build_circuit;
use qpolicy::{
    DeviceConfig, DeviceLayout, DeviceReadout, GradientMethod, Idle, NoiseConfig, Policy,
    PolicyError, Precision, QuantumConfig, QuantumPolicy,
};

fn on(name: &str) -> QuantumConfig {
    QuantumConfig {
        device: Some(DeviceConfig {
            name: name.into(),
            ..DeviceConfig::default()
        }),
        ..QuantumConfig::default()
    }
}

fn policy(config: QuantumConfig, d: usize, q: usize, seed: u64) -> QuantumPolicy {
    let mut p = QuantumPolicy::new(config, d, q, &mut rng(seed)).expect("build");
    let n = p.params().len();
    let v = uniform(&mut rng(seed + 7), n, -2.0, 2.0);
    p.set_params(&v).expect("set");
    p
}

/// The largest entrywise difference of `a` and `b`.
fn max_gap(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The reference: the policy's own circuit (no device) compiled by `qdevice` with Aer's
/// noise and Aer's readout, run by `DeviceSimulator`, mapped by the trainable head `w · z + b`.
fn reference_values(
    p: &QuantumPolicy,
    device: &str,
    idle: IdleNoise,
    obs: &[f64],
    batch: usize,
) -> Vec<f64> {
    reference_values_with(p, device, (ReadoutModel::Aer, idle), obs, batch)
}

/// [`reference_values`] with the readout model given.
fn reference_values_with(
    p: &QuantumPolicy,
    device: &str,
    (readout, idle): (ReadoutModel, IdleNoise),
    obs: &[f64],
    batch: usize,
) -> Vec<f64> {
    let (d, q) = (p.obs_dim(), p.action_count());
    let logical = build_circuit(&QuantumConfig::default(), d, q).expect("circuit");
    let dev = shipped(device).expect("shipped");
    let dc = DeviceCircuit::with_idle(&logical, &dev, &LayoutChoice::Auto, readout, idle)
        .expect("compiles");
    let mut sim = DeviceSimulator::new(dc, batch).expect("simulator");
    let na = p.param_count().quantum;
    let mut z = vec![0.0; batch * q];
    sim.forward(&p.params()[..na], obs, batch, &mut z)
        .expect("forward");
    let (w, b) = p.params()[na..].split_at(q);
    z.chunks_exact(q)
        .flat_map(|row| (0..q).map(move |a| w[a] * row[a] + b[a]))
        .collect()
}

#[test]
fn device_policy_values_are_the_device_simulators_on_every_shipped_device() {
    let (d, q, batch) = (16, 5, 2);
    for (i, name) in ["manila", "brisbane", "torino"].into_iter().enumerate() {
        let mut p = policy(on(name), d, q, 10 + i as u64);
        assert!(p.is_noisy());
        let x = uniform(&mut rng(20 + i as u64), batch * d, -1.0, 1.0);
        let got = common::values(&mut p, &x, batch);
        assert_eq!(
            bits(&got),
            bits(&reference_values(&p, name, IdleNoise::None, &x, batch)),
            "{name}"
        );
        // and the device model is not the noiseless policy
        let mut plain = policy(QuantumConfig::default(), d, q, 10 + i as u64);
        let clean = common::values(&mut plain, &x, batch);
        let gap = max_gap(&got, &clean);
        assert!(
            gap > 1e-3,
            "{name}: device values within {gap:e} of noiseless"
        );
        let dc = p.device_circuit().expect("device circuit");
        assert_eq!(dc.native.layout.len(), q, "{name}");
    }
}

/// `idle = "thermal"`: the values are `DeviceSimulator`'s on the circuit
/// `DeviceCircuit::with_idle(…, IdleNoise::Thermal)` builds, bit for bit, and not the
/// `idle = "none"` ones.
#[test]
fn idle_thermal_policy_values_are_the_device_simulators_with_idle_relaxation() {
    let (d, q, batch) = (7, 3, 2);
    for (i, name) in ["manila", "torino"].into_iter().enumerate() {
        let mut config = on(name);
        config.device.as_mut().expect("device").idle = Idle::Thermal;
        let mut p = policy(config, d, q, 40 + i as u64);
        let x = uniform(&mut rng(50 + i as u64), batch * d, -1.0, 1.0);
        let got = common::values(&mut p, &x, batch);
        assert_eq!(
            bits(&got),
            bits(&reference_values(&p, name, IdleNoise::Thermal, &x, batch)),
            "{name}"
        );
        let none = reference_values(&p, name, IdleNoise::None, &x, batch);
        let gap = max_gap(&got, &none);
        assert!(
            gap > 1e-6,
            "{name}: idle relaxation moved the values by {gap:e}"
        );
    }
}

/// `readout = "asymmetric"`: the policy's values are `DeviceSimulator`'s under the snapshot's
/// `P(1|0)`, `P(0|1)` bit for bit, differ from Aer's symmetric model's, and shots run (each
/// shot's bits flipped asymmetrically; unbiasedness is `qdevice`'s `tests/engines.rs`).
#[test]
fn asymmetric_readout_policy_values_are_the_device_simulators() {
    let (d, q, batch) = (7, 3, 2);
    for (i, name) in ["manila", "brisbane"].into_iter().enumerate() {
        let mut config = on(name);
        config.device.as_mut().expect("device").readout = Some(DeviceReadout::Asymmetric);
        let mut p = policy(config.clone(), d, q, 90 + i as u64);
        let x = uniform(&mut rng(95 + i as u64), batch * d, -1.0, 1.0);
        let got = common::values(&mut p, &x, batch);
        let want = (ReadoutModel::Asymmetric, IdleNoise::None);
        assert_eq!(
            bits(&got),
            bits(&reference_values_with(&p, name, want, &x, batch)),
            "{name}"
        );
        let aer = reference_values(&p, name, IdleNoise::None, &x, batch);
        let gap = max_gap(&got, &aer);
        assert!(gap > 1e-6, "{name}: the readout models differ by {gap:e}");
        config.shots = 64;
        let mut shot_policy = policy(config, d, q, 90 + i as u64);
        let est = common::values(&mut shot_policy, &x, batch);
        assert!(
            est.iter().all(|v| v.is_finite()),
            "{name}: shots under asymmetric readout"
        );
    }
}

#[test]
fn name_none_is_the_plain_policy_bit_for_bit() {
    let (mut a, mut b) = (
        policy(QuantumConfig::default(), 7, 3, 3),
        policy(on("none"), 7, 3, 3),
    );
    assert!(!b.is_noisy() && b.device_circuit().is_none());
    let x = uniform(&mut rng(4), 3 * 7, -1.0, 1.0);
    let loss = Loss::new(&mut rng(5), 3 * 3);
    assert_eq!(
        bits(&common::values(&mut a, &x, 3)),
        bits(&common::values(&mut b, &x, 3))
    );
    assert_eq!(
        bits(&analytic_grad(&mut a, &x, 3, &loss)),
        bits(&analytic_grad(&mut b, &x, 3, &loss))
    );
}

/// Adjoint through the device model (the policy's `backward`, new code: qsim's adjoint on the
/// native slots, the chain rule back to the logical ones, the readout and the head) against
/// central differences of the policy's own forward (h = 1e-5: error O(h²) ≈ 1e-10 relative),
/// and against `DeviceSimulator::vjp` by finite differences on the native circuit.
#[test]
fn device_policy_gradients_match_finite_differences() {
    let (d, q, batch) = (7, 3, 2);
    let mut p = policy(on("manila"), d, q, 30);
    let x = uniform(&mut rng(31), batch * d, -1.0, 1.0);
    let loss = Loss::new(&mut rng(32), batch * q);
    let g = analytic_grad(&mut p, &x, batch, &loss);
    let r = fd_grad(&mut p, &x, batch, &loss, 1e-5);
    let err = rel_err(&g, &r);
    assert!(err < 1e-6, "adjoint vs central differences: {err:e}");
    assert!(r.iter().any(|v| v.abs() > 1e-3), "trivial gradient");

    // ∂L/∂obs through the device too
    let mut values = vec![0.0; batch * q];
    p.forward(&x, batch, &mut values).expect("forward");
    let mut g_obs = vec![0.0; batch * d];
    p.zero_grad();
    p.backward_with_obs_grad(&loss.grad(&values), &mut g_obs)
        .expect("backward");
    let h = 1e-5;
    let mut fd_obs = vec![0.0; batch * d];
    for (i, slot) in fd_obs.iter_mut().enumerate() {
        let (mut up, mut down) = (x.clone(), x.clone());
        up[i] += h;
        down[i] -= h;
        let lu = loss.value(&common::values(&mut p, &up, batch));
        let ld = loss.value(&common::values(&mut p, &down, batch));
        *slot = (lu - ld) / (2.0 * h);
    }
    let err = rel_err(&g_obs, &fd_obs);
    assert!(err < 1e-6, "observation gradient: {err:e}");

    // the angles' part against the simulator's own finite-difference vjp
    let na = p.param_count().quantum;
    let dc = p.device_circuit().expect("device").clone();
    let mut sim = DeviceSimulator::new(dc, batch).expect("sim");
    let w = &p.params()[na..na + q];
    let dv = loss.grad(&values);
    let dz: Vec<f64> = dv
        .chunks_exact(q)
        .flat_map(|r| (0..q).map(move |a| r[a] * w[a]))
        .collect();
    let (mut z, mut gp) = (vec![0.0; batch * q], vec![0.0; na]);
    sim.vjp(
        qsim::GradMethod::FiniteDifference { step: 1e-5 },
        &p.params()[..na],
        &x,
        batch,
        &dz,
        &mut z,
        &mut gp,
        None,
    )
    .expect("vjp");
    let err = rel_err(&g[..na], &gp);
    assert!(
        err < 1e-6,
        "adjoint vs the simulator's differences: {err:e}"
    );
}

#[test]
fn parameter_shift_through_the_device_matches_the_adjoint() {
    let (d, q, batch) = (5, 2, 2);
    let mut a = policy(on("manila"), d, q, 40);
    let shift = QuantumConfig {
        gradient: GradientMethod::ParameterShift,
        ..on("manila")
    };
    let mut s = policy(shift, d, q, 40);
    let x = uniform(&mut rng(41), batch * d, -1.0, 1.0);
    let loss = Loss::new(&mut rng(42), batch * q);
    let err = rel_err(
        &analytic_grad(&mut a, &x, batch, &loss),
        &analytic_grad(&mut s, &x, batch, &loss),
    );
    assert!(err < 1e-9, "parameter shift vs adjoint: {err:e}");
}

/// Parameter shift with shots on a device — every shifted native circuit estimated from its
/// own shots, readout error included, as hardware gives the gradient: the mean of many
/// estimates approaches the device model's exact gradient (5 standard errors, estimated
/// from the spread), and one stream gives the same estimate twice.
#[test]
fn parameter_shift_with_shots_on_a_device_is_unbiased() {
    let (d, q, batch) = (3, 2, 1);
    let mut exact = policy(on("manila"), d, q, 90);
    let config = QuantumConfig {
        gradient: GradientMethod::ParameterShift,
        shots: 128,
        ..on("manila")
    };
    let mut shot = policy(config.clone(), d, q, 90);
    let x = uniform(&mut rng(91), batch * d, -1.0, 1.0);
    let dv = uniform(&mut rng(92), batch * q, -1.0, 1.0);
    let grads = |p: &mut QuantumPolicy| {
        common::values(p, &x, batch);
        p.zero_grad();
        p.backward(&dv).expect("backward");
        p.grads().to_vec()
    };
    let g0 = grads(&mut exact);
    let na = exact.param_count().quantum;
    let reps = 300;
    let (mut sum, mut sum2) = (vec![0.0; na], vec![0.0; na]);
    for _ in 0..reps {
        let g = grads(&mut shot);
        for j in 0..na {
            sum[j] += g[j];
            sum2[j] += g[j] * g[j];
        }
    }
    let r = f64::from(reps);
    for j in 0..na {
        let mean = sum[j] / r;
        let se = ((sum2[j] / r - mean * mean) / r).sqrt();
        assert!(se > 0.0, "angle {j}: the estimates vary");
        assert!(
            (mean - g0[j]).abs() <= 5.0 * se + 1e-12,
            "angle {j}: {mean} vs {}",
            g0[j]
        );
    }
    let (mut a, mut b) = (policy(config.clone(), d, q, 90), policy(config, d, q, 90));
    assert_eq!(bits(&grads(&mut a)), bits(&grads(&mut b)));
}

/// The acting paths (several rows of one network; one network per drone) are one forward of
/// batch 1 each, bit for bit, with and without shots (each network drawing from its own
/// stream).
#[test]
fn acting_paths_are_one_forward_each_on_a_device() {
    let (d, q, k) = (7, 3, 3);
    for shots in [0, 64] {
        let config = QuantumConfig {
            shots,
            ..on("manila")
        };
        let nets: Vec<QuantumPolicy> = (0..k)
            .map(|i| policy(config.clone(), d, q, 50 + i as u64))
            .collect();
        let x = uniform(&mut rng(60), k * d, -1.0, 1.0);
        let mut one_each = Vec::new();
        for (i, p) in nets.iter().enumerate() {
            let mut p = p.clone();
            one_each.extend(common::values(&mut p, &x[i * d..(i + 1) * d], 1));
        }
        let mut each = nets.clone();
        let mut refs: Vec<&mut QuantumPolicy> = each.iter_mut().collect();
        let mut got = vec![0.0; k * q];
        QuantumPolicy::forward_each(&mut refs, &x, &mut got).expect("forward_each");
        assert_eq!(bits(&got), bits(&one_each), "forward_each, shots {shots}");

        let mut rows = nets[0].clone();
        let mut got = vec![0.0; k * q];
        rows.forward_rows(&x, k, &mut got).expect("forward_rows");
        let mut single = nets[0].clone();
        let mut want = Vec::new();
        for i in 0..k {
            want.extend(common::values(&mut single, &x[i * d..(i + 1) * d], 1));
        }
        assert_eq!(bits(&got), bits(&want), "forward_rows, shots {shots}");
    }
}

/// With `shots = N` the readout is an N-shot estimate around the exact device value: over
/// 200 estimates of 256 shots, the mean of each `⟨Z_k⟩` lies within 5 standard errors
/// (`σ ≤ 1/√(256 · 200)` per mean) of the exact value; the same stream gives the same draws.
#[test]
fn shots_on_a_device_are_seeded_estimates_of_the_exact_value() {
    let (d, q) = (5, 2);
    let mut exact = policy(on("manila"), d, q, 70);
    let x = uniform(&mut rng(71), d, -1.0, 1.0);
    common::values(&mut exact, &x, 1);
    let z = exact.last_expval().to_vec();
    let config = QuantumConfig {
        shots: 256,
        ..on("manila")
    };
    let mut p = policy(config.clone(), d, q, 70);
    let mut mean = vec![0.0; q];
    let reps = 200;
    for _ in 0..reps {
        common::values(&mut p, &x, 1);
        for (m, v) in mean.iter_mut().zip(p.last_expval()) {
            *m += v / reps as f64;
        }
    }
    let se = 1.0 / ((256 * reps) as f64).sqrt();
    for k in 0..q {
        assert!(
            (mean[k] - z[k]).abs() < 5.0 * se,
            "qubit {k}: mean {} vs exact {}",
            mean[k],
            z[k]
        );
    }
    let (mut a, mut b) = (policy(config.clone(), d, q, 70), policy(config, d, q, 70));
    assert_eq!(
        bits(&common::values(&mut a, &x, 1)),
        bits(&common::values(&mut b, &x, 1))
    );
}

#[test]
fn a_serialised_device_policy_comes_back_with_the_same_values() {
    let config = QuantumConfig {
        device: Some(DeviceConfig {
            name: "manila".into(),
            layout: DeviceLayout::Fixed(vec![2, 1, 0]),
            idle: Idle::None,
            readout: Some(DeviceReadout::Asymmetric),
        }),
        ..QuantumConfig::default()
    };
    let mut p = policy(config, 7, 3, 80);
    let x = uniform(&mut rng(81), 7, -1.0, 1.0);
    let want = common::values(&mut p, &x, 1);
    let bytes = postcard::to_stdvec(&p).expect("postcard");
    let mut back: QuantumPolicy = postcard::from_bytes(&bytes).expect("decode");
    assert_eq!(bits(&common::values(&mut back, &x, 1)), bits(&want));
    let json = serde_json::to_string(p.config()).expect("json");
    assert!(json.contains(r#""layout":[2,1,0]"#), "{json}");
    assert!(json.contains(r#""readout":"asymmetric""#), "{json}");
    let back: QuantumConfig = serde_json::from_str(&json).expect("json back");
    assert_eq!(&back, p.config());
    assert_eq!(
        p.device_circuit().expect("device").native.layout,
        vec![2, 1, 0]
    );
}

/// Each exclusion and each bad value is a `DeviceConfig` error naming its key.
#[test]
fn device_configuration_errors_name_their_key() {
    let with = |f: &dyn Fn(&mut QuantumConfig)| {
        let mut c = on("manila");
        f(&mut c);
        c
    };
    let cases: Vec<(QuantumConfig, &str, &str)> = vec![
        (
            with(&|c| c.noise.depolarizing = 0.01),
            "noise.depolarizing",
            "device.name = \"manila\"",
        ),
        (
            with(&|c| c.noise.readout = 0.02),
            "noise.readout",
            "device.name",
        ),
        (with(&|c| c.precision = Precision::F32), "precision", "f64"),
        (on("nowhere"), "device.name", "manila"),
        (on("no/such/file.toml"), "device.name", "no/such/file.toml"),
        (
            with(&|c| {
                c.device.as_mut().expect("device").layout = DeviceLayout::Fixed(vec![0, 1, 9])
            }),
            "device.layout",
            "auto",
        ),
        (
            with(&|c| {
                c.device.as_mut().expect("device").layout = DeviceLayout::Fixed(vec![0, 0, 1])
            }),
            "device.layout",
            "distinct",
        ),
        (
            with(&|c| c.device.as_mut().expect("device").layout = DeviceLayout::Fixed(vec![0, 1])),
            "device.layout",
            "qubits",
        ),
    ];
    for (config, key, says) in cases {
        match config.validate(7, 3) {
            Err(PolicyError::DeviceConfig { key: k, message }) => {
                assert_eq!(k, key, "{message}");
                assert!(message.contains(says), "{key}: {message}");
            }
            other => panic!("{key}: expected a DeviceConfig error, got {other:?}"),
        }
    }
    // the defaults and "none" combine with the uniform noise as before
    let mut ok = on("none");
    ok.noise = NoiseConfig {
        depolarizing: 0.01,
        ..NoiseConfig::default()
    };
    assert!(ok.validate(7, 3).is_ok());
}
