//! The naive reference path: every gate expanded to a dense `2^n × 2^n` matrix and
//! multiplied into a complex state vector. Slow (O(4^n) per gate) and obviously correct;
//! every fast kernel is tested against it.

use crate::circuit::Circuit;
use crate::complex::{Complex, Matrix};
use crate::error::QsimError;
use crate::gate::Gate;
use crate::state::StateVector;

/// The full `2^n × 2^n` matrix of `gate` on an `n`-qubit register (qubit 0 the most
/// significant index bit): entry `(i, j)` is the gate-matrix entry addressed by the bits of
/// `i` and `j` on the gate's wires (first wire most significant), times `δ` of all other
/// bits. For a one-qubit gate on wire `k` this equals `I^{⊗k} ⊗ U ⊗ I^{⊗(n−k−1)}`.
pub fn expand(gate: &Gate, n_qubits: usize) -> Result<Matrix, QsimError> {
    gate.check_wires(n_qubits)?;
    let u = gate.matrix();
    let wires = gate.wires();
    let dim = 1usize << n_qubits;
    let bit = |idx: usize, w: usize| (idx >> (n_qubits - 1 - w)) & 1;
    let sub = |idx: usize| wires.iter().fold(0, |acc, &w| (acc << 1) | bit(idx, w));
    let wmask: usize = wires.iter().map(|&w| 1usize << (n_qubits - 1 - w)).sum();
    let mut m = Matrix::zeros(dim);
    for i in 0..dim {
        for j in 0..dim {
            if i & !wmask == j & !wmask {
                m.set(i, j, u.get(sub(i), sub(j)));
            }
        }
    }
    Ok(m)
}

/// The Kronecker product `m_0 ⊗ m_1 ⊗ …` (the first factor acts on qubit 0).
pub fn kron_all(factors: &[Matrix]) -> Matrix {
    factors
        .iter()
        .fold(Matrix::identity(1), |acc, f| acc.kron(f))
}

/// Applies `gate` to `state` (length `2^n`) by dense matrix–vector multiplication.
pub fn apply(state: &[Complex], n_qubits: usize, gate: &Gate) -> Result<Vec<Complex>, QsimError> {
    if state.len() != 1 << n_qubits {
        return Err(QsimError::LengthMismatch {
            what: "state",
            expected: 1 << n_qubits,
            got: state.len(),
        });
    }
    Ok(expand(gate, n_qubits)?.apply(state))
}

/// Runs `gates` on `|0…0⟩` densely.
pub fn run_gates(n_qubits: usize, gates: &[Gate]) -> Result<StateVector, QsimError> {
    let mut psi = StateVector::zero(n_qubits).to_complex();
    for g in gates {
        psi = apply(&psi, n_qubits, g)?;
    }
    Ok(StateVector::from_complex(&psi))
}

/// Runs `circuit` for one sample (`params`, and that sample's `input_row`) densely.
pub fn run(circuit: &Circuit, params: &[f64], input_row: &[f64]) -> Result<StateVector, QsimError> {
    run_gates(circuit.n_qubits(), &circuit.gates(params, input_row)?)
}

/// `⟨Z_k⟩` for every qubit `k`: `Σ_i |ψ_i|² (1 − 2·bit_k(i))`.
pub fn expval_z(state: &StateVector) -> Vec<f64> {
    let dim = state.re.len();
    let n = dim.trailing_zeros() as usize;
    (0..n)
        .map(|k| {
            (0..dim)
                .map(|i| {
                    let p = state.re[i] * state.re[i] + state.im[i] * state.im[i];
                    if (i >> (n - 1 - k)) & 1 == 0 { p } else { -p }
                })
                .sum()
        })
        .collect()
}

/// Runs `circuit` (gates and noise channels) for one sample densely on the density matrix
/// `|0…0⟩⟨0…0|`: `ρ → U ρ U†` with every gate expanded by [`expand`], and
/// `ρ → Σ_i K_i ρ K_i†` with every Kraus operator ([`crate::Channel::kraus`]) expanded by a
/// Kronecker product with identities (two-qubit channels: [`crate::PairChannel::kraus`]
/// embedded entry by entry). Returns ρ (`2^n × 2^n`).
pub fn run_density(
    circuit: &Circuit,
    params: &[f64],
    input_row: &[f64],
) -> Result<Matrix, QsimError> {
    let n = circuit.n_qubits();
    let gates = circuit.gates(params, input_row)?;
    let mut rho = Matrix::zeros(1 << n);
    rho.set(0, 0, Complex::ONE);
    let mut channels = circuit.channels().iter().enumerate().peekable();
    let mut pairs = circuit.pair_channels().iter().peekable();
    for g in 0..=gates.len() {
        loop {
            let next_single = channels
                .peek()
                .filter(|(_, c)| c.after == g)
                .map(|&(j, _)| j);
            let kraus: Vec<Matrix> = if let Some(p) =
                pairs.next_if(|p| p.after == g && next_single.is_none_or(|j| p.before <= j))
            {
                p.channel
                    .kraus()
                    .iter()
                    .map(|k| embed_pair(k, p.wires, n))
                    .collect()
            } else if let Some((_, c)) = channels.next_if(|(_, c)| c.after == g) {
                c.channel
                    .kraus()
                    .into_iter()
                    .map(|k| {
                        let factors: Vec<Matrix> = (0..n)
                            .map(|w| {
                                if w == c.wire {
                                    k.clone()
                                } else {
                                    Matrix::identity(2)
                                }
                            })
                            .collect();
                        kron_all(&factors)
                    })
                    .collect()
            } else {
                break;
            };
            let mut out = Matrix::zeros(1 << n);
            for kk in &kraus {
                out = add(&out, &kk.mul(&rho).mul(&kk.adjoint()));
            }
            rho = out;
        }
        if let Some(gate) = gates.get(g) {
            let u = expand(gate, n)?;
            rho = u.mul(&rho).mul(&u.adjoint());
        }
    }
    Ok(rho)
}

/// A 4×4 operator on wires `[a, b]` (a the more significant bit) as a `2^n × 2^n` matrix,
/// entry by entry as [`expand`] does for gates.
fn embed_pair(k: &Matrix, wires: [usize; 2], n: usize) -> Matrix {
    let dim = 1usize << n;
    let bit = |idx: usize, w: usize| (idx >> (n - 1 - w)) & 1;
    let sub = |idx: usize| (bit(idx, wires[0]) << 1) | bit(idx, wires[1]);
    let wmask = (1usize << (n - 1 - wires[0])) | (1usize << (n - 1 - wires[1]));
    let mut m = Matrix::zeros(dim);
    for i in 0..dim {
        for j in 0..dim {
            if i & !wmask == j & !wmask {
                m.set(i, j, k.get(sub(i), sub(j)));
            }
        }
    }
    m
}

/// `⟨Z_k⟩ = Σ_i ρ_ii (1 − 2·bit_k(i))` for every qubit `k` of a density matrix.
pub fn expval_z_density(rho: &Matrix) -> Vec<f64> {
    let dim = rho.dim();
    let n = dim.trailing_zeros() as usize;
    (0..n)
        .map(|k| {
            (0..dim)
                .map(|i| {
                    let p = rho.get(i, i).re;
                    if (i >> (n - 1 - k)) & 1 == 0 { p } else { -p }
                })
                .sum()
        })
        .collect()
}

fn add(a: &Matrix, b: &Matrix) -> Matrix {
    let dim = a.dim();
    let mut m = Matrix::zeros(dim);
    for r in 0..dim {
        for c in 0..dim {
            m.set(r, c, a.get(r, c) + b.get(r, c));
        }
    }
    m
}
