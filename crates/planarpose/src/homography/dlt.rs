//! Normalised Direct Linear Transform (Hartley & Zisserman, Multiple View Geometry, Alg. 4.2).
//!
//! Contract: n ≥ 4 correspondences `u[i] → q[i]` → `H`, `H[2,2] = 1`, minimising the algebraic
//! error ‖A·h‖ with ‖h‖ = 1 on isotropically normalised data. The 9×9 scatter `AᵀA` is
//! accumulated in O(1) memory and its smallest eigenvector taken.

use super::normalization::{Normalization, Whitening};
use super::{
    check_inputs, four_point_shortcut, refine_null_vector9, smallest_eigenvector9, with_unit_h33,
};
use crate::error::Result;
use nalgebra::{Matrix3, SMatrix, SVector, Vector2};

/// The two DLT equations `rₓ·h = 0`, `r_y·h = 0` of the correspondence `a → b`
/// (h = H row-major).
#[inline]
pub(crate) fn equations(a: &Vector2<f64>, b: &Vector2<f64>) -> (SVector<f64, 9>, SVector<f64, 9>) {
    (
        SVector::<f64, 9>::from([a.x, a.y, 1.0, 0.0, 0.0, 0.0, -b.x * a.x, -b.x * a.y, -b.x]),
        SVector::<f64, 9>::from([0.0, 0.0, 0.0, a.x, a.y, 1.0, -b.y * a.x, -b.y * a.y, -b.y]),
    )
}

/// The normalised-DLT homography from `u` to `q` (`H[2,2] = 1`).
pub fn homography(u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Result<Matrix3<f64>> {
    check_inputs(u, q)?;
    if let Some(h) = four_point_shortcut(u, q) {
        return Ok(h);
    }
    let na = Whitening::of(u)?;
    let nb = Normalization::of(q)?;
    let rows = |ui: &Vector2<f64>, qi: &Vector2<f64>| equations(&na.apply(ui), &nb.apply(qi));
    let mut ata = SMatrix::<f64, 9, 9>::zeros();
    for (ui, qi) in u.iter().zip(q) {
        let (rx, ry) = rows(ui, qi);
        ata += rx * rx.transpose() + ry * ry.transpose();
    }
    let mut h = smallest_eigenvector9(&ata);
    // The residual of the rows, for one Newton step at ε·κ(A) instead of ε·κ(A)².
    // Two steps: the solve with the normal matrix contracts the error by ε·κ(A)² per step.
    for _ in 0..2 {
        let mut grad = SVector::<f64, 9>::zeros();
        for (ui, qi) in u.iter().zip(q) {
            let (rx, ry) = rows(ui, qi);
            grad += rx * rx.dot(&h) + ry * ry.dot(&h);
        }
        h = refine_null_vector9(&ata, &h, &grad);
    }
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    with_unit_h33(nb.inverse_matrix() * hn * na.matrix())
}
