//! RPnP-Virtual of Collins & Bartoli (IJCV 2014, §4.6): RPnP (Li, Xu & Xie, PAMI 2012) on the
//! original model points with their image points predicted by the homography instead of the
//! measured ones.
//!
//! Contract: n ≥ 4 canonical points → up to 4 poses; `opts.homography` picks the estimator.
//! Deterministic. Exact on noise-free data.

use super::p3p::{virtual_image_point, BEYOND_HORIZON};
use super::support::check_problem;
use super::{rpnp, MethodInfo, MethodOptions, Poses, Problem};
use crate::error::Result;
use crate::homography;

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "rpnp_virtual",
    min_points: 4,
    max_solutions: 4,
    exact: true,
    citation: "Collins & Bartoli, IJCV 2014, §4.6 (RPnP-Virtual), with Li, Xu & Xie, PAMI 2012",
};

/// Up to `INFO.max_solutions` poses of the canonical points `p.u` (centred, z = 0) seen at
/// the undistorted normalised image points `p.q`, unscored ([`crate::methods::estimate`]
/// scores, sorts and maps them back to the user's frame).
pub fn solve(p: &Problem<'_>, opts: &MethodOptions) -> Result<Poses> {
    check_problem(p, INFO.min_points)?;
    let h = homography::estimate(opts.homography, p.u, p.q)?;
    let q =
        p.u.iter()
            .map(|u| virtual_image_point(&h, u).ok_or(BEYOND_HORIZON))
            .collect::<Result<Vec<_>>>()?;
    rpnp::solve(&Problem { u: p.u, q: &q }, opts)
}
