//! Bad input is a typed error, not a panic.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

use qsim::{Angle, Circuit, Gate, GateKind, GradMethod, QsimError, Simulator, StateBatch};
use qsim::{Batch, Simulate, Vjp};

#[test]
fn circuit_construction_errors() {
    assert_eq!(
        Circuit::new(0).unwrap_err(),
        QsimError::InvalidQubitCount {
            n_qubits: 0,
            max: qsim::MAX_QUBITS
        }
    );
    assert!(matches!(
        Circuit::new(qsim::MAX_QUBITS + 1),
        Err(QsimError::InvalidQubitCount { .. })
    ));
    let mut c = Circuit::new(3).unwrap();
    assert_eq!(
        c.h(3).unwrap_err(),
        QsimError::WireOutOfRange {
            wire: 3,
            n_qubits: 3
        }
    );
    assert_eq!(
        c.cnot(1, 1).unwrap_err(),
        QsimError::DuplicateWire {
            gate: "cnot",
            wire: 1
        }
    );
    assert_eq!(
        c.cu3(2, 2, Angle::Param(0), Angle::Param(1), Angle::Param(2))
            .unwrap_err(),
        QsimError::DuplicateWire {
            gate: "cu3",
            wire: 2
        }
    );
    assert_eq!(
        c.push(GateKind::RX, &[0, 1], &[Angle::Param(0)])
            .unwrap_err(),
        QsimError::WrongWireCount {
            gate: "rx",
            expected: 1,
            got: 2
        }
    );
    assert_eq!(
        c.push(GateKind::U3, &[0], &[Angle::Param(0)]).unwrap_err(),
        QsimError::WrongAngleCount {
            gate: "u3",
            expected: 3,
            got: 1
        }
    );
    assert_eq!(
        c.rx(0, Angle::Const(f64::NAN)).unwrap_err(),
        QsimError::NonFinite {
            what: "constant angle"
        }
    );
    // Failed pushes leave the circuit unchanged.
    assert!(c.is_empty() && c.n_params() == 0);
    let mut d = Circuit::with_slots(2, 2, 1).unwrap();
    d.rx(0, Angle::Param(1)).unwrap();
    assert_eq!(
        d.rx(0, Angle::Param(2)).unwrap_err(),
        QsimError::ParamSlotOutOfRange {
            slot: 2,
            n_params: 2
        }
    );
    assert_eq!(
        d.ry(1, Angle::input(1, 1.0)).unwrap_err(),
        QsimError::InputSlotOutOfRange {
            slot: 1,
            n_inputs: 1
        }
    );
    assert_eq!((d.n_params(), d.n_inputs()), (2, 1));
    assert_eq!(
        Gate::new(GateKind::SWAP, &[0, 0], &[]).unwrap_err(),
        QsimError::DuplicateWire {
            gate: "swap",
            wire: 0
        }
    );
    let mut sb = StateBatch::new(2, 1).unwrap();
    assert_eq!(
        sb.apply(&Gate::new(GateKind::H, &[2], &[]).unwrap())
            .unwrap_err(),
        QsimError::WireOutOfRange {
            wire: 2,
            n_qubits: 2
        }
    );
}

