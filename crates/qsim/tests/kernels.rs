//! Every fast gate kernel against the dense Kronecker-expanded reference, on seeded random
//! states, for every target (and control/target pair) and n ∈ {1, 2, 3, 5, 8}; plus
//! norm preservation, unitarity, inverses and the qubit-order convention.

#![allow(clippy::unwrap_used)] // tests: a panic is a failure

use qsim::reference;
use qsim::{Complex, Gate, GateKind, Matrix, StateBatch, StateVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const QUBIT_COUNTS: [usize; 5] = [1, 2, 3, 5, 8];
/// Batch sizes: one sample (runs of amplitudes vectorised) and three (samples vectorised).
const BATCHES: [usize; 2] = [1, 3];

fn random_state(n: usize, rng: &mut ChaCha8Rng) -> StateVector {
    let dim = 1 << n;
    let mut s = StateVector {
        re: (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect(),
        im: (0..dim).map(|_| rng.random_range(-1.0..1.0)).collect(),
    };
    let norm = s.norm_sqr().sqrt();
    s.re.iter_mut()
        .chain(s.im.iter_mut())
        .for_each(|x| *x /= norm);
    s
}

fn random_angles(kind: GateKind, rng: &mut ChaCha8Rng) -> Vec<f64> {
    (0..kind.n_angles())
        .map(|_| rng.random_range(-std::f64::consts::PI..std::f64::consts::PI))
        .collect()
}

/// Every wire list a gate of this kind can take on `n` qubits.
fn wire_sets(kind: GateKind, n: usize) -> Vec<Vec<usize>> {
    if kind.n_wires() == 1 {
        (0..n).map(|w| vec![w]).collect()
    } else {
        let mut v = Vec::new();
        for a in 0..n {
            for b in 0..n {
                if a != b {
                    v.push(vec![a, b]);
                }
            }
        }
        v
    }
}

fn max_diff(a: &StateVector, b: &StateVector) -> f64 {
    a.re.iter()
        .zip(&b.re)
        .chain(a.im.iter().zip(&b.im))
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn every_kernel_matches_dense_reference() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let mut checked = 0;
    for (n, batch_size) in QUBIT_COUNTS
        .into_iter()
        .flat_map(|n| BATCHES.map(|b| (n, b)))
    {
        for kind in GateKind::ALL {
            for wires in wire_sets(kind, n) {
                let gate = Gate::new(kind, &wires, &random_angles(kind, &mut rng)).unwrap();
                let mut batch = StateBatch::new(n, batch_size).unwrap();
                let inits: Vec<StateVector> =
                    (0..batch_size).map(|_| random_state(n, &mut rng)).collect();
                for (b, s) in inits.iter().enumerate() {
                    batch.set_sample(b, &s.re, &s.im).unwrap();
                }
                batch.apply(&gate).unwrap();
                for (b, s) in inits.iter().enumerate() {
                    let want = StateVector::from_complex(
                        &reference::apply(&s.to_complex(), n, &gate).unwrap(),
                    );
                    let got = batch.sample(b).unwrap();
                    assert!(max_diff(&got, &want) < 1e-13, "{kind:?} {wires:?} n={n}");
                    // Unitary gates preserve the norm.
                    assert!((got.norm_sqr() - 1.0).abs() < 1e-13, "{kind:?} norm");
                }
                // The adjoint kernel undoes the gate.
                batch.apply_adjoint(&gate).unwrap();
                for (b, s) in inits.iter().enumerate() {
                    assert!(
                        max_diff(&batch.sample(b).unwrap(), s) < 1e-13,
                        "{kind:?} adjoint"
                    );
                }
                checked += 1;
            }
        }
    }
    // Two batch sizes × (10 one-qubit kinds × Σn + 7 two-qubit kinds × Σ n(n−1)), n ∈ {1,2,3,5,8}.
    assert_eq!(checked, 2 * (10 * 19 + 7 * (2 + 6 + 20 + 56)));
}

#[test]
fn gate_matrices_are_unitary() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for kind in GateKind::ALL {
        let wires: Vec<usize> = (0..kind.n_wires()).collect();
        for _ in 0..5 {
            let u = Gate::new(kind, &wires, &random_angles(kind, &mut rng))
                .unwrap()
                .matrix();
            let id = Matrix::identity(u.dim());
            assert!(
                u.mul(&u.adjoint()).max_abs_diff(&id) < 1e-14,
                "{kind:?} U·U†"
            );
            assert!(
                u.adjoint().mul(&u).max_abs_diff(&id) < 1e-14,
                "{kind:?} U†·U"
            );
        }
    }
}

#[test]
fn parametrised_gates_invert_with_negated_angles() {
    // RX(θ)⁻¹ = RX(−θ) (same for RY, RZ and controlled versions); U3(θ,φ,λ)⁻¹ = U3(−θ,−λ,−φ).
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for kind in GateKind::ALL.into_iter().filter(|k| k.n_angles() > 0) {
        let wires: Vec<usize> = (0..kind.n_wires()).collect();
        let a = random_angles(kind, &mut rng);
        let inv: Vec<f64> = if a.len() == 3 {
            vec![-a[0], -a[2], -a[1]]
        } else {
            vec![-a[0]]
        };
        let u = Gate::new(kind, &wires, &a).unwrap();
        let v = Gate::new(kind, &wires, &inv).unwrap();
        let n = 3;
        let s = random_state(n, &mut rng);
        let mut batch = StateBatch::new(n, 1).unwrap();
        batch.set_sample(0, &s.re, &s.im).unwrap();
        batch.apply(&u).unwrap();
        batch.apply(&v).unwrap();
        assert!(max_diff(&batch.sample(0).unwrap(), &s) < 1e-13, "{kind:?}");
        assert!(
            v.matrix()
                .mul(&u.matrix())
                .max_abs_diff(&Matrix::identity(u.matrix().dim()))
                < 1e-14
        );
    }
}

#[test]
fn fixed_gate_identities() {
    // Named relations between fixed gates: S² = Z, T² = S, H X H = Z, X Y = iZ.
    let g = |k| Gate::new(k, &[0], &[]).unwrap().matrix();
    use GateKind::*;
    assert!(g(S).mul(&g(S)).max_abs_diff(&g(Z)) < 1e-15);
    assert!(g(T).mul(&g(T)).max_abs_diff(&g(S)) < 1e-15);
    assert!(g(H).mul(&g(X)).mul(&g(H)).max_abs_diff(&g(Z)) < 1e-15);
    let iz = Matrix::from_rows(&[Complex::I, Complex::ZERO, Complex::ZERO, -Complex::I]).unwrap();
    assert!(g(X).mul(&g(Y)).max_abs_diff(&iz) < 1e-15);
}

#[test]
fn qubit_zero_is_the_most_significant_bit() {
    // A one-qubit gate on wire k expands to I^{⊗k} ⊗ U ⊗ I^{⊗(n−k−1)}.
    let n = 3;
    let id = Matrix::identity(2);
    for k in 0..n {
        let gate = Gate::new(GateKind::U3, &[k], &[0.3, -1.1, 2.0]).unwrap();
        let mut f = vec![id.clone(); n];
        f[k] = gate.matrix();
        let kron = reference::kron_all(&f);
        assert!(reference::expand(&gate, n).unwrap().max_abs_diff(&kron) < 1e-15);
    }
    // CNOT on (0, 1) of two qubits is the textbook matrix with the control as the high bit,
    // and equals kron(|0⟩⟨0|, I) + kron(|1⟩⟨1|, X).
    let cnot = Gate::new(GateKind::CNOT, &[0, 1], &[]).unwrap();
    let p0 =
        Matrix::from_rows(&[Complex::ONE, Complex::ZERO, Complex::ZERO, Complex::ZERO]).unwrap();
    let p1 =
        Matrix::from_rows(&[Complex::ZERO, Complex::ZERO, Complex::ZERO, Complex::ONE]).unwrap();
    let x = Gate::new(GateKind::X, &[0], &[]).unwrap().matrix();
    let k0 = p0.kron(&id);
    let k1 = p1.kron(&x);
    let mut sum = Matrix::zeros(4);
    for i in 0..4 {
        for j in 0..4 {
            sum.set(i, j, k0.get(i, j) + k1.get(i, j));
        }
    }
    assert!(reference::expand(&cnot, 2).unwrap().max_abs_diff(&sum) < 1e-15);
    // Fast kernel: X on wire 0 of |000⟩ gives index 0b100 = 4.
    let mut b = StateBatch::new(3, 1).unwrap();
    b.apply(&Gate::new(GateKind::X, &[0], &[]).unwrap())
        .unwrap();
    let s = b.sample(0).unwrap();
    assert_eq!(s.re[4], 1.0);
    let mut z = [0.0; 3];
    b.expval_z(&mut z).unwrap();
    assert_eq!(z, [-1.0, 1.0, 1.0]);
}
