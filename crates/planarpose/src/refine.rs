//! GEOMREF: iterative refinement of a plane's pose on a geometric cost (Collins & Bartoli, IJCV
//! 2014, §4.5: the ML reprojection error for image noise, the symmetric transfer error when the
//! model is noisy too), by Levenberg–Marquardt (Marquardt, SIAM J. Appl. Math. 11, 1963).
//!
//! Contract: `refine_pose(pose, model, obs, opts)` → a pose whose cost is never higher than the
//! input's, and a report of both costs. Six parameters: the rotation is perturbed on the right,
//! `R·exp([δω]ₓ)`, the translation additively, `t + δt`; the iteration runs in the canonical
//! plane frame (centred model) for conditioning and maps back.
//!
//! Costs (all sums of squares):
//! * [`RefineCost::Reprojection`]: `Σ ‖proj(R·Xᵢ + t) − obsᵢ‖²`, in normalised units for
//!   [`Observations::Normalized`], in pixels through the full camera for
//!   [`Observations::Pixels`] (analytic Jacobian through the intrinsics and the lens model).
//! * [`RefineCost::SymmetricTransfer`]: the reprojection term plus, for each image point, the
//!   distance on the plane between the model point and the back-projection of the
//!   (undistorted, normalised) image point through the plane's homography `H = [r1 r2 t]`,
//!   scaled by `s_obs/s_model` (ratio of the RMS spreads of the observations and of the model)
//!   so both terms are in observation units.

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::lm::{minimize, LeastSquares};
use crate::plane::{canonicalize, ModelPoints, DEFAULT_PLANE_TOLERANCE};
use crate::pose::{rvec_to_rotation, skew, Pose};
use crate::reprojection::Observations;
#[cfg(doc)]
use crate::validate::check_finite;
use nalgebra::{Matrix2x3, Matrix3, SMatrix, SVector, Vector2, Vector3};

/// The geometric cost to refine on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RefineCost {
    /// Maximum likelihood for image noise: the reprojection error.
    #[default]
    Reprojection,
    /// Reprojection plus back-projection onto the plane: for noise in model and image.
    SymmetricTransfer,
}

/// Options of [`refine_pose`]: start from `RefineOptions::default()` and set fields with the
/// `with_*` methods (or assign them).
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct RefineOptions {
    /// The cost to minimise (default: the reprojection error).
    pub cost: RefineCost,
    /// Cap on accepted Levenberg–Marquardt steps.
    pub max_iterations: usize,
    /// Largest accepted distance of 3D model points from their fitted plane, relative to their
    /// RMS in-plane spread (default 1e-3).
    pub plane_tolerance: f64,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions {
            cost: RefineCost::Reprojection,
            max_iterations: 100,
            plane_tolerance: DEFAULT_PLANE_TOLERANCE,
        }
    }
}

crate::option_setters!(RefineOptions {
    with_cost(cost: RefineCost);
    with_max_iterations(max_iterations: usize);
    with_plane_tolerance(plane_tolerance: f64);
});

/// What a refinement did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineReport {
    /// Cost (sum of squares) of the input pose (always finite: where it is undefined, a model
    /// point on the camera plane, the refinement is an error).
    pub initial_cost: f64,
    /// Cost of the returned pose, `≤ initial_cost`.
    pub final_cost: f64,
    /// Accepted steps.
    pub iterations: usize,
    /// A local minimum was reached to working precision (not merely the iteration cap).
    pub converged: bool,
}

/// Projection residual `proj(R·x + t) − obs` of object point `x` (canonical or not) and its
/// Jacobian with respect to `(δω, δt)` for the pose `(R·exp([δω]ₓ), t + δt)`. Normalised
/// coordinates when `camera` is `None`, pixels through the camera otherwise. `None` when the
/// point is on the camera plane.
pub fn projection_residual(
    pose: &Pose,
    x: &Vector3<f64>,
    obs: &Vector2<f64>,
    camera: Option<&Camera>,
) -> Option<(Vector2<f64>, SMatrix<f64, 2, 6>)> {
    let (xn, iz) = dehomogenise(&pose.transform(x))?;
    let jpi = Matrix2x3::new(iz, 0.0, -xn.x * iz, 0.0, iz, -xn.y * iz);
    // ∂(R·exp([δω]ₓ)·x)/∂δω = −R·[x]ₓ.
    let dx_dw = -(pose.r * skew(x));
    let (r, jimg) = match camera {
        None => (xn - obs, jpi),
        Some(cam) => {
            // The pixel and ∂pixel/∂xn in one evaluation of the lens model.
            let (px, jk) = cam.denormalize_with_jacobian(xn);
            (px - obs, jk * jpi)
        }
    };
    let mut j = SMatrix::<f64, 2, 6>::zeros();
    j.fixed_view_mut::<2, 3>(0, 0).copy_from(&(jimg * dx_dw));
    j.fixed_view_mut::<2, 3>(0, 3).copy_from(&jimg);
    Some((r, j))
}

