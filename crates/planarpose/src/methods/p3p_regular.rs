//! P3P-Regular of Collins & Bartoli (IJCV 2014, §4.6): P3P (Gao et al., PAMI 2003) on three
//! virtual correspondences at the bottom-left, top-left and top-right corners of the model's
//! bounding box, their image points predicted by the homography.
//!
//! Contract: n ≥ 4 canonical points → up to 4 poses (the right angle guarantees at least one and
//! at most two in front of the camera, by Gao et al.); `opts.homography` picks the estimator.
//! Deterministic. Exact on noise-free data.

use super::p3p::{bounding_box, p3p_virtual};
use super::support::check_problem;
use super::{MethodInfo, MethodOptions, Poses, Problem};
use crate::error::Result;
use crate::homography;
use nalgebra::Vector2;

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "p3p_regular",
    min_points: 4,
    max_solutions: 4,
    exact: true,
    citation:
        "Collins & Bartoli, IJCV 2014, §4.6 (P3P-Regular), with Gao, Hou, Tang & Cheng, PAMI 2003",
};

/// Up to `INFO.max_solutions` poses of the canonical points `p.u` (centred, z = 0) seen at
/// the undistorted normalised image points `p.q`, unscored ([`crate::methods::estimate`]
/// scores, sorts and maps them back to the user's frame).
pub fn solve(p: &Problem<'_>, opts: &MethodOptions) -> Result<Poses> {
    check_problem(p, INFO.min_points)?;
    let h = homography::estimate(opts.homography, p.u, p.q)?;
    let (lo, hi) = bounding_box(p.u);
    // Canonical coordinates: x to the right, y up.
    let corners = [
        Vector2::new(lo.x, lo.y),
        Vector2::new(lo.x, hi.y),
        Vector2::new(hi.x, hi.y),
    ];
    Ok(p3p_virtual(&h, &corners, p)?.into_iter().collect())
}
