//! `solve_ransac` and its result `RobustSolution`: the core's LO-MSAC + IPPE estimator
//! (`planarpose::robust`), inputs converted and copied by `convert`, run without the GIL.

use crate::camera::camera_arg;
use crate::convert::{bad, count, err, flag, iterations, points, real, shape_str, with_f64, Opt};
use crate::covariance as cov;
use crate::types::{candidates_iter, read_only, PyCandidate, PySolution};
use numpy::ndarray::Array1;
use numpy::IntoPyArray;
use planarpose::RansacOptions;
use pyo3::exceptions::PyIndexError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// The result of :func:`solve_ransac`: the two IPPE candidates of the final model (best first,
/// RMS in pixels over the inliers; a sequence of 2 Candidates like :class:`Solution`, whose
/// ``best``, ``ambiguity`` and ``to_dict()`` it shares), ``solution`` (the same as a
/// :class:`Solution`), ``inliers`` (N,) bool (read-only), ``num_inliers``, ``inlier_ratio``
/// (num_inliers / N) and ``iterations`` (minimal samples drawn).
#[pyclass(name = "RobustSolution", module = "planarpose", frozen, sequence)]
pub struct PyRobustSolution {
    solution: Py<PySolution>,
    inliers: Py<PyAny>,
    num_inliers: usize,
    inlier_ratio: f64,
    iterations: usize,
}

#[pymethods]
impl PyRobustSolution {
    fn __len__(&self) -> usize {
        2
    }

    fn __getitem__(&self, i: isize) -> PyResult<PyCandidate> {
        let k = if i < 0 { i + 2 } else { i };
        if !(0..2).contains(&k) {
            return Err(PyIndexError::new_err(
                "RobustSolution index out of range (it has 2 candidates)",
            ));
        }
        Ok(self.solution.get().candidate(k as usize))
    }

    /// ``best, alternative = result``: the two candidates, best first.
    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let solution = self.solution.get();
        candidates_iter(py, [solution.candidate(0), solution.candidate(1)])
    }

    /// The candidates of the final model as a :class:`Solution`.
    #[getter]
    fn solution(&self, py: Python<'_>) -> Py<PySolution> {
        self.solution.clone_ref(py)
    }

    /// The candidate with the lower RMS over the inliers.
    #[getter]
    fn best(&self) -> PyCandidate {
        self.solution.get().candidate(0)
    }

    /// RMS of the second candidate over RMS of the first, over the inliers (≥ 1).
    #[getter]
    fn ambiguity(&self) -> f64 {
        self.solution.get().s.ambiguity()
    }

    /// (N,) bool, read-only: correspondence i reprojects within the threshold under the best
    /// candidate.
    #[getter]
    fn inliers(&self, py: Python<'_>) -> Py<PyAny> {
        self.inliers.clone_ref(py)
    }

    /// Number of inliers.
    #[getter]
    fn num_inliers(&self) -> usize {
        self.num_inliers
    }

    /// num_inliers / N.
    #[getter]
    fn inlier_ratio(&self) -> f64 {
        self.inlier_ratio
    }

    /// Minimal samples drawn (samples degenerate in the model excepted): the count of the
    /// stopping rule.
    #[getter]
    fn iterations(&self) -> usize {
        self.iterations
    }

    /// A JSON-serialisable dict: the Solution's (candidates, ambiguity), num_inliers,
    /// inlier_ratio, iterations.
    #[allow(clippy::wrong_self_convention)]
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = self.solution.get().to_dict(py)?;
        d.set_item("num_inliers", self.num_inliers)?;
        d.set_item("inlier_ratio", self.inlier_ratio)?;
        d.set_item("iterations", self.iterations)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "RobustSolution(num_inliers={}, inlier_ratio={:.4}, iterations={}, ambiguity={:.6e},\n  best={})",
            self.num_inliers,
            self.inlier_ratio,
            self.iterations,
            self.solution.get().s.ambiguity(),
            self.best().__repr__()
        )
    }
}

/// Per-correspondence quality, (N,) or (N, 1).
fn quality(obj: &Bound<'_, PyAny>, n: usize) -> PyResult<Vec<f64>> {
    with_f64(obj, "quality", |shape, v| {
        if !(matches!(shape, [k] | [k, 1] if *k == n)) {
            return Err(bad(format!(
                "quality must have shape ({n},), one value per correspondence, got {}",
                shape_str(shape)
            )));
        }
        Ok(v.to_vec())
    })
}

