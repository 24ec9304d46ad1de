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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::SplitMix64;

    /// The normal equations against finite differences of the cost through the same
    /// retraction: Jᵀr is half the gradient (at a perturbed H, where the residuals are not
    /// zero), and on noise-free data at the true H, where they are, JᵀJ is half the Hessian.
    #[test]
    fn normal_equations_match_finite_differences_of_the_cost() {
        let mut rng = SplitMix64::from_name("symmetric_transfer_normal_equations");
        for _ in 0..20 {
            let h = Matrix3::new(
                1.0 + 0.2 * rng.normal(),
                0.2 * rng.normal(),
                0.3 * rng.normal(),
                0.2 * rng.normal(),
                1.0 + 0.2 * rng.normal(),
                0.3 * rng.normal(),
                0.1 * rng.normal(),
                0.1 * rng.normal(),
                1.0,
            );
            let a: Vec<Vector2<f64>> = (0..10)
                .map(|_| Vector2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)))
                .collect();
            let b: Vec<Vector2<f64>> = a
                .iter()
                .map(|u| {
                    let x = h * Vector3::new(u.x, u.y, 1.0);
                    Vector2::new(x.x / x.z, x.y / x.z)
                })
                .collect();
            let problem = Symmetric { a: &a, b: &b };
            let step = |x: &Matrix3<f64>, k: usize, s: f64| {
                let mut d = SVector::<f64, 8>::zeros();
                d[k] = s;
                problem.retract(x, &d)
            };
            let cost = |x: &Matrix3<f64>| problem.cost(x).unwrap();
            // Hessian at the true H (zero residuals): 2·JᵀJ.
            let (c0, jtj, _) = problem.normal_equations(&h).unwrap();
            assert!(c0 < 1e-20, "{c0}");
            let d = 1e-4;
            for i in 0..8 {
                for j in 0..8 {
                    let hij = |si: f64, sj: f64| cost(&step(&step(&h, i, si * d), j, sj * d));
                    let fd = (hij(1.0, 1.0) - hij(1.0, -1.0) - hij(-1.0, 1.0) + hij(-1.0, -1.0))
                        / (4.0 * d * d);
                    assert!(
                        (fd - 2.0 * jtj[(i, j)]).abs() <= 1e-4 * (1.0 + jtj.norm()),
                        "JᵀJ[{i},{j}] = {} against {}",
                        jtj[(i, j)],
                        fd / 2.0
                    );
                }
            }
            // Gradient at a perturbed H: 2·Jᵀr.
            let mut off = SVector::<f64, 8>::zeros();
            for k in 0..8 {
                off[k] = 0.01 * rng.normal();
            }
            let hp = problem.retract(&h, &off);
            let (_, _, jtr) = problem.normal_equations(&hp).unwrap();
            for k in 0..8 {
                let fd = (cost(&step(&hp, k, 1e-6)) - cost(&step(&hp, k, -1e-6))) / 2e-6;
                assert!(
                    (fd - 2.0 * jtr[k]).abs() <= 1e-5 * (1.0 + jtr.norm()),
                    "Jᵀr[{k}] = {} against {}",
                    jtr[k],
                    fd / 2.0
                );
            }
        }
    }
}
