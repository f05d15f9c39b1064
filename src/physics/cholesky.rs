//! The small symmetric positive-definite solves of the per-particle fits
//! (the wall's mirror fit, 4 × 4; the tensor Laplacian, 6 × 6): Cholesky
//! on the leading n × n block of an N × N array, with a conditioning test.

use super::real::Real;

/// The Cholesky factor L (M = L Lᵀ, lower triangle) of the leading n × n
/// block of the symmetric M whose upper triangle is given; None where it
/// is ill-conditioned: the Hadamard ratio det/Π diag (Π Lᵢᵢ²/Mᵢᵢ, 1 for
/// independent directions, → 0 as they become dependent) at most
/// `min_ratio`, or a pivot not positive.
pub fn factor<const N: usize>(
    m: &[[f64; N]; N],
    n: usize,
    min_ratio: f64,
) -> Option<[[f64; N]; N]> {
    let mut l = [[0.0f64; N]; N];
    let mut ratio = 1.0;
    for j in 0..n {
        let mut d = m[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > 0.0 && m[j][j] > 0.0) {
            return None;
        }
        ratio *= d / m[j][j];
        let ljj = d.sqrt();
        l[j][j] = ljj;
        for i in j + 1..n {
            let mut s = m[j][i];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / ljj;
        }
    }
    (ratio > min_ratio).then_some(l)
}

/// x with L Lᵀ x = b over the leading n entries (forward, then back
/// substitution); b may be packed lanes (`F64x4`), each lane solved by the
/// operations of its own scalar solve.
pub fn solve<T: Real, const N: usize>(l: &[[f64; N]; N], b: &[T; N], n: usize) -> [T; N] {
    let mut y = [T::splat(0.0); N];
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s = s - T::splat(l[i][k]) * y[k];
        }
        y[i] = s / T::splat(l[i][i]);
    }
    let mut x = [T::splat(0.0); N];
    for i in (0..n).rev() {
        let mut s = y[i];
        for k in i + 1..n {
            s = s - T::splat(l[k][i]) * x[k];
        }
        x[i] = s / T::splat(l[i][i]);
    }
    x
}
