//! Python bindings of planarpose: array conversion, validation and GIL release only.
//!
//! The public Python API lives in `python/planarpose/__init__.py`, which normalises user input
//! (dtype, contiguity, shapes) and wraps these raw functions' arrays into Solution/Candidate
//! objects. Every function here re-validates shapes so that no input can panic across the FFI.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use numpy::{
    PyArray1, PyArray2, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods,
};
use planarpose::homography::HomographyMethod;
use planarpose::methods::{self, Method, MethodOptions};
use planarpose::plane::DEFAULT_PLANE_TOLERANCE;
use planarpose::reprojection::Observations;
use planarpose::{Camera, Candidate, Error, ModelPoints, SolveOptions};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use rayon::prelude::*;

create_exception!(
    _planarpose,
    PlanarPoseError,
    PyValueError,
    "Bad input to planarpose (the message names it), or a pose that cannot be computed."
);

fn err(e: Error) -> PyErr {
    PlanarPoseError::new_err(e.to_string())
}

fn bad(msg: String) -> PyErr {
    PlanarPoseError::new_err(msg)
}

/// Batches at least this large are split over threads.
const PARALLEL_BATCH: usize = 256;

/// A contiguous float64 view, or a clear error naming the argument.
fn contiguous<'a>(a: &'a PyReadonlyArrayDyn<'_, f64>, name: &str) -> PyResult<&'a [f64]> {
    a.as_slice()
        .map_err(|_| bad(format!("{name} must be a C-contiguous float64 array")))
}

fn shape_str(s: &[usize]) -> String {
    format!(
        "({})",
        s.iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    )
}

/// `(N, 2)` points.
fn points2<'a>(a: &'a PyReadonlyArrayDyn<'_, f64>, name: &str) -> PyResult<&'a [[f64; 2]]> {
    let s = a.shape();
    if s.len() != 2 || s[1] != 2 {
        return Err(bad(format!(
            "{name} must have shape (N, 2), got {}",
            shape_str(s)
        )));
    }
    Ok(contiguous(a, name)?.as_chunks::<2>().0)
}

/// `(N, 2)` or `(N, 3)` model points.
fn model_points<'a>(a: &'a PyReadonlyArrayDyn<'_, f64>, name: &str) -> PyResult<ModelPoints<'a>> {
    let s = a.shape();
    if s.len() != 2 || !(s[1] == 2 || s[1] == 3) {
        return Err(bad(format!(
            "{name} must have shape (N, 3) or (N, 2), got {}",
            shape_str(s)
        )));
    }
    let flat = contiguous(a, name)?;
    Ok(if s[1] == 2 {
        ModelPoints::Planar(flat.as_chunks::<2>().0)
    } else {
        ModelPoints::Spatial(flat.as_chunks::<3>().0)
    })
}

/// Copies a small array's values (row-major), whatever its strides; N is the expected size.
fn small_copy<const N: usize>(a: &Bound<'_, PyArrayDyn<f64>>, name: &str) -> PyResult<[f64; N]> {
    if a.len() != N {
        return Err(bad(format!("{name} must have {N} values, got {}", a.len())));
    }
    let mut out = [0.0; N];
    // SAFETY: the GIL is held for the whole copy and no Rust reference to the array escapes, so
    // no other Rust code can alias it mutably; this skips numpy's per-call borrow bookkeeping.
    let view = unsafe { a.as_array() };
    for (o, v) in out.iter_mut().zip(view.iter()) {
        *o = *v;
    }
    Ok(out)
}

fn camera(
    k: &Bound<'_, PyArrayDyn<f64>>,
    dist: Option<&Bound<'_, PyArrayDyn<f64>>>,
) -> PyResult<Camera> {
    let s = k.shape();
    if s != [3, 3] {
        return Err(bad(format!(
            "camera_matrix must have shape (3, 3), got {}",
            shape_str(s)
        )));
    }
    let kv = small_copy::<9>(k, "camera_matrix")?;
    let m = Matrix3::from_row_slice(&kv);
    let mut d = [0.0f64; 14];
    let n = match dist {
        Some(a) => {
            let n = a.len();
            if n > 14 {
                return Err(err(Error::InvalidDistortion { len: n }));
            }
            // SAFETY: as in small_copy.
            for (o, v) in d.iter_mut().zip(unsafe { a.as_array() }.iter()) {
                *o = *v;
            }
            n
        }
        None => 0,
    };
    Camera::new(m, &d[..n]).map_err(err)
}

