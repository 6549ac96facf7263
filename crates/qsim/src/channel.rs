//! Noise: one-qubit channels placed in a circuit, and a symmetric readout error per wire.
//!
//! Conventions are PennyLane's (`default.mixed`), which the reference data uses:
//! depolarizing(p) `ρ → (1 − p) ρ + p/3 (XρX + YρY + ZρZ)`; amplitude damping(γ) with Kraus
//! `[[1,0],[0,√(1−γ)]]`, `[[0,√γ],[0,0]]`; phase damping(γ) with Kraus
//! `[[1,0],[0,√(1−γ)]]`, `[[0,0],[0,√γ]]`; bit flip(p) `(1 − p) ρ + p XρX`; phase flip(p)
//! `(1 − p) ρ + p ZρZ`.

use crate::complex::{Complex, Matrix};
use crate::error::QsimError;

/// A one-qubit noise channel with its probability (or damping rate), in `[0, 1]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Channel {
    /// `ρ → (1 − p) ρ + p/3 (XρX + YρY + ZρZ)`.
    Depolarizing(f64),
    /// Amplitude damping with rate γ (decay of |1⟩ to |0⟩).
    AmplitudeDamping(f64),
    /// Phase damping with rate γ (loss of coherence, populations kept).
    PhaseDamping(f64),
    /// `ρ → (1 − p) ρ + p XρX`.
    BitFlip(f64),
    /// `ρ → (1 − p) ρ + p ZρZ`.
    PhaseFlip(f64),
}

/// What a channel does to the 2×2 block `[[ρ00, ρ01], [ρ10, ρ11]]` of its wire (the other
/// wires' indices fixed): populations `(ρ00, ρ11) ← pop · (ρ00, ρ11)` and coherences
/// `(ρ01, ρ10) ← coh · (ρ01, ρ10)`, both real 2×2 row-major. Every channel of [`Channel`]
/// has this form; its Heisenberg-picture dual `O → Σ K† O K` is the transpose of each block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Transfer {
    pub pop: [f64; 4],
    pub coh: [f64; 4],
}

impl Transfer {
    /// The dual map (Heisenberg picture): each block transposed.
    pub(crate) fn dual(&self) -> Transfer {
        let t = |m: [f64; 4]| [m[0], m[2], m[1], m[3]];
        Transfer {
            pop: t(self.pop),
            coh: t(self.coh),
        }
    }
}

impl Channel {
    /// Builds a channel from its lower-case name (`"depolarizing"`, `"amplitude_damping"`,
    /// `"phase_damping"`, `"bit_flip"`, `"phase_flip"`) and probability, checked.
    pub fn from_name(name: &str, p: f64) -> Result<Channel, QsimError> {
        let c = match name {
            "depolarizing" => Channel::Depolarizing(p),
            "amplitude_damping" => Channel::AmplitudeDamping(p),
            "phase_damping" => Channel::PhaseDamping(p),
            "bit_flip" => Channel::BitFlip(p),
            "phase_flip" => Channel::PhaseFlip(p),
            other => return Err(QsimError::UnknownChannel(other.to_string())),
        };
        c.check()?;
        Ok(c)
    }

