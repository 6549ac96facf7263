//! A minimal complex number and dense matrix, used by the gate definitions and the
//! reference path (never by the fast kernels, which work on split real/imaginary arrays).

use std::ops::{Add, Mul, Neg, Sub};

/// A complex number in Cartesian form.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Complex {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
}

impl Complex {
    /// Zero.
    pub const ZERO: Complex = Complex { re: 0.0, im: 0.0 };
    /// One.
    pub const ONE: Complex = Complex { re: 1.0, im: 0.0 };
    /// The imaginary unit.
    pub const I: Complex = Complex { re: 0.0, im: 1.0 };

    /// `re + i·im`.
    pub const fn new(re: f64, im: f64) -> Self {
        Complex { re, im }
    }
    /// `e^{iθ} = cos θ + i sin θ`.
    pub fn cis(theta: f64) -> Self {
        let (s, c) = libm::sincos(theta);
        Complex { re: c, im: s }
    }
    /// The complex conjugate.
    pub fn conj(self) -> Self {
        Complex {
            re: self.re,
            im: -self.im,
        }
    }
    /// `|z|²`.
    pub fn norm_sqr(self) -> f64 {
        self.re * self.re + self.im * self.im
    }
    /// `|z|`.
    pub fn abs(self) -> f64 {
        self.re.hypot(self.im)
    }
    /// Multiplication by a real number.
    pub fn scale(self, k: f64) -> Self {
        Complex {
            re: self.re * k,
            im: self.im * k,
        }
    }
}

impl Add for Complex {
    type Output = Complex;
    fn add(self, o: Complex) -> Complex {
        Complex::new(self.re + o.re, self.im + o.im)
    }
}
impl Sub for Complex {
    type Output = Complex;
    fn sub(self, o: Complex) -> Complex {
        Complex::new(self.re - o.re, self.im - o.im)
    }
}
impl Mul for Complex {
    type Output = Complex;
    fn mul(self, o: Complex) -> Complex {
        Complex::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
}
impl Neg for Complex {
    type Output = Complex;
    fn neg(self) -> Complex {
        Complex::new(-self.re, -self.im)
    }
}

/// A dense square complex matrix, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Matrix {
    dim: usize,
    data: Vec<Complex>,
}

impl Matrix {
    /// The `dim × dim` zero matrix.
    pub fn zeros(dim: usize) -> Self {
        Matrix {
            dim,
            data: vec![Complex::ZERO; dim * dim],
        }
    }
    /// The `dim × dim` identity.
    pub fn identity(dim: usize) -> Self {
        let mut m = Matrix::zeros(dim);
        for i in 0..dim {
            m.data[i * dim + i] = Complex::ONE;
        }
        m
    }
    /// Builds a matrix from row-major entries; `None` unless `rows.len()` is a square number.
    pub fn from_rows(rows: &[Complex]) -> Option<Self> {
        let dim = (rows.len() as f64).sqrt().round() as usize;
        (dim * dim == rows.len()).then(|| Matrix {
            dim,
            data: rows.to_vec(),
        })
    }
    /// The side length.
    pub fn dim(&self) -> usize {
        self.dim
    }
    /// Entry `(row, col)`.
    pub fn get(&self, row: usize, col: usize) -> Complex {
        self.data[row * self.dim + col]
    }
    /// Sets entry `(row, col)`.
    pub fn set(&mut self, row: usize, col: usize, v: Complex) {
        self.data[row * self.dim + col] = v;
    }
    /// Row-major entries.
    pub fn as_slice(&self) -> &[Complex] {
        &self.data
    }
    /// The matrix product `self · other`.
    ///
    /// # Panics
    /// If the dimensions differ (a programming error in reference code, not user input).
    pub fn mul(&self, other: &Matrix) -> Matrix {
        let d = self.dim;
        assert_eq!(d, other.dim, "matrix dimensions differ");
        let mut out = Matrix::zeros(d);
        for i in 0..d {
            for k in 0..d {
                let a = self.get(i, k);
                if a == Complex::ZERO {
                    continue;
                }
                for j in 0..d {
                    out.data[i * d + j] = out.data[i * d + j] + a * other.get(k, j);
                }
            }
        }
        out
    }
    /// The conjugate transpose.
    pub fn adjoint(&self) -> Matrix {
        let d = self.dim;
        let mut out = Matrix::zeros(d);
        for i in 0..d {
            for j in 0..d {
                out.data[j * d + i] = self.get(i, j).conj();
            }
        }
        out
    }
    /// The Kronecker product `self ⊗ other`: `self` acts on the more significant index bits.
    pub fn kron(&self, other: &Matrix) -> Matrix {
        let (a, b) = (self.dim, other.dim);
        let d = a * b;
        let mut out = Matrix::zeros(d);
        for i in 0..a {
            for j in 0..a {
                let x = self.get(i, j);
                for k in 0..b {
                    for l in 0..b {
                        out.data[(i * b + k) * d + (j * b + l)] = x * other.get(k, l);
                    }
                }
            }
        }
        out
    }
    /// The matrix–vector product `self · v`.
    ///
    /// # Panics
    /// If `v.len()` differs from the dimension ([`crate::reference::apply`] checks first).
    pub fn apply(&self, v: &[Complex]) -> Vec<Complex> {
        let d = self.dim;
        assert_eq!(d, v.len(), "vector length differs from matrix dimension");
        (0..d)
            .map(|i| (0..d).fold(Complex::ZERO, |acc, j| acc + self.get(i, j) * v[j]))
            .collect()
    }
    /// `max_{ij} |self_ij − other_ij|`.
    pub fn max_abs_diff(&self, other: &Matrix) -> f64 {
        self.data
            .iter()
            .zip(&other.data)
            .map(|(a, b)| (*a - *b).abs())
            .fold(0.0, f64::max)
    }
}
