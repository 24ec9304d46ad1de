//! Python → Rust conversion and validation, shared by every binding: one place decides which
//! array layouts, dtypes and option types are accepted, and every refusal is a `PlanarPoseError`
//! naming the argument.
//!
//! Inputs are *copied* into Rust-owned buffers while the GIL is held, before any computation:
//! another Python thread may write to the caller's array as soon as the GIL is released, and a
//! solve that validated one version of the data and computed on another would report a pose of
//! no input at all. The copies are small next to the solves they feed.
//!
//! Layouts: point arrays may come as (N, k) or with one extra unit axis as OpenCV writes them,
//! (N, 1, k) or (1, N, k) — e.g. the (1, 4, 2) corners of `ArucoDetector.detectMarkers` — and as
//! lists or tuples of such arrays; any real dtype (float32 included).

use nalgebra::{Matrix3, Matrix6, Vector3};
use numpy::npyffi::flags::NPY_ARRAY_ALIGNED;
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods,
    PyUntypedArray, PyUntypedArrayMethods,
};
use planarpose::homography::HomographyMethod;
use planarpose::Error;
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyBool, PyFloat, PyInt, PyString};

create_exception!(
    _planarpose,
    PlanarPoseError,
    PyValueError,
    "Bad input to planarpose (the message names it), or a pose that cannot be computed."
);

create_exception!(
    _planarpose,
    NoConsensusError,
    PlanarPoseError,
    "solve_ransac found no model with enough inliers (too many outliers, or the threshold is too small)."
);

/// A core error as a `PlanarPoseError` (`NoConsensusError`, a subclass, for a robust
/// estimate without consensus).
pub fn err(e: Error) -> PyErr {
    match e {
        Error::NoConsensus { .. } => NoConsensusError::new_err(e.to_string()),
        _ => PlanarPoseError::new_err(e.to_string()),
    }
}

/// A `PlanarPoseError` with this message.
pub fn bad(msg: impl Into<String>) -> PyErr {
    PlanarPoseError::new_err(msg.into())
}

