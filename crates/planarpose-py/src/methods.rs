//! The method family and its parts: `estimate` (any registered method), `methods`,
//! `homography`, `ippe` (Algorithm 1) and the raw minimal solver `p3p`.

use crate::camera::camera_arg;
use crate::convert::{
    bad, count, err, homography_method, iterations, mat3_out, matrix3, observations, points, real,
    shape_str, text, u0, with_f64, Opt,
};
use crate::types::PyCandidate;
use nalgebra::{Matrix2, Vector2, Vector3};
use numpy::PyArray2;
use planarpose::methods::{
    estimate as estimate_method, p3p::p3p as p3p_poses, Method, MethodOptions,
};
use planarpose::reprojection::{check_finite, score, Observations};
use planarpose::{Error, ModelPoints};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

/// The options `estimate` understands.
const ESTIMATE_OPTIONS: [&str; 7] = [
    "covariance",
    "homography",
    "max_iterations",
    "plane_tolerance",
    "seed",
    "sigma_px",
    "u0",
];

/// Runs any pose method of the family (see :func:`methods`); candidates best first.
///
/// ``method``: a name from ``methods()``, e.g. "ippe", "epnp", "rpnp", "rpp_sp".
/// ``object_points``: (N, 3) coplanar or (N, 2) on z = 0. ``image_points``: (N, 2) pixels when
/// ``camera_matrix`` (a (3, 3) K or a :class:`Camera`) is given, else normalised coordinates.
/// Options: ``homography`` (estimator of the homography-based methods), ``seed`` (methods that
/// sample), ``max_iterations`` (iterative methods), ``u0`` (IPPE's expansion point),
/// ``plane_tolerance`` (accepted deviation of (N, 3) points from their plane, as in :func:`solve`),
/// ``covariance`` / ``sigma_px`` (each candidate's (6, 6) covariance over (rvec, t), centred on
/// it, as :func:`solve` gives it; the other branch is folded in when the method returns
/// exactly two candidates; ``sigma_px`` in pixels, or normalised units without a camera).
/// Unknown options are errors.
#[pyfunction]
#[pyo3(signature = (method, object_points, image_points, camera_matrix=None, dist_coeffs=None, **options))]
pub fn estimate(
    py: Python<'_>,
    method: &Bound<'_, PyAny>,
    object_points: &Bound<'_, PyAny>,
    image_points: &Bound<'_, PyAny>,
    camera_matrix: Option<&Bound<'_, PyAny>>,
    dist_coeffs: Option<&Bound<'_, PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<Vec<PyCandidate>> {
    let method = Method::from_name(&text(method, "method")?).map_err(err)?;
    let mut opts = MethodOptions::default();
    let (mut covariance, mut sigma_px) = (Opt::Absent, Opt::Absent);
    if let Some(options) = options {
        let mut unknown: Vec<String> = Vec::new();
        for (k, v) in options.iter() {
            let key: String = k.extract()?;
            match key.as_str() {
                "homography" => opts.homography = homography_method(&v)?,
                "seed" => opts.seed = count(&v, "seed")?,
                "max_iterations" => opts.max_iterations = iterations(&v, "max_iterations")?,
                "u0" => opts.u0 = u0(Some(&v))?,
                "plane_tolerance" => opts.plane_tolerance = real(&v, "plane_tolerance")?,
                "covariance" => covariance = Opt::Given(v),
                "sigma_px" => sigma_px = Opt::Given(v),
                _ => unknown.push(key),
            }
        }
        if !unknown.is_empty() {
            unknown.sort();
            return Err(bad(format!(
                "unknown option(s) {unknown:?}; expected some of {ESTIMATE_OPTIONS:?}"
            )));
        }
    }
    let model = points(object_points, "object_points", &[2, 3])?;
    let image = points(image_points, "image_points", &[2])?;
    let cam = match camera_matrix.filter(|k| !k.is_none()) {
        Some(k) => Some(camera_arg(k, dist_coeffs)?),
        None if dist_coeffs.is_some_and(|d| !d.is_none()) => {
            return Err(bad("dist_coeffs given without camera_matrix"));
        }
        None => None,
    };
    let cov_opts = crate::covariance::request(&covariance, &sigma_px)?;
    if let Some(c) = &cov_opts {
        if model.n >= 4 && model.n == image.n {
            crate::covariance::check_dof(c, model.n)?;
        }
    }
    py.detach(|| {
        let obs = observations(cam.as_ref(), &image);
        let cands = estimate_method(method, model.model(), obs, &opts)?;
        let Some(c) = &cov_opts else {
            return Ok(cands.into_iter().map(PyCandidate::plain).collect());
        };
        if let [a, b] = cands[..] {
            // `cov::pair` reads only the candidates (their poses and residuals over the user's
            // points), never the plane deviation, so the pair is wrapped without it.
            let s = planarpose::Solution {
                candidates: [a, b],
                plane_deviation: 0.0,
            };
            let [ca, cb] = crate::covariance::pair(&s, model.model(), obs, c)?;
            return Ok(vec![
                PyCandidate {
                    c: a,
                    cov: Some(Box::new(ca)),
                },
                PyCandidate {
                    c: b,
                    cov: Some(Box::new(cb)),
                },
            ]);
        }
        cands
            .into_iter()
            .map(|k| {
                let pc = planarpose::covariance::candidate_covariance(&k, model.model(), obs, c)?;
                Ok(PyCandidate {
                    c: k,
                    cov: Some(Box::new(pc.covariance)),
                })
            })
            .collect()
    })
    .map_err(err)
}

