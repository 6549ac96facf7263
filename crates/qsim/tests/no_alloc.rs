//! Steady state allocates nothing: after a warm-up call, repeated forward, forward_each,
//! backward, vjp (all methods), parameter shift with shots and sampling calls on the same
//! simulator —
//! state-vector and density-matrix (noise channels, readout error) — perform no heap
//! allocation.
//! A counting global allocator lives in this test binary only.

#![allow(clippy::unwrap_used)]
// tests: a panic is a failure

// Implementing `GlobalAlloc` requires `unsafe`; it only forwards to `System`.
#![allow(unsafe_code)]

use qsim::{
    Angle, Channel, Circuit, DensitySimulator, GradMethod, Readout, Simulator, TransferSimulator,
};
use qsim::{Batch, Simulate, Vjp};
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
    let mut noisy = c.clone();
    for w in 0..q {
        noisy.channel(w, Channel::Depolarizing(0.01)).unwrap();
        noisy.channel(w, Channel::AmplitudeDamping(0.02)).unwrap();
    }
    let mut dm = DensitySimulator::new(&noisy, batch).unwrap();
    dm.set_readout(&Readout::uniform(q, 0.01).unwrap()).unwrap();
    let mut sim = Simulator::new(&c, batch).unwrap();
    sim.set_readout(&Readout::uniform(q, 0.02).unwrap())
        .unwrap();
    let params: Vec<f64> = (0..c.n_params()).map(|i| 0.01 * i as f64).collect();
    let inputs: Vec<f64> = (0..batch * d).map(|i| (i % 7) as f64 * 0.1).collect();
    let np = c.n_params();
    let each_params: Vec<f64> = (0..batch * np).map(|i| 0.003 * (i % 97) as f64).collect();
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
        sim.forward(Batch::new(&params, &inputs, batch), &mut z)
            .unwrap();
        sim.backward(&dz, &mut gp, Some(&mut gi)).unwrap();
        sim.forward(Batch::new(&params, &inputs[..7 * d], 7), &mut z[..7 * q])
            .unwrap();
        sim.backward(&dz[..7 * q], &mut gp, None).unwrap();
        let b7 = Batch::new(&each_params[..7 * np], &inputs[..7 * d], 7);
        sim.forward_each(b7, &mut z[..7 * q]).unwrap();
        sim.sample_expval_z_of(3, 64, &mut rng, &mut z[..q])
            .unwrap();
        sim.forward(Batch::new(&params, &inputs[..d], 1), &mut z[..q])
            .unwrap();
        sim.backward(&dz[..q], &mut gp, Some(&mut gi[..d])).unwrap();
        for m in methods {
            sim.vjp(
                m,
                Batch::new(&params, &inputs, batch),
                Vjp {
                    d_expval: &dz,
                    expval: &mut z,
                    grad_params: &mut gp,
                    grad_inputs: Some(&mut gi),
                },
            )
            .unwrap();
        }
        sim.sample_expval_z(50, &mut rng, &mut z).unwrap();
        sim.vjp_parameter_shift_shots(
            64,
            &mut rng,
            Batch::new(&params, &inputs[..2 * d], 2),
            Vjp {
                d_expval: &dz[..2 * q],
                expval: &mut z[..2 * q],
                grad_params: &mut gp,
                grad_inputs: Some(&mut gi[..2 * d]),
            },
        )
        .unwrap();
    };
    // The density-matrix simulator, at a smaller batch (parameter shift reruns it often).
    let nb = 9;
    round(&mut sim); // warm-up
    let mut zb = vec![0.0; nb * q];
    let mut gpb = vec![0.0; c.n_params()];
    let mut gib = vec![0.0; nb * d];
    let mut dm_calls = |dm: &mut DensitySimulator, rng: &mut rand_chacha::ChaCha8Rng| {
        let (ip, dd) = (&inputs[..nb * d], &dz[..nb * q]);
        dm.forward(Batch::new(&params, ip, nb), &mut zb).unwrap();
        dm.backward(dd, &mut gpb, Some(&mut gib)).unwrap();
        dm.vjp(
            GradMethod::Adjoint,
            Batch::new(&params, ip, nb),
            Vjp {
                d_expval: dd,
                expval: &mut zb,
                grad_params: &mut gpb,
                grad_inputs: None,
            },
        )
        .unwrap();
        dm.vjp(
            GradMethod::ParameterShift,
            Batch::new(&params, &inputs[..d], 1),
            Vjp {
                d_expval: &dz[..q],
                expval: &mut zb[..q],
                grad_params: &mut gpb,
                grad_inputs: Some(&mut gib[..d]),
            },
        )
        .unwrap();
        dm.vjp(
            GradMethod::FiniteDifference { step: 1e-4 },
            Batch::new(&params, &inputs[..d], 1),
            Vjp {
                d_expval: &dz[..q],
                expval: &mut zb[..q],
                grad_params: &mut gpb,
                grad_inputs: None,
            },
        )
        .unwrap();
        dm.sample_expval_z(1024, rng, &mut zb[..q]).unwrap();
        dm.vjp_parameter_shift_shots(
            100,
            rng,
            Batch::new(&params, &inputs[..d], 1),
            Vjp {
                d_expval: &dz[..q],
                expval: &mut zb[..q],
                grad_params: &mut gpb,
                grad_inputs: None,
            },
        )
        .unwrap();
    };
    let mut rng2 = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    dm_calls(&mut dm, &mut rng2); // warm-up
    let mut tr = TransferSimulator::new(&noisy, batch).unwrap();
    tr.set_readout(&Readout::uniform(q, 0.01).unwrap()).unwrap();
    let (mut zt, mut gpt, mut git) = (
        vec![0.0; nb * q],
        vec![0.0; c.n_params()],
        vec![0.0; nb * d],
    );
    let mut tr_calls = |tr: &mut TransferSimulator, rng: &mut rand_chacha::ChaCha8Rng| {
        let (ip, dd) = (&inputs[..nb * d], &dz[..nb * q]);
        let be = Batch::new(&each_params[..nb * np], ip, nb);
        tr.forward_each(be, &mut zt).unwrap();
        tr.sample_expval_z_of(nb - 1, 64, rng, &mut zt[..q])
            .unwrap();
        tr.forward(Batch::new(&params, ip, nb), &mut zt).unwrap();
        tr.backward(dd, &mut gpt, Some(&mut git)).unwrap();
        tr.vjp(
            GradMethod::Adjoint,
            Batch::new(&params, ip, nb),
            Vjp {
                d_expval: dd,
                expval: &mut zt,
                grad_params: &mut gpt,
                grad_inputs: None,
            },
        )
        .unwrap();
        tr.vjp(
            GradMethod::ParameterShift,
            Batch::new(&params, &inputs[..d], 1),
            Vjp {
                d_expval: &dz[..q],
                expval: &mut zt[..q],
                grad_params: &mut gpt,
                grad_inputs: Some(&mut git[..d]),
            },
        )
        .unwrap();
        tr.vjp(
            GradMethod::FiniteDifference { step: 1e-4 },
            Batch::new(&params, &inputs[..d], 1),
            Vjp {
                d_expval: &dz[..q],
                expval: &mut zt[..q],
                grad_params: &mut gpt,
                grad_inputs: None,
            },
        )
        .unwrap();
        tr.sample_expval_z(1024, rng, &mut zt[..q]).unwrap();
        tr.vjp_parameter_shift_shots(
            100,
            rng,
            Batch::new(&params, &inputs[..d], 1),
            Vjp {
                d_expval: &dz[..q],
                expval: &mut zt[..q],
                grad_params: &mut gpt,
                grad_inputs: None,
            },
        )
        .unwrap();
    };
    tr_calls(&mut tr, &mut rng2); // warm-up
    let before = ALLOCS.load(Ordering::SeqCst);
    for _ in 0..3 {
        round(&mut sim);
        dm_calls(&mut dm, &mut rng2);
        tr_calls(&mut tr, &mut rng2);
    }
    let after = ALLOCS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "steady-state calls allocated");
    // The counter does count: a Vec allocation is seen.
    let v: Vec<u8> = Vec::with_capacity(16);
    assert!(ALLOCS.load(Ordering::SeqCst) > after);
    drop(v);
}
