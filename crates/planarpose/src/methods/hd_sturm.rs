//! HDSt: perspective homography decomposition after Sturm (P. Sturm, "Algorithms for plane-based
//! pose estimation", CVPR 2000; as posed by Collins & Bartoli, IJCV 2014, Eq. 5).
//!
//! Contract: n ≥ 4 canonical points → 1 pose minimising `‖λ·H − [r1 r2 t]‖²` over λ, t and
//! orthonormal `[r1 r2]`, for the homography `H` of the options: with `H_{:,1:2} = U·Σ·Vᵀ`
//! (thin SVD), `[r1 r2] = ±U·Vᵀ`, `λ = ±(σ1 + σ2)/(σ1² + σ2²)`, `t = λ·h3`, the sign putting
//! the centroid in front of the camera (`t_z > 0`). Exact on noise-free data.

use super::{MethodInfo, MethodOptions, Poses, Problem};
use crate::error::{Error, Result};
use crate::homography;
use crate::pose::Pose;
use nalgebra::{Matrix3, Matrix3x2, Vector3};

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "hd_sturm",
    min_points: 4,
    max_solutions: 1,
    exact: true,
    citation: "Sturm, Algorithms for plane-based pose estimation, CVPR 2000",
};

/// Up to `INFO.max_solutions` poses of the canonical points `p.u` (centred, z = 0) seen at
/// the undistorted normalised image points `p.q`, unscored ([`crate::methods::estimate`]
/// scores, sorts and maps them back to the user's frame).
pub fn solve(p: &Problem<'_>, opts: &MethodOptions) -> Result<Poses> {
    let h = homography::estimate(opts.homography, p.u, p.q)?;
    let mut out = Poses::new();
    out.push(decompose(&h)?);
    Ok(out)
}

/// Sturm's decomposition of a model-to-normalised-image homography.
pub fn decompose(h: &Matrix3<f64>) -> Result<Pose> {
    let a: Matrix3x2<f64> = h.fixed_view::<3, 2>(0, 0).into_owned();
    let svd = a.svd(true, true);
    let (Some(u), Some(vt)) = (svd.u, svd.v_t) else {
        return Err(Error::Numerical("Sturm: SVD failed"));
    };
    let (s1, s2) = (svd.singular_values[0], svd.singular_values[1]);
    let ss = s1 * s1 + s2 * s2;
    if !(ss > 0.0) || !ss.is_finite() {
        return Err(Error::DegenerateHomography);
    }
    // Front-facing sign: t_z = λ·H33 must be positive.
    let sign = if h[(2, 2)] < 0.0 { -1.0 } else { 1.0 };
    let r32 = u * vt * sign;
    let lambda = sign * (s1 + s2) / ss;
    let (r1, r2): (Vector3<f64>, Vector3<f64>) = (r32.column(0).into(), r32.column(1).into());
    let t: Vector3<f64> = h.column(2) * lambda;
    Ok(Pose::new(
        Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]),
        t,
    ))
}
