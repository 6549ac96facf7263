//! The drivers' shot sampling (`Simulate::sample_expval_z`) reports its errors instead of dropping
//! them: each of the three simulators, before any forward pass and with a wrong-length output.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

use super::{Batch, DensitySimulator, Simulate, Simulator, TransferSimulator};
use crate::channel::Channel;
use crate::circuit::{Angle, Circuit};
use crate::error::QsimError;
use rand::SeedableRng;

fn circuit() -> Circuit {
    let mut c = Circuit::new(2).unwrap();
    c.ry(0, Angle::Param(0)).unwrap().cnot(0, 1).unwrap();
    c
}

/// Sampling before a run is `NoForward`; after a run of one sample, an output for two
/// samples is a length mismatch; with the right length it succeeds.
fn check<S: Simulate>(e: &mut S) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let mut out = [0.0; 4];
    assert_eq!(
        e.sample_expval_z(10, &mut rng, &mut out[..2]),
        Err(QsimError::NoForward)
    );
    e.run(&Batch::new(&[0.3], &[], 1), None, &mut out[..2]);
    assert_eq!(
        e.sample_expval_z(10, &mut rng, &mut out),
        Err(QsimError::LengthMismatch {
            what: "out",
            expected: 2,
            got: 4
        })
    );
    assert_eq!(e.sample_expval_z(10, &mut rng, &mut out[..2]), Ok(()));
}

#[test]
fn sample_last_reports_errors_of_every_simulator() {
    let mut noisy = circuit();
    noisy.channel(1, Channel::Depolarizing(0.1)).unwrap();
    check(&mut Simulator::new(&circuit(), 2).unwrap());
    check(&mut DensitySimulator::new(&noisy, 2).unwrap());
    check(&mut TransferSimulator::new(&noisy, 2).unwrap());
}
