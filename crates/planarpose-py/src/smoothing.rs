//! `PoseFilter` and its `FilterOutput`: the core's constant-velocity error-state Kalman filter
//! on SO(3) × R³ (`planarpose::smoothing`), one per tracked object.

use crate::convert::{bad, count, err, mat3_out, mat6_out, real, shape_str, vec3_out, with_f64};
use crate::geometry::rotation_arg;
use nalgebra::Matrix6;
use numpy::{PyArray1, PyArray2};
use planarpose::smoothing::{FilterOptions, FilterOutput, PoseFilter, UpdateStatus};
use planarpose::Pose;
use pyo3::prelude::*;
use pyo3::types::PyTuple;

type Vector<'py> = Bound<'py, PyArray1<f64>>;

/// A (6, 6) covariance over (rvec, t).
fn matrix6(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<Matrix6<f64>> {
    with_f64(obj, name, |shape, v| {
        if shape != [6, 6] {
            return Err(bad(format!(
                "{name} must have shape (6, 6), over (rvec, t), got {}",
                shape_str(shape)
            )));
        }
        Ok(Matrix6::from_row_slice(v))
    })
}

fn status_name(s: UpdateStatus) -> &'static str {
    match s {
        UpdateStatus::Started => "started",
        UpdateStatus::Fused => "fused",
        UpdateStatus::Rejected => "rejected",
        UpdateStatus::Restarted => "restarted",
    }
}

/// The filter's answer to a frame: the filtered pose ``R`` (3, 3), ``t`` (3,), ``rvec`` (3,),
/// its ``covariance`` (6, 6) over (rvec, t), ``mahalanobis2`` (squared Mahalanobis distance of
/// the frame to the prediction, 6 degrees of freedom; 0 for a start) and ``status``:
/// "started" (first frame, or first after a reset), "fused", "rejected" (outside the gate: not
/// fused, the output is the prediction) or "restarted" (rejected again: the filter restarted
/// from this frame).
#[pyclass(name = "FilterOutput", module = "planarpose", frozen)]
pub struct PyFilterOutput {
    out: FilterOutput,
}

#[pymethods]
impl PyFilterOutput {
    /// (3, 3) filtered rotation.
    #[getter(R)]
    fn r<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat3_out(py, &self.out.pose.r)
    }

    /// (3,) filtered translation, in the units of the measurements.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3_out(py, &self.out.pose.t)
    }

    /// (3,) filtered rotation vector, radians.
    #[getter]
    fn rvec<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        vec3_out(py, &self.out.pose.rvec())
    }

    /// (6, 6) covariance of the filtered pose over (rvec, t).
    #[getter]
    fn covariance<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        mat6_out(py, &self.out.covariance)
    }

    /// Squared Mahalanobis distance of the frame to the prediction (χ²₆ when consistent).
    #[getter]
    fn mahalanobis2(&self) -> f64 {
        self.out.mahalanobis2
    }

    /// "started", "fused", "rejected" or "restarted".
    #[getter]
    fn status(&self) -> &'static str {
        status_name(self.out.status)
    }

    fn __repr__(&self) -> String {
        let (r, t) = (self.out.pose.rvec(), self.out.pose.t);
        format!(
            "FilterOutput(status={:?}, rvec=[{:.6}, {:.6}, {:.6}], t=[{:.6}, {:.6}, {:.6}], mahalanobis2={:.3})",
            status_name(self.out.status),
            r.x,
            r.y,
            r.z,
            t.x,
            t.y,
            t.z,
            self.out.mahalanobis2
        )
    }
}

/// Constant-velocity pose filter for video: an error-state Kalman filter on SO(3) × R³ with
/// angular and linear velocity that fuses each frame's pose with its (6, 6) covariance over
/// (rvec, t) (e.g. a Candidate's ``covariance``), gating each frame by its Mahalanobis
/// distance to the prediction.
///
/// Per frame: ``predict(dt)`` (seconds since the previous frame), then
/// ``update(rotation, t, covariance)`` → :class:`FilterOutput`. ``reset()`` forgets the state.
/// Options: ``angular_acceleration`` (rad/s² per √Hz, white angular acceleration),
/// ``linear_acceleration`` (fraction of the distance ‖t‖ per s² per √Hz), ``gate_probability``
/// (χ²₆ gate), ``restart_after_rejections`` (consecutive rejected frames after which the next
/// rejected one restarts the filter; 0: never), ``initial_angular_velocity`` (rad/s) and
/// ``initial_linear_velocity`` (fraction of ‖t‖ per s), the prior spreads at a (re)start.
#[pyclass(name = "PoseFilter", module = "planarpose")]
pub struct PyPoseFilter {
    filter: PoseFilter,
    opts: FilterOptions,
}

impl PyPoseFilter {
    /// Runs `step` on the filter and keeps its new state only if the state (and the output)
    /// stayed finite: an extreme `dt` or measurement that overflows is an error naming `what`,
    /// and the filter is left as it was.
    fn guarded(
        &mut self,
        step: impl FnOnce(&mut PoseFilter) -> planarpose::Result<Option<FilterOutput>>,
        what: &str,
    ) -> PyResult<Option<FilterOutput>> {
        let before = self.filter.clone();
        let result = step(&mut self.filter);
        let finite = |m: &Matrix6<f64>, p: &Pose| {
            m.iter()
                .chain(p.r.iter())
                .chain(p.t.iter())
                .all(|x| x.is_finite())
        };
        let state_ok = match self.filter.estimate() {
            None => true,
            Some(Ok((p, c))) => finite(&c, &p),
            Some(Err(_)) => false,
        };
        let out_ok = match &result {
            Ok(Some(o)) => finite(&o.covariance, &o.pose) && o.mahalanobis2.is_finite(),
            _ => true,
        };
        if result.is_err() || !state_ok || !out_ok {
            self.filter = before;
        }
        let out = result.map_err(err)?;
        if !state_ok || !out_ok {
            return Err(bad(format!(
                "{what} drives the filter's state out of floating-point range; the filter is unchanged"
            )));
        }
        Ok(out)
    }
}

