//! First-order covariance of a pose over `(rvec, t)`: `Σ = σ²·(JᵀJ)⁻¹` with `J` the Jacobian of
//! the reprojection residuals through the full camera model, at the maximum-likelihood pose
//! (Hartley & Zisserman, Multiple View Geometry, 2nd ed., §5.2.3 — the covariance of an ML
//! estimate, to first order); and a closed form for the non-refined IPPE pose from the paper's
//! §3.2 analysis of image noise through the local transform `(v, J)` (Collins & Bartoli, IJCV
//! 2014, Eq. 17 and Appendix B).
//!
//! Contract: [`pose_covariance`] → a [`PoseCovariance`]: the pose it is taken at (the ML pose
//! refined from the given one, unless `refine` is off), the 6 × 6 covariance over
//! `(rvec, t)` in that order (radians, the model's units), and the σ used.
//! [`solution_covariances`] (the one to use for a solution's two candidates) adds to each the
//! other branch of the two-fold ambiguity where the data cannot exclude it, which keeps the
//! 95 % ellipsoid honest near the fold of the ambiguity. Nothing is computed unless asked:
//! candidates carry no covariance until a caller requests one.
//!
//! Parametrisation. The refinement perturbs the rotation on the right, `R·exp([δω]ₓ)`; the
//! covariance of `δω` is mapped to the rotation vector by the inverse of the right Jacobian of
//! SO(3)'s exponential, `δr = J_r(r)⁻¹·δω` (`R(r + δr) ≈ R(r)·exp([J_r(r)·δr]ₓ)`), so that the
//! reported matrix is really over `rvec` as OpenCV and the bindings return it.
//!
//! Noise level. σ is `sigma_px` when given (per-coordinate standard deviation of the image
//! noise, pixels for pixel observations, normalised units for normalised ones). Otherwise it is
//! estimated as `σ̂² = Σ rᵢ² / (2N − 6)`; that needs `2N − 6 ≥ min_dof` (default 8, N ≥ 7),
//! else [`Error::SigmaRequired`]: a square marker has 2 degrees of freedom, whose σ̂ is off by
//! a factor beyond 2 one time in five. With an estimated σ the normalised error follows
//! `6·F(6, 2N − 6)` rather than `χ²₆` (at N = 10 the 95 % `χ²₆` ellipsoid covers about 90 %).

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::ippe;
use crate::plane::{canonicalize, ModelPoints};
use crate::pose::{rotation_to_rvec, rvec_to_rotation, skew, Candidate, Pose};
use crate::refine::{projection_residual, refine_pose, RefineOptions};
use crate::reprojection::Observations;
use nalgebra::{Matrix2, Matrix3, Matrix6, SMatrix, Vector2, Vector3, Vector6};

/// Fewest residual degrees of freedom (2N − 6) from which σ is estimated by default.
pub const DEFAULT_MIN_DOF: usize = 8;

/// Options of [`pose_covariance`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct CovarianceOptions {
    /// Per-coordinate standard deviation of the image noise (pixels for pixel observations).
    /// `None`: estimated from the residuals.
    pub sigma_px: Option<f64>,
    /// Refine the pose to the maximum-likelihood one first (the covariance is that of the ML
    /// estimate, centred on it). Off: the Jacobian is taken at the given pose as it is.
    pub refine: bool,
    /// Fewest degrees of freedom 2N − 6 from which σ may be estimated.
    pub min_dof: usize,
}

impl Default for CovarianceOptions {
    fn default() -> Self {
        CovarianceOptions {
            sigma_px: None,
            refine: true,
            min_dof: DEFAULT_MIN_DOF,
        }
    }
}

impl CovarianceOptions {
    /// The defaults with a known noise level.
    pub fn with_sigma(sigma_px: f64) -> Self {
        CovarianceOptions {
            sigma_px: Some(sigma_px),
            ..Default::default()
        }
    }
}

/// Which first-order model produced a covariance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CovarianceMethod {
    /// `σ²(JᵀJ)⁻¹` of the reprojection residuals (at the ML pose when refined).
    Reprojection,
    /// The paper's §3.2 propagation through the local affine transform at the centroid.
    LocalTransform,
}

