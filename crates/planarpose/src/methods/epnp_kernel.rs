//! The measurement matrix of planar EPnP and its kernel, shared by `epnp` (the toolbox's) and
//! `epnp_gn`: with three control points every model point is `Σⱼ αᵢⱼ·cⱼ`, and the projection
//! equations are linear in the nine camera coordinates of the control points, `M·x = 0`.

use crate::error::{Error, Result};
use crate::homography::{refine_null_vector9, smallest_eigenvector9};
use crate::DECOMPOSITION_ITERATIONS;
use nalgebra::{SMatrix, SVector, SymmetricEigen, Vector2, Vector3};

/// Camera coordinates of the three control points.
pub(super) type Ctrl = [Vector3<f64>; 3];

/// The two rows of `M` for barycentric coordinates `a` and image point `q`.
fn rows(a: &[f64; 3], q: &Vector2<f64>) -> (SVector<f64, 9>, SVector<f64, 9>) {
    let mut rx = SVector::<f64, 9>::zeros();
    let mut ry = SVector::<f64, 9>::zeros();
    for j in 0..3 {
        rx[3 * j] = a[j];
        rx[3 * j + 2] = -a[j] * q.x;
        ry[3 * j + 1] = a[j];
        ry[3 * j + 2] = -a[j] * q.y;
    }
    (rx, ry)
}

/// `MᵀM` and its eigenvectors, ascending by their Rayleigh quotient.
///
/// Ranked by Rayleigh quotients, not by the decomposition's eigenvalues: nalgebra 0.33 can pair
/// eigenvalues with the wrong eigenvectors (dimforge/nalgebra#1109), which picks a non-null
/// vector as the kernel on ill-conditioned (large-unit) models.
fn ranked_eigenvectors(
    alphas: &[[f64; 3]],
    q: impl Iterator<Item = Vector2<f64>>,
) -> Result<(SMatrix<f64, 9, 9>, [SVector<f64, 9>; 9])> {
    let mut mtm = SMatrix::<f64, 9, 9>::zeros();
    for (a, q) in alphas.iter().zip(q) {
        let (rx, ry) = rows(a, &q);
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
    Ok((
        mtm,
        std::array::from_fn(|m| eig.eigenvectors.column(order[m]).into_owned()),
    ))
}

fn as_ctrl(v: &SVector<f64, 9>) -> Ctrl {
    std::array::from_fn(|j| Vector3::new(v[3 * j], v[3 * j + 1], v[3 * j + 2]))
}

/// The eigenvectors of `MᵀM` (M of size 2n × 9 for barycentric coordinates `alphas` and image
/// points `q`), ascending by their Rayleigh quotient, each as the camera coordinates of the
/// three control points: the kernel as the toolbox takes it.
pub(super) fn kernel(
    alphas: &[[f64; 3]],
    q: impl Iterator<Item = Vector2<f64>>,
) -> Result<[Ctrl; 9]> {
    let (_, basis) = ranked_eigenvectors(alphas, q)?;
    Ok(basis.map(|v| as_ctrl(&v)))
}

/// The three smallest directions of [`kernel`], the null vector polished: from the eigenvectors
/// of `MᵀM` it is accurate only to ε·κ(M)², so it is taken as the smallest eigenvector by its
/// Rayleigh residual and refined by Newton steps with the residuals of the rows themselves
/// (ε·κ(M)), as the DLT does; on noisy data the steps leave it where it is. The other two
/// directions are re-orthogonalised against it.
pub(super) fn polished_kernel(
    alphas: &[[f64; 3]],
    q: impl Iterator<Item = Vector2<f64>> + Clone,
) -> Result<[Ctrl; 3]> {
    let (mtm, ranked) = ranked_eigenvectors(alphas, q.clone())?;
    let mut basis = [ranked[0], ranked[1], ranked[2]];
    let mut v0 = smallest_eigenvector9(&mtm);
    for _ in 0..2 {
        let mut grad = SVector::<f64, 9>::zeros();
        for (a, q) in alphas.iter().zip(q.clone()) {
            let (rx, ry) = rows(a, &q);
            grad += rx * rx.dot(&v0) + ry * ry.dot(&v0);
        }
        v0 = refine_null_vector9(&mtm, &v0, &grad);
    }
    basis[0] = v0;
    for m in 1..3 {
        let (done, rest) = basis.split_at_mut(m);
        let b = &mut rest[0];
        for prev in done.iter() {
            *b -= prev * prev.dot(b);
        }
        let nb = b.norm();
        if nb > 0.0 {
            *b /= nb;
        }
    }
    Ok(basis.map(|v| as_ctrl(&v)))
}