/// Every pose method of this build: dicts with ``name``, ``min_points``, ``max_solutions``,
/// ``exact`` (recovers the pose to rounding from noise-free data) and ``citation``.
#[pyfunction(name = "methods")]
pub fn method_list<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for m in Method::ALL {
        let i = m.info();
        let d = PyDict::new(py);
        d.set_item("name", i.name)?;
        d.set_item("min_points", i.min_points)?;
        d.set_item("max_solutions", i.max_solutions)?;
        d.set_item("exact", i.exact)?;
        d.set_item("citation", i.citation)?;
        list.append(d)?;
    }
    Ok(list)
}

/// (3, 3) homography ``H`` with ``H[2, 2] = 1`` mapping (N, 2) model points to (N, 2) image
/// points (any units; pass normalised coordinates for IPPE).
///
/// ``method``: "ho" (Harker & O'Leary, default), "dlt" (normalised DLT), "taubin", "mlgn"
/// (maximum likelihood, Gauss–Newton), "stgn" (symmetric transfer, Gauss–Newton), or
/// "four_point" (exact, N = 4).
#[pyfunction]
#[pyo3(signature = (model_points, image_points, method=Opt::Absent))]
#[pyo3(text_signature = "(model_points, image_points, method='ho')")]
pub fn homography<'py>(
    py: Python<'py>,
    model_points: &Bound<'py, PyAny>,
    image_points: &Bound<'py, PyAny>,
    method: Opt<'py>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let method = method.or(planarpose::HomographyMethod::HarkerOLeary, |m| {
        planarpose::HomographyMethod::from_name(&text(m, "method")?).map_err(err)
    })?;
    let (u, q) = plane_correspondences(model_points, image_points)?;
    let h = py
        .detach(|| planarpose::homography::estimate(method, &u, &q))
        .map_err(err)?;
    if !h.iter().all(|x| x.is_finite()) {
        return Err(err(Error::DegenerateHomography));
    }
    Ok(mat3_out(py, &h))
}

type Points2 = Vec<Vector2<f64>>;

/// (N, 2) model and image points as vectors, as many of each and every coordinate finite (else
/// the error names the argument and the index, or both counts).
fn plane_correspondences(
    model_points: &Bound<'_, PyAny>,
    image_points: &Bound<'_, PyAny>,
) -> PyResult<(Points2, Points2)> {
    let u = points(model_points, "model_points", &[2])?;
    let q = points(image_points, "image_points", &[2])?;
    let vecs = |p: &[[f64; 2]]| {
        p.iter()
            .map(|p| Vector2::new(p[0], p[1]))
            .collect::<Vec<_>>()
    };
    let (u, q) = (vecs(u.as_2d()), vecs(q.as_2d()));
    for (what, pts) in [("model_points", &u), ("image_points", &q)] {
        if let Some(index) = pts
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(err(Error::NonFinite { what, index }));
        }
    }
    if u.len() != q.len() {
        return Err(err(Error::CountMismatch {
            object: u.len(),
            image: q.len(),
        }));
    }
    Ok((u, q))
}

/// Sum over points of the squared transfer error ``|pi(H @ [u, 1]) - q|^2`` of a (3, 3)
/// homography from (N, 2) model points to (N, 2) image points (image units squared; infinite
/// when a point maps to infinity): the cost the "mlgn" estimator minimises.
#[pyfunction]
#[allow(non_snake_case)]
pub fn homography_transfer_error<'py>(
    H: &Bound<'py, PyAny>,
    model_points: &Bound<'py, PyAny>,
    image_points: &Bound<'py, PyAny>,
) -> PyResult<f64> {
    let h = matrix3(H, "H")?;
    let (u, q) = plane_correspondences(model_points, image_points)?;
    Ok(planarpose::homography::ml_gauss_newton::transfer_error(
        &h, &u, &q,
    ))
}

