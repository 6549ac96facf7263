//! The Pauli-transfer form's composites (a wire's rotation pieces and one-qubit channels
//! between blocking steps multiplied into one affine map `v_xyz ← M v_xyz + t v_I`) against
//! the complex density path: runs with channels in the middle that commute with the rest of
//! the run and runs with channels that do not (amplitude damping — a translation —, phase
//! flip or phase damping before an `Ry` or a `U3`, bit flip before an `Rz`), runs of channels
//! alone (composed into one channel), and runs across a two-qubit depolarizing channel (which
//! a translation must not cross). ⟨Z⟩, ρ, and the adjoint's parameter and input gradients,
//! over a 4-lane and a one-lane block.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

#[path = "../examples/common/reference_file.rs"]
mod reference_file;

use qsim::{Angle, Channel, Circuit, DensitySimulator, GradMethod, PairChannel, TransferSimulator};
use qsim::{Batch, Simulate, Vjp};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use reference_file::rel_err;
use std::f64::consts::PI;

/// A one-qubit piece of a run.
#[derive(Clone, Copy)]
enum G {
    /// `RY(π x₀)`: a per-sample piece.
    RyIn,
    Ry,
    Rz,
    U3,
    /// `RZ(x₁)`: a per-sample `Rz`.
    RzIn,
}

/// Two qubits: `run` on wire 0 (pieces and channels, in order), with steps on wire 1
/// between its entries (they commute with it), between two CNOTs that block the run.
fn run_circuit(run: &[Result<G, Channel>]) -> Circuit {
    let mut c = Circuit::new(2).unwrap();
    let mut p = 0;
    let mut next = || {
        p += 1;
        Angle::Param(p - 1)
    };
    c.h(0).unwrap().ry(1, next()).unwrap().cnot(1, 0).unwrap();
    for step in run {
        match *step {
            Ok(G::RyIn) => c.ry(0, Angle::input(0, PI)).unwrap(),
            Ok(G::Ry) => c.ry(0, next()).unwrap(),
            Ok(G::Rz) => c.rz(0, next()).unwrap(),
            Ok(G::U3) => c.u3(0, next(), next(), next()).unwrap(),
            Ok(G::RzIn) => c.rz(0, Angle::input(1, 1.0)).unwrap(),
            Err(ch) => c.channel(0, ch).unwrap(),
        };
        c.rx(1, next()).unwrap();
    }
    c.cnot(0, 1).unwrap().u3(0, next(), next(), next()).unwrap();
    c
}

/// [`check`] on the circuit of each labelled run.
fn check_runs(cases: &[(&str, Vec<Result<G, Channel>>)]) {
    for (label, run) in cases {
        check(label, &run_circuit(run));
    }
}

/// `c` on both simulators: ⟨Z⟩, ρ and the adjoint gradients agree.
fn check(label: &str, c: &Circuit) {
    let (n, batch) = (c.n_qubits(), 5);
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let params: Vec<f64> = (0..c.n_params())
        .map(|_| rng.random_range(-PI..PI))
        .collect();
    let inputs: Vec<f64> = (0..batch * c.n_inputs())
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let d: Vec<f64> = (0..batch * n)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let mut a = DensitySimulator::new(c, batch).unwrap();
    let mut b = TransferSimulator::new(c, batch).unwrap();
    let out = |sim: &mut dyn FnMut(Vjp<'_>)| {
        let (mut z, mut g, mut gi) = (
            vec![0.0; batch * n],
            vec![0.0; c.n_params()],
            vec![0.0; batch * c.n_inputs()],
        );
        sim(Vjp {
            d_expval: &d,
            expval: &mut z,
            grad_params: &mut g,
            grad_inputs: Some(&mut gi),
        });
        (z, g, gi)
    };
    let bt = Batch::new(&params, &inputs, batch);
    let want = out(&mut |v| a.vjp(GradMethod::Adjoint, bt, v).unwrap());
    let got = out(&mut |v| b.vjp(GradMethod::Adjoint, bt, v).unwrap());
    assert!(rel_err(&got.0, &want.0) < 1e-12, "{label}: expval");
    assert!(rel_err(&got.1, &want.1) < 1e-10, "{label}: params");
    assert!(rel_err(&got.2, &want.2) < 1e-10, "{label}: inputs");
    for s in [0, 4] {
        let (ra, ia) = a.density(s).unwrap();
        let (rb, ib) = b.density(s).unwrap();
        assert!(
            rel_err(&ra, &rb) < 1e-12 && rel_err(&ia, &ib) < 1e-12,
            "{label}: ρ"
        );
    }
}

