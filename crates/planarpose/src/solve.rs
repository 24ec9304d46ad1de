//! The IPPE pipeline: pixels → normalised points → canonical plane frame → homography → (v, J)
//! → two candidates → the user's frame, sorted by RMS reprojection error.

use crate::camera::Camera;
use crate::error::Result;
use crate::homography::{self, HomographyMethod};
use crate::ippe;
use crate::plane::{canonicalize, CanonicalFrame, ModelPoints, DEFAULT_PLANE_TOLERANCE};
use crate::pose::{Candidate, Pose, Solution};
use crate::reprojection::{check_finite, score_pair, Observations};
use nalgebra::{Vector2, Vector3};

/// Options of [`solve`] and [`solve_normalized`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    /// Homography estimator (default: Harker–O'Leary, the paper's choice).
    pub homography: HomographyMethod,
    /// Where on the plane to take `v` and `J`, in object coordinates (projected onto the plane).
    /// `None`: the centroid of the model points (the paper's choice, Theorem 1).
    pub u0: Option<Vector3<f64>>,
    /// Largest accepted distance of 3D model points from their fitted plane, relative to their
    /// RMS in-plane spread (default [`DEFAULT_PLANE_TOLERANCE`], 1e-3); the points are projected
    /// onto that plane and the measured deviation is reported in [`Solution::plane_deviation`].
    pub plane_tolerance: f64,
    /// Refine both candidates on the reprojection error ([`crate::refine::refine_solution`])
    /// and re-sort them. Default: false.
    pub refine: bool,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            homography: HomographyMethod::HarkerOLeary,
            u0: None,
            plane_tolerance: DEFAULT_PLANE_TOLERANCE,
            refine: false,
        }
    }
}

pub use crate::validate::check_counts;

/// IPPE for n ≥ 4 points on any plane, image points in pixels.
///
/// `model`: (N, 2) points on z = 0 or (N, 3) coplanar points, any units; `image`: (N, 2) pixels.
/// Returns both candidates, best first, RMS in pixels.
pub fn solve(
    model: ModelPoints<'_>,
    image: &[[f64; 2]],
    camera: &Camera,
    opts: &SolveOptions,
) -> Result<Solution> {
    check_counts(model.len(), image.len(), 4)?;
    let mut q = Vec::new();
    camera.normalize_all(image, &mut q)?;
    solve_points(
        model,
        &q,
        Observations::Pixels {
            camera,
            points: image,
        },
        opts,
    )
}

/// IPPE for n ≥ 4 points on any plane, image points already in undistorted normalised
/// coordinates. RMS in normalised units.
pub fn solve_normalized(
    model: ModelPoints<'_>,
    image: &[[f64; 2]],
    opts: &SolveOptions,
) -> Result<Solution> {
    check_counts(model.len(), image.len(), 4)?;
    let mut q = Vec::new();
    Observations::Normalized(image).normalized_points(&mut q)?;
    solve_points(model, &q, Observations::Normalized(image), opts)
}

/// The canonical-frame part shared by [`solve`] and [`solve_normalized`].
fn solve_points(
    model: ModelPoints<'_>,
    q: &[Vector2<f64>],
    obs: Observations<'_>,
    opts: &SolveOptions,
) -> Result<Solution> {
    if let Some(p) = opts.u0 {
        crate::validate::check_finite_rows("u0", &[[p.x, p.y, p.z]])?;
    }
    let mut u = Vec::new();
    let frame = canonicalize(model, opts.plane_tolerance, &mut u)?;
    let polish = crate::validate::check_model_conditioning(&u, q)?;
    let h = homography::estimate(opts.homography, &u, q)?;
    let u0 = opts
        .u0
        .map(|p| frame.to_canonical(&p))
        .unwrap_or_else(Vector2::zeros);
    let mut poses = ippe::solve_canonical(&u, q, &h, &u0)?;
    if polish {
        for p in &mut poses {
            *p = crate::refine::polish_noise_free(p, &u, q, 0.0);
        }
    }
    let solution = finish(&frame, poses, model, obs)?;
    if opts.refine {
        crate::refine::refine_solution(&solution, model, obs)
    } else {
        Ok(solution)
    }
}

/// Back to the user's frame, scored and sorted.
fn finish(
    frame: &CanonicalFrame,
    poses: [Pose; 2],
    model: ModelPoints<'_>,
    obs: Observations<'_>,
) -> Result<Solution> {
    let mut s = rank(poses.map(|p| frame.pose_to_user(&p)), model, obs)?;
    s.plane_deviation = frame.plane_deviation;
    Ok(s)
}

/// Scores poses of the user's points and sorts them, best first.
fn rank(poses: [Pose; 2], model: ModelPoints<'_>, obs: Observations<'_>) -> Result<Solution> {
    let mut c = score_pair(&poses, model, obs);
    for cand in &c {
        check_finite(cand)?;
    }
    sort_pair(&mut c);
    Ok(Solution {
        candidates: c,
        plane_deviation: 0.0,
    })
}

#[inline]
fn sort_pair(c: &mut [Candidate; 2]) {
    if c[1].rms < c[0].rms {
        c.swap(0, 1);
    }
}

/// The model corners of a square marker of side `side` in OpenCV's SOLVEPNP_IPPE_SQUARE order:
/// (−s/2, s/2, 0), (s/2, s/2, 0), (s/2, −s/2, 0), (−s/2, −s/2, 0).
pub fn square_object_points(side: f64) -> [[f64; 3]; 4] {
    let h = 0.5 * side;
    [[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]]
}

/// IPPE for a square marker from its 4 image corners in pixels (OpenCV's corner order).
/// No heap allocation (the fused kernel of [`crate::square`]).
pub fn solve_square(corners: &[[f64; 2]; 4], side: f64, camera: &Camera) -> Result<Solution> {
    crate::square::solve_pixels(corners, side, camera)
}

/// [`solve_square`] with corners in undistorted normalised coordinates.
pub fn solve_square_normalized(corners: &[[f64; 2]; 4], side: f64) -> Result<Solution> {
    crate::square::solve_normalized(corners, side)
}

/// [`solve_square`], then both candidates refined on the pixel reprojection error
/// (Levenberg–Marquardt, [`crate::refine::refine_solution`]) and re-sorted.
pub fn solve_square_refined(
    corners: &[[f64; 2]; 4],
    side: f64,
    camera: &Camera,
) -> Result<Solution> {
    let s = solve_square(corners, side, camera)?;
    let object = square_object_points(side);
    crate::refine::refine_solution(
        &s,
        ModelPoints::Spatial(&object),
        Observations::Pixels {
            camera,
            points: corners,
        },
    )
}
