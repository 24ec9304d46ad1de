//! Observations and the honest fit of a pose to them: RMS reprojection error and the in-front flag.
//!
//! One rule for points that are not in front of the camera, used by every sum of squared
//! reprojection errors in the crate (one accumulator, `Fit`): a point with z ≤ 0 (or a NaN z) makes the pose
//! not in front; a point behind the camera (z < 0) still contributes the distance of its
//! pinhole projection (its mirror image), so the error says how badly such a pose fits instead
//! of hiding the point; a point exactly on the camera plane (z = 0) has no projection, its
//! residual cannot be computed and the sum is +inf (so is a NaN sum). An infinite RMS is never
//! a result: the finishing check [`check_finite`] refuses it ([`crate::Error::PointOnCameraPlane`]
//! or [`crate::Error::Overflow`]), and the pose methods' candidate selection, which wants poses
//! in front, ranks a pose that is not in front last.

use crate::camera::Camera;
use crate::error::Result;
use crate::plane::ModelPoints;
use crate::pose::{Candidate, Pose};
use nalgebra::{Vector2, Vector3};

/// What the image points are: pixels seen through a camera, or normalised coordinates.
#[derive(Debug, Clone, Copy)]
pub enum Observations<'a> {
    /// Pixel coordinates; reprojection errors are in pixels through the full camera model
    /// (intrinsics and distortion).
    Pixels {
        /// The camera that saw them.
        camera: &'a Camera,
        /// `(N, 2)` pixels.
        points: &'a [[f64; 2]],
    },
    /// Undistorted normalised coordinates; reprojection errors are in normalised units.
    Normalized(&'a [[f64; 2]]),
}

impl Observations<'_> {
    /// N, the number of points.
    pub fn len(&self) -> usize {
        match self {
            Observations::Pixels { points, .. } => points.len(),
            Observations::Normalized(p) => p.len(),
        }
    }

    /// No points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The undistorted normalised image points, written into `out` (cleared first): pixels go
    /// through the camera, normalised points are checked to be finite.
    pub fn normalized_points(&self, out: &mut Vec<Vector2<f64>>) -> Result<()> {
        match self {
            Observations::Pixels { camera, points } => camera.normalize_all(points, out),
            Observations::Normalized(points) => {
                crate::validate::check_finite_rows("image_points", points)?;
                out.clear();
                out.extend(points.iter().map(|p| Vector2::new(p[0], p[1])));
                Ok(())
            }
        }
    }

    /// Squared distance between observation `i` and the projection of camera-frame point `x`.
    #[inline]
    pub fn squared_error(&self, i: usize, x: &Vector3<f64>) -> f64 {
        let (proj, obs) = match self {
            Observations::Pixels { camera, points } => (camera.project(x), points[i]),
            Observations::Normalized(p) => (Vector2::new(x.x / x.z, x.y / x.z), p[i]),
        };
        (proj - Vector2::new(obs[0], obs[1])).norm_squared()
    }
}

/// Scores `pose` against the data: `rms = sqrt(mean_i ‖proj(R·Xᵢ + t) − obsᵢ‖²)` over every
/// point, and whether every point is strictly in front of the camera (z > 0), by the module's
/// rule for points not in front.
pub fn score(pose: &Pose, model: ModelPoints<'_>, obs: Observations<'_>) -> Candidate {
    let [c] = score_poses(&[*pose], model, obs);
    c
}

/// [`score`] for both candidates in one pass over the data (shared loads, and two independent
/// dependency chains for the CPU to overlap).
pub fn score_pair(
    poses: &[Pose; 2],
    model: ModelPoints<'_>,
    obs: Observations<'_>,
) -> [Candidate; 2] {
    score_poses(poses, model, obs)
}

fn score_poses<const K: usize>(
    poses: &[Pose; K],
    model: ModelPoints<'_>,
    obs: Observations<'_>,
) -> [Candidate; K] {
    // Fast path: pixels through a camera without distortion (the test hoisted out of the loop).
    if let Observations::Pixels { camera, points } = obs {
        if camera.distortion.is_zero() {
            let k = &camera.k;
            let (k00, k01, k02, k11, k12) = (k[(0, 0)], k[(0, 1)], k[(0, 2)], k[(1, 1)], k[(1, 2)]);
            return score_with(poses, model, |i, x| {
                let iz = 1.0 / x.z;
                let (px, py) = (x.x * iz, x.y * iz);
                let dx = k00 * px + k01 * py + k02 - points[i][0];
                let dy = k11 * py + k12 - points[i][1];
                dx * dx + dy * dy
            });
        }
    }
    if let Observations::Pixels { camera, points } = obs {
        // The lens model dispatched once, its projection inlined into the loop.
        return camera.with_projection(ScoreThrough {
            poses,
            model,
            points,
        });
    }
    score_with(poses, model, |i, x| obs.squared_error(i, x))
}