/// `(a, b, c)`, as numpy prints shapes.
pub fn shape_str(s: &[usize]) -> String {
    match s {
        [one] => format!("({one},)"),
        _ => format!(
            "({})",
            s.iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// A short description of a Python value for error messages (its type, and its repr if short).
fn describe(obj: &Bound<'_, PyAny>) -> String {
    let ty = obj
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into());
    match obj.repr() {
        Ok(r) => {
            let r = r.to_string();
            if r.chars().count() <= 40 {
                format!("{r} ({ty})")
            } else {
                ty
            }
        }
        Err(_) => ty,
    }
}

/// `numpy.asarray` and `numpy.ascontiguousarray`, looked up once.
fn numpy_fn<'py>(py: Python<'py>, name: &'static str) -> PyResult<Bound<'py, PyAny>> {
    static ASARRAY: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
    static CONTIGUOUS: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
    let cell = if name == "asarray" {
        &ASARRAY
    } else {
        &CONTIGUOUS
    };
    cell.get_or_try_init(py, || {
        Ok::<_, PyErr>(py.import("numpy")?.getattr(name)?.unbind())
    })
    .map(|f| f.bind(py).clone())
}

/// Any exception raised while converting a user's value becomes a `PlanarPoseError` naming the
/// argument; interrupts (BaseException that is not an Exception) pass through.
fn conversion_error(py: Python<'_>, e: PyErr, name: &str, what: &str) -> PyErr {
    if e.is_instance_of::<PyException>(py) {
        bad(format!("{name} must be {what} ({})", e.value(py)))
    } else {
        e
    }
}

/// Runs `f` on `obj`'s values as a C-contiguous float64 slice with its shape, converting other
/// array-likes first. The slice is the caller's memory on the fast path (an aligned C-contiguous
/// float64 array): `f` must copy what it keeps, and it runs with the GIL held.
pub fn with_f64<R>(
    obj: &Bound<'_, PyAny>,
    name: &str,
    f: impl FnOnce(&[usize], &[f64]) -> PyResult<R>,
) -> PyResult<R> {
    let a = f64_array(obj, name)?;
    // SAFETY: the array is C-contiguous and aligned, the GIL is held for the whole of `f` and no
    // Rust reference to the data outlives it (`f` copies what it keeps).
    let s = unsafe { a.as_slice() }.map_err(|_| bad(format!("{name}: unreadable array")))?;
    f(a.shape(), s)
}

/// `obj` as an aligned C-contiguous float64 array: `obj` itself when it is one (the caller's
/// memory: read it only with the GIL held, and copy what is kept), else numpy's conversion.
pub fn f64_array<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    if let Ok(a) = obj.downcast::<PyArrayDyn<f64>>() {
        if a.is_c_contiguous() && is_aligned(a.as_untyped()) {
            return Ok(a.clone());
        }
    }
    let py = obj.py();
    let what = "a numeric array (real-valued, convertible to float64)";
    let arr = if obj.is_instance_of::<PyUntypedArray>() {
        obj.clone()
    } else {
        if obj.is_none() || obj.is_instance_of::<PyString>() {
            return Err(bad(format!("{name} must be {what}, got {}", describe(obj))));
        }
        numpy_fn(py, "asarray")?
            .call1((obj,))
            .map_err(|e| conversion_error(py, e, name, what))?
    };
    let untyped = arr
        .downcast::<PyUntypedArray>()
        .map_err(|_| bad(format!("{name} must be {what}, got {}", describe(obj))))?;
    let kind = untyped.dtype().kind();
    if !matches!(kind, b'f' | b'i' | b'u' | b'b') {
        return Err(bad(format!(
            "{name} must be {what}, got an array of dtype {}",
            untyped
                .dtype()
                .str()
                .map(|s| s.to_string())
                .unwrap_or_default()
        )));
    }
    let converted = numpy_fn(py, "ascontiguousarray")?
        .call1((untyped, numpy::dtype::<f64>(py)))
        .map_err(|e| conversion_error(py, e, name, what))?;
    // numpy returned a fresh (or the same) aligned C-contiguous float64 array.
    converted
        .downcast_into::<PyArrayDyn<f64>>()
        .map_err(|_| bad(format!("{name} must be {what}")))
}

fn is_aligned(a: &Bound<'_, PyUntypedArray>) -> bool {
    // SAFETY: reading the flags of a live array object.
    unsafe { (*a.as_array_ptr()).flags & NPY_ARRAY_ALIGNED != 0 }
}

/// The shape with OpenCV's extra unit axis removed, when that makes it `rank`-dimensional:
/// (N, 1, k) and (1, N, k) → (N, k); (M, 1, N, k) and (M, N, 1, k) → (M, N, k). The axis just
/// before the last is tried first (OpenCV's (N, 1, k)), then the others from the inside out.
pub fn squeeze_to_rank(shape: &[usize], rank: usize) -> Option<Vec<usize>> {
    if shape.len() == rank {
        return Some(shape.to_vec());
    }
    if shape.len() != rank + 1 || rank == 0 {
        return None;
    }
    let axis = (0..rank).rev().find(|&a| shape[a] == 1)?;
    let mut s = shape.to_vec();
    s.remove(axis);
    Some(s)
}

fn dims_str(dims: &[usize]) -> String {
    dims.iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join("|")
}

/// N points of dimension `dim`, row-major, owned.
pub struct Points {
    pub data: Vec<f64>,
    pub n: usize,
    pub dim: usize,
}

impl Points {
    pub fn as_2d(&self) -> &[[f64; 2]] {
        debug_assert_eq!(self.dim, 2);
        self.data.as_chunks::<2>().0
    }

    pub fn as_3d(&self) -> &[[f64; 3]] {
        debug_assert_eq!(self.dim, 3);
        self.data.as_chunks::<3>().0
    }

    /// (N, 2) points on z = 0 or (N, 3) points, as the core's model points.
    pub fn model(&self) -> planarpose::ModelPoints<'_> {
        if self.dim == 2 {
            planarpose::ModelPoints::Planar(self.as_2d())
        } else {
            planarpose::ModelPoints::Spatial(self.as_3d())
        }
    }
}

/// Image points seen through `camera`, or normalised coordinates when there is none.
pub fn observations<'a>(
    camera: Option<&'a planarpose::Camera>,
    points: &'a Points,
) -> planarpose::reprojection::Observations<'a> {
    match camera {
        Some(camera) => planarpose::reprojection::Observations::Pixels {
            camera,
            points: points.as_2d(),
        },
        None => planarpose::reprojection::Observations::Normalized(points.as_2d()),
    }
}