/// `(x/z, y/z)` and `1/z` of a camera-frame point; `None` on the camera plane or for a
/// non-finite depth.
#[inline(always)]
fn dehomogenise(xc: &Vector3<f64>) -> Option<(Vector2<f64>, f64)> {
    if xc.z == 0.0 || !xc.z.is_finite() {
        return None;
    }
    let iz = 1.0 / xc.z;
    Some((Vector2::new(xc.x * iz, xc.y * iz), iz))
}

/// The residual of [`projection_residual`] alone (bit for bit the same value), for cost
/// evaluations that need no Jacobian.
#[inline]
fn projection_residual_value(
    pose: &Pose,
    x: &Vector3<f64>,
    obs: &Vector2<f64>,
    camera: Option<&Camera>,
) -> Option<Vector2<f64>> {
    let (xn, _) = dehomogenise(&pose.transform(x))?;
    Some(match camera {
        None => xn - obs,
        Some(cam) => cam.denormalize(xn) - obs,
    })
}

/// Back-projection residual on the plane, `π(H⁻¹·[q, 1]) − u` with `H = [r1 r2 t]` the
/// homography of the canonical plane (z = 0) under `pose`, and its Jacobian with respect to
/// `(δω, δt)`. `None` when `H` is singular or `q` back-projects to infinity.
pub fn backprojection_residual(
    pose: &Pose,
    u: &Vector2<f64>,
    q: &Vector2<f64>,
) -> Option<(Vector2<f64>, SMatrix<f64, 2, 6>)> {
    let r = &pose.r;
    let h = Matrix3::from_columns(&[r.column(0).into_owned(), r.column(1).into_owned(), pose.t]);
    let g = h.try_inverse()?;
    backprojection_with_inverse(pose, &g, u, q)
}

#[inline]
fn backprojection_with_inverse(
    pose: &Pose,
    g: &Matrix3<f64>,
    u: &Vector2<f64>,
    q: &Vector2<f64>,
) -> Option<(Vector2<f64>, SMatrix<f64, 2, 6>)> {
    let p = g * Vector3::new(q.x, q.y, 1.0);
    if p.z == 0.0 || !p.z.is_finite() {
        return None;
    }
    let iz = 1.0 / p.z;
    let b = Vector2::new(p.x * iz, p.y * iz);
    let jpi = Matrix2x3::new(iz, 0.0, -b.x * iz, 0.0, iz, -b.y * iz);
    // dH·p = −R·[(p1, p2, 0)]ₓ·δω + p3·δt and dp = −H⁻¹·dH·p.
    let dhp_dw = -(pose.r * skew(&Vector3::new(p.x, p.y, 0.0)));
    let jw = -(jpi * g * dhp_dw);
    let jt = -(jpi * g) * p.z;
    let mut j = SMatrix::<f64, 2, 6>::zeros();
    j.fixed_view_mut::<2, 3>(0, 0).copy_from(&jw);
    j.fixed_view_mut::<2, 3>(0, 3).copy_from(&jt);
    Some((b - u, j))
}

/// The pose cost in the canonical frame.
struct PoseCost<'a> {
    /// Canonical model points.
    u: &'a [Vector2<f64>],
    /// Undistorted normalised image points, one per model point, for the normalised residual
    /// and the back-projection (empty for the pixel reprojection cost, which does not read it).
    q: &'a [Vector2<f64>],
    /// Pixel observations and their camera, when the residual is in pixels.
    pixels: Option<(&'a Camera, &'a [[f64; 2]])>,
    /// Squared weight of the back-projection term; 0 for the reprojection cost.
    w2: f64,
}

impl PoseCost<'_> {
    /// Visits every residual block with its Jacobian; `None` if one is undefined.
    fn for_each(
        &self,
        pose: &Pose,
        mut f: impl FnMut(&Vector2<f64>, &SMatrix<f64, 2, 6>),
    ) -> Option<()> {
        let g = if self.w2 > 0.0 {
            let r = &pose.r;
            let h = Matrix3::from_columns(&[
                r.column(0).into_owned(),
                r.column(1).into_owned(),
                pose.t,
            ]);
            Some(h.try_inverse()?)
        } else {
            None
        };
        let w = self.w2.sqrt();
        for (i, ui) in self.u.iter().enumerate() {
            let x = Vector3::new(ui.x, ui.y, 0.0);
            let (r, j) = match self.pixels {
                None => projection_residual(pose, &x, &self.q[i], None)?,
                Some((cam, px)) => {
                    projection_residual(pose, &x, &Vector2::new(px[i][0], px[i][1]), Some(cam))?
                }
            };
            f(&r, &j);
            if let Some(g) = &g {
                let (rb, jb) = backprojection_with_inverse(pose, g, ui, &self.q[i])?;
                f(&(rb * w), &(jb * w));
            }
        }
        Some(())
    }
}