fn homography_method(name: &str) -> PyResult<HomographyMethod> {
    HomographyMethod::from_name(name).map_err(err)
}

/// Values per candidate in the packed output: R (9, row-major), t (3), rvec (3), rms, in_front.
const PACK: usize = 17;

fn packed<'py>(py: Python<'py>, data: Vec<f64>, lead: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    let mut shape = lead.to_vec();
    shape.push(PACK);
    Ok(PyArray1::from_vec(py, data).reshape(shape)?.into_any())
}

fn solution_out(s: &planarpose::Solution) -> PySolution {
    PySolution { s: *s }
}

/// One pose hypothesis: `X_cam = R @ X_obj + t` (see the Python docs for the fields).
#[pyclass(name = "Candidate", module = "planarpose", frozen)]
#[derive(Clone, Copy)]
struct PyCandidate {
    c: Candidate,
}

fn mat3<'py>(py: Python<'py>, m: &Matrix3<f64>) -> PyResult<Bound<'py, PyArray2<f64>>> {
    PyArray1::from_vec(py, (0..9).map(|k| m[(k / 3, k % 3)]).collect()).reshape([3, 3])
}

#[pymethods]
impl PyCandidate {
    /// (3, 3) rotation matrix (a new array on each access).
    #[getter(R)]
    fn r<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        mat3(py, &self.c.pose.r)
    }

    /// (3,) translation, in the units of the object points.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.c.pose.t.as_slice())
    }

    /// (3,) Rodrigues rotation vector (axis × angle, radians), correct at 180°.
    #[getter]
    fn rvec<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, self.c.pose.rvec().as_slice())
    }

    /// RMS reprojection error: sqrt(mean_i |proj_i − obs_i|²), pixels for pixel input.
    #[getter]
    fn rms(&self) -> f64 {
        self.c.rms
    }

    /// True when every object point is in front of the camera (z > 0).
    #[getter]
    fn in_front(&self) -> bool {
        self.c.in_front
    }

    /// (4, 4) homogeneous object-to-camera transform.
    #[getter(T)]
    fn homogeneous<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (r, t) = (&self.c.pose.r, &self.c.pose.t);
        let mut v = vec![0.0; 16];
        for i in 0..3 {
            for j in 0..3 {
                v[4 * i + j] = r[(i, j)];
            }
            v[4 * i + 3] = t[i];
        }
        v[15] = 1.0;
        PyArray1::from_vec(py, v).reshape([4, 4])
    }

    /// A JSON-serialisable dict: R, t, rvec (lists), rms, in_front.
    // Python's spelling (`to_dict`), called on a borrowed pyclass.
    #[allow(clippy::wrong_self_convention)]
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let r = &self.c.pose.r;
        let rows: Vec<Vec<f64>> = (0..3)
            .map(|i| (0..3).map(|j| r[(i, j)]).collect())
            .collect();
        d.set_item("R", rows)?;
        d.set_item("t", self.c.pose.t.as_slice().to_vec())?;
        d.set_item("rvec", self.c.pose.rvec().as_slice().to_vec())?;
        d.set_item("rms", self.c.rms)?;
        d.set_item("in_front", self.c.in_front)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let (r, t) = (self.c.pose.rvec(), self.c.pose.t);
        format!(
            "Candidate(rvec=[{:.6}, {:.6}, {:.6}], t=[{:.6}, {:.6}, {:.6}], rms={:.6e}, in_front={})",
            r.x,
            r.y,
            r.z,
            t.x,
            t.y,
            t.z,
            self.c.rms,
            if self.c.in_front { "True" } else { "False" }
        )
    }
}

/// The two IPPE candidates, best (lowest RMS) first.
#[pyclass(name = "Solution", module = "planarpose", frozen, sequence)]
struct PySolution {
    s: planarpose::Solution,
}

#[pymethods]
impl PySolution {
    fn __len__(&self) -> usize {
        2
    }

