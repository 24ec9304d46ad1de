//! The result and camera types: `Candidate`, `Solution`, `BatchSolution`, `Camera`.
//!
//! Results are built once in Rust and never re-derived in Python: a `BatchSolution` owns its
//! arrays (structure of arrays, read-only views for Python), and `solution(i)` reads them back.

use crate::convert::{
    bad, distortion, err, mat3_out, matrix3, points, row_major, text, vec3_out, Points,
};
use crate::geometry::rotation_arg;
use nalgebra::{Matrix3, Vector2, Vector3};
use numpy::ndarray::{Array1, Array2, Array3, Array4};
use numpy::npyffi::flags::NPY_ARRAY_WRITEABLE;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use planarpose::{Camera, Candidate, Error, Pose, Solution};
use pyo3::exceptions::PyIndexError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::hash::{Hash, Hasher};

// ---- Candidate ------------------------------------------------------------------------------

/// One pose hypothesis: ``X_cam = R @ X_obj + t``.
///
/// ``R`` (3, 3) proper rotation (det +1); ``t`` (3,) translation in object units; ``rvec`` (3,)
/// Rodrigues vector (radians, correct at 180°); ``rms`` RMS reprojection error
/// sqrt(mean_i |proj_i − obs_i|²) in pixels (normalised units for the ``*_normalized``
/// functions); ``in_front`` True when every object point has z > 0; ``T`` (4, 4).
#[pyclass(name = "Candidate", module = "planarpose", frozen)]
#[derive(Clone, Copy)]
pub struct PyCandidate {
    pub c: Candidate,
}

#[pymethods]
impl PyCandidate {
    /// (3, 3) rotation matrix (a new array on each access).
    #[getter(R)]
    fn r<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat3_out(py, &self.c.pose.r)
    }

    /// (3,) translation, in the units of the object points.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3_out(py, &self.c.pose.t)
    }

    /// (3,) Rodrigues rotation vector (axis × angle, radians), correct at 180°.
    #[getter]
    fn rvec<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3_out(py, &self.c.pose.rvec())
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
    fn homogeneous<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let (r, t) = (&self.c.pose.r, &self.c.pose.t);
        let mut m = Array2::<f64>::zeros((4, 4));
        for i in 0..3 {
            for j in 0..3 {
                m[(i, j)] = r[(i, j)];
            }
            m[(i, 3)] = t[i];
        }
        m[(3, 3)] = 1.0;
        m.into_pyarray(py)
    }

    /// A JSON-serialisable dict: R, t, rvec (lists), rms, in_front.
    // Python's spelling (`to_dict`), called on a borrowed pyclass.
    #[allow(clippy::wrong_self_convention)]
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let r = row_major(&self.c.pose.r);
        d.set_item("R", [&r[0..3], &r[3..6], &r[6..9]])?;
        d.set_item("t", self.c.pose.t.as_slice())?;
        d.set_item("rvec", self.c.pose.rvec().as_slice())?;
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

// ---- Solution -------------------------------------------------------------------------------

/// The two IPPE candidates, best (lowest RMS) first: a sequence of 2 Candidates, ``best``,
/// ``ambiguity`` = rms of the second / rms of the first (≥ 1; near 1 the data cannot tell the
/// two poses apart), ``to_dict()``.
#[pyclass(name = "Solution", module = "planarpose", frozen, sequence)]
pub struct PySolution {
    pub s: Solution,
}

#[pymethods]
impl PySolution {
    fn __len__(&self) -> usize {
        2
    }