impl LeastSquares<6> for PoseCost<'_> {
    type Params = Pose;

    fn cost(&self, pose: &Pose) -> Option<f64> {
        let mut c = 0.0;
        if self.w2 > 0.0 {
            self.for_each(pose, |r, _| c += r.norm_squared())?;
        } else {
            // The reprojection cost without Jacobians: the same residuals, summed in the same
            // order as `normal_equations`, so both report the same cost at the same pose.
            for (i, ui) in self.u.iter().enumerate() {
                let x = Vector3::new(ui.x, ui.y, 0.0);
                let r = match self.pixels {
                    None => projection_residual_value(pose, &x, &self.q[i], None)?,
                    Some((cam, px)) => projection_residual_value(
                        pose,
                        &x,
                        &Vector2::new(px[i][0], px[i][1]),
                        Some(cam),
                    )?,
                };
                c += r.norm_squared();
            }
        }
        c.is_finite().then_some(c)
    }

    fn normal_equations(&self, pose: &Pose) -> Option<(f64, SMatrix<f64, 6, 6>, SVector<f64, 6>)> {
        let mut c = 0.0;
        let mut jtj = SMatrix::<f64, 6, 6>::zeros();
        let mut jtr = SVector::<f64, 6>::zeros();
        self.for_each(pose, |r, j| {
            c += r.norm_squared();
            jtj += j.transpose() * j;
            jtr += j.transpose() * r;
        })?;
        c.is_finite().then_some((c, jtj, jtr))
    }

    fn retract(&self, pose: &Pose, d: &SVector<f64, 6>) -> Pose {
        let dw = Vector3::new(d[0], d[1], d[2]);
        let dt = Vector3::new(d[3], d[4], d[5]);
        Pose::new(pose.r * rvec_to_rotation(&dw), pose.t + dt)
    }
}

/// RMS spread (distance to the centroid) of a point set.
fn spread(points: impl Iterator<Item = Vector2<f64>> + Clone) -> f64 {
    let (mut n, mut mean) = (0.0, Vector2::zeros());
    for p in points.clone() {
        mean += p;
        n += 1.0;
    }
    mean /= n;
    (points.map(|p| (p - mean).norm_squared()).sum::<f64>() / n).sqrt()
}

/// Levenberg–Marquardt from `pose`; an error when the cost is undefined there (never an
/// infinite cost reported as a result).
fn levenberg_marquardt(
    cost: &PoseCost<'_>,
    pose: &Pose,
    max_iterations: usize,
) -> Result<(Pose, RefineReport)> {
    let Some(o) = minimize(cost, *pose, max_iterations) else {
        let on_camera_plane = cost
            .u
            .iter()
            .any(|u| pose.transform(&Vector3::new(u.x, u.y, 0.0)).z == 0.0);
        return Err(if on_camera_plane {
            Error::PointOnCameraPlane
        } else {
            // Only the back-projection can be undefined otherwise: H = [r1 r2 t] is singular
            // when the plane passes through the camera centre.
            Error::DegenerateHomography
        });
    };
    Ok((
        o.params,
        RefineReport {
            initial_cost: o.initial_cost,
            final_cost: o.final_cost,
            iterations: o.iterations,
            converged: o.converged,
        },
    ))
}

/// Refines a pose of canonical model points `u` (centred, z = 0) seen at undistorted normalised
/// image points `q`; residuals in normalised units.
pub fn refine_canonical(
    pose: &Pose,
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
    opts: &RefineOptions,
) -> Result<(Pose, RefineReport)> {
    crate::validate::check_counts(u.len(), q.len(), 3)?;
    crate::validate::check_finite_pose(pose)?;
    let w2 = match opts.cost {
        RefineCost::Reprojection => 0.0,
        RefineCost::SymmetricTransfer => {
            (spread(q.iter().copied()) / spread(u.iter().copied())).powi(2)
        }
    };
    let cost = PoseCost {
        u,
        q,
        pixels: None,
        w2: if w2.is_finite() { w2 } else { 0.0 },
    };
    levenberg_marquardt(&cost, pose, opts.max_iterations)
}