    fn __getitem__(&self, i: isize) -> PyResult<PyCandidate> {
        let k = if i < 0 { i + 2 } else { i };
        if !(0..2).contains(&k) {
            return Err(pyo3::exceptions::PyIndexError::new_err(
                "Solution index out of range (it has 2 candidates)",
            ));
        }
        Ok(PyCandidate {
            c: self.s.candidates[k as usize],
        })
    }

    /// The candidate with the lower RMS.
    #[getter]
    fn best(&self) -> PyCandidate {
        PyCandidate {
            c: self.s.candidates[0],
        }
    }

    /// RMS of the second candidate over RMS of the first (≥ 1; near 1: ambiguous).
    #[getter]
    fn ambiguity(&self) -> f64 {
        self.s.ambiguity()
    }

    /// A JSON-serialisable dict: candidates (best first) and ambiguity.
    // Python's spelling (`to_dict`), called on a borrowed pyclass.
    #[allow(clippy::wrong_self_convention)]
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let list = PyList::empty(py);
        for c in &self.s.candidates {
            list.append(PyCandidate { c: *c }.to_dict(py)?)?;
        }
        d.set_item("candidates", list)?;
        d.set_item("ambiguity", self.s.ambiguity())?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Solution(ambiguity={:.6e},\n  best={},\n  other={})",
            self.s.ambiguity(),
            PyCandidate {
                c: self.s.candidates[0]
            }
            .__repr__(),
            PyCandidate {
                c: self.s.candidates[1]
            }
            .__repr__()
        )
    }
}

fn solve_options(
    homography: &str,
    u0: Option<PyReadonlyArrayDyn<'_, f64>>,
    refine: bool,
) -> PyResult<SolveOptions> {
    let u0 = match u0 {
        Some(a) => {
            let v: Vec<f64> = a.as_array().iter().copied().collect();
            match v.as_slice() {
                [x, y] => Some(Vector3::new(*x, *y, 0.0)),
                [x, y, z] => Some(Vector3::new(*x, *y, *z)),
                _ => {
                    return Err(bad(format!(
                        "u0 must have 2 or 3 coordinates, got {}",
                        v.len()
                    )))
                }
            }
        }
        None => None,
    };
    Ok(SolveOptions {
        homography: homography_method(homography)?,
        u0,
        refine,
        ..SolveOptions::default()
    })
}

/// Raw IPPE on pixels. Returns the packed (2, 17) candidates, best first.
#[pyfunction]
#[pyo3(signature = (object_points, image_points, camera_matrix, dist_coeffs=None, homography="ho", u0=None, refine=false))]
#[allow(clippy::too_many_arguments)]
fn solve<'py>(
    py: Python<'py>,
    object_points: PyReadonlyArrayDyn<'py, f64>,
    image_points: PyReadonlyArrayDyn<'py, f64>,
    camera_matrix: &Bound<'py, PyArrayDyn<f64>>,
    dist_coeffs: Option<&Bound<'py, PyArrayDyn<f64>>>,
    homography: &str,
    u0: Option<PyReadonlyArrayDyn<'py, f64>>,
    refine: bool,
) -> PyResult<PySolution> {
    let model = model_points(&object_points, "object_points")?;
    let image = points2(&image_points, "image_points")?;
    let cam = camera(camera_matrix, dist_coeffs)?;
    let opts = solve_options(homography, u0, refine)?;
    let s = py
        .detach(|| planarpose::solve(model, image, &cam, &opts))
        .map_err(err)?;
    Ok(solution_out(&s))
}

/// Raw IPPE on normalised coordinates (RMS in normalised units).
#[pyfunction]
#[pyo3(signature = (object_points, normalized_points, homography="ho", u0=None, refine=false))]
fn solve_normalized<'py>(
    py: Python<'py>,
    object_points: PyReadonlyArrayDyn<'py, f64>,
    normalized_points: PyReadonlyArrayDyn<'py, f64>,
    homography: &str,
    u0: Option<PyReadonlyArrayDyn<'py, f64>>,
    refine: bool,
) -> PyResult<PySolution> {
    let model = model_points(&object_points, "object_points")?;
    let image = points2(&normalized_points, "normalized_points")?;
    let opts = solve_options(homography, u0, refine)?;
    let s = py
        .detach(|| planarpose::solve_normalized(model, image, &opts))
        .map_err(err)?;
    Ok(solution_out(&s))
}

