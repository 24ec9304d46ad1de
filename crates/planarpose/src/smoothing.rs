//! A constant-velocity pose filter for video: an error-state Kalman filter on SO(3) × R³ with
//! angular and linear velocity (Solà, "Quaternion kinematics for the error-state Kalman
//! filter", 2017, §7; the white-noise-acceleration model of Bar-Shalom, Li & Kirubarajan,
//! Estimation with Applications to Tracking and Navigation, 2001, §6.2), fusing each frame's
//! pose with its covariance ([`crate::covariance`]) and gating each frame by its Mahalanobis
//! distance to the prediction.
//!
//! Contract: `PoseFilter::new(opts)`; per frame `predict(dt)` then `update(pose, covariance)` →
//! a [`FilterOutput`]: the filtered pose, its 6 × 6 covariance over `(rvec, t)`, the squared
//! Mahalanobis distance of the frame to the prediction and whether the frame was fused,
//! rejected (inconsistent with the prediction: reported, not fused) or restarted the filter.
//! `reset()` forgets everything. No allocation; no global state.
//!
//! Model. Nominal state `(R, t, ω, v)`: the object-to-camera pose, the angular velocity `ω`
//! (rad/s, camera frame: `R ← exp([ω·dt]ₓ)·R`, a rotation about the object's origin) and the
//! velocity `v` of `t` (model units/s). Error state (12): `R = exp([δθ]ₓ)·R̂`, `t = t̂ + δt`,
//! `ω = ω̂ + δω`, `v = v̂ + δv`. Process noise: white angular acceleration of density
//! `angular_acceleration²` (rad²/s³) and white linear acceleration of density
//! `(linear_acceleration·‖t‖)²` (relative to the distance, so the defaults do not depend on the
//! model's units). Measurements: a pose with its covariance over `(rvec, t)`, mapped to the
//! left perturbation by `J_l(rvec)`.

use crate::covariance::left_jacobian;
use crate::error::{Error, Result};
use crate::pose::{rotation_to_rvec, rvec_to_rotation, Pose};
use nalgebra::{Matrix3, Matrix6, SMatrix, SVector, Vector3, Vector6};

type Matrix12 = SMatrix<f64, 12, 12>;
type Matrix6x12 = SMatrix<f64, 6, 12>;

/// Options of [`PoseFilter`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct FilterOptions {
    /// Standard deviation density of the white angular acceleration, rad/s² per √Hz.
    /// Default 0.3: the speed drifts by 0.3 rad/s (17°/s) in a second. Larger follows
    /// manoeuvres faster and smooths less; abrupt changes are caught by the gate instead.
    pub angular_acceleration: f64,
    /// Standard deviation density of the white linear acceleration, as a fraction of the
    /// distance ‖t‖ per s² per √Hz (0.5 m away, 0.15 ⇒ 0.075 m/s² per √Hz). Default 0.15.
    pub linear_acceleration: f64,
    /// A frame whose squared Mahalanobis distance to the prediction exceeds the `χ²₆` quantile
    /// of this probability is rejected (not fused). Default 0.999 (χ²₆ = 22.46).
    pub gate_probability: f64,
    /// After this many consecutive rejected frames the next rejected one restarts the filter
    /// from it (an abrupt change of motion rather than an outlier); 0 never restarts.
    /// Default 1: one inconsistent frame is reported and skipped, a second one restarts.
    pub restart_after_rejections: usize,
    /// Prior standard deviation of the angular velocity at (re)start, rad/s. Default π.
    pub initial_angular_velocity: f64,
    /// Prior standard deviation of the linear velocity at (re)start, fraction of ‖t‖ per s.
    /// Default 2.
    pub initial_linear_velocity: f64,
}

impl Default for FilterOptions {
    fn default() -> Self {
        FilterOptions {
            angular_acceleration: 0.3,
            linear_acceleration: 0.15,
            gate_probability: 0.999,
            restart_after_rejections: 1,
            initial_angular_velocity: std::f64::consts::PI,
            initial_linear_velocity: 2.0,
        }
    }
}