/// (N, k) points with k in `dims`, in any layout [`squeeze_to_rank`] accepts.
pub fn points(obj: &Bound<'_, PyAny>, name: &str, dims: &[usize]) -> PyResult<Points> {
    with_f64(obj, name, |shape, data| match squeeze_to_rank(shape, 2) {
        Some(s) if dims.contains(&s[1]) => Ok(Points {
            data: data.to_vec(),
            n: s[0],
            dim: s[1],
        }),
        _ => Err(bad(format!(
            "{name} must have shape {} (or OpenCV's (N, 1, k)), got {}",
            dims.iter()
                .rev()
                .map(|d| format!("(N, {d})"))
                .collect::<Vec<_>>()
                .join(" or "),
            shape_str(shape)
        ))),
    })
}

/// M problems of N points of dimension k in `dims`: (M, N, k), or a list of M (N, k) / (N, 1, k)
/// arrays; an empty sequence is M = 0. The values stay in `array` (row-major) and are copied a
/// block of items at a time with the GIL held ([`BatchPoints::copy_items`]).
pub struct BatchPoints<'py> {
    /// None for an empty batch given as `()`.
    array: Option<Bound<'py, PyArrayDyn<f64>>>,
    pub m: usize,
    pub n: usize,
    pub dim: usize,
}

impl BatchPoints<'_> {
    /// Appends the values of items `items` to `out`.
    pub fn copy_items(&self, items: std::ops::Range<usize>, out: &mut Vec<f64>) -> PyResult<()> {
        match &self.array {
            Some(a) => copy_rows(a, self.n * self.dim, items, out),
            None => Ok(()),
        }
    }
}

/// Appends rows `rows` of `per_row` values of an `f64_array` to `out`. The GIL is held (the
/// `Bound`), which is what reading the caller's memory needs.
pub fn copy_rows(
    a: &Bound<'_, PyArrayDyn<f64>>,
    per_row: usize,
    rows: std::ops::Range<usize>,
    out: &mut Vec<f64>,
) -> PyResult<()> {
    // SAFETY: C-contiguous and aligned (`f64_array`), read with the GIL held, copied out.
    let v = unsafe { a.as_slice() }.map_err(|_| bad("internal: an unreadable batch array"))?;
    out.extend_from_slice(&v[rows.start * per_row..rows.end * per_row]);
    Ok(())
}

pub fn batch_points<'py>(
    obj: &Bound<'py, PyAny>,
    name: &str,
    n_fixed: Option<usize>,
    dims: &[usize],
) -> PyResult<BatchPoints<'py>> {
    let a = f64_array(obj, name)?;
    let shape = a.shape().to_vec();
    if shape == [0] {
        return Ok(BatchPoints {
            array: None,
            m: 0,
            n: n_fixed.unwrap_or(0),
            dim: dims[0],
        });
    }
    let n_str = n_fixed.map_or("N".to_string(), |n| n.to_string());
    match squeeze_to_rank(&shape, 3) {
        Some(s) if dims.contains(&s[2]) && n_fixed.is_none_or(|n| s[1] == n) => Ok(BatchPoints {
            array: Some(a),
            m: s[0],
            n: s[1],
            dim: s[2],
        }),
        _ => Err(bad(format!(
            "{name} must have shape (M, {n_str}, {d}) (or a list of M ({n_str}, {d}) arrays), got {}",
            shape_str(&shape),
            d = dims_str(dims)
        ))),
    }
}