/// [`score_with`] through a camera's projection specialised to its lens model.
struct ScoreThrough<'a, const K: usize> {
    poses: &'a [Pose; K],
    model: ModelPoints<'a>,
    points: &'a [[f64; 2]],
}

impl<const K: usize> crate::camera::WithProjection for ScoreThrough<'_, K> {
    type Output = [Candidate; K];

    #[inline(always)]
    fn run<P: Fn(&Vector3<f64>) -> Vector2<f64>>(self, project: P) -> [Candidate; K] {
        let points = self.points;
        score_with(self.poses, self.model, |i, x| {
            (project(x) - Vector2::new(points[i][0], points[i][1])).norm_squared()
        })
    }
}

fn score_with<const K: usize>(
    poses: &[Pose; K],
    model: ModelPoints<'_>,
    squared_error: impl Fn(usize, &Vector3<f64>) -> f64,
) -> [Candidate; K] {
    let n = model.len();
    let mut fit = [Fit::EMPTY; K];
    let planar = matches!(model, ModelPoints::Planar(_));
    for i in 0..n {
        let p = model.point(i);
        let x: [Vector3<f64>; K] = std::array::from_fn(|k| {
            if planar {
                transform_planar(&poses[k], p.x, p.y)
            } else {
                poses[k].r * p + poses[k].t
            }
        });
        // Every candidate's error computed without a branch (a point on the camera plane gives
        // a value `add_computed` discards), so the K candidates run as K identical lanes.
        let e: [f64; K] = std::array::from_fn(|k| squared_error(i, &x[k]));
        for k in 0..K {
            fit[k].add_computed(&x[k], e[k]);
        }
    }
    let inv_n = 1.0 / n as f64;
    std::array::from_fn(|k| {
        let rms = (fit[k].sse() * inv_n).sqrt();
        Candidate {
            pose: poses[k],
            rms: if rms.is_nan() { f64::INFINITY } else { rms },
            in_front: fit[k].in_front,
        }
    })
}

/// `R·(x, y, 0) + t` without the third column (IEEE forbids the compiler to drop `r·0`).
#[inline(always)]
fn transform_planar(pose: &Pose, x: f64, y: f64) -> Vector3<f64> {
    let (r, t) = (&pose.r, &pose.t);
    Vector3::new(
        r[(0, 0)] * x + r[(0, 1)] * y + t.x,
        r[(1, 0)] * x + r[(1, 1)] * y + t.y,
        r[(2, 0)] * x + r[(2, 1)] * y + t.z,
    )
}

/// A sum of squared reprojection errors under the module's rule for points not in front of the
/// camera (see the module documentation): the one accumulator of every such sum in the crate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Fit {
    sum: f64,
    /// Every point so far had z > 0 in the camera frame.
    pub(crate) in_front: bool,
}

impl Fit {
    /// No points yet.
    pub(crate) const EMPTY: Fit = Fit {
        sum: 0.0,
        in_front: true,
    };

    /// Adds the point at camera-frame position `x`, whose squared error `squared_error`
    /// computes (called only when the point has a projection, z ≠ 0).
    #[inline(always)]
    pub(crate) fn add(&mut self, x: &Vector3<f64>, squared_error: impl FnOnce() -> f64) {
        if !(x.z > 0.0) {
            self.in_front = false;
        }
        if x.z == 0.0 {
            self.sum = f64::INFINITY;
        } else {
            self.sum += squared_error();
        }
    }

    /// [`Fit::add`] with the squared error already computed, whatever it is for a point on the
    /// camera plane (it is then replaced by +inf, which is what `add` leaves in the sum): the
    /// same sum, without a branch.
    #[inline(always)]
    pub(crate) fn add_computed(&mut self, x: &Vector3<f64>, squared_error: f64) {
        self.in_front &= x.z > 0.0;
        self.sum += if x.z == 0.0 {
            f64::INFINITY
        } else {
            squared_error
        };
    }

    /// The sum of squared errors: +inf when a residual could not be computed (a point on the
    /// camera plane) or the sum is NaN.
    #[inline]
    pub(crate) fn sse(&self) -> f64 {
        if self.sum.is_nan() {
            f64::INFINITY
        } else {
            self.sum
        }
    }

    /// [`Fit::sse`] for a pose with every point in front of the camera, +inf otherwise: the
    /// selection criterion of closed forms that must return a pose in front.
    #[inline]
    pub(crate) fn in_front_sse(&self) -> f64 {
        if self.in_front {
            self.sse()
        } else {
            f64::INFINITY
        }
    }
}

