//! HDZh: perspective homography decomposition after Zhang (Z. Zhang, "A flexible new technique
//! for camera calibration", PAMI 22(11), 2000, §3.1 and Appendix C; as described by Collins &
//! Bartoli, IJCV 2014, §2.1.1).
//!
//! Contract: n ≥ 4 canonical points → 1 pose: with `H = [h1 h2 h3]` the homography of the
//! options, `r_j = h_j/‖h_j‖`, `λ = (1/‖h1‖ + 1/‖h2‖)/2`, `t = λ·h3`, and `R` the rotation
//! nearest (Frobenius) to `[r1 r2 r1×r2]`. The sign of `H` is chosen so that the plane's
//! centroid is in front of the camera (`t_z > 0`). Exact on noise-free data.

use super::{MethodInfo, MethodOptions, Poses, Problem};
use crate::error::{Error, Result};
use crate::homography;
use crate::pose::{nearest_rotation, Pose};
use nalgebra::{Matrix3, Vector3};

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "hd_zhang",
    min_points: 4,
    max_solutions: 1,
    exact: true,
    citation: "Zhang, A flexible new technique for camera calibration, PAMI 2000",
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

/// Zhang's decomposition of a model-to-normalised-image homography.
pub fn decompose(h: &Matrix3<f64>) -> Result<Pose> {
    let (h1, h2, h3) = (h.column(0), h.column(1), h.column(2));
    let (n1, n2) = (h1.norm(), h2.norm());
    let usable = |x: f64| x > 0.0 && x.is_finite();
    if !(usable(n1) && usable(n2)) {
        return Err(Error::DegenerateHomography);
    }
    // Front-facing sign: t_z = λ·H33 must be positive.
    let sign = if h[(2, 2)] < 0.0 { -1.0 } else { 1.0 };
    let r1: Vector3<f64> = h1 * (sign / n1);
    let r2: Vector3<f64> = h2 * (sign / n2);
    let lambda = 0.5 * (1.0 / n1 + 1.0 / n2);
    let t: Vector3<f64> = h3 * (sign * lambda);
    let r = nearest_rotation(&Matrix3::from_columns(&[r1, r2, r1.cross(&r2)]));
    Ok(Pose::new(r, t))
}