    fn __getitem__(&self, i: isize) -> PyResult<PyCandidate> {
        let k = if i < 0 { i + 2 } else { i };
        if !(0..2).contains(&k) {
            return Err(PyIndexError::new_err(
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
        let [a, b] = self.s.candidates.map(|c| PyCandidate { c }.__repr__());
        format!(
            "Solution(ambiguity={:.6e},\n  best={a},\n  other={b})",
            self.s.ambiguity()
        )
    }
}

// ---- BatchSolution --------------------------------------------------------------------------

/// Results of a batch of M problems, both candidates each, best first, as arrays.
///
/// ``R`` (M, 2, 3, 3), ``t`` (M, 2, 3), ``rvec`` (M, 2, 3), ``rms`` (M, 2) pixels, ``in_front``
/// (M, 2), ``ambiguity`` (M,), ``ok`` (M,). A failed item has NaN poses and errors, ``ok``
/// False, ``in_front`` False and its error message in ``reasons`` (None for solved items).
/// The arrays are read-only views of the batch's own memory; ``solution(i)`` gives item i as
/// a :class:`Solution`.
#[pyclass(name = "BatchSolution", module = "planarpose", frozen)]
pub struct PyBatchSolution {
    m: usize,
    r: Py<PyAny>,
    t: Py<PyAny>,
    rvec: Py<PyAny>,
    rms: Py<PyAny>,
    in_front: Py<PyAny>,
    ok: Py<PyAny>,
    ambiguity: Py<PyAny>,
    failures: Vec<(usize, String)>,
    reasons: PyOnceLock<Py<PyList>>,
}

/// The batch's outputs as Rust buffers (structure of arrays), filled by `batch::run`.
pub struct BatchBuffers {
    pub r: Vec<f64>,
    pub t: Vec<f64>,
    pub rvec: Vec<f64>,
    pub rms: Vec<f64>,
    pub in_front: Vec<bool>,
    pub ok: Vec<bool>,
    pub ambiguity: Vec<f64>,
    pub failures: Vec<(usize, String)>,
}

fn read_only<'py, T: numpy::Element, D: numpy::ndarray::Dimension>(
    a: Bound<'py, numpy::PyArray<T, D>>,
) -> Py<PyAny> {
    // SAFETY: the array was just created and is referenced only here; clearing WRITEABLE is what
    // numpy's PyArray_CLEARFLAGS does.
    unsafe { (*a.as_untyped().as_array_ptr()).flags &= !NPY_ARRAY_WRITEABLE };
    a.into_any().unbind()
}

fn shaped<D: numpy::ndarray::Dimension, T>(
    shape: impl numpy::ndarray::ShapeBuilder<Dim = D>,
    v: Vec<T>,
) -> PyResult<numpy::ndarray::Array<T, D>> {
    numpy::ndarray::Array::from_shape_vec(shape, v)
        .map_err(|e| bad(format!("internal: batch output shape ({e})")))
}

impl PyBatchSolution {
    /// Wraps the buffers as numpy arrays without copying them.
    pub fn new(py: Python<'_>, m: usize, b: BatchBuffers) -> PyResult<Self> {
        Ok(PyBatchSolution {
            m,
            r: read_only(
                shaped::<_, f64>((m, 2, 3, 3), b.r).map(|a: Array4<f64>| a.into_pyarray(py))?,
            ),
            t: read_only(shaped((m, 2, 3), b.t).map(|a: Array3<f64>| a.into_pyarray(py))?),
            rvec: read_only(shaped((m, 2, 3), b.rvec).map(|a: Array3<f64>| a.into_pyarray(py))?),
            rms: read_only(shaped((m, 2), b.rms).map(|a: Array2<f64>| a.into_pyarray(py))?),
            in_front: read_only(
                shaped((m, 2), b.in_front).map(|a: Array2<bool>| a.into_pyarray(py))?,
            ),
            ok: read_only(Array1::from(b.ok).into_pyarray(py)),
            ambiguity: read_only(Array1::from(b.ambiguity).into_pyarray(py)),
            failures: b.failures,
            reasons: PyOnceLock::new(),
        })
    }

    fn reason(&self, i: usize) -> Option<&str> {
        self.failures
            .binary_search_by_key(&i, |(j, _)| *j)
            .ok()
            .map(|k| self.failures[k].1.as_str())
    }
}

#[pymethods]
impl PyBatchSolution {
    fn __len__(&self) -> usize {
        self.m
    }

    /// (M, 2, 3, 3) rotations, best candidate first.
    #[getter(R)]
    fn r(&self, py: Python<'_>) -> Py<PyAny> {
        self.r.clone_ref(py)
    }

    /// (M, 2, 3) translations, in the units of the object points.
    #[getter]
    fn t(&self, py: Python<'_>) -> Py<PyAny> {
        self.t.clone_ref(py)
    }

    /// (M, 2, 3) Rodrigues vectors (radians).
    #[getter]
    fn rvec(&self, py: Python<'_>) -> Py<PyAny> {
        self.rvec.clone_ref(py)
    }

    /// (M, 2) RMS reprojection errors, pixels (NaN for failed items).
    #[getter]
    fn rms(&self, py: Python<'_>) -> Py<PyAny> {
        self.rms.clone_ref(py)
    }

    /// (M, 2) True when every object point is in front of the camera.
    #[getter]
    fn in_front(&self, py: Python<'_>) -> Py<PyAny> {
        self.in_front.clone_ref(py)
    }

    /// (M,) True for solved items.
    #[getter]
    fn ok(&self, py: Python<'_>) -> Py<PyAny> {
        self.ok.clone_ref(py)
    }

    /// (M,) rms of the second candidate over rms of the first (≥ 1; NaN for failed items).
    #[getter]
    fn ambiguity(&self, py: Python<'_>) -> Py<PyAny> {
        self.ambiguity.clone_ref(py)
    }

    /// M entries: None for solved items, the error message for failed ones.
    #[getter]
    fn reasons(&self, py: Python<'_>) -> PyResult<Py<PyList>> {
        self.reasons
            .get_or_try_init(py, || {
                let list = PyList::new(py, (0..self.m).map(|i| self.reason(i)))?;
                Ok::<_, PyErr>(list.unbind())
            })
            .map(|l| l.clone_ref(py))
    }

    /// Item ``i`` as a Solution (negative indices count from the end); a failed item raises
    /// PlanarPoseError with its reason.
    fn solution(&self, py: Python<'_>, i: isize) -> PyResult<PySolution> {
        let k = if i < 0 { i + self.m as isize } else { i };
        if !(0..self.m as isize).contains(&k) {
            return Err(PyIndexError::new_err(format!(
                "BatchSolution index {i} out of range (it has {} items)",
                self.m
            )));
        }
        let k = k as usize;
        if let Some(why) = self.reason(k) {
            return Err(bad(why));
        }
        let r = self
            .r
            .bind(py)
            .downcast::<numpy::PyArray4<f64>>()?
            .readonly();
        let t = self
            .t
            .bind(py)
            .downcast::<numpy::PyArray3<f64>>()?
            .readonly();
        let rms = self.rms.bind(py).downcast::<PyArray2<f64>>()?.readonly();
        let inf = self
            .in_front
            .bind(py)
            .downcast::<PyArray2<bool>>()?
            .readonly();
        let (r, t, rms, inf) = (r.as_array(), t.as_array(), rms.as_array(), inf.as_array());
        let candidate = |j: usize| Candidate {
            pose: Pose::new(
                Matrix3::from_fn(|a, b| r[(k, j, a, b)]),
                Vector3::new(t[(k, j, 0)], t[(k, j, 1)], t[(k, j, 2)]),
            ),
            rms: rms[(k, j)],
            in_front: inf[(k, j)],
        };
        Ok(PySolution {
            s: Solution {
                candidates: [candidate(0), candidate(1)],
            },
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "BatchSolution(M={}, failed={})",
            self.m,
            self.failures.len()
        )
    }
}

// ---- Camera ---------------------------------------------------------------------------------

/// Which projection model a camera uses (OpenCV's pinhole + radial-tangential-thin-prism-tilt
/// model today; a fisheye model slots in here).
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
enum Model {
    OpenCv,
}

impl Model {
    const NAMES: &'static str = "\"opencv\"";

    fn from_name(name: &str) -> PyResult<Model> {
        match name {
            "opencv" => Ok(Model::OpenCv),
            other => Err(bad(format!(
                "unknown camera model {other:?}; this build supports {}",
                Model::NAMES
            ))),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Model::OpenCv => "opencv",
        }
    }
}

/// A calibrated camera, validated once and reusable across calls: intrinsic matrix ``K``,
/// distortion model and coefficients, optional image size.
///
/// ``Camera(K, dist=None, *, image_size=None, model="opencv")``: ``K`` (3, 3) upper-triangular
/// intrinsics in pixels (skew honoured), ``dist`` OpenCV's 4, 5, 8, 12 or 14 coefficients (or
/// None), ``image_size`` (width, height) in pixels or None. Pass it as ``camera_matrix`` to any
/// planarpose function (with ``dist_coeffs`` None). Immutable, hashable and picklable.
#[pyclass(name = "Camera", module = "planarpose", frozen)]
pub struct PyCamera {
    pub camera: Camera,
    dist_len: usize,
    model: Model,
    image_size: Option<(u64, u64)>,
}

fn image_size_arg(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<(u64, u64)>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    let msg = || "image_size must be (width, height), two positive integers";
    let items: Vec<Bound<'_, PyAny>> = match obj.try_iter() {
        Ok(it) => it.collect::<PyResult<_>>().map_err(|_| bad(msg()))?,
        Err(_) => return Err(bad(msg())),
    };
    if items.len() != 2 {
        return Err(bad(msg()));
    }
    let w = crate::convert::count(&items[0], "image_size width")?;
    let h = crate::convert::count(&items[1], "image_size height")?;
    if w == 0 || h == 0 {
        return Err(bad(msg()));
    }
    Ok(Some((w, h)))
}

/// Runs `f` without the GIL when the work is long enough to be worth the hand-over (~1 µs).
pub fn maybe_detach<T: Send>(py: Python<'_>, long: bool, f: impl FnOnce() -> T + Send) -> T {
    if long {
        py.detach(f)
    } else {
        f()
    }
}

/// Applies `f` to each 2D point, into an (N, 2) array; `f` returns None for a point it cannot map.
fn map_points<'py>(
    py: Python<'py>,
    pts: &Points,
    long: bool,
    f: impl Fn(usize, Vector2<f64>) -> Result<Vector2<f64>, Error> + Sync,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let out: Result<Vec<f64>, Error> = maybe_detach(py, long, || {
        let mut out = Vec::with_capacity(pts.n * 2);
        for (i, p) in pts.data.as_chunks::<2>().0.iter().enumerate() {
            let q = f(i, Vector2::new(p[0], p[1]))?;
            out.extend_from_slice(&[q.x, q.y]);
        }
        Ok(out)
    });
    Ok(shaped((pts.n, 2), out.map_err(err)?)?.into_pyarray(py))
}

fn check_finite_in(what: &'static str, i: usize, p: &[f64]) -> Result<(), Error> {
    if p.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(Error::NonFinite { what, index: i })
    }
}

