//! `solve`, `solve_normalized`, `solve_square`, `solve_square_normalized` and `refine_pose`:
//! inputs converted and copied (`convert`), the core called, the GIL released for calls long
//! enough to be worth it (~1 µs).

use crate::camera::camera_arg;
use crate::convert::maybe_detach;
use crate::convert::{
    bad, corners4, err, flag, homography_method, iterations, observations, points, real, side,
    text, u0, vector3, Opt, Points,
};
use crate::covariance as cov;
use crate::geometry::rotation_arg;
use crate::types::{PyCandidate, PySolution};
use planarpose::refine::{RefineCost, RefineOptions};
use planarpose::reprojection::{check_finite, score};
use planarpose::{Camera, ModelPoints, Pose, SolveOptions};
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn solve_options(
    homography: &Opt<'_>,
    u0_point: Option<&Bound<'_, PyAny>>,
    refine: &Opt<'_>,
    plane_tolerance: &Opt<'_>,
) -> PyResult<SolveOptions> {
    let mut o = SolveOptions::default();
    o.homography = homography.or(o.homography, homography_method)?;
    o.u0 = u0(u0_point)?;
    o.refine = refine.or(false, |r| flag(r, "refine"))?;
    o.plane_tolerance = plane_tolerance_arg(plane_tolerance, o.plane_tolerance)?;
    Ok(o)
}

/// The ``plane_tolerance`` keyword: a number (the core checks its value), else `default`.
pub(crate) fn plane_tolerance_arg(o: &Opt<'_>, default: f64) -> PyResult<f64> {
    o.or(default, |o| real(o, "plane_tolerance"))
}

/// Point sets this large are solved without the GIL (below, the hand-over costs about as much
/// as it frees).
const LONG_SOLVE_POINTS: usize = 8;

/// IPPE pose of a planar target from n ≥ 4 correspondences in pixels; both candidates, best
/// first, RMS in pixels.
///
/// ``object_points``: (N, 3) coplanar points (any plane, any units) or (N, 2) points on z = 0.
/// ``image_points``: (N, 2) pixels. Both also in OpenCV's (N, 1, k) layout, any real dtype.
/// ``camera_matrix``: (3, 3) K, or a :class:`Camera` (then ``dist_coeffs`` must be None).
/// ``dist_coeffs``: OpenCV's 4, 5, 8, 12 or 14 coefficients, or None.
/// ``homography``: the estimator, "ho" (Harker & O'Leary, default), "dlt", "taubin", "mlgn",
/// "stgn" or "four_point" (N = 4). ``u0``: a point on the plane (object coordinates) where IPPE
/// takes its local transform (default: the centroid, the paper's choice). ``refine``: refine both
/// candidates on the reprojection error and re-sort them. ``plane_tolerance``: largest accepted
/// distance of (N, 3) object points from their fitted plane, relative to their RMS in-plane
/// spread (default 1e-3); the points are projected onto that plane and the measured deviation
/// is :attr:`Solution.plane_deviation`.
/// ``covariance``: give each candidate its (6, 6) covariance over (rvec, t), centred on it
/// (σ²(JᵀJ)⁻¹ of the pixel residuals, the other branch folded in where the data cannot exclude
/// it; calibrated with ``refine=True``, too small for the unrefined IPPE pose); ``sigma_px``:
/// the per-coordinate image noise in pixels, else estimated from the residuals (needs N ≥ 7).
#[pyfunction]
#[pyo3(signature = (object_points, image_points, camera_matrix, dist_coeffs=None, *, homography=Opt::Absent, u0=None, refine=Opt::Absent, covariance=Opt::Absent, sigma_px=Opt::Absent, plane_tolerance=Opt::Absent))]
#[pyo3(
    text_signature = "(object_points, image_points, camera_matrix, dist_coeffs=None, *, homography='ho', u0=None, refine=False, covariance=False, sigma_px=None, plane_tolerance=0.001)"
)]
#[allow(clippy::too_many_arguments)]
pub fn solve(
    py: Python<'_>,
    object_points: &Bound<'_, PyAny>,
    image_points: &Bound<'_, PyAny>,
    camera_matrix: &Bound<'_, PyAny>,
    dist_coeffs: Option<&Bound<'_, PyAny>>,
    homography: Opt<'_>,
    u0: Option<&Bound<'_, PyAny>>,
    refine: Opt<'_>,
    covariance: Opt<'_>,
    sigma_px: Opt<'_>,
    plane_tolerance: Opt<'_>,
) -> PyResult<PySolution> {
    let model = points(object_points, "object_points", &[2, 3])?;
    let image = points(image_points, "image_points", &[2])?;
    let cam = camera_arg(camera_matrix, dist_coeffs)?;
    let opts = solve_options(&homography, u0, &refine, &plane_tolerance)?;
    let cov_opts = cov::request(&covariance, &sigma_px)?;
    if let Some(c) = &cov_opts {
        if model.n >= 4 && model.n == image.n {
            cov::check_dof(c, model.n)?;
        }
    }
    let long = model.n >= LONG_SOLVE_POINTS
        || opts.refine
        || !cam.distortion.is_zero()
        || cov_opts.is_some();
    let (s, cov) = maybe_detach(py, long, || {
        let s = planarpose::solve(model.model(), image.as_2d(), &cam, &opts)?;
        let cov = match &cov_opts {
            Some(c) => Some(cov::pair(
                &s,
                model.model(),
                observations(Some(&cam), &image),
                c,
            )?),
            None => None,
        };
        Ok((s, cov))
    })
    .map_err(err)?;
    Ok(PySolution {
        s,
        cov: cov.map(Box::new),
    })
}

