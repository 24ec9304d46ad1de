//! IPPE (Collins & Bartoli, IJCV 2014) under the shared calling convention.
//!
//! Contract: n ≥ 4 canonical points → 2 poses (Algorithm 2, with the homography estimator of
//! the options and `v`, `J` taken at `u0`, the centroid by default).

use super::{MethodInfo, MethodOptions, Poses, Problem};
use crate::error::Result;
use crate::homography;
use nalgebra::Vector2;

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "ippe",
    min_points: 4,
    max_solutions: 2,
    exact: true,
    citation: "Collins & Bartoli, Infinitesimal Plane-based Pose Estimation, IJCV 2014",
};

/// Up to `INFO.max_solutions` poses of the canonical points `p.u` (centred, z = 0) seen at
/// the undistorted normalised image points `p.q`, unscored ([`crate::methods::estimate`]
/// scores, sorts and maps them back to the user's frame).
pub fn solve(p: &Problem<'_>, opts: &MethodOptions) -> Result<Poses> {
    let h = homography::estimate(opts.homography, p.u, p.q)?;
    let u0 = opts
        .u0
        .map(|p| Vector2::new(p.x, p.y))
        .unwrap_or_else(Vector2::zeros);
    let [a, b] = crate::ippe::solve_canonical(p.u, p.q, &h, &u0)?;
    let mut out = Poses::new();
    out.push(a);
    out.push(b);
    Ok(out)
}