fn finite_out(what: &str, i: usize, p: Vector2<f64>) -> Result<Vector2<f64>, Error> {
    if p.x.is_finite() && p.y.is_finite() {
        Ok(p)
    } else {
        Err(Error::InvalidOption(format!(
            "{what}[{i}] maps outside the range of float64 (its projection is not finite)"
        )))
    }
}

impl PyCamera {
    fn distorted(&self) -> bool {
        !self.camera.distortion.is_zero()
    }

    /// Pixels of camera-frame points, refusing points on the camera plane.
    fn project_camera_points(
        &self,
        xs: &[[f64; 3]],
        what: &'static str,
    ) -> Result<Vec<f64>, Error> {
        let mut out = Vec::with_capacity(xs.len() * 2);
        for (i, x) in xs.iter().enumerate() {
            check_finite_in(what, i, x)?;
            if x[2] == 0.0 {
                return Err(Error::InvalidOption(format!(
                    "{what}[{i}] is on the camera plane (z = 0): it has no projection"
                )));
            }
            let p = finite_out(
                what,
                i,
                self.camera.project(&Vector3::new(x[0], x[1], x[2])),
            )?;
            out.extend_from_slice(&[p.x, p.y]);
        }
        Ok(out)
    }
}

#[pymethods]
impl PyCamera {
    #[new]
    #[pyo3(signature = (K, dist=None, *, image_size=None, model=None))]
    #[pyo3(text_signature = "(K, dist=None, *, image_size=None, model='opencv')")]
    #[allow(non_snake_case)]
    fn py_new(
        K: &Bound<'_, PyAny>,
        dist: Option<&Bound<'_, PyAny>>,
        image_size: Option<&Bound<'_, PyAny>>,
        model: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let model = match model.filter(|m| !m.is_none()) {
            Some(m) => Model::from_name(&text(m, "model")?)?,
            None => Model::OpenCv,
        };
        let k = matrix3(K, "K")?;
        let (d, n) = distortion(dist, "dist")?;
        let camera = Camera::new(k, &d[..n]).map_err(err)?;
        Ok(PyCamera {
            camera,
            dist_len: n,
            model,
            image_size: image_size_arg(image_size)?,
        })
    }