/// :func:`solve` with (N, 2) undistorted normalised image points (``K⁻¹ [x, y, 1]``); RMS in
/// normalised image units.
#[pyfunction]
#[pyo3(signature = (object_points, normalized_points, *, homography=Opt::Absent, u0=None, refine=Opt::Absent, plane_tolerance=Opt::Absent))]
#[pyo3(
    text_signature = "(object_points, normalized_points, *, homography='ho', u0=None, refine=False, plane_tolerance=0.001)"
)]
pub fn solve_normalized(
    py: Python<'_>,
    object_points: &Bound<'_, PyAny>,
    normalized_points: &Bound<'_, PyAny>,
    homography: Opt<'_>,
    u0: Option<&Bound<'_, PyAny>>,
    refine: Opt<'_>,
    plane_tolerance: Opt<'_>,
) -> PyResult<PySolution> {
    let model = points(object_points, "object_points", &[2, 3])?;
    let image = points(normalized_points, "normalized_points", &[2])?;
    let opts = solve_options(&homography, u0, &refine, &plane_tolerance)?;
    let long = model.n >= LONG_SOLVE_POINTS || opts.refine;
    let s = maybe_detach(py, long, || {
        planarpose::solve_normalized(model.model(), image.as_2d(), &opts)
    })
    .map_err(err)?;
    Ok(PySolution::plain(s))
}

/// IPPE pose of a square marker from its 4 corners in pixels; both candidates, best first.
///
/// ``corners``: (4, 2) pixels (or ``detectMarkers``' (1, 4, 2)) in OpenCV's
/// SOLVEPNP_IPPE_SQUARE / ArUco order, the images of (−s/2, s/2, 0), (s/2, s/2, 0),
/// (s/2, −s/2, 0), (−s/2, −s/2, 0). ``side_length``: s > 0, in the units wanted for t.
/// ``camera_matrix``: (3, 3) K or a :class:`Camera`; ``dist_coeffs``: OpenCV coefficients or
/// None. ``refine``: refine both candidates on the reprojection error and re-sort them.
/// ``covariance``: each candidate's (6, 6) covariance over (rvec, t), as :func:`solve` gives
/// it; a square has 2 residual degrees of freedom, too few to estimate the noise, so
/// ``sigma_px`` (the corner noise, pixels) is required with it.
#[pyfunction]
#[pyo3(signature = (corners, side_length, camera_matrix, dist_coeffs=None, *, refine=Opt::Absent, covariance=Opt::Absent, sigma_px=Opt::Absent))]
#[pyo3(
    text_signature = "(corners, side_length, camera_matrix, dist_coeffs=None, *, refine=False, covariance=False, sigma_px=None)"
)]
#[allow(clippy::too_many_arguments)]
pub fn solve_square(
    py: Python<'_>,
    corners: &Bound<'_, PyAny>,
    side_length: &Bound<'_, PyAny>,
    camera_matrix: &Bound<'_, PyAny>,
    dist_coeffs: Option<&Bound<'_, PyAny>>,
    refine: Opt<'_>,
    covariance: Opt<'_>,
    sigma_px: Opt<'_>,
) -> PyResult<PySolution> {
    let c = corners4(corners, "corners")?;
    let side = side(side_length)?;
    let refine = refine.or(false, |o| flag(o, "refine"))?;
    let cov_opts = cov::request(&covariance, &sigma_px)?;
    if let Some(o) = &cov_opts {
        cov::check_dof(o, 4)?;
    }
    // The AR hot path: a Camera object is borrowed, not copied.
    let solve = |cam: &Camera| {
        // 0.2–0.5 µs of work with any lens model (4 corners): the GIL stays, its hand-over
        // would cost a sixth of the call; refinement or a covariance is long enough to release it.
        let long = refine || cov_opts.is_some();
        maybe_detach(py, long, || {
            let s = if refine {
                planarpose::solve::solve_square_refined(&c, side, cam)
            } else {
                planarpose::solve_square(&c, side, cam)
            }?;
            let cov = match &cov_opts {
                Some(o) => {
                    let object = planarpose::square_object_points(side);
                    let obs = planarpose::reprojection::Observations::Pixels {
                        camera: cam,
                        points: &c,
                    };
                    Some(Box::new(cov::pair(
                        &s,
                        ModelPoints::Spatial(&object),
                        obs,
                        o,
                    )?))
                }
                None => None,
            };
            Ok((s, cov))
        })
    };
    let (s, cov) = match camera_matrix.downcast::<crate::camera::PyCamera>() {
        Ok(pc) if dist_coeffs.is_none_or(|d| d.is_none()) => solve(&pc.get().camera),
        _ => solve(&camera_arg(camera_matrix, dist_coeffs)?),
    }
    .map_err(err)?;
    Ok(PySolution { s, cov })
}