/// Robust pose of a plane from correspondences with outliers: LO-MSAC around the 4-point
/// homography + IPPE minimal solver, in Rust without the GIL, deterministic for a seed.
///
/// ``object_points``: (N, 3) coplanar or (N, 2) on z = 0; ``image_points``: (N, 2) pixels, N ≥ 4
/// (OpenCV's (N, 1, k) too). ``camera_matrix``: (3, 3) K or a :class:`Camera`; ``dist_coeffs``:
/// OpenCV coefficients or None. ``threshold``: inlier threshold on the reprojection error,
/// pixels through the full camera model. ``confidence``: probability that an all-inlier
/// sample was drawn when the loop stops. ``max_iterations``: cap on the minimal samples.
/// ``seed``: the sampler's seed. ``quality``: (N,) per-correspondence quality, higher is better
/// (e.g. ``-distance`` of a descriptor match): samples are drawn from the best first (PROSAC).
/// ``refine``: refine both branches of the final model on the inliers (Tukey-weighted
/// reprojection error). ``min_inliers``: fewest inliers of a consensus (≥ 4).
/// ``covariance`` / ``sigma_px``: each candidate's (6, 6) covariance over (rvec, t) over the
/// inliers, as :func:`solve` gives it (σ estimated from the inliers' residuals when
/// ``sigma_px`` is None). Raises :class:`NoConsensusError` (a PlanarPoseError) when no model
/// has ``min_inliers`` inliers; image points that cannot be undistorted count as outliers.
/// ``plane_tolerance``: as in :func:`solve`.
#[pyfunction]
#[pyo3(signature = (object_points, image_points, camera_matrix, dist_coeffs=None, *, threshold=Opt::Absent, confidence=Opt::Absent, max_iterations=Opt::Absent, seed=Opt::Absent, quality=None, refine=Opt::Absent, min_inliers=Opt::Absent, covariance=Opt::Absent, sigma_px=Opt::Absent, plane_tolerance=Opt::Absent))]
#[pyo3(
    text_signature = "(object_points, image_points, camera_matrix, dist_coeffs=None, *, threshold=2.0, confidence=0.9999, max_iterations=10000, seed=0, quality=None, refine=True, min_inliers=5, covariance=False, sigma_px=None, plane_tolerance=0.001)"
)]
#[allow(clippy::too_many_arguments)]
pub fn solve_ransac(
    py: Python<'_>,
    object_points: &Bound<'_, PyAny>,
    image_points: &Bound<'_, PyAny>,
    camera_matrix: &Bound<'_, PyAny>,
    dist_coeffs: Option<&Bound<'_, PyAny>>,
    threshold: Opt<'_>,
    confidence: Opt<'_>,
    max_iterations: Opt<'_>,
    seed: Opt<'_>,
    quality: Option<&Bound<'_, PyAny>>,
    refine: Opt<'_>,
    min_inliers: Opt<'_>,
    covariance: Opt<'_>,
    sigma_px: Opt<'_>,
    plane_tolerance: Opt<'_>,
) -> PyResult<PyRobustSolution> {
    let model = points(object_points, "object_points", &[2, 3])?;
    let image = points(image_points, "image_points", &[2])?;
    let cam = camera_arg(camera_matrix, dist_coeffs)?;
    let q = match quality.filter(|q| !q.is_none()) {
        Some(q) => Some(self::quality(q, image.n)?),
        None => None,
    };
    let mut opts = match &q {
        Some(q) => RansacOptions::with_quality(q),
        None => RansacOptions::default(),
    };
    opts.threshold = threshold.or(opts.threshold, |o| real(o, "threshold"))?;
    opts.confidence = confidence.or(opts.confidence, |o| real(o, "confidence"))?;
    opts.max_iterations =
        max_iterations.or(opts.max_iterations, |o| iterations(o, "max_iterations"))?;
    opts.seed = seed.or(opts.seed, |o| count(o, "seed"))?;
    opts.refine = refine.or(opts.refine, |o| flag(o, "refine"))?;
    opts.plane_tolerance =
        crate::solve::plane_tolerance_arg(&plane_tolerance, opts.plane_tolerance)?;
    opts.min_inliers = min_inliers.or(opts.min_inliers, |o| {
        count(o, "min_inliers").map(|k| usize::try_from(k).unwrap_or(usize::MAX))
    })?;
    let cov_opts = cov::request(&covariance, &sigma_px)?;
    let (rs, c) = py
        .detach(|| {
            let rs = planarpose::solve_ransac(model.model(), image.as_2d(), &cam, &opts)?;
            let c = match &cov_opts {
                Some(o) => {
                    let c = rs.covariances(model.model(), image.as_2d(), &cam, o)?;
                    Some([c[0].covariance, c[1].covariance])
                }
                None => None,
            };
            Ok((rs, c))
        })
        .map_err(err)?;
    Ok(PyRobustSolution {
        solution: Py::new(
            py,
            PySolution {
                s: rs.solution,
                cov: c.map(Box::new),
            },
        )?,
        inliers: read_only(Array1::from(rs.inliers).into_pyarray(py)),
        num_inliers: rs.num_inliers,
        inlier_ratio: rs.inlier_ratio,
        iterations: rs.iterations,
    })
}