    /// (3, 3) intrinsic matrix, pixels.
    #[getter(K)]
    fn k<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat3_out(py, &self.camera.k)
    }

    /// The distortion coefficients as given (OpenCV's order; empty when there are none).
    #[getter]
    fn dist<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.camera.distortion.coefficients()[..self.dist_len])
    }

    /// The projection model's name: "opencv".
    #[getter]
    fn model(&self) -> &'static str {
        self.model.name()
    }

    /// (width, height) in pixels, or None.
    #[getter]
    fn image_size(&self) -> Option<(u64, u64)> {
        self.image_size
    }

    /// (N, 2) pixels → (N, 2) undistorted normalised coordinates (``K⁻¹``, then the inverse of
    /// the distortion model).
    fn normalize<'py>(
        &self,
        py: Python<'py>,
        pixels: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let pts = points(pixels, "pixels", &[2])?;
        let long = pts.n >= 64 || (self.distorted() && pts.n >= 4);
        map_points(py, &pts, long, |i, p| {
            check_finite_in("pixels", i, p.as_slice())?;
            self.camera.normalize(p, i)
        })
    }

    /// (N, 3) points in camera coordinates → (N, 2) pixels, through the distortion model.
    fn project<'py>(
        &self,
        py: Python<'py>,
        points_cam: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let pts = points(points_cam, "points_cam", &[3])?;
        let long = pts.n >= 64 || (self.distorted() && pts.n >= 16);
        let out = maybe_detach(py, long, || {
            self.project_camera_points(pts.as_3d(), "points_cam")
        })
        .map_err(err)?;
        Ok(shaped((pts.n, 2), out)?.into_pyarray(py))
    }

    /// (N, 2) undistorted normalised coordinates → (N, 2) distorted normalised coordinates.
    fn distort<'py>(
        &self,
        py: Python<'py>,
        normalized: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let pts = points(normalized, "normalized", &[2])?;
        map_points(py, &pts, pts.n >= 64, |i, p| {
            check_finite_in("normalized", i, p.as_slice())?;
            finite_out("normalized", i, self.camera.distortion.distort(p))
        })
    }

    /// (N, 2) distorted normalised coordinates → (N, 2) undistorted ones (the inverse of
    /// :meth:`distort`, iterated until the forward model reproduces the input to rounding).
    fn undistort<'py>(
        &self,
        py: Python<'py>,
        distorted: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let pts = points(distorted, "distorted", &[2])?;
        let long = pts.n >= 64 || (self.distorted() && pts.n >= 4);
        map_points(py, &pts, long, |i, p| {
            check_finite_in("distorted", i, p.as_slice())?;
            if self.distorted() {
                self.camera.distortion.undistort(p, i)
            } else {
                Ok(p)
            }
        })
    }

    /// Pixels (N, 2) of object points (N, 3) (or (N, 2) on z = 0) under the pose ``(R, t)``
    /// (``R`` a (3, 3) rotation or a Rodrigues vector), like ``cv2.projectPoints``.
    #[pyo3(signature = (object_points, rotation, t))]
    fn project_points<'py>(
        &self,
        py: Python<'py>,
        object_points: &Bound<'py, PyAny>,
        rotation: &Bound<'py, PyAny>,
        t: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let pts = points(object_points, "object_points", &[2, 3])?;
        let pose = Pose::new(
            rotation_arg(rotation, "rotation")?,
            crate::convert::vector3(t, "t")?,
        );
        if !pose.t.iter().all(|x| x.is_finite()) {
            return Err(err(Error::NonFinite {
                what: "t",
                index: 0,
            }));
        }
        let model = pts.model();
        let xs: Vec<[f64; 3]> = (0..pts.n)
            .map(|i| {
                let x = pose.transform(&model.point(i));
                [x.x, x.y, x.z]
            })
            .collect();
        let long = pts.n >= 64 || (self.distorted() && pts.n >= 16);
        let out = maybe_detach(py, long, || {
            self.project_camera_points(&xs, "object_points")
        })
        .map_err(err)?;
        Ok(shaped((pts.n, 2), out)?.into_pyarray(py))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        match other.downcast::<PyCamera>() {
            Ok(o) => {
                let o = o.get();
                self.camera == o.camera && self.model == o.model && self.image_size == o.image_size
            }
            Err(_) => false,
        }
    }

    fn __hash__(&self) -> u64 {
        let mut h = std::collections::hash_map::DefaultHasher::new();
        for v in row_major(&self.camera.k)
            .iter()
            .chain(self.camera.distortion.coefficients().iter())
        {
            // +0.0 and -0.0 compare equal, so they must hash alike.
            (if *v == 0.0 { 0.0f64 } else { *v }).to_bits().hash(&mut h);
        }
        self.model.hash(&mut h);
        self.image_size.hash(&mut h);
        h.finish()
    }

    /// Pickling: the constructor's arguments.
    fn __getnewargs_ex__<'py>(
        &self,
        py: Python<'py>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
        let args = PyTuple::new(py, [self.k(py).into_any(), self.dist(py).into_any()])?;
        let kwargs = PyDict::new(py);
        kwargs.set_item("image_size", self.image_size)?;
        kwargs.set_item("model", self.model.name())?;
        Ok((args, kwargs))
    }

    fn __repr__(&self) -> String {
        let k = row_major(&self.camera.k);
        let fmt = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:?}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let size = match self.image_size {
            Some((w, h)) => format!("({w}, {h})"),
            None => "None".into(),
        };
        format!(
            "Camera(K=[[{}], [{}], [{}]], dist=[{}], image_size={size}, model='{}')",
            fmt(&k[0..3]),
            fmt(&k[3..6]),
            fmt(&k[6..9]),
            fmt(&self.camera.distortion.coefficients()[..self.dist_len]),
            self.model.name()
        )
    }
}

/// The camera of a call: a `planarpose.Camera` passed as `camera_matrix` (then `dist_coeffs`
/// must be None), or K and distortion coefficients validated here.
pub fn camera_arg(
    camera_matrix: &Bound<'_, PyAny>,
    dist_coeffs: Option<&Bound<'_, PyAny>>,
) -> PyResult<Camera> {
    if let Ok(c) = camera_matrix.downcast::<PyCamera>() {
        if dist_coeffs.is_some_and(|d| !d.is_none()) {
            return Err(bad(
                "dist_coeffs must be None when camera_matrix is a planarpose.Camera (the Camera holds its distortion)",
            ));
        }
        return Ok(c.get().camera);
    }
    if camera_matrix.is_none() {
        return Err(bad(
            "camera_matrix must be a (3, 3) intrinsic matrix or a planarpose.Camera, got None",
        ));
    }
    let k = matrix3(camera_matrix, "camera_matrix")?;
    let (d, n) = distortion(dist_coeffs, "dist_coeffs")?;
    Camera::new(k, &d[..n]).map_err(err)
}