impl FilterOptions {
    fn validate(&self) -> Result<()> {
        let positive = |x: f64| x > 0.0 && x.is_finite();
        if !positive(self.angular_acceleration) || !positive(self.linear_acceleration) {
            return Err(Error::InvalidOption(
                "angular_acceleration and linear_acceleration must be finite and > 0".into(),
            ));
        }
        if !positive(self.initial_angular_velocity) || !positive(self.initial_linear_velocity) {
            return Err(Error::InvalidOption(
                "initial_angular_velocity and initial_linear_velocity must be finite and > 0"
                    .into(),
            ));
        }
        if !(self.gate_probability > 0.0 && self.gate_probability < 1.0) {
            return Err(Error::InvalidOption(format!(
                "gate_probability must be in (0, 1), got {}",
                self.gate_probability
            )));
        }
        Ok(())
    }
}

/// What an update did with the frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UpdateStatus {
    /// The first frame (or the first after `reset`): the filter starts from it.
    Started,
    /// Fused with the prediction.
    Fused,
    /// Inconsistent with the prediction (Mahalanobis gate): not fused; the output is the
    /// prediction.
    Rejected,
    /// Inconsistent again after `restart_after_rejections` rejections: the filter restarted
    /// from this frame.
    Restarted,
}

/// The filter's answer to a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FilterOutput {
    /// The filtered pose.
    pub pose: Pose,
    /// Its covariance over `(rvec, t)`.
    pub covariance: Matrix6<f64>,
    /// Squared Mahalanobis distance of the frame to the prediction (6 degrees of freedom); 0
    /// for a start.
    pub mahalanobis2: f64,
    /// What the filter did with the frame.
    pub status: UpdateStatus,
}

/// The constant-velocity error-state Kalman filter (see the module documentation).
#[derive(Debug, Clone)]
pub struct PoseFilter {
    opts: FilterOptions,
    gate: f64,
    /// `None` until the first frame.
    state: Option<State>,
    rejections: usize,
}

#[derive(Debug, Clone, Copy)]
struct State {
    r: Matrix3<f64>,
    t: Vector3<f64>,
    omega: Vector3<f64>,
    v: Vector3<f64>,
    /// Covariance of the error state `(δθ, δt, δω, δv)`.
    p: Matrix12,
}

/// `χ²₆` quantile of probability `p`: `x = 2·γ⁻¹(3, p)` by Newton on the closed-form CDF
/// `1 − e^(−x/2)(1 + x/2 + x²/8)`.
fn chi2_6_quantile(p: f64) -> f64 {
    let cdf = |x: f64| 1.0 - (-0.5 * x).exp() * (1.0 + 0.5 * x + x * x / 8.0);
    let pdf = |x: f64| x * x * (-0.5 * x).exp() / 16.0;
    let mut x = 6.0f64;
    for _ in 0..100 {
        let step = (cdf(x) - p) / pdf(x).max(1e-300);
        x = (x - step).max(1e-6);
        if step.abs() < 1e-12 * x {
            break;
        }
    }
    x
}

fn check_covariance(c: &Matrix6<f64>) -> Result<()> {
    if c.iter().any(|x| !x.is_finite()) {
        return Err(Error::NonFinite {
            what: "covariance",
            index: 0,
        });
    }
    if ((c - c.transpose()).abs().max()) > 1e-9 * c.abs().max() || c.cholesky().is_none() {
        return Err(Error::Covariance(
            "the measurement covariance is not symmetric positive definite",
        ));
    }
    Ok(())
}

/// Covariance over `(rvec, t)` ↔ over the left perturbation `(δθ, δt)`.
fn rvec_to_left(rvec: &Vector3<f64>, c: &Matrix6<f64>) -> Matrix6<f64> {
    let mut a = Matrix6::identity();
    a.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&left_jacobian(rvec));
    a * c * a.transpose()
}

