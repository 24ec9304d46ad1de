//! MLGN: the maximum-likelihood homography for noise in the image only — the minimiser of the
//! transfer error `Σ‖π(H·[uᵢ, 1]) − qᵢ‖²` (Hartley & Zisserman, Multiple View Geometry, §4.2.2
//! and §4.5; the "MLGN" estimator of Collins & Bartoli, IJCV 2014, §4.4).
//!
//! Contract: n ≥ 4 correspondences → `H`, `H[2,2] = 1`, whose transfer error is never higher
//! than that of the best (lowest transfer error) of DLT, Taubin and Harker–O'Leary, from which
//! it starts. Gauss–Newton on the 8 entries of the Hartley-normalised `H` other than `H33`
//! (held at 1), with Levenberg–Marquardt damping whenever a step would raise the cost.

use super::normalization::Normalization;
use super::{check_inputs, dlt, harker_oleary, taubin, with_unit_h33};
use crate::error::{Error, Result};
use crate::lm::{minimize, LeastSquares};
use nalgebra::{Matrix3, SMatrix, SVector, Vector2};

/// Iteration cap of the homography refinements (they converge in a handful of steps).
pub(crate) const MAX_ITERATIONS: usize = 50;

/// The MLGN homography from `u` to `q` (`H[2,2] = 1`).
pub fn homography(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<Matrix3<f64>> {
    let start = best_linear_start(u, q, |h| transfer_error(h, u, q))?;
    refine_normalized(u, q, start, |a, b, h0| {
        minimize(&Transfer { a, b }, h0, MAX_ITERATIONS).map(|o| o.params)
    })
}

/// Residual `π(H·[u, 1]) − q` and its Jacobian with respect to the entries of `H` other than
/// `H33`, row-major: (H11, H12, H13, H21, H22, H23, H31, H32). `None` when `u` maps to infinity.
#[inline]
pub fn transfer_residual(
    h: &Matrix3<f64>,
    u: &Vector2<f64>,
    q: &Vector2<f64>,
) -> Option<(Vector2<f64>, SMatrix<f64, 2, 8>)> {
    let w = h[(2, 0)] * u.x + h[(2, 1)] * u.y + h[(2, 2)];
    if w == 0.0 || !w.is_finite() {
        return None;
    }
    let iw = 1.0 / w;
    let x = (h[(0, 0)] * u.x + h[(0, 1)] * u.y + h[(0, 2)]) * iw;
    let y = (h[(1, 0)] * u.x + h[(1, 1)] * u.y + h[(1, 2)]) * iw;
    let (ax, ay) = (u.x * iw, u.y * iw);
    #[rustfmt::skip]
    let jac = SMatrix::<f64, 2, 8>::from_row_slice(&[
        ax, ay, iw, 0.0, 0.0, 0.0, -x * ax, -x * ay,
        0.0, 0.0, 0.0, ax, ay, iw, -y * ax, -y * ay,
    ]);
    Some((Vector2::new(x - q.x, y - q.y), jac))
}

/// `Σ‖π(H·[uᵢ, 1]) − qᵢ‖²`; infinite when a point maps to infinity.
pub fn transfer_error(h: &Matrix3<f64>, u: &[Vector2<f64>], q: &[Vector2<f64>]) -> f64 {
    let mut sum = 0.0;
    for (ui, qi) in u.iter().zip(q) {
        match transfer_residual(h, ui, qi) {
            Some((r, _)) => sum += r.norm_squared(),
            None => return f64::INFINITY,
        }
    }
    if sum.is_nan() {
        f64::INFINITY
    } else {
        sum
    }
}

/// The lowest-`cost` of the DLT, Taubin and Harker–O'Leary homographies (the first error when
/// all three fail).
pub(crate) fn best_linear_start(
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
    cost: impl Fn(&Matrix3<f64>) -> f64,
) -> Result<Matrix3<f64>> {
    check_inputs(u, q)?;
    let mut best: Option<(f64, Matrix3<f64>)> = None;
    let mut first_error = None;
    for estimate in [
        dlt::homography,
        taubin::homography,
        harker_oleary::homography,
    ] {
        match estimate(u, q) {
            Ok(h) => {
                let c = cost(&h);
                if best.as_ref().is_none_or(|(bc, _)| c < *bc) {
                    best = Some((c, h));
                }
            }
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    match (best, first_error) {
        (Some((_, h)), _) => Ok(h),
        (None, Some(e)) => Err(e),
        (None, None) => Err(Error::DegenerateHomography),
    }
}

/// Runs `refine` on the Hartley-normalised problem (`H' = N_q·H·N_u⁻¹`, scaled to `H'33 = 1`)
/// and maps the result back; keeps `start` when the refinement cannot run.
pub(crate) fn refine_normalized(
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
    start: Matrix3<f64>,
    refine: impl FnOnce(&[Vector2<f64>], &[Vector2<f64>], Matrix3<f64>) -> Option<Matrix3<f64>>,
) -> Result<Matrix3<f64>> {
    let na = Normalization::of(u)?;
    let nb = Normalization::of(q)?;
    let hn = nb.matrix() * start * na.inverse_matrix();
    let h33 = hn[(2, 2)];
    if !(h33.abs() > 1e-12 * hn.abs().max()) {
        return Ok(start);
    }
    let hn = hn / h33;
    // Normalised copies of the points (one allocation each per call, none per iteration).
    let a: Vec<Vector2<f64>> = u.iter().map(|p| na.apply(p)).collect();
    let b: Vec<Vector2<f64>> = q.iter().map(|p| nb.apply(p)).collect();
    match refine(&a, &b, hn) {
        Some(h) => with_unit_h33(nb.inverse_matrix() * h * na.matrix()).or(Ok(start)),
        None => Ok(start),
    }
}

/// Adds an 8-vector step to the entries of `H` other than `H33`.
#[inline]
pub(crate) fn add_step(h: &Matrix3<f64>, d: &SVector<f64, 8>) -> Matrix3<f64> {
    let mut out = *h;
    for k in 0..8 {
        out[(k / 3, k % 3)] += d[k];
    }
    out
}

/// The transfer error on normalised points, for [`minimize`].
struct Transfer<'a> {
    a: &'a [Vector2<f64>],
    b: &'a [Vector2<f64>],
}

impl LeastSquares<8> for Transfer<'_> {
    type Params = Matrix3<f64>;

    fn cost(&self, h: &Matrix3<f64>) -> Option<f64> {
        let c = transfer_error(h, self.a, self.b);
        c.is_finite().then_some(c)
    }

    fn normal_equations(
        &self,
        h: &Matrix3<f64>,
    ) -> Option<(f64, SMatrix<f64, 8, 8>, SVector<f64, 8>)> {
        let mut cost = 0.0;
        let mut jtj = SMatrix::<f64, 8, 8>::zeros();
        let mut jtr = SVector::<f64, 8>::zeros();
        for (ai, bi) in self.a.iter().zip(self.b) {
            let (r, j) = transfer_residual(h, ai, bi)?;
            cost += r.norm_squared();
            jtj += j.transpose() * j;
            jtr += j.transpose() * r;
        }
        cost.is_finite().then_some((cost, jtj, jtr))
    }

    fn retract(&self, h: &Matrix3<f64>, d: &SVector<f64, 8>) -> Matrix3<f64> {
        add_step(h, d)
    }
}