/// A pose with its first-order covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseCovariance {
    /// The pose the covariance is centred on (ML-refined unless `refine` was off).
    pub pose: Pose,
    /// 6 × 6 covariance over `(rvec, t)`: radians² for the rotation block, the model's units²
    /// for the translation block.
    pub covariance: Matrix6<f64>,
    /// The per-coordinate image noise σ used (pixels for pixel observations).
    pub sigma: f64,
    /// σ was estimated from the residuals (not given).
    pub sigma_estimated: bool,
    /// Residual degrees of freedom, 2N − 6.
    pub dof: usize,
    /// How the covariance was computed.
    pub method: CovarianceMethod,
    /// Weight `p` of the other branch of the ambiguity folded into the covariance by
    /// [`solution_covariances`] (0 when not applied or when the other branch is excluded).
    pub branch_weight: f64,
}

impl PoseCovariance {
    /// `eᵀ Σ⁻¹ e` of the difference `e = (rvec − rvec_ref, t − t_ref)` of `other` from the
    /// centre: distributed as χ²₆ when `other` is drawn from this covariance.
    pub fn mahalanobis2(&self, other: &Pose) -> Result<f64> {
        let e = pose_difference(other, &self.pose);
        let inv = self
            .covariance
            .cholesky()
            .ok_or(Error::Covariance("the covariance is not positive definite"))?;
        Ok(e.dot(&inv.solve(&e)))
    }
}

/// `(rvec(a) − rvec(b), t(a) − t(b))`, the coordinates the covariance is over.
pub fn pose_difference(a: &Pose, b: &Pose) -> Vector6<f64> {
    let (ra, rb) = (a.rvec(), b.rvec());
    let dt = a.t - b.t;
    Vector6::new(ra.x - rb.x, ra.y - rb.y, ra.z - rb.z, dt.x, dt.y, dt.z)
}

/// Right Jacobian of SO(3)'s exponential: `R(r + δ) ≈ R(r)·exp([J_r(r)·δ]ₓ)`.
pub fn right_jacobian(r: &Vector3<f64>) -> Matrix3<f64> {
    let theta2 = r.norm_squared();
    let k = skew(r);
    if theta2 < 1e-12 {
        return Matrix3::identity() - 0.5 * k + k * k / 6.0;
    }
    let theta = theta2.sqrt();
    Matrix3::identity() - (1.0 - theta.cos()) / theta2 * k
        + (theta - theta.sin()) / (theta2 * theta) * k * k
}

/// Left Jacobian: `R(r + δ) ≈ exp([J_l(r)·δ]ₓ)·R(r)`; `J_l(r) = J_r(−r) = J_r(r)ᵀ`.
pub fn left_jacobian(r: &Vector3<f64>) -> Matrix3<f64> {
    right_jacobian(r).transpose()
}

/// Covariance of `(δω, δt)` (right perturbation) mapped to `(rvec, t)`.
fn to_rvec_coordinates(rvec: &Vector3<f64>, cov: &Matrix6<f64>) -> Result<Matrix6<f64>> {
    let jr_inv = right_jacobian(rvec).try_inverse().ok_or(Error::Covariance(
        "the rotation is 180° (2π-periodic rotation vector): rvec is singular there",
    ))?;
    let mut g = Matrix6::identity();
    g.fixed_view_mut::<3, 3>(0, 0).copy_from(&jr_inv);
    let out = g * cov * g.transpose();
    finite(out)
}

fn finite(m: Matrix6<f64>) -> Result<Matrix6<f64>> {
    if m.iter().all(|x| x.is_finite()) {
        Ok((m + m.transpose()) * 0.5)
    } else {
        Err(Error::Covariance("it came out non-finite"))
    }
}