/// The 4 corners, copied out while the GIL is held (8 values: no borrow tracking needed).
fn corners4(a: &Bound<'_, PyArrayDyn<f64>>) -> PyResult<[[f64; 2]; 4]> {
    let s = a.shape();
    if s != [4, 2] {
        return Err(bad(format!(
            "corners must have shape (4, 2), got {}",
            shape_str(s)
        )));
    }
    let v = small_copy::<8>(a, "corners")?;
    Ok([[v[0], v[1]], [v[2], v[3]], [v[4], v[5]], [v[6], v[7]]])
}

/// Raw square-marker IPPE on pixels.
#[pyfunction]
#[pyo3(signature = (corners, side_length, camera_matrix, dist_coeffs=None, refine=false))]
fn solve_square<'py>(
    _py: Python<'py>,
    corners: &Bound<'py, PyArrayDyn<f64>>,
    side_length: f64,
    camera_matrix: &Bound<'py, PyArrayDyn<f64>>,
    dist_coeffs: Option<&Bound<'py, PyArrayDyn<f64>>>,
    refine: bool,
) -> PyResult<PySolution> {
    let c = corners4(corners)?;
    let cam = camera(camera_matrix, dist_coeffs)?;
    // ~100 ns of work: releasing the GIL would cost more than it frees.
    let s = if refine {
        planarpose::solve::solve_square_refined(&c, side_length, &cam)
    } else {
        planarpose::solve_square(&c, side_length, &cam)
    }
    .map_err(err)?;
    Ok(solution_out(&s))
}

/// Raw square-marker IPPE on normalised coordinates.
#[pyfunction]
fn solve_square_normalized<'py>(
    _py: Python<'py>,
    corners: &Bound<'py, PyArrayDyn<f64>>,
    side_length: f64,
) -> PyResult<PySolution> {
    let c = corners4(corners)?;
    let s = planarpose::solve_square_normalized(&c, side_length).map_err(err)?;
    Ok(solution_out(&s))
}

/// Writes one candidate into a `PACK`-long slice.
fn pack_slice(out: &mut [f64], c: &Candidate) {
    let r = &c.pose.r;
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = r[(i, j)];
        }
    }
    out[9..12].copy_from_slice(c.pose.t.as_slice());
    out[12..15].copy_from_slice(c.pose.rvec().as_slice());
    out[15] = c.rms;
    out[16] = if c.in_front { 1.0 } else { 0.0 };
}

/// One item's output slots: index, packed candidates, ok flag, error.
type BatchSlot<'a> = (
    usize,
    ((&'a mut [f64], &'a mut bool), &'a mut Option<Box<Error>>),
);

/// Runs `f(i)` for each item (in parallel for large batches); returns the packed (M, 2, 17)
/// candidates (NaN for failed items), `ok` (M,), and the failures as (indices, messages).
fn run_batch<'py, F>(py: Python<'py>, m: usize, f: F) -> PyResult<Bound<'py, PyTuple>>
where
    F: Fn(usize) -> planarpose::Result<planarpose::Solution> + Sync,
{
    let mut data = vec![0.0f64; m * 2 * PACK];
    let mut ok = vec![false; m];
    // Boxed: a pointer-sized slot per item (None is null) instead of a whole Error.
    let mut errors: Vec<Option<Box<Error>>> = Vec::new();
    errors.resize_with(m, || None);
    let one = |(i, ((chunk, ok), e)): BatchSlot<'_>| match f(i) {
        Ok(s) => {
            pack_slice(&mut chunk[..PACK], &s.candidates[0]);
            pack_slice(&mut chunk[PACK..], &s.candidates[1]);
            *ok = true;
        }
        Err(x) => {
            chunk.fill(f64::NAN);
            chunk[PACK - 1] = 0.0;
            chunk[2 * PACK - 1] = 0.0;
            *e = Some(Box::new(x));
        }
    };
    py.detach(|| {
        if m >= PARALLEL_BATCH {
            data.par_chunks_mut(2 * PACK)
                .zip(ok.par_iter_mut())
                .zip(errors.par_iter_mut())
                .enumerate()
                .with_min_len(256)
                .for_each(one);
        } else {
            data.chunks_mut(2 * PACK)
                .zip(ok.iter_mut())
                .zip(errors.iter_mut())
                .enumerate()
                .for_each(&one);
        }
    });
    let failed: Vec<usize> = errors
        .iter()
        .enumerate()
        .filter_map(|(i, e)| e.as_ref().map(|_| i))
        .collect();
    let messages: Vec<String> = errors.iter().flatten().map(|e| e.to_string()).collect();
    let packed = packed(py, data, &[m, 2])?;
    let ok = PyArray1::from_vec(py, ok).into_any();
    let failed = PyArray1::from_vec(py, failed).into_any();
    let messages = PyList::new(py, messages)?.into_any();
    PyTuple::new(py, [packed, ok, failed, messages])
}

