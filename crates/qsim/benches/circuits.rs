//! The Q-policy-shaped circuit (RY(π·x) encoders re-uploaded over 16 inputs, each chunk
//! followed by U3 on every wire and a CU3 ring) on 4 and 5 qubits: forward, and forward +
//! adjoint gradient, for batches 1, 32, 256 and 1024, one thread. Divan reports time per
//! call and samples per second (`cargo bench -p qsim`).
//!
//! `noisy_*`: the same circuit with depolarizing(0.01) after every gate on each wire it
//! touches (encoders included), through the density-matrix simulator; forward, and forward +
//! adjoint (`vjp`, parameter and input gradients, as the state-vector rows) at B = 1, 32, 256.
//! `transfer_*`: the same through the Pauli-transfer form (`TransferSimulator`);
//! `transfer_cost_*`: at 2–6 qubits, B = 32 (the cost model's measured rows).

use divan::counter::ItemsCount;
use divan::{Bencher, black_box};
use qsim::{Angle, Channel, Circuit, DensitySimulator, GradMethod, Simulator, TransferSimulator};
use qsim::{Batch, Simulate, Vjp};

fn main() {
    divan::main();
}

const BATCHES: [usize; 4] = [1, 32, 256, 1024];

fn qpolicy_circuit(q: usize, d: usize) -> Circuit {
    qpolicy_circuit_noisy(q, d, None)
}

/// With `noise`, that channel after every gate on each wire the gate touches.
fn qpolicy_circuit_noisy(q: usize, d: usize, noise: Option<Channel>) -> Circuit {
    let mut c = Circuit::new(q).expect("valid qubit count");
    let after = |c: &mut Circuit, wires: &[usize]| {
        for &w in wires {
            if let Some(ch) = noise {
                c.channel(w, ch).expect("valid channel");
            }
        }
    };
    let mut p = 0;
    for r in 0..d.div_ceil(q) {
        for k in 0..q {
            if r * q + k < d {
                c.ry(k, Angle::input(r * q + k, std::f64::consts::PI))
                    .expect("valid gate");
                after(&mut c, &[k]);
            }
        }
        for k in 0..q {
            c.u3(k, Angle::Param(p), Angle::Param(p + 1), Angle::Param(p + 2))
                .expect("valid gate");
            after(&mut c, &[k]);
            p += 3;
        }
        for k in 0..q {
            let t = (k + 1) % q;
            c.cu3(
                k,
                t,
                Angle::Param(p),
                Angle::Param(p + 1),
                Angle::Param(p + 2),
            )
            .expect("valid gate");
            after(&mut c, &[k, t]);
            p += 3;
        }
    }
    c
}

struct Setup {
    sim: Simulator,
    params: Vec<f64>,
    inputs: Vec<f64>,
    dz: Vec<f64>,
    z: Vec<f64>,
    gp: Vec<f64>,
    gi: Vec<f64>,
}

fn setup(q: usize, batch: usize) -> Setup {
    let d = 16;
    let c = qpolicy_circuit(q, d);
    Setup {
        sim: Simulator::new(&c, batch).expect("simulator"),
        params: (0..c.n_params()).map(|i| 0.1 + 0.013 * i as f64).collect(),
        inputs: (0..batch * d)
            .map(|i| ((i * 37) % 101) as f64 / 50.0 - 1.0)
            .collect(),
        dz: vec![0.25; batch * q],
        z: vec![0.0; batch * q],
        gp: vec![0.0; c.n_params()],
        gi: vec![0.0; batch * d],
    }
}

fn forward(bencher: Bencher, q: usize, batch: usize) {
    let mut s = setup(q, batch);
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        s.sim
            .forward(Batch::new(&s.params, &s.inputs, batch), &mut s.z)
            .expect("forward");
        black_box(&s.z);
    });
}

fn forward_adjoint(bencher: Bencher, q: usize, batch: usize) {
    let mut s = setup(q, batch);
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        s.sim
            .forward(Batch::new(&s.params, &s.inputs, batch), &mut s.z)
            .expect("forward");
        s.sim
            .backward(&s.dz, &mut s.gp, Some(&mut s.gi))
            .expect("backward");
        black_box(&s.gp);
    });
}

#[divan::bench(args = BATCHES)]
fn q4_forward(bencher: Bencher, batch: usize) {
    forward(bencher, 4, batch);
}

#[divan::bench(args = BATCHES)]
fn q4_forward_adjoint(bencher: Bencher, batch: usize) {
    forward_adjoint(bencher, 4, batch);
}

#[divan::bench(args = BATCHES)]
fn q5_forward(bencher: Bencher, batch: usize) {
    forward(bencher, 5, batch);
}

#[divan::bench(args = BATCHES)]
fn q5_forward_adjoint(bencher: Bencher, batch: usize) {
    forward_adjoint(bencher, 5, batch);
}

const NOISY_BATCHES: [usize; 3] = [1, 32, 256];

struct NoisySetup {
    sim: DensitySimulator,
    params: Vec<f64>,
    inputs: Vec<f64>,
    dz: Vec<f64>,
    z: Vec<f64>,
    gp: Vec<f64>,
    gi: Vec<f64>,
}

