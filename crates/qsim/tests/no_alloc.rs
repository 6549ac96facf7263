//! Steady state allocates nothing: after a warm-up call, repeated forward, backward, vjp
//! (all methods) and sampling calls on the same simulator perform no heap allocation.
//! A counting global allocator lives in this test binary only.

#![allow(clippy::unwrap_used)]
// tests: a panic is a failure

// Implementing `GlobalAlloc` requires `unsafe`; it only forwards to `System`.
#![allow(unsafe_code)]

use qsim::{Angle, Circuit, GradMethod, Simulator};
use rand::SeedableRng;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steady_state_calls_do_not_allocate() {
    let (q, d) = (5usize, 16usize);
    let mut c = Circuit::new(q).unwrap();
    let mut p = 0;
    for r in 0..d.div_ceil(q) {
        for k in 0..q.min(d - r * q) {
            c.ry(k, Angle::input(r * q + k, std::f64::consts::PI))
                .unwrap();
        }
        for k in 0..q {
            c.u3(k, Angle::Param(p), Angle::Param(p + 1), Angle::Param(p + 2))
                .unwrap();
            p += 3;
        }
        for k in 0..q {
            c.cu3(
                k,
                (k + 1) % q,
                Angle::Param(p),
                Angle::Param(p + 1),
                Angle::Param(p + 2),
            )
            .unwrap();
            p += 3;
        }
    }
    let batch = 100;
    let mut sim = Simulator::new(&c, batch).unwrap();
    let params: Vec<f64> = (0..c.n_params()).map(|i| 0.01 * i as f64).collect();
    let inputs: Vec<f64> = (0..batch * d).map(|i| (i % 7) as f64 * 0.1).collect();
    let dz = vec![0.5; batch * q];
    let mut z = vec![0.0; batch * q];
    let mut gp = vec![0.0; c.n_params()];
    let mut gi = vec![0.0; batch * d];
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let methods = [
        GradMethod::Adjoint,
        GradMethod::ParameterShift,
        GradMethod::FiniteDifference { step: 1e-4 },
    ];
    let mut round = |sim: &mut Simulator| {
        sim.forward(&params, &inputs, batch, &mut z).unwrap();
        sim.backward(&dz, &mut gp, Some(&mut gi)).unwrap();
        sim.forward(&params, &inputs[..7 * d], 7, &mut z[..7 * q])
            .unwrap();
        sim.backward(&dz[..7 * q], &mut gp, None).unwrap();
        sim.forward(&params, &inputs[..d], 1, &mut z[..q]).unwrap();
        sim.backward(&dz[..q], &mut gp, Some(&mut gi[..d])).unwrap();
        for m in methods {
            sim.vjp(
                m,
                &params,
                &inputs,
                batch,
                &dz,
                &mut z,
                &mut gp,
                Some(&mut gi),
            )
            .unwrap();
        }
        sim.sample_expval_z(50, &mut rng, &mut z).unwrap();
    };
    round(&mut sim); // warm-up
    let before = ALLOCS.load(Ordering::SeqCst);
    for _ in 0..3 {
        round(&mut sim);
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "steady-state calls allocated");
    // The counter does count: a Vec allocation is seen.
    let v: Vec<u8> = Vec::with_capacity(16);
    assert!(ALLOCS.load(Ordering::SeqCst) > after);
    drop(v);
}
