//! Batches of state vectors with the fast kernels exposed gate by gate.

use crate::complex::Complex;
use crate::error::QsimError;
use crate::gate::{Gate, GateKind, base_mat2};
use crate::kernels::{self, mask};

/// One state vector, real and imaginary parts apart; index bit `n−1−k` is qubit `k`
/// (qubit 0 is the most significant bit).
#[derive(Debug, Clone, PartialEq)]
pub struct StateVector {
    /// Real parts, length `2^n`.
    pub re: Vec<f64>,
    /// Imaginary parts, length `2^n`.
    pub im: Vec<f64>,
}

impl StateVector {
    /// `|0…0⟩` on `n_qubits` qubits.
    pub fn zero(n_qubits: usize) -> StateVector {
        let dim = 1usize << n_qubits;
        let mut re = vec![0.0; dim];
        re[0] = 1.0;
        StateVector {
            re,
            im: vec![0.0; dim],
        }
    }
    /// The amplitudes as complex numbers.
    pub fn to_complex(&self) -> Vec<Complex> {
        self.re
            .iter()
            .zip(&self.im)
            .map(|(&r, &i)| Complex::new(r, i))
            .collect()
    }
    /// Builds a state from complex amplitudes.
    pub fn from_complex(amps: &[Complex]) -> StateVector {
        StateVector {
            re: amps.iter().map(|a| a.re).collect(),
            im: amps.iter().map(|a| a.im).collect(),
        }
    }
    /// `Σ |ψ_i|²`.
    pub fn norm_sqr(&self) -> f64 {
        self.re
            .iter()
            .zip(&self.im)
            .map(|(r, i)| r * r + i * i)
            .sum()
    }
}

/// `batch` states of `n` qubits stored amplitude-major with the batch innermost
/// (`re[a * batch + b]` is amplitude `a` of sample `b`), for applying single gates with
/// the same fast kernels the [`crate::Simulator`] uses. Buffers are allocated once in
/// [`StateBatch::new`].
#[derive(Debug, Clone)]
pub struct StateBatch {
    n_qubits: usize,
    batch: usize,
    re: Vec<f64>,
    im: Vec<f64>,
    probs: Vec<f64>,
}

impl StateBatch {
    /// `batch` copies of `|0…0⟩`.
    pub fn new(n_qubits: usize, batch: usize) -> Result<StateBatch, QsimError> {
        if n_qubits == 0 || n_qubits > crate::MAX_QUBITS {
            return Err(QsimError::InvalidQubitCount {
                n_qubits,
                max: crate::MAX_QUBITS,
            });
        }
        let len = (1usize << n_qubits)
            .checked_mul(batch)
            .ok_or(QsimError::TooLarge { n_qubits, batch })?;
        let mut s = StateBatch {
            n_qubits,
            batch,
            re: vec![0.0; len],
            im: vec![0.0; len],
            probs: vec![0.0; (n_qubits + 1) * batch],
        };
        s.reset();
        Ok(s)
    }
    /// Qubit count.
    pub fn n_qubits(&self) -> usize {
        self.n_qubits
    }
    /// Number of states.
    pub fn batch(&self) -> usize {
        self.batch
    }
    /// Resets every state to `|0…0⟩`.
    pub fn reset(&mut self) {
        self.re.fill(0.0);
        self.im.fill(0.0);
        self.re[..self.batch].fill(1.0);
    }
    /// Overwrites sample `b` with the given amplitudes (length `2^n` each).
    pub fn set_sample(&mut self, b: usize, re: &[f64], im: &[f64]) -> Result<(), QsimError> {
        self.check_sample(b)?;
        let dim = 1 << self.n_qubits;
        for (what, v) in [("re", re), ("im", im)] {
            if v.len() != dim {
                return Err(QsimError::LengthMismatch {
                    what,
                    expected: dim,
                    got: v.len(),
                });
            }
        }
        for a in 0..dim {
            self.re[a * self.batch + b] = re[a];
            self.im[a * self.batch + b] = im[a];
        }
        Ok(())
    }
    /// A copy of sample `b`.
    pub fn sample(&self, b: usize) -> Result<StateVector, QsimError> {
        self.check_sample(b)?;
        let dim = 1 << self.n_qubits;
        Ok(StateVector {
            re: (0..dim).map(|a| self.re[a * self.batch + b]).collect(),
            im: (0..dim).map(|a| self.im[a * self.batch + b]).collect(),
        })
    }
    fn check_sample(&self, b: usize) -> Result<(), QsimError> {
        if b >= self.batch {
            return Err(QsimError::SampleOutOfRange {
                sample: b,
                batch: self.batch,
            });
        }
        Ok(())
    }
    /// Applies `gate` to every state (fast kernel).
    pub fn apply(&mut self, gate: &Gate) -> Result<(), QsimError> {
        self.apply_impl(gate, false)
    }
    /// Applies `gate†` to every state (fast kernel), undoing [`StateBatch::apply`].
    pub fn apply_adjoint(&mut self, gate: &Gate) -> Result<(), QsimError> {
        self.apply_impl(gate, true)
    }
    fn apply_impl(&mut self, gate: &Gate, adjoint: bool) -> Result<(), QsimError> {
        gate.check_wires(self.n_qubits)?;
        let n = self.n_qubits;
        let dim = 1 << n;
        let w = gate.wires();
        if gate.kind() == GateKind::SWAP {
            kernels::swap(
                &mut self.re,
                &mut self.im,
                self.batch,
                dim,
                mask(n, w[0]),
                mask(n, w[1]),
            );
            return Ok(());
        }
        let mut a = [0.0; 3];
        a[..gate.angles().len()].copy_from_slice(gate.angles());
        let mut m = base_mat2(gate.kind(), &a);
        if adjoint {
            m = m.adjoint();
        }
        let (tm, cm) = if gate.kind().is_controlled() {
            (mask(n, w[1]), mask(n, w[0]))
        } else {
            (mask(n, w[0]), 0)
        };
        kernels::apply(&mut self.re, &mut self.im, self.batch, dim, tm, cm, &m);
        Ok(())
    }
    /// Writes `⟨Z_k⟩` of every state into `out[b * n + k]`.
    pub fn expval_z(&mut self, out: &mut [f64]) -> Result<(), QsimError> {
        let need = self.batch * self.n_qubits;
        if out.len() != need {
            return Err(QsimError::LengthMismatch {
                what: "expval",
                expected: need,
                got: out.len(),
            });
        }
        kernels::expval_z(
            &self.re,
            &self.im,
            self.batch,
            self.n_qubits,
            out,
            &mut self.probs,
        );
        Ok(())
    }
}