/// Raw batch IPPE. object_points (M,N,2|3) or shared (N,2|3); image_points (M,N,2).
/// Returns (packed (M,2,17), ok (M,), reasons).
#[pyfunction]
#[pyo3(signature = (object_points, image_points, camera_matrix, dist_coeffs=None, homography="ho"))]
fn solve_batch<'py>(
    py: Python<'py>,
    object_points: PyReadonlyArrayDyn<'py, f64>,
    image_points: PyReadonlyArrayDyn<'py, f64>,
    camera_matrix: &Bound<'py, PyArrayDyn<f64>>,
    dist_coeffs: Option<&Bound<'py, PyArrayDyn<f64>>>,
    homography: &str,
) -> PyResult<Bound<'py, PyTuple>> {
    let cam = camera(camera_matrix, dist_coeffs)?;
    let opts = SolveOptions {
        homography: homography_method(homography)?,
        ..SolveOptions::default()
    };
    let is = image_points.shape();
    if is.len() != 3 || is[2] != 2 {
        return Err(bad(format!(
            "image_points must have shape (M, N, 2), got {}",
            shape_str(is)
        )));
    }
    let (m, n) = (is[0], is[1]);
    let os = object_points.shape().to_vec();
    let shared = os.len() == 2;
    let ok_shape = (shared && os[0] == n && (os[1] == 2 || os[1] == 3))
        || (os.len() == 3 && os[0] == m && os[1] == n && (os[2] == 2 || os[2] == 3));
    if !ok_shape {
        return Err(bad(format!(
            "object_points must have shape (M, N, 3|2) or (N, 3|2) matching image_points {}, got {}",
            shape_str(is),
            shape_str(&os)
        )));
    }
    let dim = os[os.len() - 1];
    let obj = contiguous(&object_points, "object_points")?;
    let img = contiguous(&image_points, "image_points")?;
    let stride = if shared { 0 } else { n * dim };
    run_batch(py, m, |i| {
        let o = &obj[i * stride..i * stride + n * dim];
        let model = if dim == 2 {
            ModelPoints::Planar(o.as_chunks::<2>().0)
        } else {
            ModelPoints::Spatial(o.as_chunks::<3>().0)
        };
        planarpose::solve(
            model,
            img[i * n * 2..(i + 1) * n * 2].as_chunks::<2>().0,
            &cam,
            &opts,
        )
    })
}

/// Raw batch square-marker IPPE. corners (M,4,2).
#[pyfunction]
#[pyo3(signature = (corners, side_length, camera_matrix, dist_coeffs=None))]
fn solve_square_batch<'py>(
    py: Python<'py>,
    corners: PyReadonlyArrayDyn<'py, f64>,
    side_length: f64,
    camera_matrix: &Bound<'py, PyArrayDyn<f64>>,
    dist_coeffs: Option<&Bound<'py, PyArrayDyn<f64>>>,
) -> PyResult<Bound<'py, PyTuple>> {
    let cam = camera(camera_matrix, dist_coeffs)?;
    let s = corners.shape();
    if s.len() != 3 || s[1] != 4 || s[2] != 2 {
        return Err(bad(format!(
            "corners must have shape (M, 4, 2), got {}",
            shape_str(s)
        )));
    }
    let m = s[0];
    let quads = contiguous(&corners, "corners")?.as_chunks::<8>().0;
    run_batch(py, m, |i| {
        let v = &quads[i];
        let c = [[v[0], v[1]], [v[2], v[3]], [v[4], v[5]], [v[6], v[7]]];
        planarpose::solve_square(&c, side_length, &cam)
    })
}

