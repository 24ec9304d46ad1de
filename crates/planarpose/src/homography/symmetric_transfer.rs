//! STGN: the homography minimising the symmetric transfer error (Hartley & Zisserman, Multiple
//! View Geometry, §4.2.2, Eq. 4.7; the "STGN" estimator of Collins & Bartoli, IJCV 2014, §4.4,
//! used when the model points are noisy too).
//!
//! Contract: n ≥ 4 correspondences → `H`, `H[2,2] = 1`, whose [`symmetric_transfer_error`] is
//! never higher than that of the best of DLT, Taubin and Harker–O'Leary, from which it starts.
//! Gauss–Newton on the 8 entries of the Hartley-normalised `H` other than `H33`, with
//! Levenberg–Marquardt damping whenever a step would raise the cost.
//!
//! Units. `u` is in model units and `q` in normalised image units, so the two terms are made
//! commensurable by expressing the model-side residual in image units: it is scaled by
//! `s_q / s_u`, the ratio of the RMS spreads (distance to the centroid) of the image and model
//! points. This is exactly the unweighted symmetric transfer error of the Hartley-normalised
//! data (both sets at RMS spread √2), which is what the iteration minimises.

use super::ml_gauss_newton::{
    add_step, best_linear_start, refine_normalized, transfer_residual, MAX_ITERATIONS,
};
use crate::error::Result;
use crate::lm::{minimize, LeastSquares};
use nalgebra::{Matrix3, SMatrix, SVector, Vector2, Vector3};

/// The STGN homography from `u` to `q` (`H[2,2] = 1`).
pub fn homography(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<Matrix3<f64>> {
    let start = best_linear_start(u, q, |h| symmetric_transfer_error(h, u, q))?;
    refine_normalized(u, q, start, |a, b, h0| {
        minimize(&Symmetric { a, b }, h0, MAX_ITERATIONS).map(|o| o.params)
    })
}

/// Residual `π(H⁻¹·[q, 1]) − u` and its Jacobian with respect to the entries of `H` other than
/// `H33` (row-major, as [`transfer_residual`]); `h_inv` is `H⁻¹`. `None` when `q` maps to
/// infinity.
#[inline]
pub fn backward_residual(
    h_inv: &Matrix3<f64>,
    u: &Vector2<f64>,
    q: &Vector2<f64>,
) -> Option<(Vector2<f64>, SMatrix<f64, 2, 8>)> {
    let p = h_inv * Vector3::new(q.x, q.y, 1.0);
    if p.z == 0.0 || !p.z.is_finite() {
        return None;
    }
    let iz = 1.0 / p.z;
    let (x, y) = (p.x * iz, p.y * iz);
    // d(H⁻¹) = −H⁻¹·dH·H⁻¹, so ∂p/∂H_kl = −(H⁻¹)_{:,k}·p_l; then through π.
    let mut jac = SMatrix::<f64, 2, 8>::zeros();
    for e in 0..8 {
        let (k, l) = (e / 3, e % 3);
        let dp = -h_inv.column(k) * p[l];
        jac[(0, e)] = (dp.x - x * dp.z) * iz;
        jac[(1, e)] = (dp.y - y * dp.z) * iz;
    }
    Some((Vector2::new(x - u.x, y - u.y), jac))
}

/// `Σ ‖π(H·uᵢ) − qᵢ‖² + (s_q/s_u)²·‖π(H⁻¹·qᵢ) − uᵢ‖²`, in squared normalised image units
/// (`s_q`, `s_u`: RMS distances of the image and model points to their centroids); infinite
/// when a point maps to infinity or `H` is singular.
pub fn symmetric_transfer_error(h: &Matrix3<f64>, u: &[Vector2<f64>], q: &[Vector2<f64>]) -> f64 {
    let (Some(h_inv), Some(w)) = (h.try_inverse(), spread_ratio(u, q)) else {
        return f64::INFINITY;
    };
    let c = sum_symmetric(h, &h_inv, u, q, w * w);
    if c.is_nan() {
        f64::INFINITY
    } else {
        c
    }
}

/// `s_q / s_u`, the ratio of RMS spreads (image over model).
fn spread_ratio(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Option<f64> {
    let (_, su2) = super::normalization::centred_moments(u);
    let (_, sq2) = super::normalization::centred_moments(q);
    let w = (sq2 / su2).sqrt();
    (w.is_finite() && w > 0.0).then_some(w)
}

fn sum_symmetric(
    h: &Matrix3<f64>,
    h_inv: &Matrix3<f64>,
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
    w2: f64,
) -> f64 {
    let mut sum = 0.0;
    for (ui, qi) in u.iter().zip(q) {
        match (
            transfer_residual(h, ui, qi),
            backward_residual(h_inv, ui, qi),
        ) {
            (Some((f, _)), Some((b, _))) => sum += f.norm_squared() + w2 * b.norm_squared(),
            _ => return f64::INFINITY,
        }
    }
    sum
}

/// The symmetric transfer error on Hartley-normalised points (weight 1), for [`minimize`].
struct Symmetric<'a> {
    a: &'a [Vector2<f64>],
    b: &'a [Vector2<f64>],
}

impl LeastSquares<8> for Symmetric<'_> {
    type Params = Matrix3<f64>;

    fn cost(&self, h: &Matrix3<f64>) -> Option<f64> {
        let c = sum_symmetric(h, &h.try_inverse()?, self.a, self.b, 1.0);
        c.is_finite().then_some(c)
    }

    fn normal_equations(
        &self,
        h: &Matrix3<f64>,
    ) -> Option<(f64, SMatrix<f64, 8, 8>, SVector<f64, 8>)> {
        let h_inv = h.try_inverse()?;
        let mut cost = 0.0;
        let mut jtj = SMatrix::<f64, 8, 8>::zeros();
        let mut jtr = SVector::<f64, 8>::zeros();
        for (ai, bi) in self.a.iter().zip(self.b) {
            let (rf, jf) = transfer_residual(h, ai, bi)?;
            let (rb, jb) = backward_residual(&h_inv, ai, bi)?;
            cost += rf.norm_squared() + rb.norm_squared();
            jtj += jf.transpose() * jf + jb.transpose() * jb;
            jtr += jf.transpose() * rf + jb.transpose() * rb;
        }
        cost.is_finite().then_some((cost, jtj, jtr))
    }

    fn retract(&self, h: &Matrix3<f64>, d: &SVector<f64, 8>) -> Matrix3<f64> {
        add_step(h, d)
    }
}