/// First-order covariance of the pose of `model` seen at `obs` (see the module documentation).
///
/// `pose`: the estimate (object → camera); it is refined to the ML pose first unless
/// `opts.refine` is off. Errors: bad input as [`refine_pose`]; [`Error::SigmaRequired`] when σ
/// is not given and 2N − 6 < `opts.min_dof`; [`Error::InvalidOption`] for a non-positive
/// `sigma_px`; [`Error::Covariance`] when `JᵀJ` is singular (the pose is not determined by the
/// data) or the rotation is 180°.
pub fn pose_covariance(
    pose: &Pose,
    model: ModelPoints<'_>,
    obs: Observations<'_>,
    opts: &CovarianceOptions,
) -> Result<PoseCovariance> {
    crate::solve::check_counts(model.len(), obs.len(), 4)?;
    if let Some(s) = opts.sigma_px {
        if !(s > 0.0) || !s.is_finite() {
            return Err(Error::InvalidOption(format!(
                "sigma_px must be finite and > 0, got {s}"
            )));
        }
    }
    let n = model.len();
    let dof = 2 * n - 6;
    if opts.sigma_px.is_none() && dof < opts.min_dof {
        return Err(Error::SigmaRequired { dof });
    }
    let at = if opts.refine {
        let ropts = RefineOptions {
            plane_tolerance: f64::INFINITY,
            ..RefineOptions::default()
        };
        refine_pose(pose, model, obs, &ropts)?.0
    } else {
        *pose
    };
    let (camera, points): (Option<&Camera>, &[[f64; 2]]) = match obs {
        Observations::Pixels { camera, points } => (Some(camera), points),
        Observations::Normalized(p) => (None, p),
    };
    let mut jtj = Matrix6::<f64>::zeros();
    let mut sum2 = 0.0;
    for (i, p) in points.iter().enumerate() {
        let x = model.point(i);
        let (r, j) = projection_residual(&at, &x, &Vector2::new(p[0], p[1]), camera).ok_or(
            Error::Covariance("a model point lies on the camera plane under the pose"),
        )?;
        jtj += j.transpose() * j;
        sum2 += r.norm_squared();
    }
    let (sigma, estimated) = match opts.sigma_px {
        Some(s) => (s, false),
        None => ((sum2 / dof as f64).sqrt(), true),
    };
    // Equilibrate before inverting: rotation and translation columns differ by the depth.
    let d = Vector6::from_fn(|i, _| 1.0 / jtj[(i, i)].sqrt().max(f64::MIN_POSITIVE));
    let scaled = Matrix6::from_fn(|r, c| jtj[(r, c)] * d[r] * d[c]);
    let inv = scaled.cholesky().ok_or(Error::Covariance(
        "the information matrix JᵀJ is singular: the data do not determine the pose",
    ))?;
    let cov_w = Matrix6::from_fn(|r, c| inv.inverse()[(r, c)] * d[r] * d[c]) * (sigma * sigma);
    Ok(PoseCovariance {
        pose: at,
        covariance: to_rvec_coordinates(&at.rvec(), &cov_w)?,
        sigma,
        sigma_estimated: estimated,
        dof,
        method: CovarianceMethod::Reprojection,
        branch_weight: 0.0,
    })
}

/// [`pose_covariance`] of a candidate (as returned by `solve`, `solve_square`, `solve_ransac`,
/// `methods::estimate`). Costs nothing until called.
pub fn candidate_covariance(
    candidate: &Candidate,
    model: ModelPoints<'_>,
    obs: Observations<'_>,
    opts: &CovarianceOptions,
) -> Result<PoseCovariance> {
    pose_covariance(&candidate.pose, model, obs, opts)
}

