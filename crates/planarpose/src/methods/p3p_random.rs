//! P3P-Random of Collins & Bartoli (IJCV 2014, §4.6): P3P (Gao et al., PAMI 2003) on three
//! virtual correspondences drawn uniformly in the model's bounding box, their image points
//! predicted by the homography.
//!
//! Contract: n ≥ 4 canonical points → up to 4 poses; `opts.seed` seeds the draw (SplitMix64),
//! `opts.homography` picks the estimator. May find no solution (the paper reports 3–4 % of noisy
//! cases): that is `Error::Numerical`, never an empty success. Exact on noise-free data.
//!
//! A drawn triangle whose area is below 1 % of the box's is redrawn (at most 64 draws): a
//! near-collinear triple makes P3P arbitrarily ill-conditioned, which says nothing about where
//! the virtual points are placed, which is what §4.6 compares.

use super::p3p::{bounding_box, p3p_virtual};
use super::support::check_problem;
use super::{MethodInfo, MethodOptions, Poses, Problem};
use crate::error::{Error, Result};
use crate::homography;
use crate::rng::SplitMix64;
use nalgebra::Vector2;

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "p3p_random",
    min_points: 4,
    max_solutions: 4,
    exact: true,
    citation:
        "Collins & Bartoli, IJCV 2014, §4.6 (P3P-Random), with Gao, Hou, Tang & Cheng, PAMI 2003",
};

/// Smallest accepted triangle area, relative to the bounding box's.
const MIN_AREA_FRACTION: f64 = 0.01;
const MAX_DRAWS: usize = 64;

/// Up to `INFO.max_solutions` poses of the canonical points `p.u` (centred, z = 0) seen at
/// the undistorted normalised image points `p.q`, unscored ([`crate::methods::estimate`]
/// scores, sorts and maps them back to the user's frame).
pub fn solve(p: &Problem<'_>, opts: &MethodOptions) -> Result<Poses> {
    check_problem(p, INFO.min_points)?;
    let h = homography::estimate(opts.homography, p.u, p.q)?;
    let (lo, hi) = bounding_box(p.u);
    let size = hi - lo;
    let box_area = size.x * size.y;
    let mut rng = SplitMix64::new(opts.seed);
    for _ in 0..MAX_DRAWS {
        let v: [Vector2<f64>; 3] =
            std::array::from_fn(|_| Vector2::new(rng.range(lo.x, hi.x), rng.range(lo.y, hi.y)));
        let e1 = v[1] - v[0];
        let e2 = v[2] - v[0];
        let area = 0.5 * (e1.x * e2.y - e1.y * e2.x).abs();
        if !(area >= MIN_AREA_FRACTION * box_area) {
            continue;
        }
        let poses = p3p_virtual(&h, &v, p)?;
        return Ok(poses.into_iter().collect());
    }
    Err(Error::Numerical(
        "p3p_random: no non-degenerate virtual triangle in 64 draws (model box degenerate?)",
    ))
}
