//! The measurement matrix of planar EPnP and its kernel, shared by `epnp` (the toolbox's) and
//! `epnp_gn`: with three control points every model point is `Σⱼ αᵢⱼ·cⱼ`, and the projection
//! equations are linear in the nine camera coordinates of the control points, `M·x = 0`.

use super::support::DECOMPOSITION_ITERATIONS;
use crate::error::{Error, Result};
use nalgebra::{SMatrix, SVector, SymmetricEigen, Vector2, Vector3};

/// Camera coordinates of the three control points.
pub(super) type Ctrl = [Vector3<f64>; 3];

/// The eigenvectors of `MᵀM` (M of size 2n × 9 for barycentric coordinates `alphas` and image
/// points `q`), ascending by their Rayleigh quotient, each as the camera coordinates of the
/// three control points.
///
/// Ranked by Rayleigh quotients, not by the decomposition's eigenvalues: nalgebra 0.33 can pair
/// eigenvalues with the wrong eigenvectors (dimforge/nalgebra#1109), which picks a non-null
/// vector as the kernel on ill-conditioned (large-unit) models.
pub(super) fn kernel(
    alphas: &[[f64; 3]],
    q: impl Iterator<Item = Vector2<f64>>,
) -> Result<[Ctrl; 9]> {
    let mut mtm = SMatrix::<f64, 9, 9>::zeros();
    for (a, q) in alphas.iter().zip(q) {
        let mut rx = SVector::<f64, 9>::zeros();
        let mut ry = SVector::<f64, 9>::zeros();
        for j in 0..3 {
            rx[3 * j] = a[j];
            rx[3 * j + 2] = -a[j] * q.x;
            ry[3 * j + 1] = a[j];
            ry[3 * j + 2] = -a[j] * q.y;
        }
        mtm += rx * rx.transpose() + ry * ry.transpose();
    }
    if mtm.iter().any(|x| !x.is_finite()) {
        return Err(Error::Numerical(
            "epnp: the measurement matrix is not finite",
        ));
    }
    let eig = SymmetricEigen::try_new(mtm, f64::EPSILON, DECOMPOSITION_ITERATIONS).ok_or(
        Error::Numerical("epnp: the eigen-decomposition did not converge"),
    )?;
    let rayleigh: [f64; 9] = std::array::from_fn(|k| {
        let v = eig.eigenvectors.column(k);
        (v.transpose() * mtm * v)[0]
    });
    let mut order: [usize; 9] = std::array::from_fn(|i| i);
    order.sort_by(|&a, &b| rayleigh[a].total_cmp(&rayleigh[b]));
    Ok(std::array::from_fn(|m| {
        let col = eig.eigenvectors.column(order[m]);
        std::array::from_fn(|j| Vector3::new(col[3 * j], col[3 * j + 1], col[3 * j + 2]))
    }))
}