/// The 4 corners of one square marker: (4, 2), (1, 4, 2) or (4, 1, 2).
pub fn corners4(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<[[f64; 2]; 4]> {
    // Fast path of the AR hot loop: no Vec.
    with_f64(obj, name, |shape, v| match squeeze_to_rank(shape, 2) {
        Some(s) if s == [4, 2] => Ok([[v[0], v[1]], [v[2], v[3]], [v[4], v[5]], [v[6], v[7]]]),
        _ => Err(bad(format!(
            "{name} must have shape (4, 2) (or OpenCV's (1, 4, 2)), got {}",
            shape_str(shape)
        ))),
    })
}

/// A (3, 3) matrix, row-major.
pub fn matrix3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix3<f64>> {
    with_f64(obj, name, |shape, v| {
        if shape != [3, 3] {
            return Err(bad(format!(
                "{name} must have shape (3, 3), got {}",
                shape_str(shape)
            )));
        }
        Ok(Matrix3::from_row_slice(v))
    })
}

/// A 3-vector given as (3,), (3, 1) or (1, 3).
pub fn vector3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Vector3<f64>> {
    with_f64(obj, name, |shape, v| {
        if !matches!(shape, [3] | [3, 1] | [1, 3]) {
            return Err(bad(format!(
                "{name} must have shape (3,) (or (3, 1)), got {}",
                shape_str(shape)
            )));
        }
        Ok(Vector3::new(v[0], v[1], v[2]))
    })
}

/// OpenCV distortion coefficients in any shape ((k,), (1, k), (k, 1)); None or empty: none.
/// Lengths are checked by the core (4, 5, 8, 12 or 14).
pub fn distortion(obj: Option<&Bound<'_, PyAny>>, name: &str) -> PyResult<([f64; 14], usize)> {
    let mut d = [0.0; 14];
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok((d, 0));
    };
    with_f64(obj, name, |shape, v| {
        if shape.iter().filter(|&&s| s != 1).count() > 1 {
            return Err(bad(format!(
                "{name} must be a vector of OpenCV coefficients, got shape {}",
                shape_str(shape)
            )));
        }
        if v.len() > 14 {
            return Err(err(Error::InvalidDistortion { len: v.len() }));
        }
        d[..v.len()].copy_from_slice(v);
        Ok((d, v.len()))
    })
}

/// A real number (Python or numpy int/float, not bool, not str).
pub fn real(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    if let Ok(f) = obj.downcast::<PyFloat>() {
        return Ok(f.value());
    }
    if obj.is_instance_of::<PyBool>() || obj.is_instance_of::<PyString>() || obj.is_none() {
        return Err(bad(format!(
            "{name} must be a number, got {}",
            describe(obj)
        )));
    }
    if obj.is_instance_of::<PyInt>() {
        return obj.extract::<f64>().map_err(|_| {
            bad(format!(
                "{name} is too large for a float64: {}",
                describe(obj)
            ))
        });
    }
    // numpy scalars and 0-d / one-element arrays of a real dtype.
    with_f64(obj, name, |shape, v| {
        if v.len() != 1 {
            return Err(bad(format!(
                "{name} must be a number, got an array of shape {}",
                shape_str(shape)
            )));
        }
        Ok(v[0])
    })
    .map_err(|_| bad(format!("{name} must be a number, got {}", describe(obj))))
}

/// A marker's side length (the core checks its value).
pub fn side(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    real(obj, "side_length")
}

