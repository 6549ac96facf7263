//! The acting path: `Policy::forward_each` (one network per drone, one simulator call) and
//! `Policy::forward_rows` (one shared network) against one `forward(row, 1, …)` per drone —
//! the same value bits and the same shot streams afterwards, noiseless (f64, f32) and noisy
//! (channels, readout, shots), for the quantum policy, the MLP and `AnyPolicy`.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

use qpolicy::{
    AnyPolicy, MlpConfig, MlpPolicy, NoiseConfig, Policy, PolicyError, Precision, QuantumConfig,
    QuantumPolicy,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const D: usize = 11;
const A: usize = 5;
const DRONES: usize = 5;

fn configs() -> Vec<(&'static str, QuantumConfig)> {
    let noisy = NoiseConfig {
        depolarizing: 0.01,
        amplitude_damping: 0.02,
        readout: 0.03,
        ..NoiseConfig::default()
    };
    vec![
        ("noiseless f64", QuantumConfig::default()),
        (
            "noiseless f32",
            QuantumConfig {
                precision: Precision::F32,
                ..QuantumConfig::default()
            },
        ),
        (
            "noiseless, shots",
            QuantumConfig {
                shots: 64,
                ..QuantumConfig::default()
            },
        ),
        (
            "noisy",
            QuantumConfig {
                noise: noisy,
                ..QuantumConfig::default()
            },
        ),
        (
            "noisy, shots",
            QuantumConfig {
                noise: noisy,
                shots: 32,
                ..QuantumConfig::default()
            },
        ),
    ]
}

/// Drone `i`'s network: its own initialisation and shot stream (as the trainer gives them).
fn quantum(config: &QuantumConfig, i: u64) -> QuantumPolicy {
    let mut p =
        QuantumPolicy::new(config.clone(), D, A, &mut ChaCha8Rng::seed_from_u64(i)).unwrap();
    let mut shot = ChaCha8Rng::seed_from_u64(3);
    shot.set_stream(400 + i);
    p.set_shot_rng(shot);
    p
}

fn observations(k: usize) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    (0..k * D).map(|_| rng.random_range(-1.5..1.5)).collect()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// `forward_each` over `nets` against one `forward` per network on clones: equal value bits
/// and equal policy generators afterwards.
fn check_each<P: Policy + Clone>(what: &str, nets: &mut [P]) {
    let k = nets.len();
    let obs = observations(k);
    let mut alone = nets.to_vec();
    let mut want = vec![0.0; k * A];
    for (i, p) in alone.iter_mut().enumerate() {
        p.forward(&obs[i * D..(i + 1) * D], 1, &mut want[i * A..(i + 1) * A])
            .unwrap();
    }
    let mut got = vec![0.0; k * A];
    let mut refs: Vec<&mut P> = nets.iter_mut().collect();
    P::forward_each(&mut refs, &obs, &mut got).unwrap();
    assert_eq!(bits(&got), bits(&want), "{what}: values");
    for (a, b) in nets.iter().zip(&alone) {
        assert_eq!(a.rng_state(), b.rng_state(), "{what}: shot streams");
        let readout = bits(a.last_readout());
        assert_eq!(
            readout,
            bits(b.last_readout()),
            "{what}: each network's readout"
        );
    }
}

/// `forward_rows` of one network against one `forward` per row on a clone.
fn check_rows<P: Policy + Clone>(what: &str, net: &mut P) {
    let obs = observations(DRONES);
    let mut alone = net.clone();
    let mut want = vec![0.0; DRONES * A];
    let mut readout = Vec::new();
    for i in 0..DRONES {
        alone
            .forward(&obs[i * D..(i + 1) * D], 1, &mut want[i * A..(i + 1) * A])
            .unwrap();
        readout.extend_from_slice(alone.last_readout());
    }
    let mut got = vec![0.0; DRONES * A];
    net.forward_rows(&obs, DRONES, &mut got).unwrap();
    assert_eq!(bits(&got), bits(&want), "{what}: values");
    assert_eq!(
        bits(net.last_readout()),
        bits(&readout),
        "{what}: every row's readout"
    );
    assert_eq!(net.rng_state(), alone.rng_state(), "{what}: shot stream");
}

#[test]
fn quantum_acting_path_equals_one_forward_per_drone() {
    for (what, config) in configs() {
        for k in [1usize, 2, DRONES] {
            let mut nets: Vec<QuantumPolicy> = (0..k as u64).map(|i| quantum(&config, i)).collect();
            check_each(what, &mut nets);
            // twice: the second call reuses the sized simulator and the parameter cache
            check_each(what, &mut nets);
            let mut any: Vec<AnyPolicy> = nets.into_iter().map(AnyPolicy::Quantum).collect();
            check_each(what, &mut any);
        }
        check_rows(what, &mut quantum(&config, 7));
        check_rows(what, &mut AnyPolicy::Quantum(quantum(&config, 7)));
    }
}

#[test]
fn mlp_acting_path_equals_one_forward_per_drone() {
    let mut nets: Vec<MlpPolicy> = (0..DRONES as u64)
        .map(|i| {
            MlpPolicy::new(
                MlpConfig::default(),
                D,
                A,
                &mut ChaCha8Rng::seed_from_u64(i),
            )
            .unwrap()
        })
        .collect();
    check_rows("mlp", &mut nets[0].clone());
    check_each("mlp", &mut nets);
}

/// No backward may follow the acting path: each network reports it (none holds a pass of its
/// own), and a forward makes backward possible again.
#[test]
fn no_backward_after_the_acting_path() {
    let config = QuantumConfig::default();
    let mut nets: Vec<QuantumPolicy> = (0..3).map(|i| quantum(&config, i)).collect();
    let obs = observations(3);
    for p in &mut nets {
        p.forward(&obs[..D], 1, &mut [0.0; A]).unwrap();
    }
    let mut refs: Vec<&mut QuantumPolicy> = nets.iter_mut().collect();
    QuantumPolicy::forward_each(&mut refs, &obs, &mut [0.0; 3 * A]).unwrap();
    for p in &mut nets {
        assert!(matches!(
            p.backward(&[1.0; A]),
            Err(PolicyError::BackwardWithoutForward)
        ));
    }
    let p = &mut nets[1];
    p.forward(&obs[..D], 1, &mut [0.0; A]).unwrap();
    p.backward(&[1.0; A]).unwrap();
    let mut refs: Vec<&mut QuantumPolicy> = nets.iter_mut().collect();
    let short = QuantumPolicy::forward_each(&mut refs, &obs[..2 * D], &mut [0.0; 3 * A]);
    assert!(matches!(short, Err(PolicyError::ObsLength { .. })));
}
