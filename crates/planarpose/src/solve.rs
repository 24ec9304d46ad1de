//! The IPPE pipeline: pixels → normalised points → canonical plane frame → homography → (v, J)
//! → two candidates → the user's frame, sorted by RMS reprojection error.

use crate::camera::Camera;
use crate::error::Result;
use crate::homography::{self, square, HomographyMethod};
use crate::ippe;
use crate::plane::{canonicalize, CanonicalFrame, ModelPoints, DEFAULT_PLANE_TOLERANCE};
use crate::pose::{Candidate, Pose, Solution};
use crate::reprojection::{check_finite, score_pair, Observations};
use nalgebra::{Vector2, Vector3};

/// Options of [`solve`] and [`solve_normalized`]: start from `SolveOptions::default()` and set
/// fields with the `with_*` methods (or assign them).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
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
    /// Refine both candidates on the reprojection error (Levenberg–Marquardt in the canonical
    /// frame of the solve, [`crate::refine`]) and re-sort them. Default: false.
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

crate::option_setters!(SolveOptions {
    with_homography(homography: HomographyMethod);
    with_u0(u0: Vector3<f64>) => Some;
    with_plane_tolerance(plane_tolerance: f64);
    with_refine(refine: bool);
});

pub use crate::validate::check_counts;

/// IPPE for n ≥ 4 points on any plane, image points in pixels.
///
/// `model`: (N, 2) points on z = 0 or (N, 3) coplanar points, any units; `image`: (N, 2) pixels.
/// Returns both candidates, best first, RMS in pixels; `t` is in the model's units.
///
/// ```
/// use planarpose::nalgebra::{Matrix3, Rotation3, Vector3};
/// use planarpose::{solve, Camera, ModelPoints, Pose, SolveOptions};
///
/// let camera = Camera::new(Matrix3::new(800., 0., 320., 0., 800., 240., 0., 0., 1.), &[])?;
/// let model = [[0.0, 0.0], [0.3, 0.0], [0.3, 0.2], [0.0, 0.2], [0.1, 0.15]]; // metres, z = 0
/// let truth = Pose::new(
///     *Rotation3::from_euler_angles(0.3, -0.2, 0.1).matrix(),
///     Vector3::new(-0.1, 0.05, 1.5),
/// );
/// let image: Vec<[f64; 2]> = model
///     .iter()
///     .map(|m| {
///         let px = camera.project(&truth.transform(&Vector3::new(m[0], m[1], 0.0)));
///         [px.x, px.y]
///     })
///     .collect();
/// let solution = solve(ModelPoints::Planar(&model), &image, &camera, &SolveOptions::default())?;
/// let best = solution.best();
/// assert!(best.rms < 1e-9); // pixels
/// assert!(best.pose.rotation_distance(&truth) < 1e-9); // radians
/// assert!((best.pose.t - truth.t).norm() < 1e-9);
/// # Ok::<(), planarpose::Error>(())
/// ```
pub fn solve(
    model: ModelPoints<'_>,
    image: &[[f64; 2]],
    camera: &Camera,
    opts: &SolveOptions,
) -> Result<Solution> {
    check_counts(model.len(), image.len(), 4)?;
    with_scratch(|q, u| {
        camera.normalize_all(image, q)?;
        solve_points(
            model,
            q,
            u,
            Observations::Pixels {
                camera,
                points: image,
            },
            opts,
        )
    })
}

/// Largest point count whose working arrays [`with_scratch`] keeps for the thread's next solve
/// (2 × 64 KiB); larger solves allocate and free their own.
const SCRATCH_POINTS: usize = 4096;

/// The two working arrays of a solve: normalised image points, canonical model points.
type Scratch = (Vec<Vector2<f64>>, Vec<Vector2<f64>>);

thread_local! {
    static SCRATCH: std::cell::Cell<Scratch> = const { std::cell::Cell::new((Vec::new(), Vec::new())) };
}

/// Runs `f` with the thread's two working arrays (normalised image points, canonical model
/// points), emptied: at small n the two heap allocations per solve cost as much as the
/// conditioning checks (~10 % of a four-point solve). Taken out of the thread-local cell for
/// the call, so a nested solve simply gets fresh arrays.
fn with_scratch<R>(f: impl FnOnce(&mut Vec<Vector2<f64>>, &mut Vec<Vector2<f64>>) -> R) -> R {
    let (mut q, mut u) = SCRATCH.with(|s| s.take());
    let result = f(&mut q, &mut u);
    if q.capacity().max(u.capacity()) <= SCRATCH_POINTS {
        SCRATCH.with(|s| s.set((q, u)));
    }
    result
}

