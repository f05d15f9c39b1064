//! The number the pair formulas are written for: one `f64`, or four side by
//! side (`F64x4`, the CPU pair loop's packed lanes). A formula written once
//! over `Real` does the same operations in the same order for either, so a
//! lane holds bit for bit what the scalar call returns.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The arithmetic a pair formula uses.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
{
    /// A constant of the formula, in every lane.
    fn splat(x: f64) -> Self;
}

impl Real for f64 {
    #[inline(always)]
    fn splat(x: f64) -> f64 {
        x
    }
}

/// Four f64 lanes, element-wise. Written as plain arrays so that the
/// compiler packs them into whatever vector registers the function it is
/// inlined into may use (two SSE2 halves on any x86-64, one AVX register
/// where the caller enables AVX); without fused multiply-adds every lane is
/// the scalar operation's IEEE result on every CPU.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct F64x4(pub [f64; 4]);

impl F64x4 {
    /// Lane l holds `f(l)`.
    #[inline(always)]
    pub fn from_fn(f: impl Fn(usize) -> f64) -> Self {
        F64x4([f(0), f(1), f(2), f(3)])
    }

    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(f64::abs)
    }

    #[inline(always)]
    pub fn sqrt(self) -> Self {
        self.map(f64::sqrt)
    }

    #[inline(always)]
    pub fn max(self, o: Self) -> Self {
        self.zip(o, f64::max)
    }

    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let a = self.0;
        F64x4([f(a[0]), f(a[1]), f(a[2]), f(a[3])])
    }

    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let (a, b) = (self.0, o.0);
        F64x4([f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2]), f(a[3], b[3])])
    }
}

impl Real for F64x4 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        F64x4([x; 4])
    }
}

impl Add for F64x4 {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self.zip(o, |a, b| a + b)
    }
}

impl Sub for F64x4 {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self.zip(o, |a, b| a - b)
    }
}

impl Mul for F64x4 {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        self.zip(o, |a, b| a * b)
    }
}

impl Div for F64x4 {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        self.zip(o, |a, b| a / b)
    }
}

impl Neg for F64x4 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each lane is the scalar operation on that lane's operands, bit for
    /// bit, including signed zeros and the rounding of a division.
    #[test]
    fn lanes_are_the_scalar_operations() {
        let a = F64x4([1.0 / 3.0, -0.0, 7.5e-300, -2.25]);
        let b = F64x4([3.0, 0.0, 1e10, 1.0 / 7.0]);
        type Packed = fn(F64x4, F64x4) -> F64x4;
        type Scalar = fn(f64, f64) -> f64;
        let ops: [(Packed, Scalar); 4] = [
            (|x, y| x + y, |x, y| x + y),
            (|x, y| x - y, |x, y| x - y),
            (|x, y| x * y, |x, y| x * y),
            (|x, y| x / y, |x, y| x / y),
        ];
        for (packed, scalar) in ops {
            let p = packed(a, b);
            for l in 0..4 {
                assert_eq!(p.0[l].to_bits(), scalar(a.0[l], b.0[l]).to_bits());
            }
        }
        assert_eq!((-a).0[1].to_bits(), 0.0f64.to_bits());
        assert_eq!(a.abs().0[3], 2.25);
        assert_eq!(F64x4::splat(2.0), F64x4::from_fn(|_| 2.0));
    }
}