/// Below this RMS reprojection error, relative to the RMS spread of the image points, the data
/// count as noise-free for [`polish_noise_free`]: 1e-6 is above the residual a closed form's
/// rounding leaves on noise-free thin targets (a rotation error about the long axis barely
/// moves the image: RPnP's 3e-5 rad left 2e-8 of the spread) and below any real measurement
/// noise (1e-6 of a 100 px target is 1e-4 px).
pub const NOISE_FREE_RMS: f64 = 1e-6;

/// A pose of canonical points `u` that fits the normalised image points `q` to within
/// `max(NOISE_FREE_RMS, rounding_misfit)` of their RMS spread, polished by up to three
/// Gauss–Newton steps on the reprojection error; any other pose is returned unchanged.
///
/// For the closed forms whose intermediate quantities lose digits on noise-free thin or
/// fronto-parallel configurations (a polynomial root, a square root of rounding-sized
/// quantities): the reprojection error vanishes at the true pose, so the steps take such a
/// pose to rounding, while on noisy data (the gate fails) the method's own answer is kept and
/// its statistics are unchanged. `rounding_misfit` is the relative misfit the caller's own
/// rounding can cause (0 when it is below [`NOISE_FREE_RMS`]): a pose that fits within it is
/// no better determined by the closed form than by its rounding, so it is polished too.
pub fn polish_noise_free(
    pose: &Pose,
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
    rounding_misfit: f64,
) -> Pose {
    let (_, spread2) = crate::homography::normalization::centred_moments(q);
    let sse = crate::reprojection::canonical_fit(pose, u, q).sse();
    // Both sums are over the same points: the ratio of RMS values is √(sse / spread²).
    let gate = NOISE_FREE_RMS.max(rounding_misfit);
    if !(sse <= gate * gate * spread2) || u.len() != q.len() {
        return *pose;
    }
    let cost = PoseCost {
        u,
        q,
        pixels: None,
        w2: 0.0,
    };
    levenberg_marquardt(&cost, pose, 3).map_or(*pose, |(p, _)| p)
}

/// Refines `pose` (object → camera, in the user's frame) of `model` seen at `obs`.
pub fn refine_pose(
    pose: &Pose,
    model: ModelPoints<'_>,
    obs: Observations<'_>,
    opts: &RefineOptions,
) -> Result<(Pose, RefineReport)> {
    crate::validate::check_counts(model.len(), obs.len(), 3)?;
    crate::validate::check_finite_pose(pose)?;
    let mut q = Vec::with_capacity(obs.len());
    let symmetric = opts.cost == RefineCost::SymmetricTransfer;
    let pixels = match obs {
        Observations::Pixels { camera, points } => {
            // Undistortion is only needed for the back-projection term.
            if symmetric {
                camera.normalize_all(points, &mut q)?;
            } else {
                crate::validate::check_finite_rows("image_points", points)?;
            }
            Some((camera, points))
        }
        Observations::Normalized(_) => {
            obs.normalized_points(&mut q)?;
            None
        }
    };
    let mut u = Vec::new();
    let frame = canonicalize(model, opts.plane_tolerance, &mut u)?;
    let w2 = match opts.cost {
        RefineCost::Reprojection => 0.0,
        RefineCost::SymmetricTransfer => {
            let s_obs = match pixels {
                Some((_, px)) => spread(px.iter().map(|p| Vector2::new(p[0], p[1]))),
                None => spread(q.iter().copied()),
            };
            (s_obs / spread(u.iter().copied())).powi(2)
        }
    };
    let cost = PoseCost {
        u: &u,
        q: &q,
        pixels,
        w2: if w2.is_finite() { w2 } else { 0.0 },
    };
    let (p, report) =
        levenberg_marquardt(&cost, &frame.pose_to_canonical(pose), opts.max_iterations)?;
    Ok((frame.pose_to_user(&p), report))
}

/// Refines `pose` of the canonical points `u` (centred, z = 0) of a frame the caller has
/// already computed, on the reprojection error against `obs` (pixels through its camera, or the
/// normalised points, which must equal `q`): the refinement step of `solve(..., refine = true)`
/// and [`crate::solve::solve_square_refined`], with no second canonicalisation and no scoring
/// (the caller scores the refined poses once, in the user's frame). A pose whose cost is
/// undefined (a point on the camera plane, a non-finite pose) is returned unchanged, for the
/// caller's finishing check ([`check_finite`]) to name the problem.
pub(crate) fn refine_in_frame(
    pose: &Pose,
    u: &[Vector2<f64>],
    q: &[Vector2<f64>],
    obs: Observations<'_>,
) -> Pose {
    let cost = PoseCost {
        u,
        q,
        pixels: match obs {
            Observations::Pixels { camera, points } => Some((camera, points)),
            Observations::Normalized(_) => None,
        },
        w2: 0.0,
    };
    minimize(&cost, *pose, RefineOptions::default().max_iterations).map_or(*pose, |o| o.params)
}