/// :func:`solve_square` with (4, 2) corners in undistorted normalised coordinates.
#[pyfunction]
pub fn solve_square_normalized(
    corners: &Bound<'_, PyAny>,
    side_length: &Bound<'_, PyAny>,
) -> PyResult<PySolution> {
    let c = corners4(corners, "corners")?;
    let side = side(side_length)?;
    let s = planarpose::solve_square_normalized(&c, side).map_err(err)?;
    Ok(PySolution::plain(s))
}

fn refine_cost(obj: &Bound<'_, PyAny>) -> PyResult<RefineCost> {
    match text(obj, "cost")?.as_ref() {
        "reprojection" => Ok(RefineCost::Reprojection),
        "symmetric" => Ok(RefineCost::SymmetricTransfer),
        other => Err(bad(format!(
            "unknown cost {other:?}; expected \"reprojection\" or \"symmetric\""
        ))),
    }
}

/// Levenberg–Marquardt refinement of one pose (GEOMREF, the paper's §4.5) on a geometric cost.
///
/// ``object_points`` (N, 3) coplanar or (N, 2) on z = 0, N ≥ 3; ``image_points`` (N, 2) pixels
/// through ``camera`` (a :class:`Camera` or a (3, 3) K with ``dist_coeffs``), or normalised
/// coordinates when ``camera`` is None; the starting pose ``rotation`` ((3, 3) or a Rodrigues
/// vector) and ``t``. ``cost``: "reprojection" (maximum likelihood for image noise) or
/// "symmetric" (adds the back-projection error on the plane, scaled into image units, for noise
/// in the model too). Returns ``(Candidate, report)``: the refined pose with its RMS
/// reprojection error, and a dict with ``initial_cost`` and ``final_cost`` (sums of squares, in
/// ``cost_units``), ``iterations`` and ``converged``. The cost never rises.
/// ``plane_tolerance``: as in :func:`solve`.
#[pyfunction]
#[pyo3(signature = (object_points, image_points, camera, rotation, t, *, dist_coeffs=None, cost=Opt::Absent, max_iterations=Opt::Absent, plane_tolerance=Opt::Absent))]
#[pyo3(
    text_signature = "(object_points, image_points, camera, rotation, t, *, dist_coeffs=None, cost='reprojection', max_iterations=100, plane_tolerance=0.001)"
)]
#[allow(clippy::too_many_arguments)]
pub fn refine_pose<'py>(
    py: Python<'py>,
    object_points: &Bound<'py, PyAny>,
    image_points: &Bound<'py, PyAny>,
    camera: &Bound<'py, PyAny>,
    rotation: &Bound<'py, PyAny>,
    t: &Bound<'py, PyAny>,
    dist_coeffs: Option<&Bound<'py, PyAny>>,
    cost: Opt<'py>,
    max_iterations: Opt<'py>,
    plane_tolerance: Opt<'py>,
) -> PyResult<(PyCandidate, Bound<'py, PyDict>)> {
    let model: Points = points(object_points, "object_points", &[2, 3])?;
    let image = points(image_points, "image_points", &[2])?;
    let cam = if camera.is_none() {
        if dist_coeffs.is_some_and(|d| !d.is_none()) {
            return Err(bad("dist_coeffs given without a camera"));
        }
        None
    } else {
        Some(camera_arg(camera, dist_coeffs)?)
    };
    let pose = Pose::new(rotation_arg(rotation, "rotation")?, vector3(t, "t")?);
    let mut opts = RefineOptions::default();
    opts.cost = cost.or(RefineCost::Reprojection, refine_cost)?;
    opts.max_iterations = max_iterations.or(100, |o| iterations(o, "max_iterations"))?;
    opts.plane_tolerance = plane_tolerance_arg(&plane_tolerance, opts.plane_tolerance)?;
    let (refined, report) = py
        .detach(|| {
            let obs = observations(cam.as_ref(), &image);
            let (p, report) = planarpose::refine::refine_pose(&pose, model.model(), obs, &opts)?;
            let c = score(&p, model.model(), obs);
            check_finite(&c)?;
            Ok((c, report))
        })
        .map_err(err)?;
    if !(report.final_cost.is_finite() && report.initial_cost.is_finite()) {
        return Err(bad(
            "the starting pose puts an object point on the camera plane (z = 0): the cost is undefined there",
        ));
    }
    let d = PyDict::new(py);
    d.set_item("initial_cost", report.initial_cost)?;
    d.set_item("final_cost", report.final_cost)?;
    d.set_item(
        "cost_units",
        if cam.is_some() {
            "px^2"
        } else {
            "normalized^2"
        },
    )?;
    d.set_item("iterations", report.iterations)?;
    d.set_item("converged", report.converged)?;
    Ok((PyCandidate::plain(refined), d))
}