/// Algorithm 1: (gamma, R1, R2).
#[pyfunction]
fn ippe<'py>(
    py: Python<'py>,
    v: PyReadonlyArrayDyn<'py, f64>,
    jacobian: PyReadonlyArrayDyn<'py, f64>,
) -> PyResult<Bound<'py, PyTuple>> {
    if v.shape() != [2] {
        return Err(bad(format!(
            "v must have shape (2,), got {}",
            shape_str(v.shape())
        )));
    }
    if jacobian.shape() != [2, 2] {
        return Err(bad(format!(
            "J must have shape (2, 2), got {}",
            shape_str(jacobian.shape())
        )));
    }
    let va = v.as_array();
    let ja = jacobian.as_array();
    let r = planarpose::ippe(
        &Vector2::new(va[[0]], va[[1]]),
        &Matrix2::new(ja[[0, 0]], ja[[0, 1]], ja[[1, 0]], ja[[1, 1]]),
    )
    .map_err(err)?;
    let mat = |m: &Matrix3<f64>| -> PyResult<Bound<'py, PyArray2<f64>>> {
        PyArray1::from_vec(py, (0..9).map(|k| m[(k / 3, k % 3)]).collect()).reshape([3, 3])
    };
    PyTuple::new(
        py,
        [
            r.gamma.into_pyobject(py)?.into_any(),
            mat(&r.r1)?.into_any(),
            mat(&r.r2)?.into_any(),
        ],
    )
}

/// Homography from model points (N,2|3 coplanar) to image points (N,2), H[2,2] = 1, in the
/// user's coordinates (the canonical frame is undone for 2D input; 3D input returns the
/// homography of the plane's canonical 2D coordinates composed back where it is well defined).
#[pyfunction]
#[pyo3(signature = (model_points, image_points, method="ho"))]
fn homography<'py>(
    py: Python<'py>,
    model_points: PyReadonlyArrayDyn<'py, f64>,
    image_points: PyReadonlyArrayDyn<'py, f64>,
    method: &str,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let s = model_points.shape();
    if s.len() != 2 || s[1] != 2 {
        return Err(bad(format!(
            "model_points must have shape (N, 2), got {}",
            shape_str(s)
        )));
    }
    let u: Vec<Vector2<f64>> = points2(&model_points, "model_points")?
        .iter()
        .map(|p| Vector2::new(p[0], p[1]))
        .collect();
    let q: Vec<Vector2<f64>> = points2(&image_points, "image_points")?
        .iter()
        .map(|p| Vector2::new(p[0], p[1]))
        .collect();
    for (what, pts) in [("model_points", &u), ("image_points", &q)] {
        if let Some(index) = pts
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(err(Error::NonFinite { what, index }));
        }
    }
    let h = planarpose::homography::estimate(homography_method(method)?, &u, &q).map_err(err)?;
    PyArray1::from_vec(py, (0..9).map(|k| h[(k / 3, k % 3)]).collect()).reshape([3, 3])
}

/// Every registered pose method as a list of dicts.
#[pyfunction]
fn methods_info<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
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

/// Raw `estimate`: any method, candidates best first as (R (k,3,3), t, rvec, rms, in_front).
#[pyfunction]
#[pyo3(signature = (method, object_points, image_points, camera_matrix=None, dist_coeffs=None, homography="ho", seed=0, max_iterations=100, u0=None))]
#[allow(clippy::too_many_arguments)]
fn estimate<'py>(
    py: Python<'py>,
    method: &str,
    object_points: PyReadonlyArrayDyn<'py, f64>,
    image_points: PyReadonlyArrayDyn<'py, f64>,
    camera_matrix: Option<Bound<'py, PyArrayDyn<f64>>>,
    dist_coeffs: Option<Bound<'py, PyArrayDyn<f64>>>,
    homography: &str,
    seed: u64,
    max_iterations: usize,
    u0: Option<PyReadonlyArrayDyn<'py, f64>>,
) -> PyResult<Vec<PyCandidate>> {
    let method = Method::from_name(method).map_err(err)?;
    let model = model_points(&object_points, "object_points")?;
    let image = points2(&image_points, "image_points")?;
    let u0 = solve_options("ho", u0, false)?.u0;
    let opts = MethodOptions {
        homography: homography_method(homography)?,
        seed,
        max_iterations,
        plane_tolerance: DEFAULT_PLANE_TOLERANCE,
        u0,
    };
    let cam = match &camera_matrix {
        Some(k) => Some(camera(k, dist_coeffs.as_ref())?),
        None => {
            if dist_coeffs.is_some() {
                return Err(bad("dist_coeffs given without camera_matrix".into()));
            }
            None
        }
    };
    let cands = py
        .detach(|| {
            let obs = match &cam {
                Some(c) => Observations::Pixels {
                    camera: c,
                    points: image,
                },
                None => Observations::Normalized(image),
            };
            methods::estimate(method, model, obs, &opts)
        })
        .map_err(err)?;
    Ok(cands.into_iter().map(|c| PyCandidate { c }).collect())
}