/// IPPE for n ≥ 4 points on any plane, image points already in undistorted normalised
/// coordinates. RMS in normalised units.
pub fn solve_normalized(
    model: ModelPoints<'_>,
    image: &[[f64; 2]],
    opts: &SolveOptions,
) -> Result<Solution> {
    check_counts(model.len(), image.len(), 4)?;
    with_scratch(|q, u| {
        Observations::Normalized(image).normalized_points(q)?;
        solve_points(model, q, u, Observations::Normalized(image), opts)
    })
}

/// The canonical-frame part shared by [`solve`] and [`solve_normalized`].
fn solve_points(
    model: ModelPoints<'_>,
    q: &[Vector2<f64>],
    u: &mut Vec<Vector2<f64>>,
    obs: Observations<'_>,
    opts: &SolveOptions,
) -> Result<Solution> {
    if let Some(p) = opts.u0 {
        crate::validate::check_finite_rows("u0", &[[p.x, p.y, p.z]])?;
    }
    let frame = canonicalize(model, opts.plane_tolerance, u)?;
    let u: &[Vector2<f64>] = u;
    let polish = crate::validate::check_model_conditioning(u, q)?;
    let h = homography::estimate(opts.homography, u, q)?;
    let u0 = opts
        .u0
        .map(|p| frame.to_canonical(&p))
        .unwrap_or_else(Vector2::zeros);
    let mut poses = ippe::solve_canonical(u, q, &h, &u0)?;
    if polish {
        for p in &mut poses {
            *p = crate::refine::polish_noise_free(p, u, q, 0.0);
        }
    }
    if opts.refine {
        // In the frame just computed: the canonical points and normalised image points are
        // already at hand, and the refined poses are scored once, below.
        for p in &mut poses {
            *p = crate::refine::refine_in_frame(p, u, q, obs);
        }
    }
    to_user_solution(&frame, poses, model, obs)
}

/// Back to the user's frame, scored and sorted.
fn to_user_solution(
    frame: &CanonicalFrame,
    poses: [Pose; 2],
    model: ModelPoints<'_>,
    obs: Observations<'_>,
) -> Result<Solution> {
    let mut s = scored_solution(poses.map(|p| frame.pose_to_user(&p)), model, obs)?;
    s.plane_deviation = frame.plane_deviation;
    Ok(s)
}

/// Scores poses of the user's points and sorts them, best first.
fn scored_solution(
    poses: [Pose; 2],
    model: ModelPoints<'_>,
    obs: Observations<'_>,
) -> Result<Solution> {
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

pub use crate::homography::square::square_object_points;

/// IPPE for a square marker from its 4 image corners in pixels (OpenCV's corner order: the
/// images of [`square_object_points`]). `side` in the units wanted for `t`. No heap allocation (the fused kernel of
/// [`crate::square`]).
///
/// ```
/// use planarpose::nalgebra::{Matrix3, Rotation3, Vector3};
/// use planarpose::{solve_square, square_object_points, Camera, Pose};
///
/// let camera = Camera::new(Matrix3::new(600., 0., 320., 0., 600., 240., 0., 0., 1.), &[])?;
/// let truth = Pose::new(
///     *Rotation3::from_euler_angles(2.8, 0.2, -0.4).matrix(),
///     Vector3::new(0.02, -0.01, 0.4),
/// );
/// let corners = square_object_points(0.05).map(|c| {
///     let px = camera.project(&truth.transform(&Vector3::from(c)));
///     [px.x, px.y]
/// });
/// let solution = solve_square(&corners, 0.05, &camera)?;
/// assert!(solution.best().pose.rotation_distance(&truth) < 1e-9);
/// // The other candidate of the planar ambiguity, and how much worse it fits.
/// assert!(solution.ambiguity() >= 1.0);
/// # Ok::<(), planarpose::Error>(())
/// ```
pub fn solve_square(corners: &[[f64; 2]; 4], side: f64, camera: &Camera) -> Result<Solution> {
    crate::square::solve_pixels(corners, side, camera)
}

/// [`solve_square`] with corners in undistorted normalised coordinates.
pub fn solve_square_normalized(corners: &[[f64; 2]; 4], side: f64) -> Result<Solution> {
    crate::square::solve_normalized(corners, side)
}

/// [`solve_square`], then both candidates refined on the pixel reprojection error
/// (Levenberg–Marquardt in the square's own frame, [`crate::refine`]) and re-sorted.
pub fn solve_square_refined(
    corners: &[[f64; 2]; 4],
    side: f64,
    camera: &Camera,
) -> Result<Solution> {
    let s = solve_square(corners, side, camera)?;
    let obs = Observations::Pixels {
        camera,
        points: corners,
    };
    // The square's frame is its own canonical frame; the pixel cost does not read `q`.
    let u = square::square_corners(side);
    let poses = s
        .candidates
        .map(|c| crate::refine::refine_in_frame(&c.pose, &u, &[], obs));
    let object = square_object_points(side).map(|p| [p[0], p[1]]);
    scored_solution(poses, ModelPoints::Planar(&object), obs)
}