/// The covariances of both candidates of a solution, each aware of the other branch.
///
/// Each candidate gets [`pose_covariance`]; then, where the data cannot exclude the other branch
/// of the two-fold ambiguity, its second moment about the candidate is added: with `C` the
/// sum of squared residuals at each refined pose and `w = exp(−(C_other − C)/(2σ²))` the
/// likelihood ratio of the other branch, `Σ ← Σ + p·d·dᵀ`, `p = w/(1 + w)`, `d` the difference
/// `(rvec, t)` between the two. That is the second moment about the candidate of the two-point
/// mixture of the branches (each with covariance Σ). Where one branch fits clearly better `p`
/// vanishes and Σ is σ²(JᵀJ)⁻¹; near the fold of the ambiguity (small or distant targets seen
/// nearly face on), where σ²(JᵀJ)⁻¹ alone covers the true pose 85 % of the time instead of 95 %,
/// it restores the coverage (see the README's table). When both candidates refine to the same
/// pose `d` = 0.
pub fn solution_covariances(
    candidates: &[Candidate; 2],
    model: ModelPoints<'_>,
    obs: Observations<'_>,
    opts: &CovarianceOptions,
) -> Result<[PoseCovariance; 2]> {
    let mut c = [
        pose_covariance(&candidates[0].pose, model, obs, opts)?,
        pose_covariance(&candidates[1].pose, model, obs, opts)?,
    ];
    let cost = |p: &Pose| {
        let s = crate::reprojection::score(p, model, obs);
        s.rms * s.rms * model.len() as f64
    };
    let costs = [cost(&c[0].pose), cost(&c[1].pose)];
    let d = pose_difference(&c[1].pose, &c[0].pose);
    let ddt = d * d.transpose();
    for k in 0..2 {
        let sigma2 = c[k].sigma * c[k].sigma;
        let log_w = -(costs[1 - k] - costs[k]) / (2.0 * sigma2);
        // p = w/(1 + w) = 1/(1 + e^(−ln w)), finite for any ln w.
        let p = if log_w.is_nan() {
            0.0
        } else {
            1.0 / (1.0 + (-log_w).exp())
        };
        if p > 0.0 && p.is_finite() {
            c[k].covariance += ddt * p;
            c[k].branch_weight = p;
        }
    }
    Ok(c)
}