/// P3P (Gao et al. 2003): every pose mapping 3 object points (3, 3) onto the rays through 3
/// normalised image points (3, 2). Returns a list of 0 to 4 Candidates, unscored (rms = NaN).
#[pyfunction]
fn p3p(
    object_points: PyReadonlyArrayDyn<'_, f64>,
    normalized_points: PyReadonlyArrayDyn<'_, f64>,
) -> PyResult<Vec<PyCandidate>> {
    if object_points.shape() != [3, 3] {
        return Err(bad(format!(
            "object_points must have shape (3, 3), got {}",
            shape_str(object_points.shape())
        )));
    }
    let q = points2(&normalized_points, "normalized_points")?;
    if q.len() != 3 {
        return Err(bad(format!(
            "normalized_points must have shape (3, 2), got ({}, 2)",
            q.len()
        )));
    }
    let o = contiguous(&object_points, "object_points")?;
    let model = [0, 1, 2].map(|i| Vector3::new(o[3 * i], o[3 * i + 1], o[3 * i + 2]));
    let bearings = [0, 1, 2].map(|i| Vector3::new(q[i][0], q[i][1], 1.0));
    Ok(planarpose::methods::p3p::p3p(model, bearings)
        .into_iter()
        .map(|pose| PyCandidate {
            c: Candidate {
                pose,
                rms: f64::NAN,
                in_front: true,
            },
        })
        .collect())
}

/// A Solution from one packed batch row (2, 17), so batch items are the same type as
/// `solve`'s results.
#[pyfunction]
fn solution_from_packed(packed: PyReadonlyArrayDyn<'_, f64>) -> PyResult<PySolution> {
    if packed.shape() != [2, PACK] {
        return Err(bad(format!(
            "packed must have shape (2, {PACK}), got {}",
            shape_str(packed.shape())
        )));
    }
    let v = contiguous(&packed, "packed")?;
    let candidate = |row: &[f64]| Candidate {
        pose: planarpose::Pose::new(
            Matrix3::from_row_slice(&row[..9]),
            Vector3::new(row[9], row[10], row[11]),
        ),
        rms: row[15],
        in_front: row[16] != 0.0,
    };
    Ok(PySolution {
        s: planarpose::Solution {
            candidates: [candidate(&v[..PACK]), candidate(&v[PACK..])],
            // The packed batch row does not carry it (yet): see the core's report.
            plane_deviation: 0.0,
        },
    })
}

#[pymodule]
fn _planarpose(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("PlanarPoseError", m.py().get_type::<PlanarPoseError>())?;
    m.add_class::<PyCandidate>()?;
    m.add_class::<PySolution>()?;
    m.add_function(wrap_pyfunction!(solve, m)?)?;
    m.add_function(wrap_pyfunction!(solve_normalized, m)?)?;
    m.add_function(wrap_pyfunction!(solve_square, m)?)?;
    m.add_function(wrap_pyfunction!(solve_square_normalized, m)?)?;
    m.add_function(wrap_pyfunction!(solve_batch, m)?)?;
    m.add_function(wrap_pyfunction!(solve_square_batch, m)?)?;
    m.add_function(wrap_pyfunction!(ippe, m)?)?;
    m.add_function(wrap_pyfunction!(homography, m)?)?;
    m.add_function(wrap_pyfunction!(methods_info, m)?)?;
    m.add_function(wrap_pyfunction!(estimate, m)?)?;
    m.add_function(wrap_pyfunction!(p3p, m)?)?;
    m.add_function(wrap_pyfunction!(solution_from_packed, m)?)?;
    Ok(())
}
