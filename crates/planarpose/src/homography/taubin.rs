//! Taubin's gradient-weighted algebraic fit (G. Taubin, "Estimation of planar curves, surfaces,
//! and nonplanar space curves defined by implicit equations...", PAMI 13(11), 1991) applied to
//! the homography's DLT equations, on whitened model points and Hartley-normalised image points.
//!
//! Contract: n ≥ 4 correspondences `u[i] → q[i]` (not collinear, not coincident) → `H`,
//! `H[2,2] = 1`, minimising `Σₖ fₖ(h)² / Σₖ ‖∇ₓ fₖ(h)‖²` over the 2n DLT equations `fₖ`, the
//! gradient being taken with respect to all four coordinates of the correspondence (noise in
//! both point sets). Exact on noise-free data (there the minimiser is polished as the DLT's null
//! vector). O(n) time, no heap allocation.
//!
//! The quotient is the generalised eigenproblem `M·h = λ·N·h` (M: the DLT scatter, N: the
//! scatter of the equations' gradients). N does not involve the translation entries h3, h6,
//! so they are eliminated in closed form (a Schur complement of M), leaving a 7-parameter
//! problem whose N is positive definite for non-collinear points; it is reduced to a symmetric
//! eigenproblem with the Cholesky factor of N.

use super::dlt::equations;
use super::harker_oleary::NOISE_FREE_RESIDUAL;
use super::normalization::{Normalization, Whitening};
use super::{check_inputs, refine_null_vector9, smallest_eigenvector7, with_unit_h33};
use crate::error::{Error, Result};
use nalgebra::{Matrix2, Matrix3, SMatrix, SVector, Vector2};

/// Indices of the entries of h = vec_rowmajor(H) kept after eliminating h3 and h6.
const KEEP: [usize; 7] = [0, 1, 3, 4, 6, 7, 8];

/// The Taubin homography from `u` to `q` (`H[2,2] = 1`).
pub fn homography(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<Matrix3<f64>> {
    check_inputs(u, q)?;
    let na = Whitening::of(u)?;
    let nb = Normalization::of(q)?;

    let mut m = SMatrix::<f64, 9, 9>::zeros();
    let mut nn = SMatrix::<f64, 9, 9>::zeros();
    for (ui, qi) in u.iter().zip(q) {
        let a = na.apply(ui);
        let b = nb.apply(qi);
        let (rx, ry) = equations(&a, &b);
        m += rx * rx.transpose() + ry * ry.transpose();
        // ∂rx/∂(ax, ay, bx) and ∂ry/∂(ax, ay, by); ∂rx/∂by = ∂ry/∂bx = 0.
        let grads = [
            [(0, 1.0), (6, -b.x)],
            [(1, 1.0), (7, -b.x)],
            [(3, 1.0), (6, -b.y)],
            [(4, 1.0), (7, -b.y)],
        ];
        for g in &grads {
            for &(i, gi) in g {
                for &(j, gj) in g {
                    nn[(i, j)] += gi * gj;
                }
            }
        }
        // ∂rx/∂bx = ∂ry/∂by = −(0, 0, 0, 0, 0, 0, ax, ay, 1): twice the same outer product.
        let w = [a.x, a.y, 1.0];
        for i in 0..3 {
            for j in 0..3 {
                nn[(6 + i, 6 + j)] += 2.0 * w[i] * w[j];
            }
        }
    }

    // Eliminate h3 (index 2) and h6 (index 5): h_t = −M_tt⁻¹·M_tr·h_r.
    let mtt = Matrix2::new(m[(2, 2)], m[(2, 5)], m[(5, 2)], m[(5, 5)]);
    let mtt_inv = mtt.try_inverse().ok_or(Error::DegenerateHomography)?;
    let mut mtr = SMatrix::<f64, 2, 7>::zeros();
    let mut mrr = SMatrix::<f64, 7, 7>::zeros();
    let mut nrr = SMatrix::<f64, 7, 7>::zeros();
    for (c, &j) in KEEP.iter().enumerate() {
        mtr[(0, c)] = m[(2, j)];
        mtr[(1, c)] = m[(5, j)];
        for (r, &i) in KEEP.iter().enumerate() {
            mrr[(r, c)] = m[(i, j)];
            nrr[(r, c)] = nn[(i, j)];
        }
    }
    let back = mtt_inv * mtr;
    let schur = mrr - mtr.transpose() * back;

    // M'·h = λ·N·h with N = L·Lᵀ ⇔ (L⁻¹·M'·L⁻ᵀ)·y = λ·y, h = L⁻ᵀ·y.
    let chol = nrr.cholesky().ok_or(Error::CollinearPoints)?;
    let l = chol.l();
    let x = l
        .solve_lower_triangular(&schur)
        .ok_or(Error::Numerical("Taubin: triangular solve failed"))?;
    let c = l
        .solve_lower_triangular(&x.transpose())
        .ok_or(Error::Numerical("Taubin: triangular solve failed"))?;
    let c = (c + c.transpose()) * 0.5;
    if c.iter().any(|x| !x.is_finite()) {
        return Err(Error::DegenerateHomography);
    }
    let y = smallest_eigenvector7(&c);
    let hr = l
        .transpose()
        .solve_upper_triangular(&y)
        .ok_or(Error::Numerical("Taubin: triangular solve failed"))?;
    let ht = -(back * hr);
    let h = SVector::<f64, 9>::from([
        hr[0], hr[1], ht[0], hr[2], hr[3], ht[1], hr[4], hr[5], hr[6],
    ]);
    let mut h = h / h.norm();
    // Noise-free data: Taubin's minimiser is then the null vector of the DLT scatter M (every
    // equation vanishes), but the Cholesky reduction leaves it only at ε·κ(M)-ish; the Newton
    // steps on M's null vector with residuals from the rows (as the DLT's) take it to rounding.
    // On noisy data the algebraic residual is orders of magnitude above the gate and Taubin's
    // answer is left as it is.
    if (m * h).dot(&h) <= NOISE_FREE_RESIDUAL * m.trace() {
        for _ in 0..2 {
            let mut grad = SVector::<f64, 9>::zeros();
            for (ui, qi) in u.iter().zip(q) {
                let (rx, ry) = equations(&na.apply(ui), &nb.apply(qi));
                grad += rx * rx.dot(&h) + ry * ry.dot(&h);
            }
            h = refine_null_vector9(&m, &h, &grad);
        }
    }
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    with_unit_h33(nb.inverse_matrix() * hn * na.matrix())
}
