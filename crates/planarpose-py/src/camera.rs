//! `planarpose.Camera`: the core's `Camera` validated once and reusable across calls, with its
//! projection, normalisation and distortion bound; and `camera_arg`, which takes a Camera or
//! K/dist wherever a function needs a camera.

use crate::convert::{
    bad, distortion, err, mat3_out, matrix3, maybe_detach, points, row_major, text, Points,
};
use crate::geometry::rotation_arg;
use crate::types::shaped;
use nalgebra::{Vector2, Vector3};
use numpy::{IntoPyArray, PyArray1, PyArray2};
use planarpose::{Camera, Error, Pose};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::hash::{Hash, Hasher};

/// Which projection model a camera uses: OpenCV's pinhole + radial-tangential-thin-prism-tilt
/// model (`cv2.projectPoints`), or `cv2.fisheye`'s Kannala–Brandt model.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
enum Model {
    OpenCv,
    Fisheye,
}

impl Model {
    const NAMES: &'static str = "\"opencv\", \"fisheye\"";

    fn from_name(name: &str) -> PyResult<Model> {
        match name {
            "opencv" => Ok(Model::OpenCv),
            "fisheye" => Ok(Model::Fisheye),
            other => Err(bad(format!(
                "unknown camera model {other:?}; this build supports {}",
                Model::NAMES
            ))),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Model::OpenCv => "opencv",
            Model::Fisheye => "fisheye",
        }
    }
}

/// A calibrated camera, validated once and reusable across calls: intrinsic matrix ``K``,
/// distortion model and coefficients, optional image size.
///
/// ``Camera(K, dist=None, *, image_size=None, model="opencv")``: ``K`` (3, 3) upper-triangular
/// intrinsics in pixels (skew honoured), ``dist`` OpenCV's 4, 5, 8, 12 or 14 coefficients (or
/// None) for ``model="opencv"``, or ``cv2.fisheye``'s 4 coefficients ``k1..k4`` (or None) for
/// ``model="fisheye"`` (its skew ``alpha`` enters as ``K[0, 1] = alpha * fx``, as
/// ``cv2.fisheye.calibrate`` returns K), ``image_size`` (width, height) in pixels or None. Pass
/// it as ``camera_matrix`` to any planarpose function (with ``dist_coeffs`` None). Immutable,
/// hashable and picklable. ``K, dist = camera`` unpacks an OpenCV-model camera (so code written
/// for ``load_camera``'s former ``(K, dist)`` keeps working); a fisheye camera refuses to unpack,
/// since its coefficients would be read as OpenCV's.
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
    /// The model's coefficients, zero-padded: OpenCV's 14, or the fisheye model's 4.
    fn coefficients(&self) -> [f64; 14] {
        match self.camera.distortion.model() {
            planarpose::camera::LensModel::Fisheye(k) => {
                let mut c = [0.0; 14];
                c[..4].copy_from_slice(&k);
                c
            }
            _ => *self.camera.distortion.coefficients(),
        }
    }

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
        let camera = match model {
            Model::OpenCv => Camera::new(k, &d[..n]),
            Model::Fisheye => match n {
                0 | 4 => Camera::fisheye(k, [d[0], d[1], d[2], d[3]]),
                _ => {
                    return Err(bad(format!(
                        "dist must have the 4 coefficients k1, k2, k3, k4 of the fisheye model, got {n}"
                    )))
                }
            },
        }
        .map_err(err)?;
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

    /// The distortion coefficients as given (OpenCV's order, empty when there are none; the
    /// fisheye model's k1..k4).
    #[getter]
    fn dist<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.coefficients()[..self.dist_len])
    }

    /// ``K, dist = camera``: an OpenCV-model camera as (K, dist); a fisheye camera raises.
    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        if self.model == Model::Fisheye {
            return Err(bad(
                "a fisheye Camera does not unpack into (K, dist): its coefficients would be read as \
                 OpenCV's pinhole distortion; pass the Camera itself as camera_matrix"
                    .to_string(),
            ));
        }
        PyTuple::new(py, [self.k(py).into_any(), self.dist(py).into_any()])?
            .into_any()
            .try_iter()
            .map(|it| it.into_any())
    }

    /// The projection model's name: "opencv" or "fisheye".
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
            fmt(&self.coefficients()[..self.dist_len]),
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