/// A non-negative integer (Python int or numpy integer; not bool, not float).
pub fn count(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<u64> {
    let is_int = obj.is_instance_of::<PyInt>()
        || obj
            .downcast::<PyUntypedArray>()
            .is_err_and(|_| obj.hasattr("__index__").unwrap_or(false));
    if obj.is_instance_of::<PyBool>() || !is_int {
        return Err(bad(format!(
            "{name} must be a non-negative integer, got {}",
            describe(obj)
        )));
    }
    obj.extract::<u64>().map_err(|_| {
        bad(format!(
            "{name} must be a non-negative integer below 2**64, got {}",
            describe(obj)
        ))
    })
}

/// Largest accepted iteration cap: far above any convergence need, low enough that a garbage
/// value cannot make a call run for hours.
pub const MAX_ITERATIONS: u64 = 1_000_000;

/// An iteration cap in `0..=MAX_ITERATIONS`.
pub fn iterations(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<usize> {
    let n = count(obj, name)?;
    if n > MAX_ITERATIONS {
        return Err(bad(format!(
            "{name} must be at most {MAX_ITERATIONS}, got {n}"
        )));
    }
    Ok(n as usize)
}

/// `True` or `False` (numpy booleans too); 0 and 1 are refused, so a misplaced positional
/// argument is caught.
pub fn flag(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<bool> {
    if let Ok(b) = obj.downcast::<PyBool>() {
        return Ok(b.is_true());
    }
    let is_numpy_bool = obj
        .get_type()
        .fully_qualified_name()
        .is_ok_and(|n| matches!(n.to_cow().as_deref(), Ok("numpy.bool" | "numpy.bool_")));
    if is_numpy_bool {
        return obj.is_truthy();
    }
    Err(bad(format!(
        "{name} must be True or False, got {}",
        describe(obj)
    )))
}

/// A string option.
pub fn text<'a>(obj: &'a Bound<'_, PyAny>, name: &str) -> PyResult<std::borrow::Cow<'a, str>> {
    obj.downcast::<PyString>()
        .map_err(|_| bad(format!("{name} must be a string, got {}", describe(obj))))?
        .to_cow()
        .map_err(|_| bad(format!("{name} must be a valid string")))
}

pub fn homography_method(obj: &Bound<'_, PyAny>) -> PyResult<HomographyMethod> {
    HomographyMethod::from_name(&text(obj, "homography")?).map_err(err)
}

/// `u0`: a point on the plane, 2 or 3 finite coordinates.
pub fn u0(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Vector3<f64>>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    with_f64(obj, "u0", |shape, v| {
        let p = match v {
            [x, y] => Vector3::new(*x, *y, 0.0),
            [x, y, z] => Vector3::new(*x, *y, *z),
            _ => {
                return Err(bad(format!(
                    "u0 must have 2 or 3 coordinates, got shape {}",
                    shape_str(shape)
                )))
            }
        };
        if !p.iter().all(|x| x.is_finite()) {
            return Err(bad("u0 contains a non-finite value (NaN or inf)"));
        }
        Ok(p)
    })
    .map(Some)
}

/// Runs `f` without the GIL when the work is long enough to be worth the hand-over (~1 µs).
pub fn maybe_detach<T: Send>(py: Python<'_>, long: bool, f: impl FnOnce() -> T + Send) -> T {
    if long {
        py.detach(f)
    } else {
        f()
    }
}

// ---- Rust → Python --------------------------------------------------------------------------

pub fn mat3_out<'py>(py: Python<'py>, m: &Matrix3<f64>) -> Bound<'py, PyArray2<f64>> {
    let v = row_major(m);
    numpy::ndarray::arr2(&[[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]])
        .into_pyarray(py)
}

pub fn mat6_out<'py>(py: Python<'py>, m: &Matrix6<f64>) -> Bound<'py, PyArray2<f64>> {
    numpy::ndarray::Array2::from_shape_fn((6, 6), |(i, j)| m[(i, j)]).into_pyarray(py)
}

pub fn vec3_out<'py>(py: Python<'py>, v: &Vector3<f64>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

/// Row-major values of `m`.
pub fn row_major(m: &Matrix3<f64>) -> [f64; 9] {
    [
        m[(0, 0)],
        m[(0, 1)],
        m[(0, 2)],
        m[(1, 0)],
        m[(1, 1)],
        m[(1, 2)],
        m[(2, 0)],
        m[(2, 1)],
        m[(2, 2)],
    ]
}

/// A keyword argument that may be absent. It tells "not given" from an explicit None, so that
/// `homography=None` is refused by name instead of silently taking the default.
pub enum Opt<'py> {
    Absent,
    Given(Bound<'py, PyAny>),
}

impl<'py> FromPyObject<'py> for Opt<'py> {
    fn extract_bound(ob: &Bound<'py, PyAny>) -> PyResult<Self> {
        Ok(Opt::Given(ob.clone()))
    }
}

impl<'py> Opt<'py> {
    /// `default` when absent, else `convert` of the given value.
    pub fn or<T>(
        &self,
        default: T,
        convert: impl FnOnce(&Bound<'py, PyAny>) -> PyResult<T>,
    ) -> PyResult<T> {
        match self {
            Opt::Absent => Ok(default),
            Opt::Given(o) => convert(o),
        }
    }
}

/// The conversion of point arrays, for the Python modules of the package (the OpenCV interop):
/// ``obj`` as an (N, k) float64 array with k in ``dims``, in any layout `points` accepts.
#[pyfunction]
#[pyo3(name = "_as_points")]
pub fn as_points<'py>(
    py: Python<'py>,
    obj: &Bound<'py, PyAny>,
    name: &str,
    dims: Vec<usize>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let p = points(obj, name, &dims)?;
    numpy::ndarray::Array2::from_shape_vec((p.n, p.dim), p.data)
        .map_err(|e| bad(format!("internal: {e}")))
        .map(|a| a.into_pyarray(py))
}