#[test]
fn simulator_call_errors() {
    let mut c = Circuit::new(2).unwrap();
    c.ry(0, Angle::input(0, 1.0))
        .unwrap()
        .crx(0, 1, Angle::Param(0))
        .unwrap();
    let mut sim = Simulator::new(&c, 4).unwrap();
    let mut z = [0.0; 8];
    let mut g = [0.0; 1];
    assert_eq!(
        sim.backward(&[0.0; 2], &mut g, None).unwrap_err(),
        QsimError::NoForward
    );
    assert_eq!(sim.state(0).unwrap_err(), QsimError::NoForward);
    assert_eq!(
        sim.forward(Batch::new(&[0.1], &[0.0; 5], 5), &mut [0.0; 10])
            .unwrap_err(),
        QsimError::BatchTooLarge {
            batch: 5,
            max_batch: 4
        }
    );
    assert_eq!(
        sim.forward(Batch::new(&[0.1], &[0.0; 3], 4), &mut z)
            .unwrap_err(),
        QsimError::LengthMismatch {
            what: "inputs",
            expected: 4,
            got: 3
        }
    );
    assert_eq!(
        sim.forward(Batch::new(&[0.1, 0.2], &[0.0; 4], 4), &mut z)
            .unwrap_err(),
        QsimError::LengthMismatch {
            what: "params",
            expected: 1,
            got: 2
        }
    );
    assert_eq!(
        sim.forward(Batch::new(&[0.1], &[0.0; 4], 4), &mut z[..7])
            .unwrap_err(),
        QsimError::LengthMismatch {
            what: "expval",
            expected: 8,
            got: 7
        }
    );
    assert_eq!(
        sim.forward(Batch::new(&[f64::INFINITY], &[0.0; 4], 4), &mut z)
            .unwrap_err(),
        QsimError::NonFinite { what: "params" }
    );
    sim.forward(Batch::new(&[0.1], &[0.0; 4], 4), &mut z)
        .unwrap();
    assert_eq!(
        sim.backward(&[0.0; 6], &mut g, None).unwrap_err(),
        QsimError::LengthMismatch {
            what: "d_expval",
            expected: 8,
            got: 6
        }
    );
    assert_eq!(
        sim.backward(&[0.0; 8], &mut g, Some(&mut [0.0; 3]))
            .unwrap_err(),
        QsimError::LengthMismatch {
            what: "grad_inputs",
            expected: 4,
            got: 3
        }
    );
    assert_eq!(
        sim.state(4).unwrap_err(),
        QsimError::SampleOutOfRange {
            sample: 4,
            batch: 4
        }
    );
    let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(0);
    assert_eq!(
        sim.sample_expval_z(0, &mut rng, &mut z).unwrap_err(),
        QsimError::ZeroShots
    );
    for step in [0.0, -1e-3, f64::NAN] {
        let e = sim
            .vjp(
                GradMethod::FiniteDifference { step },
                Batch::new(&[0.1], &[0.0; 4], 4),
                Vjp {
                    d_expval: &[0.0; 8],
                    expval: &mut z,
                    grad_params: &mut g,
                    grad_inputs: None,
                },
            )
            .unwrap_err();
        assert!(matches!(e, QsimError::InvalidStep { .. }));
    }
}