/// The paper's §3.2 closed form for the covariance of the non-refined IPPE pose `pose`.
///
/// To first order the homography is the least-squares affine map of the (centred) model points
/// to the image (Theorem 1's proof); its value and Jacobian at the centroid, `(v, J)`, are then
/// linear in the image points, with `Σ_v = σ²/N` (Eq. 17, with per-point covariances through
/// the camera: `Σ_qᵢ = σ²·Mᵢ⁻¹Mᵢ⁻ᵀ`, `Mᵢ` the Jacobian of pixels in normalised coordinates) and
/// `J`'s covariance from the same linear map; `(v, J)` determine the pose (Algorithm 1, with
/// `t = [v; 1]/γ`), whose Jacobian in `(v, J)` is taken by central differences of [`ippe::ippe`]
/// (12 evaluations). Exact in the affine limit (a small or distant target); it ignores the
/// noise of the homography's perspective terms. It agrees with `σ²(JᵀJ)⁻¹` to a few percent
/// per standard deviation (`tests/covariance.rs`) at O(N) without refinement: it is the ML
/// precision, so centred on the non-refined IPPE pose (whose error is larger than the ML
/// pose's) it under-covers; use [`pose_covariance`] with refinement for calibrated ellipsoids.
/// Requires `sigma_px` (no residual estimate: the IPPE pose is not the ML one).
pub fn local_transform_covariance(
    pose: &Pose,
    model: ModelPoints<'_>,
    obs: Observations<'_>,
    sigma_px: f64,
) -> Result<PoseCovariance> {
    crate::solve::check_counts(model.len(), obs.len(), 4)?;
    if !(sigma_px > 0.0) || !sigma_px.is_finite() {
        return Err(Error::InvalidOption(format!(
            "sigma_px must be finite and > 0, got {sigma_px}"
        )));
    }
    let mut u = Vec::new();
    let frame = canonicalize(model, f64::INFINITY, &mut u)?;
    let mut q = Vec::new();
    obs.normalized_points(&mut q)?;
    let n = u.len() as f64;
    let s = u
        .iter()
        .fold(Matrix2::zeros(), |a, ui| a + ui * ui.transpose());
    let s_inv = s
        .try_inverse()
        .ok_or(Error::Covariance("the model points are collinear"))?;
    // Covariance of p = (v, vec J) (column-major J), accumulated point by point.
    let mut cov_p = Matrix6::<f64>::zeros();
    let sigma2 = sigma_px * sigma_px;
    for (ui, qi) in u.iter().zip(&q) {
        let c = match obs {
            Observations::Pixels { camera, .. } => {
                let k2 = Matrix2::new(camera.k[(0, 0)], camera.k[(0, 1)], 0.0, camera.k[(1, 1)]);
                let m = if camera.distortion.is_zero() {
                    k2
                } else {
                    k2 * distortion_jacobian(camera, qi)
                };
                let mi = m
                    .try_inverse()
                    .ok_or(Error::Covariance("the camera model is singular at a point"))?;
                mi * mi.transpose() * sigma2
            }
            Observations::Normalized(_) => Matrix2::identity() * sigma2,
        };
        let w = s_inv * ui;
        let mut l = SMatrix::<f64, 6, 2>::zeros();
        l.fixed_view_mut::<2, 2>(0, 0)
            .copy_from(&(Matrix2::identity() / n));
        l.fixed_view_mut::<2, 2>(2, 0)
            .copy_from(&(Matrix2::identity() * w.x));
        l.fixed_view_mut::<2, 2>(4, 0)
            .copy_from(&(Matrix2::identity() * w.y));
        cov_p += l * c * l.transpose();
    }
    // (v, J) of the given pose at the centroid: the canonical pose maps u = 0 to t_c.
    let canonical = frame.pose_to_canonical(pose);
    let tc = canonical.t;
    if !(tc.z > 0.0) {
        return Err(Error::Covariance(
            "the model centroid is not in front of the camera",
        ));
    }
    let v0 = Vector2::new(tc.x / tc.z, tc.y / tc.z);
    let proj = SMatrix::<f64, 2, 3>::new(1.0, 0.0, -v0.x, 0.0, 1.0, -v0.y);
    let j0: Matrix2<f64> = (proj * canonical.r.fixed_view::<3, 2>(0, 0)) / tc.z;
    // Which of the two IPPE rotations is this pose's branch.
    let rot0 = ippe::ippe(&v0, &j0)?;
    let branch = if rot0.r1.transpose().dot(&canonical.r) >= rot0.r2.transpose().dot(&canonical.r) {
        0
    } else {
        1
    };
    let rvec0 = pose.rvec();
    let f = |p: &Vector6<f64>| -> Result<Vector6<f64>> {
        let v = Vector2::new(p[0], p[1]);
        let j = Matrix2::new(p[2], p[4], p[3], p[5]);
        let rot = ippe::ippe(&v, &j)?;
        let r = if branch == 0 { rot.r1 } else { rot.r2 };
        let t = Vector3::new(v.x, v.y, 1.0) / rot.gamma;
        let user = frame.pose_to_user(&Pose::new(r, t));
        // The rotation relative to the estimate, in rvec coordinates about it.
        let rv = rvec0
            + right_jacobian(&rvec0)
                .try_inverse()
                .unwrap_or(Matrix3::identity())
                * rotation_to_rvec(&(rvec_to_rotation(&rvec0).transpose() * user.r));
        Ok(Vector6::new(rv.x, rv.y, rv.z, user.t.x, user.t.y, user.t.z))
    };
    let p0 = Vector6::new(v0.x, v0.y, j0[(0, 0)], j0[(1, 0)], j0[(0, 1)], j0[(1, 1)]);
    let jscale = j0.abs().max();
    let mut g = Matrix6::<f64>::zeros();
    for k in 0..6 {
        let h = if k < 2 {
            1e-6 * (1.0 + v0.norm())
        } else {
            1e-6 * jscale
        };
        let mut a = p0;
        let mut b = p0;
        a[k] += h;
        b[k] -= h;
        g.set_column(k, &((f(&a)? - f(&b)?) / (2.0 * h)));
    }
    Ok(PoseCovariance {
        pose: *pose,
        covariance: finite(g * cov_p * g.transpose())?,
        sigma: sigma_px,
        sigma_estimated: false,
        dof: 2 * u.len() - 6,
        method: CovarianceMethod::LocalTransform,
        branch_weight: 0.0,
    })
}

