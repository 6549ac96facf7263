//! `Simulate::forward_each` (one parameter set per sample) against one `forward` per sample:
//! the same bits on every simulator, batches within one block and across several, with
//! readout error and noise channels (folded, affine and taped ones in the Pauli-transfer
//! form); the states kept for shots; no adjoint after it; the uniform-gate cache intact.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

use qsim::{
    Angle, Batch, Channel, Circuit, DensitySimulator, QsimError, Readout, Simulate, Simulator,
    Simulator32, TransferSimulator,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// A re-uploading circuit on `q` qubits with every kind of gate the simulators resolve
/// differently: encoder rotations (chained into the next U3 in the state vector), uniform U3,
/// CU3, RX, CRZ, fixed H, CNOT and SWAP, a constant-angle RZ and a gate with a parameter and an
/// input; with `noisy`, channels after most gates (depolarizing and bit flip fold into the
/// Pauli-transfer rotations, amplitude damping does not, a strong phase flip is taped).
fn circuit(q: usize, noisy: bool) -> Circuit {
    let mut c = Circuit::new(q).unwrap();
    let mut p = 0;
    let mut next = || {
        p += 1;
        Angle::Param(p - 1)
    };
    for r in 0..2 {
        for k in 0..q {
            c.ry(k, Angle::input(r * q + k, PI)).unwrap();
            c.u3(k, next(), next(), next()).unwrap();
            if noisy {
                c.channel(k, Channel::Depolarizing(0.02)).unwrap();
            }
        }
        for k in 0..q {
            c.cu3(k, (k + 1) % q, next(), next(), next()).unwrap();
            if noisy {
                c.channel(k, Channel::AmplitudeDamping(0.05)).unwrap();
            }
        }
        c.rx(0, next()).unwrap().h(1).unwrap().cnot(1, 0).unwrap();
        c.crz(0, 1, next()).unwrap().swap(0, q - 1).unwrap();
        c.rz(1, Angle::Const(0.7)).unwrap();
        c.u3(0, next(), Angle::input(r * q, 0.5), Angle::Const(0.1))
            .unwrap();
        if noisy {
            c.channel(1, Channel::BitFlip(0.03)).unwrap();
            c.channel(0, Channel::PhaseFlip(0.3)).unwrap();
        }
    }
    c
}

/// `forward_each` on `batch` samples of random parameters and inputs against `forward` of
/// each sample alone on a simulator of batch 1 (both built by `make`, with `readout`): equal
/// bits; sample `i`'s shots (own stream) equal the lone sample's. Three rounds on one
/// simulator — new parameters, the same again (lanes keep their coefficients), one lane
/// changed — with a plain `forward` of other parameters between them. Then a backward is
/// refused, and a plain `forward` equals a fresh simulator's.
fn check<S: Simulate>(make: impl Fn(&Circuit, usize) -> S, c: &Circuit, batch: usize) {
    let (q, np, ni) = (c.n_qubits(), c.n_params(), c.n_inputs());
    let mut rng = ChaCha8Rng::seed_from_u64(batch as u64);
    let mut params: Vec<f64> = (0..batch * np).map(|_| rng.random_range(-PI..PI)).collect();
    let inputs: Vec<f64> = (0..batch * ni)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let readout = Readout::per_wire(&(0..q).map(|k| 0.01 * k as f64).collect::<Vec<_>>()).unwrap();
    let mut each = make(c, batch);
    each.set_readout(&readout).unwrap();
    let mut one = make(c, 1);
    one.set_readout(&readout).unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    for round in 0..3 {
        if round == 2 {
            params[(batch - 1) * np] += 0.25;
        }
        let mut z = vec![0.0; batch * q];
        each.forward_each(Batch::new(&params, &inputs, batch), &mut z)
            .unwrap();
        for i in 0..batch {
            let (p, x) = (&params[i * np..(i + 1) * np], &inputs[i * ni..(i + 1) * ni]);
            let mut zi = vec![0.0; q];
            one.forward(Batch::new(p, x, 1), &mut zi).unwrap();
            assert_eq!(
                bits(&z[i * q..(i + 1) * q]),
                bits(&zi),
                "sample {i}/{batch}, round {round}"
            );
            let (mut a, mut b) = (vec![0.0; q], vec![0.0; q]);
            let mut r1 = ChaCha8Rng::seed_from_u64(40 + i as u64);
            let mut r2 = r1.clone();
            each.sample_expval_z_of(i, 50, &mut r1, &mut a).unwrap();
            one.sample_expval_z(50, &mut r2, &mut b).unwrap();
            assert_eq!(bits(&a), bits(&b), "shots of sample {i}, round {round}");
        }
        let other = vec![0.5; np];
        each.forward(Batch::new(&other, &inputs[..ni], 1), &mut [0.0; 8][..q])
            .unwrap();
    }
    let mut z = vec![0.0; batch * q];
    each.forward_each(Batch::new(&params, &inputs, batch), &mut z)
        .unwrap();
    let mut g = vec![0.0; np];
    assert_eq!(
        each.backward(&vec![1.0; batch * q], &mut g, None),
        Err(QsimError::NoAdjointAfterForwardEach)
    );
    let x = &inputs[..ni];
    let (mut z1, mut z2) = (vec![0.0; q], vec![0.0; q]);
    each.forward(Batch::new(&params[..np], x, 1), &mut z1)
        .unwrap();
    let mut fresh = make(c, batch);
    fresh.set_readout(&readout).unwrap();
    fresh
        .forward(Batch::new(&params[..np], x, 1), &mut z2)
        .unwrap();
    assert_eq!(z1, z2, "forward after forward_each");
    assert!(each.backward(&vec![1.0; q], &mut g, None).is_ok());
}

#[test]
fn forward_each_equals_one_forward_per_sample_on_every_simulator() {
    for q in [2usize, 3, 5] {
        let (clean, noisy) = (circuit(q, false), circuit(q, true));
        for batch in [1usize, 5, 19] {
            check(|c, b| Simulator::new(c, b).unwrap(), &clean, batch);
            check(|c, b| Simulator32::new(c, b).unwrap(), &clean, batch);
            check(|c, b| DensitySimulator::new(c, b).unwrap(), &noisy, batch);
            check(|c, b| TransferSimulator::new(c, b).unwrap(), &noisy, batch);
        }
    }
}

#[test]
fn forward_each_checks_its_slices() {
    let c = circuit(2, false);
    let np = c.n_params();
    let mut sim = Simulator::new(&c, 3).unwrap();
    let (params, inputs, mut z) = (vec![0.1; 3 * np], vec![0.2; 3 * 4], vec![0.0; 6]);
    let want = QsimError::LengthMismatch {
        what: "params",
        expected: 3 * np,
        got: np,
    };
    let got = sim.forward_each(Batch::new(&params[..np], &inputs, 3), &mut z);
    assert_eq!(got, Err(want));
    let got = sim.forward_each(Batch::new(&params, &inputs, 3), &mut z[..5]);
    assert!(matches!(
        got,
        Err(QsimError::LengthMismatch { what: "expval", .. })
    ));
    let mut bad = params.clone();
    bad[2 * np] = f64::NAN;
    let got = sim.forward_each(Batch::new(&bad, &inputs, 3), &mut z);
    assert_eq!(got, Err(QsimError::NonFinite { what: "params" }));
    let got = sim.forward_each(Batch::new(&vec![0.1; 4 * np], &[0.0; 16], 4), &mut [0.0; 8]);
    assert!(matches!(got, Err(QsimError::BatchTooLarge { .. })));
}