/// The [`Fit`] of `pose` to canonical model points `u` (on z = 0) seen at undistorted
/// normalised image points `q` (same length): squared errors in normalised units.
pub(crate) fn canonical_fit(pose: &Pose, u: &[Vector2<f64>], q: &[Vector2<f64>]) -> Fit {
    let mut fit = Fit::EMPTY;
    for (ui, qi) in u.iter().zip(q) {
        let x = transform_planar(pose, ui.x, ui.y);
        fit.add(&x, || {
            (Vector2::new(x.x / x.z, x.y / x.z) - qi).norm_squared()
        });
    }
    fit
}

pub use crate::validate::check_finite;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;
    use nalgebra::Matrix3;

    /// A camera looking along +z from `(0, 0, −t_z)` at the plane z = 0 of the object, with the
    /// object plane tilted about y so that the points with x > 2 are behind the camera.
    fn tilted(t_z: f64) -> Pose {
        // R maps (x, y, 0) to (x·c, y, −x·s): z_cam = t_z − x·s.
        let (s, c) = (0.5f64.sin(), 0.5f64.cos());
        Pose::new(
            Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c),
            Vector3::new(0.0, 0.0, t_z),
        )
    }

    #[test]
    fn one_rule_for_points_not_in_front() {
        let pose = tilted(1.0);
        let s = 0.5f64.sin();
        let q = [Vector2::new(0.01, 0.02); 3];
        // In front, behind (mirror projection) and on the camera plane (x = t_z / s).
        let u = [
            Vector2::new(0.1, 0.2),
            Vector2::new(3.0, 0.2),
            Vector2::new(1.0 / s, 0.2),
        ];
        let mirror = {
            let x = pose.transform(&Vector3::new(3.0, 0.2, 0.0));
            assert!(x.z < 0.0);
            (Vector2::new(x.x / x.z, x.y / x.z) - q[1]).norm_squared()
        };
        let front = canonical_fit(&pose, &u[..1], &q[..1]);
        assert!(front.in_front && front.sse().is_finite());
        let behind = canonical_fit(&pose, &u[..2], &q[..2]);
        assert!(!behind.in_front);
        assert_eq!(
            behind.sse(),
            front.sse() + mirror,
            "z < 0 counts its mirror image"
        );
        assert_eq!(behind.in_front_sse(), f64::INFINITY);
        let x = pose.transform(&Vector3::new(u[2].x, u[2].y, 0.0));
        assert_eq!(
            x.z, 0.0,
            "the third point must lie on the camera plane exactly"
        );
        let on_plane = canonical_fit(&pose, &u, &q);
        assert!(!on_plane.in_front);
        assert_eq!(
            on_plane.sse(),
            f64::INFINITY,
            "no projection: the sum is +inf"
        );

        // The user-frame score follows the same rule, and the finishing check refuses +inf.
        let model: Vec<[f64; 2]> = u.iter().map(|p| [p.x, p.y]).collect();
        let obs: Vec<[f64; 2]> = q.iter().map(|p| [p.x, p.y]).collect();
        let c = score(
            &pose,
            ModelPoints::Planar(&model[..2]),
            Observations::Normalized(&obs[..2]),
        );
        assert!(!c.in_front);
        assert_eq!(c.rms, (behind.sse() / 2.0).sqrt());
        assert!(
            check_finite(&c).is_ok(),
            "a finite RMS behind the camera is a result"
        );
        let c = score(
            &pose,
            ModelPoints::Planar(&model),
            Observations::Normalized(&obs),
        );
        assert_eq!(c.rms, f64::INFINITY);
        assert!(matches!(check_finite(&c), Err(Error::PointOnCameraPlane)));
    }

    #[test]
    fn nan_sums_are_infinite() {
        let mut fit = Fit::EMPTY;
        fit.add(&Vector3::new(0.0, 0.0, 1.0), || f64::NAN);
        assert_eq!(fit.sse(), f64::INFINITY);
        let mut fit = Fit::EMPTY;
        fit.add(&Vector3::new(0.0, 0.0, f64::NAN), || 1.0);
        assert!(!fit.in_front, "a NaN depth is not in front");
    }

    #[test]
    fn canonical_fit_is_the_normalised_score() {
        let pose = tilted(4.0);
        let u: Vec<Vector2<f64>> = (0..7)
            .map(|i| Vector2::new((i as f64 * 0.7).sin(), (i as f64 * 1.3).cos()))
            .collect();
        let q: Vec<Vector2<f64>> = (0..7)
            .map(|i| Vector2::new(0.01 * i as f64, -0.02 * i as f64))
            .collect();
        let model: Vec<[f64; 2]> = u.iter().map(|p| [p.x, p.y]).collect();
        let obs: Vec<[f64; 2]> = q.iter().map(|p| [p.x, p.y]).collect();
        let c = score(
            &pose,
            ModelPoints::Planar(&model),
            Observations::Normalized(&obs),
        );
        let fit = canonical_fit(&pose, &u, &q);
        assert!(c.in_front && fit.in_front);
        assert_eq!(c.rms, (fit.sse() / 7.0).sqrt());
    }
}
