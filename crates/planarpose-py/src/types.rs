//! The result types: `Candidate`, `Solution`, `BatchSolution` (the `Camera` is in `camera.rs`).
//!
//! Results are built once in Rust and never re-derived in Python: a `BatchSolution` owns its
//! arrays (structure of arrays, read-only views for Python), and `solution(i)` reads them back.

use crate::convert::{bad, mat3_out, mat6_out, row_major, vec3_out};
use nalgebra::{Matrix3, Matrix6, Vector3};
use numpy::ndarray::{Array1, Array2, Array3, Array4};
use numpy::npyffi::flags::NPY_ARRAY_WRITEABLE;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use planarpose::{Candidate, Pose, Solution};
use pyo3::exceptions::PyIndexError;
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyList, PyTuple};

/// An iterator over two candidates (the ``__iter__`` of `Solution` and `RobustSolution`).
pub fn candidates_iter(py: Python<'_>, candidates: [PyCandidate; 2]) -> PyResult<Bound<'_, PyAny>> {
    PyTuple::new(py, candidates)?
        .into_any()
        .try_iter()
        .map(|it| it.into_any())
}

// ---- Candidate ------------------------------------------------------------------------------

/// One pose hypothesis: ``X_cam = R @ X_obj + t``.
///
/// ``R`` (3, 3) proper rotation (det +1); ``t`` (3,) translation in object units; ``rvec`` (3,)
/// Rodrigues vector (radians, correct at 180°); ``rms`` RMS reprojection error
/// sqrt(mean_i |proj_i − obs_i|²) in pixels (normalised units for the ``*_normalized``
/// functions); ``in_front`` True when every object point has z > 0; ``T`` (4, 4);
/// ``covariance`` (6, 6) over (rvec, t) when the solve was asked for it (``covariance=True``),
/// else None; ``covariance_ros()`` the same in ROS's PoseWithCovariance layout.
#[pyclass(name = "Candidate", module = "planarpose", frozen)]
#[derive(Clone)]
pub struct PyCandidate {
    pub c: Candidate,
    /// Covariance over (rvec, t), when requested (boxed: the pyclass stays small for the
    /// common case without one).
    pub cov: Option<Box<Matrix6<f64>>>,
}

impl PyCandidate {
    /// A candidate without a covariance.
    pub fn plain(c: Candidate) -> Self {
        PyCandidate { c, cov: None }
    }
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

    /// (6, 6) first-order covariance over (rvec, t) — radians² in the rotation block, the
    /// object units² in the translation block — centred on this candidate's pose; None unless
    /// the solve had ``covariance=True``.
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        self.cov.as_ref().map(|m| mat6_out(py, m))
    }

    /// This pose and its covariance in ROS's ``geometry_msgs/PoseWithCovariance`` layout.
    ///
    /// A dict: ``position`` (3,) = t; ``orientation`` (4,) the unit quaternion (x, y, z, w) of R,
    /// w ≥ 0; ``rpy`` (3,) roll, pitch, yaw in radians, the fixed-axis angles of
    /// R = Rz(yaw)·Ry(pitch)·Rx(roll) (tf2's RPY); ``covariance`` (6, 6) over
    /// (x, y, z, roll, pitch, yaw), first order (``.ravel()`` is the message's row-major
    /// float64[36]). The pose is the object's frame in the camera's optical frame (x right,
    /// y down, z forward). Raises PlanarPoseError without a covariance, or at pitch ±90°.
    fn covariance_ros<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let cov = self.cov.as_ref().ok_or_else(|| {
            bad("this candidate has no covariance: solve with covariance=True (and sigma_px=... for a square marker)")
        })?;
        let ros = planarpose::covariance::to_ros(&self.c.pose, cov).map_err(crate::convert::err)?;
        let d = PyDict::new(py);
        d.set_item("position", PyArray1::from_slice(py, &ros.position))?;
        d.set_item("orientation", PyArray1::from_slice(py, &ros.orientation))?;
        d.set_item("rpy", PyArray1::from_slice(py, &ros.rpy))?;
        d.set_item(
            "covariance",
            mat6_out(py, &Matrix6::from_row_slice(&ros.covariance)),
        )?;
        Ok(d)
    }

    /// A JSON-serialisable dict: R, t, rvec (lists), rms, in_front, and covariance (6 lists of
    /// 6, over (rvec, t)) when there is one.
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
        if let Some(m) = &self.cov {
            let rows: Vec<Vec<f64>> = (0..6)
                .map(|i| (0..6).map(|j| m[(i, j)]).collect())
                .collect();
            d.set_item("covariance", rows)?;
        }
        Ok(d)
    }

    pub(crate) fn __repr__(&self) -> String {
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
/// two poses apart), ``plane_deviation`` (of the object points from their plane, relative to
/// their spread), ``to_dict()``. With ``covariance=True`` each candidate carries its
/// ``covariance``.
#[pyclass(name = "Solution", module = "planarpose", frozen, sequence)]
pub struct PySolution {
    pub s: Solution,
    /// Both candidates' covariances, when requested (boxed: a solution without them stays
    /// small, which the AR hot path measures).
    pub cov: Option<Box<[Matrix6<f64>; 2]>>,
}

impl PySolution {
    /// A solution without covariances.
    pub fn plain(s: Solution) -> Self {
        PySolution { s, cov: None }
    }

    pub fn candidate(&self, k: usize) -> PyCandidate {
        PyCandidate {
            c: self.s.candidates[k],
            cov: self.cov.as_ref().map(|c| Box::new(c[k])),
        }
    }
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
        Ok(self.candidate(k as usize))
    }

    /// ``best, alternative = solution``: the two candidates, best first (an ``__iter__`` of its
    /// own, so that type checkers see a Solution as iterable, as it is through ``__getitem__``).
    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        candidates_iter(py, [self.candidate(0), self.candidate(1)])
    }

    /// The candidate with the lower RMS.
    #[getter]
    fn best(&self) -> PyCandidate {
        self.candidate(0)
    }

    /// RMS of the second candidate over RMS of the first (≥ 1; near 1: ambiguous).
    #[getter]
    fn ambiguity(&self) -> f64 {
        self.s.ambiguity()
    }

    /// Largest distance of the (N, 3) object points from the plane fitted to them, relative to
    /// their RMS in-plane spread (0 for (N, 2) points and points exactly on a plane); at most
    /// the ``plane_tolerance`` of the solve.
    #[getter]
    fn plane_deviation(&self) -> f64 {
        self.s.plane_deviation
    }

    /// A JSON-serialisable dict: candidates (best first), ambiguity and plane_deviation.
    #[allow(clippy::wrong_self_convention)]
    pub(crate) fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let list = PyList::empty(py);
        for k in 0..2 {
            list.append(self.candidate(k).to_dict(py)?)?;
        }
        d.set_item("candidates", list)?;
        d.set_item("ambiguity", self.s.ambiguity())?;
        d.set_item("plane_deviation", self.s.plane_deviation)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let [a, b] = self.s.candidates.map(|c| PyCandidate::plain(c).__repr__());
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
/// (M, 2), ``ambiguity`` (M,), ``plane_deviation`` (M,), ``ok`` (M,). A failed item has NaN poses and errors, ``ok``
/// False, ``in_front`` False and its error message in ``reasons`` (None for solved items).
/// With ``covariance=True``, ``covariance`` (M, 2, 6, 6) over (rvec, t) per candidate (NaN for
/// failed items; None when not requested).
/// The arrays are read-only views of the batch's own memory; ``solution(i)`` gives item i as
/// a :class:`Solution`.
#[pyclass(name = "BatchSolution", module = "planarpose", frozen)]
pub struct PyBatchSolution {
    m: usize,
    r: Py<PyAny>,
    t: Py<PyAny>,
    /// Computed from `r` on first access (two arctangents per item, ~40 % of a square batch's
    /// output cost when every caller paid it).
    rvec: PyOnceLock<Py<PyAny>>,
    rms: Py<PyAny>,
    in_front: Py<PyAny>,
    ok: Py<PyAny>,
    ambiguity: Py<PyAny>,
    plane_deviation: Py<PyAny>,
    covariance: Option<Py<PyAny>>,
    failures: Vec<(usize, String)>,
    reasons: PyOnceLock<Py<PyList>>,
}

