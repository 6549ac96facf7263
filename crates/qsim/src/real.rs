//! The floating-point type the state-vector kernels compute in ([`Real`]: `f64` or `f32`),
//! and the fused multiply–add shapes they are written in.
//!
//! Every product that is accumulated goes through [`Real::mul_add`], one rounding instead of
//! two. The build fixes the instruction set at compile time (x86-64-v3: one `vfmadd` per
//! call; the SSE2 baseline: the C library's `fma`, correctly rounded in software), so the
//! results are bit-identical on every x86-64 — only the speed differs.

use std::fmt::Debug;
use std::iter::Sum;
use std::ops::{Add, AddAssign, Mul, MulAssign, Neg, Sub, SubAssign};

/// A floating-point type the kernels are generic over. Parameters, inputs, ⟨Z⟩ and gradients
/// cross the simulator's API as `f64` whatever the kernels compute in.
pub trait Real:
    Copy
    + Default
    + Debug
    + PartialEq
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + Sum
    + for<'a> Sum<&'a Self>
    + Send
    + Sync
    + 'static
{
    /// Zero.
    const ZERO: Self;
    /// One.
    const ONE: Self;
    /// Bytes per number.
    const BYTES: usize;
    /// The name used in configuration files and reports (`"f64"`, `"f32"`).
    const NAME: &'static str;
    /// `self · a + b`, rounded once.
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// The nearest value of this type.
    fn from_f64(x: f64) -> Self;
    /// The value as `f64` (exact).
    fn to_f64(self) -> f64;
}

/// `Real` for a primitive float: `mul_add` is the primitive's own (one rounding).
macro_rules! impl_real {
    ($t:ty, $bytes:expr) => {
        impl Real for $t {
            const ZERO: $t = 0.0;
            const ONE: $t = 1.0;
            const BYTES: usize = $bytes;
            const NAME: &'static str = stringify!($t);
            #[inline(always)]
            fn mul_add(self, a: $t, b: $t) -> $t {
                <$t>::mul_add(self, a, b)
            }
            #[inline(always)]
            fn from_f64(x: f64) -> $t {
                x as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                f64::from(self)
            }
        }
    };
}

impl_real!(f64, 8);
impl_real!(f32, 4);

/// `a·b + c·d` with one product fused.
#[inline(always)]
pub(crate) fn dot2<T: Real>(a: T, b: T, c: T, d: T) -> T {
    a.mul_add(b, c * d)
}

/// `a·b − c·d` with one product fused.
#[inline(always)]
pub(crate) fn cross2<T: Real>(a: T, b: T, c: T, d: T) -> T {
    a.mul_add(b, -(c * d))
}

/// `acc + a·b + c·d`, both products fused (`c·d` first).
#[inline(always)]
pub(crate) fn acc2<T: Real>(acc: T, a: T, b: T, c: T, d: T) -> T {
    a.mul_add(b, c.mul_add(d, acc))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mul_add_rounds_once() {
        // (1 + 2^-30)² = 1 + 2^-29 + 2^-60: the 2^-60 term is lost by a rounded product
        // and kept by a fused one (1 + 2^-29 − (1 + 2^-29) leaves exactly 2^-60).
        let x = 1.0 + 2f64.powi(-30);
        let p = 1.0 + 2f64.powi(-29);
        assert_eq!(x.mul_add(x, -p), 2f64.powi(-60));
        assert_eq!(x * x - p, 0.0);
        let y = 1.0 + 2f32.powi(-12);
        let q = 1.0 + 2f32.powi(-11);
        assert_eq!(<f32 as Real>::mul_add(y, y, -q), 2f32.powi(-24));
        assert_eq!(dot2(2.0, 3.0, 4.0, 5.0), 26.0);
        assert_eq!(cross2(2.0, 3.0, 4.0, 5.0), -14.0);
        assert_eq!(acc2(1.0, 2.0, 3.0, 4.0, 5.0), 27.0);
    }
}