#[pymethods]
impl PyPoseFilter {
    #[new]
    #[pyo3(signature = (*, angular_acceleration=None, linear_acceleration=None, gate_probability=None, restart_after_rejections=None, initial_angular_velocity=None, initial_linear_velocity=None))]
    #[pyo3(
        text_signature = "(*, angular_acceleration=0.3, linear_acceleration=0.15, gate_probability=0.999, restart_after_rejections=1, initial_angular_velocity=3.141592653589793, initial_linear_velocity=2.0)"
    )]
    fn py_new(
        angular_acceleration: Option<&Bound<'_, PyAny>>,
        linear_acceleration: Option<&Bound<'_, PyAny>>,
        gate_probability: Option<&Bound<'_, PyAny>>,
        restart_after_rejections: Option<&Bound<'_, PyAny>>,
        initial_angular_velocity: Option<&Bound<'_, PyAny>>,
        initial_linear_velocity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let mut o = FilterOptions::default();
        let set = |v: Option<&Bound<'_, PyAny>>, name: &str, default: f64| match v {
            Some(v) => real(v, name),
            None => Ok(default),
        };
        o.angular_acceleration = set(
            angular_acceleration,
            "angular_acceleration",
            o.angular_acceleration,
        )?;
        o.linear_acceleration = set(
            linear_acceleration,
            "linear_acceleration",
            o.linear_acceleration,
        )?;
        o.gate_probability = set(gate_probability, "gate_probability", o.gate_probability)?;
        o.initial_angular_velocity = set(
            initial_angular_velocity,
            "initial_angular_velocity",
            o.initial_angular_velocity,
        )?;
        o.initial_linear_velocity = set(
            initial_linear_velocity,
            "initial_linear_velocity",
            o.initial_linear_velocity,
        )?;
        if let Some(v) = restart_after_rejections {
            let k = count(v, "restart_after_rejections")?;
            o.restart_after_rejections = usize::try_from(k).unwrap_or(usize::MAX);
        }
        Ok(PyPoseFilter {
            filter: PoseFilter::new(o).map_err(err)?,
            opts: o,
        })
    }

    /// Propagates the state by ``dt`` seconds at constant velocity (nothing before the first
    /// frame). ``dt`` must be finite and ≥ 0.
    fn predict(&mut self, dt: &Bound<'_, PyAny>) -> PyResult<()> {
        let dt = real(dt, "dt")?;
        self.guarded(|f| f.predict(dt).map(|()| None), "dt")
            .map(|_| ())
    }

    /// Fuses a frame's pose — ``rotation`` (3, 3) or a Rodrigues vector (3,), ``t`` (3,) — with
    /// its ``covariance`` (6, 6) over (rvec, t), symmetric positive definite. Call
    /// :meth:`predict` first with the time since the previous frame.
    fn update(
        &mut self,
        rotation: &Bound<'_, PyAny>,
        t: &Bound<'_, PyAny>,
        covariance: &Bound<'_, PyAny>,
    ) -> PyResult<PyFilterOutput> {
        let pose = Pose::new(
            rotation_arg(rotation, "rotation")?,
            crate::convert::vector3(t, "t")?,
        );
        let c = matrix6(covariance, "covariance")?;
        let out = self.guarded(|f| f.update(&pose, &c).map(Some), "the measurement")?;
        Ok(PyFilterOutput {
            out: out.ok_or_else(|| bad("internal: no filter output"))?,
        })
    }

    /// Forgets the state: the next update starts the filter again.
    fn reset(&mut self) {
        self.filter.reset();
    }

    /// Whether a frame has started the filter.
    #[getter]
    fn is_started(&self) -> bool {
        self.filter.is_started()
    }

    /// The gate on the squared Mahalanobis distance (χ²₆ quantile of ``gate_probability``).
    #[getter]
    fn gate(&self) -> f64 {
        self.filter.gate()
    }

    /// ``(R (3, 3), t (3,), covariance (6, 6))`` of the current estimate (after the last
    /// predict or update), or None before the first frame.
    fn estimate<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyTuple>>> {
        match self.filter.estimate() {
            None => Ok(None),
            Some(r) => {
                let (pose, c) = r.map_err(err)?;
                PyTuple::new(
                    py,
                    [
                        mat3_out(py, &pose.r).into_any(),
                        vec3_out(py, &pose.t).into_any(),
                        mat6_out(py, &c).into_any(),
                    ],
                )
                .map(Some)
            }
        }
    }

    /// ``(omega (3,), v (3,))``: angular velocity (rad/s, camera frame) and velocity of t
    /// (units/s), or None before the first frame.
    fn velocity<'py>(&self, py: Python<'py>) -> Option<(Vector<'py>, Vector<'py>)> {
        self.filter
            .velocity()
            .map(|(w, v)| (vec3_out(py, &w), vec3_out(py, &v)))
    }

    fn __repr__(&self) -> String {
        let o = &self.opts;
        format!(
            "PoseFilter(angular_acceleration={:?}, linear_acceleration={:?}, gate_probability={:?}, restart_after_rejections={}, initial_angular_velocity={:?}, initial_linear_velocity={:?}, started={})",
            o.angular_acceleration,
            o.linear_acceleration,
            o.gate_probability,
            o.restart_after_rejections,
            o.initial_angular_velocity,
            o.initial_linear_velocity,
            if self.filter.is_started() { "True" } else { "False" }
        )
    }
}
