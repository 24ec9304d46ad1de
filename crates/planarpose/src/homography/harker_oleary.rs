//! Harker & O'Leary, "Computation of Homographies", BMVC 2005: homography by total least squares
//! with equilibration, reduced to a 3×3 symmetric eigenproblem.
//!
//! Contract: n ≥ 4 correspondences `u[i] → q[i]` (not all coincident, not collinear) → `H`,
//! `H[2,2] = 1`. O(n) time, no heap allocation.
//!
//! With both point sets isotropically normalised, the DLT equations of point i are
//! `h1·a + h2·b + h3 − x'(h7·a + h8·b + h9) = 0` (and the same for y'). Because the normalised
//! model points are centred, the translations h3, h6 and then the affine part (h1, h2),
//! (h4, h5) can be eliminated in closed form by least squares, leaving a 2n×3 system `D` in
//! (h7, h8, h9) alone. Its smallest right singular vector is the eigenvector of the smallest
//! eigenvalue of `DᵀD`, which is accumulated here in O(1) memory:
//! `DᵀD = MᵀM − (A·M)ᵀ(A·Aᵀ)⁻¹(A·M)` for `M` the centred equation columns and `A` the 2×n
//! matrix of normalised model points.

use super::normalization::Normalization;
use super::{check_inputs, finish};
use crate::error::{Error, Result};
use nalgebra::{Matrix2, Matrix2x3, Matrix3, SymmetricEigen, Vector2, Vector3};

/// The Harker–O'Leary homography from `u` to `q` (`H[2,2] = 1`).
pub fn homography(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<Matrix3<f64>> {
    check_inputs(u, q)?;
    let na = Normalization::of(u)?;
    let nb = Normalization::of(q)?;
    let n = u.len() as f64;

    // Means of the bilinear columns −x'a, −x'b, −y'a, −y'b.
    let mut mc = [0.0f64; 4];
    for (ui, qi) in u.iter().zip(q) {
        let a = na.apply(ui);
        let b = nb.apply(qi);
        mc[0] -= b.x * a.x;
        mc[1] -= b.x * a.y;
        mc[2] -= b.y * a.x;
        mc[3] -= b.y * a.y;
    }
    for m in &mut mc {
        *m /= n;
    }

    let mut mtm = Matrix3::zeros();
    let mut amx = Matrix2x3::zeros();
    let mut amy = Matrix2x3::zeros();
    let mut aat = Matrix2::zeros();
    for (ui, qi) in u.iter().zip(q) {
        let a = na.apply(ui);
        let b = nb.apply(qi);
        let mx = Vector3::new(-b.x * a.x - mc[0], -b.x * a.y - mc[1], -b.x);
        let my = Vector3::new(-b.y * a.x - mc[2], -b.y * a.y - mc[3], -b.y);
        mtm += mx * mx.transpose() + my * my.transpose();
        amx += a * mx.transpose();
        amy += a * my.transpose();
        aat += a * a.transpose();
    }
    let aat_inv = aat.try_inverse().ok_or(Error::CollinearPoints)?;
    let bx = aat_inv * amx;
    let by = aat_inv * amy;
    let dtd = mtm - amx.transpose() * bx - amy.transpose() * by;
    let h789 = smallest_eigenvector(&dtd);

    let h12 = -(bx * h789);
    let h45 = -(by * h789);
    let h3 = -(mc[0] * h789.x + mc[1] * h789.y);
    let h6 = -(mc[2] * h789.x + mc[3] * h789.y);
    let hn = Matrix3::new(h12.x, h12.y, h3, h45.x, h45.y, h6, h789.x, h789.y, h789.z);
    finish(nb.inverse_matrix() * hn * na.matrix())
}

/// Unit eigenvector of the smallest eigenvalue of a symmetric 3×3 matrix, polished by one step
/// of inverse iteration (the matrix is singular for noise-free data, so the step is exact there).
pub(crate) fn smallest_eigenvector(s: &Matrix3<f64>) -> Vector3<f64> {
    let scale = s.abs().max().max(f64::MIN_POSITIVE);
    let eig = SymmetricEigen::new(s / scale);
    let k = eig.eigenvalues.imin();
    let mut v: Vector3<f64> = eig.eigenvectors.column(k).into_owned();
    // Inverse iteration with a tiny shift below the eigenvalue sharpens the eigenvector when the
    // eigen solver's rotations left it a few ulps off.
    let shift = eig.eigenvalues[k] - 1e-12;
    let m = s / scale - Matrix3::identity() * shift;
    if let Some(w) = m.lu().solve(&v) {
        let norm = w.norm();
        if norm.is_finite() && norm > 0.0 {
            v = w / norm;
        }
    }
    v
}