/// Central-difference Jacobian of the distortion model at the normalised point `p`.
fn distortion_jacobian(cam: &Camera, p: &Vector2<f64>) -> Matrix2<f64> {
    let d = &cam.distortion;
    let h = 1e-6 * (1.0 + p.norm());
    let (ex, ey) = (Vector2::new(h, 0.0), Vector2::new(0.0, h));
    Matrix2::from_columns(&[
        (d.distort(p + ex) - d.distort(p - ex)) / (2.0 * h),
        (d.distort(p + ey) - d.distort(p - ey)) / (2.0 * h),
    ])
}

/// A pose and covariance in ROS's `geometry_msgs/PoseWithCovariance` layout.
///
/// The pose is the object's frame expressed in the camera's optical frame (ROS REP 103's
/// `*_optical_frame`: x right, y down, z forward, OpenCV's axes): `position = t`,
/// `orientation` the unit quaternion `(x, y, z, w)` of `R` (w ≥ 0). `covariance` is the 6 × 6
/// row-major matrix over `(x, y, z, roll, pitch, yaw)`: the message's "rotation about X, Y, Z"
/// are the fixed-axis angles of `R = Rz(yaw)·Ry(pitch)·Rx(roll)` (tf2's `getRPY`/`setRPY`),
/// and the rotation block is first-order through the Jacobian of those angles in `rvec`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RosPoseWithCovariance {
    /// `t`, in the units of the model points.
    pub position: [f64; 3],
    /// Unit quaternion `(x, y, z, w)` of `R`, `w ≥ 0`.
    pub orientation: [f64; 4],
    /// Roll, pitch, yaw of the orientation, radians (pitch in [−π/2, π/2]).
    pub rpy: [f64; 3],
    /// 6 × 6 row-major covariance over `(x, y, z, roll, pitch, yaw)` (model units², rad²).
    pub covariance: [f64; 36],
}

/// Fixed-axis roll, pitch, yaw of `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.
pub fn rotation_to_rpy(r: &Matrix3<f64>) -> Vector3<f64> {
    let pitch = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    let roll = r[(2, 1)].atan2(r[(2, 2)]);
    let yaw = r[(1, 0)].atan2(r[(0, 0)]);
    Vector3::new(roll, pitch, yaw)
}

/// Unit quaternion `(x, y, z, w)`, w ≥ 0, of a rotation matrix.
pub fn rotation_to_quaternion(r: &Matrix3<f64>) -> [f64; 4] {
    let q = nalgebra::UnitQuaternion::from_matrix(r);
    let c = q.coords; // (x, y, z, w)
    let s = if c.w < 0.0 { -1.0 } else { 1.0 };
    [s * c.x, s * c.y, s * c.z, s * c.w]
}

/// Jacobian of `(roll, pitch, yaw)` with respect to `rvec` at `rvec`.
///
/// With `R = Rz(y)·Ry(p)·Rx(r)`, a change of the angles turns the frame by the fixed-frame
/// angular velocity `ω = E·(ṙ, ṗ, ẏ)`, `E = [Rz·Ry·e_x, Rz·e_y, e_z]`; a change of `rvec` by
/// `ω = J_l(rvec)·δrvec` (left Jacobian). So `∂rpy/∂rvec = E⁻¹·J_l(rvec)`, singular where
/// `cos(pitch) = 0` (gimbal lock).
pub fn rpy_jacobian(rvec: &Vector3<f64>) -> Result<Matrix3<f64>> {
    let rpy = rotation_to_rpy(&rvec_to_rotation(rvec));
    let (sp, cp) = rpy.y.sin_cos();
    let (sy, cy) = rpy.z.sin_cos();
    if !(cp.abs() > 1e-9) {
        return Err(Error::Covariance(
            "pitch is ±90° (gimbal lock): roll and yaw, and so ROS's covariance, are undefined",
        ));
    }
    let e = Matrix3::from_columns(&[
        Vector3::new(cy * cp, sy * cp, -sp),
        Vector3::new(-sy, cy, 0.0),
        Vector3::new(0.0, 0.0, 1.0),
    ]);
    let e_inv = e.try_inverse().ok_or(Error::Covariance("gimbal lock"))?;
    Ok(e_inv * left_jacobian(rvec))
}