    /// Lower-case name, as in the reference files.
    pub fn name(&self) -> &'static str {
        match self {
            Channel::Depolarizing(_) => "depolarizing",
            Channel::AmplitudeDamping(_) => "amplitude_damping",
            Channel::PhaseDamping(_) => "phase_damping",
            Channel::BitFlip(_) => "bit_flip",
            Channel::PhaseFlip(_) => "phase_flip",
        }
    }

    /// The probability (or rate) of the channel.
    pub fn p(&self) -> f64 {
        match *self {
            Channel::Depolarizing(p)
            | Channel::AmplitudeDamping(p)
            | Channel::PhaseDamping(p)
            | Channel::BitFlip(p)
            | Channel::PhaseFlip(p) => p,
        }
    }

    /// Checks the probability lies in `[0, 1]` (NaN is rejected too).
    pub fn check(&self) -> Result<(), QsimError> {
        let p = self.p();
        if (0.0..=1.0).contains(&p) {
            Ok(())
        } else {
            Err(QsimError::InvalidProbability {
                what: self.name(),
                p,
            })
        }
    }

    /// The Kraus operators `K_i` (`ρ → Σ K_i ρ K_i†`), 2×2 each: the dense reference path.
    pub fn kraus(&self) -> Vec<Matrix> {
        let m = |e: [f64; 4], im: [f64; 4]| {
            let mut x = Matrix::zeros(2);
            for k in 0..4 {
                x.set(k / 2, k % 2, Complex::new(e[k], im[k]));
            }
            x
        };
        let z = [0.0; 4];
        let id = [1.0, 0.0, 0.0, 1.0];
        let scaled = |s: f64, e: [f64; 4]| e.map(|v| s * v);
        let (px, py, pz) = (
            [0.0, 1.0, 1.0, 0.0],
            [0.0, -1.0, 1.0, 0.0],
            [1.0, 0.0, 0.0, -1.0],
        );
        match *self {
            Channel::Depolarizing(p) => {
                let s = (p / 3.0).sqrt();
                vec![
                    m(scaled((1.0 - p).sqrt(), id), z),
                    m(scaled(s, px), z),
                    // Y = [[0, −i], [i, 0]]
                    m(z, scaled(s, py)),
                    m(scaled(s, pz), z),
                ]
            }
            Channel::AmplitudeDamping(g) => vec![
                m([1.0, 0.0, 0.0, (1.0 - g).sqrt()], z),
                m([0.0, g.sqrt(), 0.0, 0.0], z),
            ],
            Channel::PhaseDamping(g) => vec![
                m([1.0, 0.0, 0.0, (1.0 - g).sqrt()], z),
                m([0.0, 0.0, 0.0, g.sqrt()], z),
            ],
            Channel::BitFlip(p) => vec![
                m(scaled((1.0 - p).sqrt(), id), z),
                m(scaled(p.sqrt(), px), z),
            ],
            Channel::PhaseFlip(p) => vec![
                m(scaled((1.0 - p).sqrt(), id), z),
                m(scaled(p.sqrt(), pz), z),
            ],
        }
    }

    /// The closed form on one wire's 2×2 block (worked out from the Kraus sums above).
    pub(crate) fn transfer(&self) -> Transfer {
        match *self {
            // XρX + YρY + ZρZ has diagonal (ρ00 + 2ρ11, 2ρ00 + ρ11) and off-diagonal −ρ01.
            Channel::Depolarizing(p) => {
                let (a, b, c) = (1.0 - 2.0 * p / 3.0, 2.0 * p / 3.0, 1.0 - 4.0 * p / 3.0);
                Transfer {
                    pop: [a, b, b, a],
                    coh: [c, 0.0, 0.0, c],
                }
            }
            Channel::AmplitudeDamping(g) => {
                let s = (1.0 - g).sqrt();
                Transfer {
                    pop: [1.0, g, 0.0, 1.0 - g],
                    coh: [s, 0.0, 0.0, s],
                }
            }
            Channel::PhaseDamping(g) => {
                let s = (1.0 - g).sqrt();
                Transfer {
                    pop: [1.0, 0.0, 0.0, 1.0],
                    coh: [s, 0.0, 0.0, s],
                }
            }
            Channel::BitFlip(p) => Transfer {
                pop: [1.0 - p, p, p, 1.0 - p],
                coh: [1.0 - p, p, p, 1.0 - p],
            },
            Channel::PhaseFlip(p) => Transfer {
                pop: [1.0, 0.0, 0.0, 1.0],
                coh: [1.0 - 2.0 * p, 0.0, 0.0, 1.0 - 2.0 * p],
            },
        }
    }
}