fn left_to_rvec(rvec: &Vector3<f64>, c: &Matrix6<f64>) -> Result<Matrix6<f64>> {
    let inv = left_jacobian(rvec).try_inverse().ok_or(Error::Covariance(
        "the rotation is 180°: rvec is singular there",
    ))?;
    let mut a = Matrix6::identity();
    a.fixed_view_mut::<3, 3>(0, 0).copy_from(&inv);
    let out = a * c * a.transpose();
    Ok((out + out.transpose()) * 0.5)
}

impl PoseFilter {
    /// A filter with no track yet; an error when `opts` are out of range.
    pub fn new(opts: FilterOptions) -> Result<Self> {
        opts.validate()?;
        Ok(PoseFilter {
            gate: chi2_6_quantile(opts.gate_probability),
            opts,
            state: None,
            rejections: 0,
        })
    }

    /// Forgets the state: the next update starts the filter again.
    pub fn reset(&mut self) {
        self.state = None;
        self.rejections = 0;
    }

    /// Whether a frame has started the filter.
    pub fn is_started(&self) -> bool {
        self.state.is_some()
    }

    /// The gate on the squared Mahalanobis distance (χ²₆ quantile of `gate_probability`).
    pub fn gate(&self) -> f64 {
        self.gate
    }

    /// The current estimate (after the last predict or update): pose and covariance over
    /// `(rvec, t)`; `None` before the first frame.
    pub fn estimate(&self) -> Option<Result<(Pose, Matrix6<f64>)>> {
        self.state.as_ref().map(|s| s.pose_covariance())
    }

    /// Angular velocity (rad/s, camera frame) and velocity of `t` (model units/s).
    pub fn velocity(&self) -> Option<(Vector3<f64>, Vector3<f64>)> {
        self.state.as_ref().map(|s| (s.omega, s.v))
    }

    /// Propagates the state by `dt` seconds at constant velocity. Before the first frame it
    /// does nothing. Errors for a negative or non-finite `dt`.
    pub fn predict(&mut self, dt: f64) -> Result<()> {
        if !(dt >= 0.0) || !dt.is_finite() {
            return Err(Error::InvalidOption(format!(
                "dt must be finite and >= 0 seconds, got {dt}"
            )));
        }
        let Some(s) = self.state.as_mut() else {
            return Ok(());
        };
        let step = rvec_to_rotation(&(s.omega * dt));
        s.r = step * s.r;
        s.t += s.v * dt;
        let mut f = Matrix12::identity();
        f.fixed_view_mut::<3, 3>(0, 0).copy_from(&step);
        f.fixed_view_mut::<3, 3>(0, 6)
            .copy_from(&(left_jacobian(&(s.omega * dt)) * dt));
        f.fixed_view_mut::<3, 3>(3, 9)
            .copy_from(&(Matrix3::identity() * dt));
        let qa = self.opts.angular_acceleration.powi(2);
        let ql = (self.opts.linear_acceleration * s.t.norm()).powi(2);
        let (d1, d2, d3) = (dt, dt * dt / 2.0, dt * dt * dt / 3.0);
        let mut q = Matrix12::zeros();
        for i in 0..3 {
            q[(i, i)] = d3 * qa;
            q[(i, i + 6)] = d2 * qa;
            q[(i + 6, i)] = d2 * qa;
            q[(i + 6, i + 6)] = d1 * qa;
            q[(i + 3, i + 3)] = d3 * ql;
            q[(i + 3, i + 9)] = d2 * ql;
            q[(i + 9, i + 3)] = d2 * ql;
            q[(i + 9, i + 9)] = d1 * ql;
        }
        s.p = f * s.p * f.transpose() + q;
        Ok(())
    }

    fn start(&mut self, pose: &Pose, covariance_left: &Matrix6<f64>) {
        let mut p = Matrix12::zeros();
        p.fixed_view_mut::<6, 6>(0, 0).copy_from(covariance_left);
        let wa = self.opts.initial_angular_velocity.powi(2);
        let wl = (self.opts.initial_linear_velocity * pose.t.norm()).powi(2);
        for i in 0..3 {
            p[(i + 6, i + 6)] = wa;
            p[(i + 9, i + 9)] = wl;
        }
        self.state = Some(State {
            r: pose.r,
            t: pose.t,
            omega: Vector3::zeros(),
            v: Vector3::zeros(),
            p,
        });
        self.rejections = 0;
    }

