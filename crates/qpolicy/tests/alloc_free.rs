//! The training calls — act at batch 1, TD forward + backward at batch 32, target forward,
//! target copy — do not allocate once the buffers have been sized by a first call, noisy
//! policies with shots included.
//!
//! One test only in this binary: the allocation counter is process-wide.
#![allow(unsafe_code)] // a counting wrapper around the system allocator, test only

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use qpolicy::{
    GradientMethod, Head, LayerKind, MlpConfig, MlpMatchedConfig, Policy, PolicyConfig,
    QuantumConfig,
};
use rand::SeedableRng;

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every method forwards to `System` with the caller's arguments unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn training_calls_are_allocation_free_in_steady_state() {
    let q = |c: QuantumConfig| PolicyConfig::Quantum(c);
    let configs = [
        q(QuantumConfig::default()),
        q(QuantumConfig {
            gradient: GradientMethod::ParameterShift,
            ..QuantumConfig::default()
        }),
        q(QuantumConfig {
            gradient: GradientMethod::FiniteDifference { step: 1e-4 },
            layer: LayerKind::Cu3,
            head: Head::Fixed { scale: 2.0 },
            ..QuantumConfig::default()
        }),
        // Noise (density-matrix path), readout, shots with both shot-compatible gradients.
        q(QuantumConfig {
            noise: qpolicy::NoiseConfig {
                depolarizing: 0.01,
                amplitude_damping: 0.01,
                readout: 0.02,
                ..qpolicy::NoiseConfig::default()
            },
            shots: 256,
            ..QuantumConfig::default()
        }),
        q(QuantumConfig {
            noise: qpolicy::NoiseConfig {
                phase_damping: 0.01,
                after: qpolicy::NoiseAfter::EveryLayer,
                ..qpolicy::NoiseConfig::default()
            },
            gradient: GradientMethod::ParameterShift,
            shots: 100,
            ..QuantumConfig::default()
        }),
        PolicyConfig::Mlp(MlpConfig::default()),
        PolicyConfig::MlpMatched(MlpMatchedConfig::default()),
    ];
    // The counter sees allocations at all.
    let c0 = ALLOCS.load(Ordering::Relaxed);
    let probe = std::hint::black_box(vec![0u8; 64]);
    assert!(ALLOCS.load(Ordering::Relaxed) > c0 && probe.len() == 64);
    let (d, a, b) = (16, 5, 32);
    let obs: Vec<f64> = (0..b * d)
        .map(|i| ((i * 37 % 101) as f64 / 50.0) - 1.0)
        .collect();
    let dv: Vec<f64> = (0..b * a).map(|i| ((i * 13 % 7) as f64) - 3.0).collect();
    for config in configs {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
        let mut online = config.build(d, a, &mut rng).expect("build");
        let mut target = online.clone();
        let mut v1 = vec![0.0; a];
        let mut vb = vec![0.0; b * a];
        let mut step = |online: &mut qpolicy::AnyPolicy, target: &mut qpolicy::AnyPolicy| {
            online.forward(&obs[..d], 1, &mut v1).expect("act");
            target.forward(&obs, b, &mut vb).expect("target");
            online.forward(&obs, b, &mut vb).expect("td forward");
            online.zero_grad();
            online.backward(&dv).expect("td backward");
            target.copy_params_from(online).expect("target copy");
        };
        step(&mut online, &mut target); // sizes every buffer
        let before = ALLOCS.load(Ordering::Relaxed);
        for _ in 0..3 {
            step(&mut online, &mut target);
        }
        let after = ALLOCS.load(Ordering::Relaxed);
        assert_eq!(after - before, 0, "{config:?}: allocations in steady state");
    }
}