/// The least-squares affine map of (N, 2) model points onto (N, 2) image points, N ≥ 3:
/// ``(A, sse)`` with ``A`` (2, 3) such that ``image ≈ A @ [u, 1]`` and ``sse`` the sum of squared
/// residuals (image units squared): the maximum-likelihood affine fit and its cost, as the
/// affine-camera methods and the paper's Eq. 38 use it.
#[pyfunction]
pub fn affine_fit<'py>(
    py: Python<'py>,
    model_points: &Bound<'py, PyAny>,
    image_points: &Bound<'py, PyAny>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, f64)> {
    let (u, q) = plane_correspondences(model_points, image_points)?;
    let (a, sse) = planarpose::methods::ippe_affine::affine_fit_residual(&u, &q).map_err(err)?;
    let rows: Vec<Vec<f64>> = (0..2)
        .map(|r| (0..3).map(|c| a[(r, c)]).collect())
        .collect();
    Ok((numpy::PyArray2::from_vec2(py, &rows)?, sse))
}

/// Algorithm 1 of the paper: ``(gamma, R1, R2)`` from ``v`` (2,) and ``J`` (2, 2).
///
/// ``v`` is the image (normalised coordinates) of the point where the local transform is
/// taken, ``J`` the 2×2 Jacobian of the model-to-image transform there. ``gamma`` > 0 is the
/// inverse depth of that point; ``R1`` and ``R2`` are the two rotations (``R2`` is ``R1``
/// reflected about the plane whose normal is the line of sight through ``v``).
#[pyfunction]
#[allow(non_snake_case)]
pub fn ippe<'py>(
    py: Python<'py>,
    v: &Bound<'py, PyAny>,
    J: &Bound<'py, PyAny>,
) -> PyResult<Bound<'py, PyTuple>> {
    let v = with_f64(v, "v", |s, x| match s {
        [2] | [2, 1] | [1, 2] => Ok(Vector2::new(x[0], x[1])),
        _ => Err(bad(format!("v must have shape (2,), got {}", shape_str(s)))),
    })?;
    let j = with_f64(J, "J", |s, x| match s {
        [2, 2] => Ok(Matrix2::new(x[0], x[1], x[2], x[3])),
        _ => Err(bad(format!(
            "J must have shape (2, 2), got {}",
            shape_str(s)
        ))),
    })?;
    let r = planarpose::ippe(&v, &j).map_err(err)?;
    PyTuple::new(
        py,
        [
            r.gamma.into_pyobject(py)?.into_any(),
            mat3_out(py, &r.r1).into_any(),
            mat3_out(py, &r.r2).into_any(),
        ],
    )
}

/// P3P (Gao, Hou, Tang & Cheng, PAMI 2003): every pose (0 to 4) that puts 3 object points
/// (3, 3) on the rays through 3 undistorted normalised image points (3, 2).
///
/// Each Candidate's ``rms`` is its reprojection error on the three points (normalised units;
/// ≈ 0 for every root, since three points cannot tell the roots apart) and ``in_front`` its
/// cheirality. Degenerate input (collinear object points, non-finite values) gives [].
#[pyfunction]
pub fn p3p(
    object_points: &Bound<'_, PyAny>,
    normalized_points: &Bound<'_, PyAny>,
) -> PyResult<Vec<PyCandidate>> {
    let o = points(object_points, "object_points", &[3])?;
    let q = points(normalized_points, "normalized_points", &[2])?;
    if o.n != 3 || q.n != 3 {
        return Err(bad(format!(
            "p3p needs exactly 3 object points (3, 3) and 3 image points (3, 2), got {} and {}",
            o.n, q.n
        )));
    }
    let (o3, q2) = (o.as_3d(), q.as_2d());
    let model = [0, 1, 2].map(|i| Vector3::new(o3[i][0], o3[i][1], o3[i][2]));
    let bearings = [0, 1, 2].map(|i| Vector3::new(q2[i][0], q2[i][1], 1.0));
    let mut out = Vec::new();
    for pose in p3p_poses(model, bearings) {
        let c = score(
            &pose,
            ModelPoints::Spatial(o3),
            Observations::Normalized(q2),
        );
        if check_finite(&c).is_ok() {
            out.push(PyCandidate::plain(c));
        }
    }
    Ok(out)
}