    /// Fuses a frame's pose with its covariance over `(rvec, t)` (e.g.
    /// [`crate::covariance::PoseCovariance`]). Call [`PoseFilter::predict`] first with the time
    /// since the previous frame. Errors: a non-finite pose or covariance, or a covariance that
    /// is not symmetric positive definite.
    pub fn update(&mut self, pose: &Pose, covariance: &Matrix6<f64>) -> Result<FilterOutput> {
        if pose.r.iter().chain(pose.t.iter()).any(|x| !x.is_finite()) {
            return Err(Error::NonFinite {
                what: "pose",
                index: 0,
            });
        }
        check_covariance(covariance)?;
        let rvec = pose.rvec();
        let meas = rvec_to_left(&rvec, covariance);
        let Some(s) = self.state else {
            self.start(pose, &meas);
            return self.output(0.0, UpdateStatus::Started);
        };
        let dtheta = rotation_to_rvec(&(pose.r * s.r.transpose()));
        let dt = pose.t - s.t;
        let y = Vector6::new(dtheta.x, dtheta.y, dtheta.z, dt.x, dt.y, dt.z);
        let mut h = Matrix6x12::zeros();
        h.fixed_view_mut::<6, 6>(0, 0)
            .copy_from(&Matrix6::identity());
        let innovation = s.p.fixed_view::<6, 6>(0, 0) + meas;
        let chol = innovation
            .cholesky()
            .ok_or(Error::Covariance("the innovation covariance is singular"))?;
        let d2 = y.dot(&chol.solve(&y));
        if !(d2 <= self.gate) {
            if self.opts.restart_after_rejections > 0
                && self.rejections >= self.opts.restart_after_rejections
            {
                self.start(pose, &meas);
                return self.output(d2, UpdateStatus::Restarted);
            }
            self.rejections += 1;
            return self.output(d2, UpdateStatus::Rejected);
        }
        // K = P·Hᵀ·S⁻¹ (P·Hᵀ is P's first six columns).
        let pht: SMatrix<f64, 12, 6> = s.p.fixed_view::<12, 6>(0, 0).into_owned();
        let k: SMatrix<f64, 12, 6> = chol.solve(&pht.transpose()).transpose();
        let dx: SVector<f64, 12> = k * y;
        let ikh = Matrix12::identity() - k * h;
        let p = ikh * s.p * ikh.transpose() + k * meas * k.transpose();
        self.state = Some(State {
            r: rvec_to_rotation(&Vector3::new(dx[0], dx[1], dx[2])) * s.r,
            t: s.t + Vector3::new(dx[3], dx[4], dx[5]),
            omega: s.omega + Vector3::new(dx[6], dx[7], dx[8]),
            v: s.v + Vector3::new(dx[9], dx[10], dx[11]),
            p: (p + p.transpose()) * 0.5,
        });
        self.rejections = 0;
        self.output(d2, UpdateStatus::Fused)
    }

    fn output(&self, mahalanobis2: f64, status: UpdateStatus) -> Result<FilterOutput> {
        let s = self
            .state
            .as_ref()
            .ok_or(Error::Numerical("the filter has no state"))?;
        let (pose, covariance) = s.pose_covariance()?;
        Ok(FilterOutput {
            pose,
            covariance,
            mahalanobis2,
            status,
        })
    }
}

impl State {
    fn pose_covariance(&self) -> Result<(Pose, Matrix6<f64>)> {
        let pose = Pose::new(self.r, self.t);
        let c: Matrix6<f64> = self.p.fixed_view::<6, 6>(0, 0).into_owned();
        Ok((pose, left_to_rvec(&pose.rvec(), &c)?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_quantiles() {
        assert!((chi2_6_quantile(0.95) - 12.591_587).abs() < 1e-5);
        assert!((chi2_6_quantile(0.999) - 22.457_744).abs() < 1e-5);
    }
}