/// The batch's outputs as Rust buffers (structure of arrays), filled by `batch::run`.
pub struct BatchBuffers {
    pub r: Vec<f64>,
    pub t: Vec<f64>,
    pub rms: Vec<f64>,
    pub in_front: Vec<bool>,
    pub ok: Vec<bool>,
    pub ambiguity: Vec<f64>,
    /// (M,) each item's `Solution::plane_deviation`.
    pub plane_deviation: Vec<f64>,
    /// (M, 2, 6, 6) row-major, when requested.
    pub covariance: Option<Vec<f64>>,
    pub failures: Vec<(usize, String)>,
}

pub(crate) fn read_only<'py, T: numpy::Element, D: numpy::ndarray::Dimension>(
    a: Bound<'py, numpy::PyArray<T, D>>,
) -> Py<PyAny> {
    // SAFETY: the array was just created and is referenced only here; clearing WRITEABLE is what
    // numpy's PyArray_CLEARFLAGS does.
    unsafe { (*a.as_untyped().as_array_ptr()).flags &= !NPY_ARRAY_WRITEABLE };
    a.into_any().unbind()
}

pub(crate) fn shaped<D: numpy::ndarray::Dimension, T>(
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
            rvec: PyOnceLock::new(),
            rms: read_only(shaped((m, 2), b.rms).map(|a: Array2<f64>| a.into_pyarray(py))?),
            in_front: read_only(
                shaped((m, 2), b.in_front).map(|a: Array2<bool>| a.into_pyarray(py))?,
            ),
            ok: read_only(Array1::from(b.ok).into_pyarray(py)),
            ambiguity: read_only(Array1::from(b.ambiguity).into_pyarray(py)),
            plane_deviation: read_only(Array1::from(b.plane_deviation).into_pyarray(py)),
            covariance: match b.covariance {
                Some(c) => Some(read_only(
                    shaped((m, 2, 6, 6), c).map(|a: Array4<f64>| a.into_pyarray(py))?,
                )),
                None => None,
            },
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
    fn rvec(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        self.rvec
            .get_or_try_init(py, || {
                let r = self
                    .r
                    .bind(py)
                    .downcast::<numpy::PyArray4<f64>>()?
                    .readonly();
                let ok = self.ok.bind(py).downcast::<PyArray1<bool>>()?.readonly();
                let (r, ok) = (r.as_slice()?, ok.as_slice()?);
                let v = py.detach(|| {
                    let mut v = vec![f64::NAN; 6 * self.m];
                    for (i, out) in v.chunks_exact_mut(3).enumerate() {
                        if ok[i / 2] {
                            let m = Matrix3::from_row_slice(&r[9 * i..9 * i + 9]);
                            out.copy_from_slice(planarpose::pose::rotation_to_rvec(&m).as_slice());
                        }
                    }
                    v
                });
                shaped((self.m, 2, 3), v).map(|a: Array3<f64>| read_only(a.into_pyarray(py)))
            })
            .map(|a| a.clone_ref(py))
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

    /// (M, 2, 6, 6) covariances over (rvec, t) of both candidates (NaN for failed items), or
    /// None when the batch was solved without ``covariance=True``.
    /// (M,) each item's plane deviation, as :attr:`Solution.plane_deviation` (NaN for failed
    /// items).
    #[getter]
    fn plane_deviation(&self, py: Python<'_>) -> Py<PyAny> {
        self.plane_deviation.clone_ref(py)
    }

    #[getter]
    fn covariance(&self, py: Python<'_>) -> Option<Py<PyAny>> {
        self.covariance.as_ref().map(|c| c.clone_ref(py))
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
        let dev = self
            .plane_deviation
            .bind(py)
            .downcast::<numpy::PyArray1<f64>>()?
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
        let cov = match &self.covariance {
            Some(c) => {
                let c = c.bind(py).downcast::<numpy::PyArray4<f64>>()?.readonly();
                let c = c.as_array();
                Some(Box::new(
                    [0, 1].map(|j| Matrix6::from_fn(|a, b| c[(k, j, a, b)])),
                ))
            }
            None => None,
        };
        Ok(PySolution {
            s: Solution {
                candidates: [candidate(0), candidate(1)],
                plane_deviation: dev.as_array()[k],
            },
            cov,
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