/// A channel placed in a circuit: on `wire`, after the first `after` gates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedChannel {
    /// Number of gates that precede the channel.
    pub after: usize,
    /// The wire it acts on.
    pub wire: usize,
    /// The channel.
    pub channel: Channel,
}

/// A readout error per wire: the measured bit of wire `k` reads 1 from 0 with probability
/// `a_k = P(1|0)` and 0 from 1 with probability `b_k = P(0|1)`, independently per shot, so
/// the measured `⟨Z_k⟩` is `(1 − a_k − b_k) ⟨Z_k⟩ + (b_k − a_k)`. Symmetric (`a_k = b_k =
/// r_k`, [`Readout::per_wire`]) it is `(1 − 2 r_k) ⟨Z_k⟩`.
#[derive(Debug, Clone, PartialEq)]
pub struct Readout {
    /// `P(1|0)` per wire.
    p1_given_0: Vec<f64>,
    /// `P(0|1)` per wire.
    p0_given_1: Vec<f64>,
}

fn check_readout_probability(p: f64) -> Result<(), QsimError> {
    if (0.0..=1.0).contains(&p) {
        Ok(())
    } else {
        Err(QsimError::InvalidProbability { what: "readout", p })
    }
}

impl Readout {
    /// No readout error on `n_qubits` wires.
    pub fn none(n_qubits: usize) -> Readout {
        Readout {
            p1_given_0: vec![0.0; n_qubits],
            p0_given_1: vec![0.0; n_qubits],
        }
    }

    /// The same flip probability `r ∈ [0, 1]` on each of `n_qubits` wires.
    pub fn uniform(n_qubits: usize, r: f64) -> Result<Readout, QsimError> {
        Readout::per_wire(&vec![r; n_qubits])
    }

    /// One symmetric flip probability per wire, each in `[0, 1]`.
    pub fn per_wire(flip: &[f64]) -> Result<Readout, QsimError> {
        Readout::asymmetric(flip, flip)
    }

    /// Per wire `P(1|0)` (`p1_given_0[k]`) and `P(0|1)` (`p0_given_1[k]`), each in `[0, 1]`,
    /// the two slices of one length.
    pub fn asymmetric(p1_given_0: &[f64], p0_given_1: &[f64]) -> Result<Readout, QsimError> {
        if p1_given_0.len() != p0_given_1.len() {
            return Err(QsimError::LengthMismatch {
                what: "readout P(0|1)",
                expected: p1_given_0.len(),
                got: p0_given_1.len(),
            });
        }
        for &p in p1_given_0.iter().chain(p0_given_1) {
            check_readout_probability(p)?;
        }
        Ok(Readout {
            p1_given_0: p1_given_0.to_vec(),
            p0_given_1: p0_given_1.to_vec(),
        })
    }

    /// The number of wires.
    pub fn n_wires(&self) -> usize {
        self.p1_given_0.len()
    }

    /// `P(1|0)` of wire `k`.
    pub fn p1_given_0(&self, k: usize) -> f64 {
        self.p1_given_0[k]
    }

    /// `P(0|1)` of wire `k`.
    pub fn p0_given_1(&self, k: usize) -> f64 {
        self.p0_given_1[k]
    }

    /// Whether every probability is 0.
    pub fn is_off(&self) -> bool {
        self.p1_given_0
            .iter()
            .chain(&self.p0_given_1)
            .all(|&r| r == 0.0)
    }

    /// The factor `1 − a_k − b_k` of wire `k` (`1 − 2 r_k` when symmetric).
    pub fn factor(&self, k: usize) -> f64 {
        1.0 - (self.p1_given_0[k] + self.p0_given_1[k])
    }

    /// The offset `b_k − a_k` of wire `k` (0 when symmetric).
    pub fn offset(&self, k: usize) -> f64 {
        self.p0_given_1[k] - self.p1_given_0[k]
    }