/// Noise: probabilities outside [0, 1] (and NaN), wires out of range, unknown channel
/// names, a noisy circuit given to the state-vector simulator, readout of the wrong width,
/// zero shots and calls before a forward pass on the density-matrix simulator.
#[test]
fn noise_errors() {
    use qsim::{Channel, DensitySimulator, Readout};
    let mut c = Circuit::new(2).unwrap();
    for (ch, what) in [
        (Channel::Depolarizing(-0.1), "depolarizing"),
        (Channel::AmplitudeDamping(1.5), "amplitude_damping"),
        (Channel::PhaseDamping(f64::NAN), "phase_damping"),
        (Channel::BitFlip(2.0), "bit_flip"),
        (Channel::PhaseFlip(-1e-9), "phase_flip"),
    ] {
        match c.channel(0, ch).unwrap_err() {
            QsimError::InvalidProbability { what: w, .. } => assert_eq!(w, what),
            e => panic!("unexpected {e:?}"),
        }
    }
    assert_eq!(
        c.channel(2, Channel::BitFlip(0.1)).unwrap_err(),
        QsimError::WireOutOfRange {
            wire: 2,
            n_qubits: 2
        }
    );
    assert!(c.channels().is_empty(), "rejected channels are not added");
    assert_eq!(
        Channel::from_name("dephasing", 0.1).unwrap_err(),
        QsimError::UnknownChannel("dephasing".into())
    );
    assert!(matches!(
        Channel::from_name("bit_flip", 1.01),
        Err(QsimError::InvalidProbability { .. })
    ));
    // p = 0 and p = 1 are valid.
    c.channel(0, Channel::Depolarizing(0.0)).unwrap();
    c.channel(1, Channel::AmplitudeDamping(1.0)).unwrap();
    assert_eq!(
        Simulator::new(&c, 1).unwrap_err(),
        QsimError::NeedsDensityMatrix { n_channels: 2 }
    );
    assert!(matches!(
        Readout::uniform(2, 0.6 + 0.5),
        Err(QsimError::InvalidProbability {
            what: "readout",
            ..
        })
    ));
    assert!(matches!(
        Readout::asymmetric(&[0.1, 0.2], &[0.1, -0.01]),
        Err(QsimError::InvalidProbability { what: "readout", p }) if p == -0.01
    ));
    assert!(matches!(
        Readout::asymmetric(&[0.1, 0.2], &[0.1]),
        Err(QsimError::LengthMismatch {
            expected: 2,
            got: 1,
            ..
        })
    ));
    let mut sim = DensitySimulator::new(&c, 2).unwrap();
    assert_eq!(
        sim.set_readout(&Readout::none(3)).unwrap_err(),
        QsimError::ReadoutWires {
            got: 3,
            n_qubits: 2
        }
    );
    let mut g = [0.0; 0];
    assert_eq!(
        sim.backward(&[0.0; 2], &mut g, None).unwrap_err(),
        QsimError::NoForward
    );
    let mut z = [0.0; 2];
    assert_eq!(
        sim.sample_expval_z(10, &mut rand::rng(), &mut z)
            .unwrap_err(),
        QsimError::NoForward
    );
    sim.forward(Batch::new(&[], &[], 1), &mut z).unwrap();
    assert_eq!(
        sim.sample_expval_z(0, &mut rand::rng(), &mut z)
            .unwrap_err(),
        QsimError::ZeroShots
    );
    assert!(matches!(
        sim.forward(Batch::new(&[], &[], 3), &mut [0.0; 6]),
        Err(QsimError::BatchTooLarge { .. })
    ));
    assert!(matches!(
        sim.vjp(
            GradMethod::FiniteDifference { step: 0.0 },
            Batch::new(&[], &[], 1),
            Vjp {
                d_expval: &[0.0; 2],
                expval: &mut z,
                grad_params: &mut g,
                grad_inputs: None
            }
        ),
        Err(QsimError::InvalidStep { .. })
    ));
    assert!(matches!(
        sim.density(1),
        Err(QsimError::SampleOutOfRange { .. })
    ));
    // Density matrices above MAX_DENSITY_QUBITS are refused, not allocated.
    let big = Circuit::new(qsim::MAX_DENSITY_QUBITS + 1).unwrap();
    let want = QsimError::InvalidQubitCount {
        n_qubits: qsim::MAX_DENSITY_QUBITS + 1,
        max: qsim::MAX_DENSITY_QUBITS,
    };
    assert_eq!(DensitySimulator::new(&big, 1).unwrap_err(), want);
    assert_eq!(qsim::TransferSimulator::new(&big, 1).unwrap_err(), want);
    // The Pauli-transfer form reports the same errors.
    let mut tr = qsim::TransferSimulator::new(&c, 2).unwrap();
    assert_eq!(
        tr.set_readout(&Readout::none(1)).unwrap_err(),
        QsimError::ReadoutWires {
            got: 1,
            n_qubits: 2
        }
    );
    assert_eq!(
        tr.backward(&[0.0; 2], &mut g, None).unwrap_err(),
        QsimError::NoForward
    );
    tr.forward(Batch::new(&[], &[], 1), &mut z).unwrap();
    assert_eq!(
        tr.sample_expval_z(0, &mut rand::rng(), &mut z).unwrap_err(),
        QsimError::ZeroShots
    );
    assert!(matches!(
        tr.forward(Batch::new(&[], &[], 3), &mut [0.0; 6]),
        Err(QsimError::BatchTooLarge { .. })
    ));
    assert!(matches!(
        tr.density(1),
        Err(QsimError::SampleOutOfRange { .. })
    ));
}