/// The pose and its `(rvec, t)` covariance in ROS's PoseWithCovariance layout (see
/// [`RosPoseWithCovariance`]). Errors at gimbal lock (pitch ±90°).
pub fn to_ros(pose: &Pose, covariance: &Matrix6<f64>) -> Result<RosPoseWithCovariance> {
    let rvec = pose.rvec();
    let jr = rpy_jacobian(&rvec)?;
    // (x, y, z, roll, pitch, yaw) = A·(rvec, t).
    let mut a = Matrix6::<f64>::zeros();
    a.fixed_view_mut::<3, 3>(0, 3)
        .copy_from(&Matrix3::identity());
    a.fixed_view_mut::<3, 3>(3, 0).copy_from(&jr);
    let c = finite(a * covariance * a.transpose())?;
    let mut flat = [0.0; 36];
    for r in 0..6 {
        for k in 0..6 {
            flat[6 * r + k] = c[(r, k)];
        }
    }
    let rpy = rotation_to_rpy(&pose.r);
    Ok(RosPoseWithCovariance {
        position: [pose.t.x, pose.t.y, pose.t.z],
        orientation: rotation_to_quaternion(&pose.r),
        rpy: [rpy.x, rpy.y, rpy.z],
        covariance: flat,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn right_jacobian_matches_finite_differences() {
        for r in [
            Vector3::new(0.3, -0.2, 0.5),
            Vector3::new(1e-9, 0.0, 2e-9),
            Vector3::new(-2.0, 1.0, 0.7),
        ] {
            let jr = right_jacobian(&r);
            let r0 = rvec_to_rotation(&r);
            let h = 1e-6;
            for k in 0..3 {
                let mut d = Vector3::zeros();
                d[k] = h;
                // log(R(r)ᵀ·R(r + δ)) / h ≈ J_r·e_k.
                let w = rotation_to_rvec(&(r0.transpose() * rvec_to_rotation(&(r + d)))) / h;
                assert!((w - jr.column(k)).norm() < 1e-5, "r {r:?} k {k}");
                let wl = rotation_to_rvec(&(rvec_to_rotation(&(r + d)) * r0.transpose())) / h;
                assert!((wl - left_jacobian(&r).column(k)).norm() < 1e-5);
            }
        }
    }

    #[test]
    fn rpy_jacobian_matches_finite_differences() {
        for r in [
            Vector3::new(0.3, -0.2, 0.5),
            Vector3::new(-1.0, 0.4, 2.2),
            Vector3::new(0.0, 0.0, 0.0),
        ] {
            let j = rpy_jacobian(&r).unwrap();
            let h = 1e-6;
            for k in 0..3 {
                let mut d = Vector3::zeros();
                d[k] = h;
                let a = rotation_to_rpy(&rvec_to_rotation(&(r + d)));
                let b = rotation_to_rpy(&rvec_to_rotation(&(r - d)));
                assert!(
                    ((a - b) / (2.0 * h) - j.column(k)).norm() < 1e-6,
                    "r {r:?} k {k}"
                );
            }
        }
        // The angles reproduce the rotation.
        let r = rvec_to_rotation(&Vector3::new(-1.0, 0.4, 2.2));
        let a = rotation_to_rpy(&r);
        let rz = rvec_to_rotation(&Vector3::new(0.0, 0.0, a.z));
        let ry = rvec_to_rotation(&Vector3::new(0.0, a.y, 0.0));
        let rx = rvec_to_rotation(&Vector3::new(a.x, 0.0, 0.0));
        assert!((rz * ry * rx - r).norm() < 1e-14);
        let gimbal = rotation_to_rvec(&rvec_to_rotation(&Vector3::new(
            0.0,
            std::f64::consts::FRAC_PI_2,
            0.0,
        )));
        assert!(matches!(rpy_jacobian(&gimbal), Err(Error::Covariance(_))));
    }

    #[test]
    fn quaternion_matches_the_rotation() {
        let r = rvec_to_rotation(&Vector3::new(0.4, -1.2, 0.3));
        let [x, y, z, w] = rotation_to_quaternion(&r);
        let q = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        assert!((q.to_rotation_matrix().matrix() - r).norm() < 1e-14);
        assert!(w >= 0.0);
    }
}