    /// Maps rows of `⟨Z⟩` (`batch × n_qubits`) to their measured values, `factor · ⟨Z⟩ +
    /// offset` (untouched when every probability is 0; no offset added where it is 0).
    pub fn apply(&self, expval: &mut [f64]) {
        let n = self.n_wires();
        if n == 0 || self.is_off() {
            return;
        }
        for row in expval.chunks_exact_mut(n) {
            for (k, z) in row.iter_mut().enumerate() {
                *z *= self.factor(k);
                let offset = self.offset(k);
                if offset != 0.0 {
                    *z += offset;
                }
            }
        }
    }

    /// Scales rows of `∂L/∂⟨Z⟩_measured` (`batch × n_qubits`) to `∂L/∂⟨Z⟩` (the chain rule:
    /// the factors only).
    pub fn scale_derivatives(&self, d: &mut [f64]) {
        let n = self.n_wires();
        if n == 0 || self.is_off() {
            return;
        }
        for row in d.chunks_exact_mut(n) {
            for (k, x) in row.iter_mut().enumerate() {
                *x *= self.factor(k);
            }
        }
    }
}

/// A two-qubit noise channel (Qiskit Aer's `depolarizing_error(λ, 2)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PairChannel {
    /// `ρ → (1 − λ) ρ + λ · Tr_ab(ρ) ⊗ I/4` on wires `a, b`, λ ∈ `[0, 16/15]` (the upper
    /// end is the fully depolarizing Pauli channel; every non-identity two-qubit Pauli
    /// component is scaled by `1 − λ`). Self-dual.
    Depolarizing(f64),
}

impl PairChannel {
    /// The parameter λ.
    pub fn lambda(&self) -> f64 {
        match *self {
            PairChannel::Depolarizing(l) => l,
        }
    }

    /// Checks λ lies in `[0, 16/15]` (NaN is rejected too).
    pub fn check(&self) -> Result<(), QsimError> {
        let l = self.lambda();
        if (0.0..=16.0 / 15.0).contains(&l) {
            Ok(())
        } else {
            Err(QsimError::InvalidProbability {
                what: "two-qubit depolarizing",
                p: l,
            })
        }
    }

    /// The Kraus operators (4×4, first wire the more significant bit): `√(1 − 15λ/16) I`
    /// and `√(λ/16) P` for the 15 non-identity Paulis `P = σ_i ⊗ σ_j`. The dense reference.
    pub fn kraus(&self) -> Vec<Matrix> {
        let l = self.lambda();
        let paulis = [
            [Complex::ONE, Complex::ZERO, Complex::ZERO, Complex::ONE],
            [Complex::ZERO, Complex::ONE, Complex::ONE, Complex::ZERO],
            [Complex::ZERO, -Complex::I, Complex::I, Complex::ZERO],
            [Complex::ONE, Complex::ZERO, Complex::ZERO, -Complex::ONE],
        ];
        let mut out = Vec::with_capacity(16);
        for (i, p) in paulis.iter().enumerate() {
            for (j, q) in paulis.iter().enumerate() {
                let w = if i == 0 && j == 0 {
                    (1.0 - 15.0 * l / 16.0).max(0.0).sqrt()
                } else {
                    (l / 16.0).sqrt()
                };
                let a = Matrix::from_rows(&p.map(|z| z * Complex::new(w, 0.0)))
                    .unwrap_or_else(|| Matrix::zeros(2));
                let b = Matrix::from_rows(q).unwrap_or_else(|| Matrix::zeros(2));
                out.push(a.kron(&b));
            }
        }
        out
    }
}

/// A two-qubit channel placed in a circuit: on `wires`, after the first `after` gates and
/// after the first `before` one-qubit channels (so the two kinds keep their insertion order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlacedPairChannel {
    /// Number of gates that precede the channel.
    pub after: usize,
    /// Number of one-qubit channels placed before it.
    pub before: usize,
    /// Its two wires.
    pub wires: [usize; 2],
    /// The channel.
    pub channel: PairChannel,
}
