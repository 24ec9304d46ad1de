//! GEOMREF: the gold-standard iterative refinement of Collins & Bartoli (IJCV 2014, §4.5) under
//! the shared calling convention.
//!
//! Contract: n ≥ 4 canonical points → up to 2 poses. Candidates are pooled from IPPE (with the
//! homography of the options), HDZh and HDSt (with the DLT, their best estimator in the paper's
//! §4.4); the one with the lowest reprojection error is refined by Levenberg–Marquardt on the
//! reprojection error in normalised coordinates (the ML cost for image noise, [`crate::refine`]).
//! The IPPE candidate on the other branch of the two-fold ambiguity (the one whose rotation is
//! farther from the best's) is refined too and returned second unless it converges onto the
//! first. Exact on noise-free data.

use super::{hd_sturm, hd_zhang, MethodInfo, MethodOptions, Poses, Problem};
use crate::error::{Error, Result};
use crate::homography::{self, HomographyMethod};
use crate::pose::Pose;
use crate::refine::{refine_canonical, RefineOptions};
use crate::reprojection::canonical_fit;
use nalgebra::Vector2;

/// Name, minimum points, maximum solutions, exactness and citation of this method.
pub const INFO: MethodInfo = MethodInfo {
    name: "geomref",
    min_points: 4,
    max_solutions: 2,
    exact: true,
    citation: "Collins & Bartoli, IJCV 2014, §4.5 (GEOMREF, Gauss-Newton on the ML cost)",
};

/// Up to `INFO.max_solutions` poses of the canonical points `p.u` (centred, z = 0) seen at
/// the undistorted normalised image points `p.q`, unscored ([`crate::methods::estimate`]
/// scores, sorts and maps them back to the user's frame).
pub fn solve(p: &Problem<'_>, opts: &MethodOptions) -> Result<Poses> {
    let h = homography::estimate(opts.homography, p.u, p.q)?;
    let ippe = crate::ippe::solve_canonical(p.u, p.q, &h, &Vector2::zeros())?;
    let mut pool: arrayvec::ArrayVec<Pose, 4> = arrayvec::ArrayVec::new();
    pool.extend(ippe);
    if let Ok(hd) = homography::estimate(HomographyMethod::Dlt, p.u, p.q) {
        if let Ok(z) = hd_zhang::decompose(&hd) {
            pool.push(z);
        }
        if let Ok(s) = hd_sturm::decompose(&hd) {
            pool.push(s);
        }
    }
    let sse = |pose: &Pose| canonical_fit(pose, p.u, p.q).sse();
    let best = pool
        .iter()
        .min_by(|a, b| sse(a).total_cmp(&sse(b)))
        .copied()
        .ok_or(Error::Numerical("GEOMREF: no candidate"))?;
    let other = if best.rotation_distance(&ippe[0]) > best.rotation_distance(&ippe[1]) {
        ippe[0]
    } else {
        ippe[1]
    };
    let ropts = RefineOptions {
        max_iterations: opts.max_iterations,
        ..RefineOptions::default()
    };
    let mut out = Poses::new();
    let (first, _) = refine_canonical(&best, p.u, p.q, &ropts)?;
    out.push(first);
    let (second, _) = refine_canonical(&other, p.u, p.q, &ropts)?;
    // Same basin: the refined alternative adds nothing.
    let same = first.rotation_distance(&second) <= 1e-9
        && (first.t - second.t).norm() <= 1e-9 * first.t.norm();
    if !same {
        out.push(second);
    }
    Ok(out)
}