fn noisy_setup(q: usize, batch: usize) -> NoisySetup {
    let d = 16;
    let c = qpolicy_circuit_noisy(q, d, Some(Channel::Depolarizing(0.01)));
    NoisySetup {
        sim: DensitySimulator::new(&c, batch).expect("simulator"),
        params: (0..c.n_params()).map(|i| 0.1 + 0.013 * i as f64).collect(),
        inputs: (0..batch * d)
            .map(|i| ((i * 37) % 101) as f64 / 50.0 - 1.0)
            .collect(),
        dz: vec![0.25; batch * q],
        z: vec![0.0; batch * q],
        gp: vec![0.0; c.n_params()],
        gi: vec![0.0; batch * d],
    }
}

fn noisy_forward(bencher: Bencher, q: usize, batch: usize) {
    let mut s = noisy_setup(q, batch);
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        s.sim
            .forward(Batch::new(&s.params, &s.inputs, batch), &mut s.z)
            .expect("forward");
        black_box(&s.z);
    });
}

fn noisy_forward_adjoint(bencher: Bencher, q: usize, batch: usize) {
    let mut s = noisy_setup(q, batch);
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        s.sim
            .vjp(
                GradMethod::Adjoint,
                Batch::new(&s.params, &s.inputs, batch),
                Vjp {
                    d_expval: &s.dz,
                    expval: &mut s.z,
                    grad_params: &mut s.gp,
                    grad_inputs: Some(&mut s.gi),
                },
            )
            .expect("vjp");
        black_box(&s.gp);
    });
}

#[divan::bench(args = NOISY_BATCHES, sample_count = 30)]
fn noisy_q4_forward(bencher: Bencher, batch: usize) {
    noisy_forward(bencher, 4, batch);
}

#[divan::bench(args = NOISY_BATCHES, sample_count = 30)]
fn noisy_q4_forward_adjoint(bencher: Bencher, batch: usize) {
    noisy_forward_adjoint(bencher, 4, batch);
}

#[divan::bench(args = NOISY_BATCHES, sample_count = 30)]
fn noisy_q5_forward(bencher: Bencher, batch: usize) {
    noisy_forward(bencher, 5, batch);
}

#[divan::bench(args = NOISY_BATCHES, sample_count = 30)]
fn noisy_q5_forward_adjoint(bencher: Bencher, batch: usize) {
    noisy_forward_adjoint(bencher, 5, batch);
}

fn noisy_circuit(q: usize) -> Circuit {
    qpolicy_circuit_noisy(q, 16, Some(Channel::Depolarizing(0.01)))
}

fn transfer_forward(bencher: Bencher, q: usize, batch: usize) {
    let s = noisy_setup(q, batch);
    let mut sim = TransferSimulator::new(&noisy_circuit(q), batch).expect("simulator");
    let mut z = s.z.clone();
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        sim.forward(Batch::new(&s.params, &s.inputs, batch), &mut z)
            .expect("forward");
        black_box(&z);
    });
}

fn transfer_forward_adjoint(bencher: Bencher, q: usize, batch: usize) {
    let mut s = noisy_setup(q, batch);
    let mut sim = TransferSimulator::new(&noisy_circuit(q), batch).expect("simulator");
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        sim.vjp(
            GradMethod::Adjoint,
            Batch::new(&s.params, &s.inputs, batch),
            Vjp {
                d_expval: &s.dz,
                expval: &mut s.z,
                grad_params: &mut s.gp,
                grad_inputs: Some(&mut s.gi),
            },
        )
        .expect("vjp");
        black_box(&s.gp);
    });
}

#[divan::bench(args = NOISY_BATCHES, sample_count = 30)]
fn transfer_q4_forward(bencher: Bencher, batch: usize) {
    transfer_forward(bencher, 4, batch);
}

#[divan::bench(args = NOISY_BATCHES, sample_count = 30)]
fn transfer_q4_forward_adjoint(bencher: Bencher, batch: usize) {
    transfer_forward_adjoint(bencher, 4, batch);
}

#[divan::bench(args = NOISY_BATCHES, sample_count = 30)]
fn transfer_q5_forward(bencher: Bencher, batch: usize) {
    transfer_forward(bencher, 5, batch);
}

#[divan::bench(args = NOISY_BATCHES, sample_count = 30)]
fn transfer_q5_forward_adjoint(bencher: Bencher, batch: usize) {
    transfer_forward_adjoint(bencher, 5, batch);
}

/// Qubit counts of the cost-model rows (docs/performance.md, "Cost model of the noisy path").
const COST_QUBITS: [usize; 5] = [2, 3, 4, 5, 6];

#[divan::bench(args = COST_QUBITS, sample_count = 30)]
fn transfer_cost_forward_b32(bencher: Bencher, q: usize) {
    transfer_forward(bencher, q, 32);
}

#[divan::bench(args = COST_QUBITS, sample_count = 30)]
fn transfer_cost_forward_adjoint_b32(bencher: Bencher, q: usize) {
    transfer_forward_adjoint(bencher, q, 32);
}