#[test]
fn channels_that_do_not_commute_stay_in_the_middle_of_a_run() {
    use Channel::*;
    let cases: [(&str, Vec<Result<G, Channel>>); 7] = [
        (
            "amplitude damping",
            vec![Ok(G::RyIn), Err(AmplitudeDamping(0.3)), Ok(G::U3)],
        ),
        (
            "amplitude damping, Rz",
            vec![Ok(G::Rz), Err(AmplitudeDamping(0.3)), Ok(G::Rz)],
        ),
        (
            "phase flip, Ry",
            vec![Ok(G::Ry), Err(PhaseFlip(0.2)), Ok(G::RyIn)],
        ),
        (
            "phase damping, U3",
            vec![Ok(G::U3), Err(PhaseDamping(0.4)), Ok(G::U3)],
        ),
        (
            "bit flip, Rz",
            vec![Ok(G::RzIn), Err(BitFlip(0.2)), Ok(G::Rz)],
        ),
        (
            "depolarizing then phase flip, U3",
            vec![
                Ok(G::Rz),
                Err(Depolarizing(0.1)),
                Ok(G::Rz),
                Err(PhaseFlip(0.2)),
                Ok(G::U3),
            ],
        ),
        (
            "phase flip before the run, Ry",
            vec![Err(PhaseFlip(0.2)), Ok(G::Ry), Ok(G::RyIn)],
        ),
    ];
    check_runs(&cases);
}

#[test]
fn channels_that_commute_move_to_the_end_of_the_run() {
    use Channel::*;
    let cases: [(&str, Vec<Result<G, Channel>>); 5] = [
        (
            "depolarizing, every piece",
            vec![
                Err(Depolarizing(0.2)),
                Ok(G::RyIn),
                Err(Depolarizing(0.1)),
                Ok(G::U3),
                Err(Depolarizing(0.3)),
                Ok(G::Rz),
            ],
        ),
        (
            "phase flip, Rz",
            vec![Ok(G::Rz), Err(PhaseFlip(0.2)), Ok(G::RzIn)],
        ),
        (
            "phase damping and phase flip, Rz",
            vec![
                Ok(G::RzIn),
                Err(PhaseDamping(0.3)),
                Ok(G::Rz),
                Err(PhaseFlip(0.1)),
                Ok(G::Rz),
            ],
        ),
        (
            "phase flip commutes, then not",
            vec![
                Ok(G::Rz),
                Err(PhaseFlip(0.2)),
                Ok(G::Rz),
                Ok(G::RyIn),
                Ok(G::U3),
            ],
        ),
        (
            "a moved channel, then amplitude damping",
            vec![
                Ok(G::U3),
                Err(Depolarizing(0.2)),
                Ok(G::RyIn),
                Err(AmplitudeDamping(0.2)),
                Ok(G::U3),
            ],
        ),
    ];
    check_runs(&cases);
}

#[test]
fn runs_of_channels_alone_compose_into_one() {
    use Channel::*;
    let cases: [(&str, Vec<Result<G, Channel>>); 3] = [
        (
            "amplitude damping, phase damping, depolarizing, amplitude damping",
            vec![
                Err(AmplitudeDamping(0.3)),
                Err(PhaseDamping(0.2)),
                Err(Depolarizing(0.1)),
                Err(AmplitudeDamping(0.1)),
            ],
        ),
        (
            "bit flip, amplitude damping",
            vec![Err(BitFlip(0.2)), Err(AmplitudeDamping(0.25))],
        ),
        ("one amplitude damping", vec![Err(AmplitudeDamping(0.4))]),
    ];
    check_runs(&cases);
}

/// Two qubits, wire 0's runs crossing two-qubit depolarizing channels on (0, 1): a run
/// without translation runs on across one, a run with amplitude damping must end before it,
/// and one that gains amplitude damping after it must not move its earlier members across.
#[test]
fn runs_across_a_two_qubit_channel() {
    let pair = PairChannel::Depolarizing(0.3);
    let mut c = Circuit::new(2).unwrap();
    let mut p = 0;
    let mut next = || {
        p += 1;
        Angle::Param(p - 1)
    };
    c.h(0).unwrap().ry(1, next()).unwrap().cnot(1, 0).unwrap();
    // Diagonal, then the pair, then amplitude damping and a piece.
    c.ry(0, next()).unwrap();
    c.channel(0, Channel::PhaseDamping(0.2)).unwrap();
    c.pair_channel(0, 1, pair).unwrap();
    c.channel(0, Channel::AmplitudeDamping(0.3)).unwrap();
    c.rz(0, next()).unwrap();
    // Amplitude damping before the pair: the run ends there.
    c.pair_channel(1, 0, pair).unwrap();
    c.ry(0, Angle::input(0, PI)).unwrap();
    c.u3(1, next(), next(), next()).unwrap();
    c.channel(0, Channel::AmplitudeDamping(0.2)).unwrap();
    c.pair_channel(0, 1, pair).unwrap();
    c.u3(0, next(), next(), next()).unwrap();
    // Channels alone on both sides of a pair.
    c.channel(1, Channel::PhaseFlip(0.1)).unwrap();
    c.pair_channel(0, 1, pair).unwrap();
    c.channel(1, Channel::AmplitudeDamping(0.2)).unwrap();
    c.pair_channel(0, 1, pair).unwrap();
    c.channel(1, Channel::Depolarizing(0.1)).unwrap();
    c.cnot(0, 1).unwrap().u3(0, next(), next(), next()).unwrap();
    c.rz(1, Angle::input(1, 1.0)).unwrap();
    check("across pairs", &c);
}
